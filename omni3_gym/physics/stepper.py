"""The batch steppers of the compiled physics (numba): the validation of a batch, the steppers of each
configuration, and their calls on one thread or in blocks of rows.

They step the same closed form as ``reference.dynamics.forward_dynamics`` (eq. 2.15), written per robot with
scalars (``physics.rigid``, ``physics.friction``, ``physics.slip``, the drives' ``actuators.motors``) so that
one robot's step costs a few hundred nanoseconds and a batch is a loop over robots.
``tests/physics/test_kernels.py`` holds every compiled function of the physics against the NumPy reference.

Each robot's parameters are its own row of the parameter table (``params.Col``
names the columns; ``params.derive_columns`` computes ``x11 = X22``, ``x33``, the
coupling ``c = 3 I1 / (2 r²)`` and the reciprocals that turn the hot path's
divisions into multiplications), so the robots of one batch may all differ.

The drive (``actuators.base.Drive``) turns each wheel's command into its torque inside the integration,
through its compiled methods: the ideal drive holds the command as the torque; the DC motor drive holds it
as the motor voltage and evaluates the motor's torque at every RK4 stage from that stage's wheel speed; the
velocity drives hold it as a wheel-speed setpoint that a discrete PI loop turns into the motor voltage every
``update_every`` substeps.

Speed and compile time: each combination of friction law, integrator and drive gets its own batch stepper
(``_make_stepper``), compiled on first use, whose two codes are constants and whose drive's methods are
inlined, so numba prunes every branch on them and a process compiles only what it steps. The stepper steps
robots two at a time, so that the processor overlaps two independent dependency chains (the friction solve is
a sequential Gauss-Seidel sweep); a batch of one (the single env) gets a stepper of one robot at a time
instead, which compiles in half the time. ``step_one`` is the one-robot reference the tests hold both to, bit
for bit. The stages of a substep are inlined into the stepper by numba; the RK4 derivative is a compiled call
(LLVM inlines it where the codes are constants), since numba copies an inlined function's whole IR at every
call site. First use of a configuration compiles in seconds (``bench/cold_start.py``); later processes load it
from numba's cache.
"""

from __future__ import annotations

import math
from typing import Any

from omni3_gym.actuators.base import Drive
from omni3_gym.actuators.motors import DRIVE_STATE_SIZE, WHEEL_RATE
from omni3_gym.codes import (
    BAD_SHAPE,
    BAD_STATE,
    MULTIRATE,
    NONFINITE_RESULT,
    OK,
    RIGID,
    RK4,
    SHAPE_OF_ACTIVE,
    SHAPE_OF_COMMAND,
    SHAPE_OF_DRIVE_STATE,
    SHAPE_OF_STATE,
    SHAPE_OF_TABLE,
    SLIP,
)
from omni3_gym.jit import compiled
from omni3_gym.params import N_COLUMNS
from omni3_gym.physics.blocks import in_row_blocks
from omni3_gym.physics.friction import _implicit_law, implicit_friction, implicit_friction_two
from omni3_gym.physics.geometry import (
    _first_diverged,
    _first_nonfinite,
    _load,
    _load_row,
    _store,
    _store_row,
    first_diverged_robot,
    row_of,
)
from omni3_gym.physics.multirate import make_multirate_stepper
from omni3_gym.physics.rigid import _drive_update, _euler_smooth, _finish_substep, _rk4_smooth
from omni3_gym.physics.slip import slip_substep


def _make_validator(drive_class: type[Drive]) -> Any:
    @compiled
    def validate_batch(table, state, command, active, drive_state):  # pragma: no cover - compiled
        """``(status, flat index)`` of the first bad command or state of the active rows, or ``(OK, -1)``;
        ``(BAD_SHAPE, SHAPE_OF_...)`` first if an array's shape does not fit the state's N rows."""
        drive = drive_class()
        n = state.shape[0]
        if state.shape[1] != 9:
            return BAD_SHAPE, SHAPE_OF_STATE
        if command.shape[0] != n or command.shape[1] != 3:
            return BAD_SHAPE, SHAPE_OF_COMMAND
        if active.shape[0] != n:
            return BAD_SHAPE, SHAPE_OF_ACTIVE
        if table.shape[1] != N_COLUMNS or (table.shape[0] != 1 and table.shape[0] != n):
            return BAD_SHAPE, SHAPE_OF_TABLE
        if drive_state.shape[0] != n or drive_state.shape[1] != DRIVE_STATE_SIZE:
            return BAD_SHAPE, SHAPE_OF_DRIVE_STATE
        not_finite, past_limit = drive.command_statuses()
        for i in range(n):
            if not active[i]:
                continue
            limit = drive.command_limit(row_of(table, i))
            for j in range(3):
                t = command[i, j]
                if not math.isfinite(t):
                    return not_finite, i * 3 + j
                if abs(t) > limit:
                    return past_limit, i * 3 + j
            j = _first_nonfinite(state[i])
            if j >= 0:
                return BAD_STATE, i * 9 + j
        return OK, -1

    return validate_batch


_VALIDATORS: dict[type[Drive], Any] = {}


def validate_batch(table, drive, state, command, active, drive_state):
    """``(status, flat index)`` of the first bad command or state of the active rows of a batch under ``drive``
    (``actuators.base.Drive``), or ``(OK, -1)``; ``(BAD_SHAPE, SHAPE_OF_...)`` first if an array's shape does not
    fit the state's N rows. Compiled once per drive class."""
    drive_class = type(drive)
    if drive_class not in _VALIDATORS:
        _VALIDATORS[drive_class] = _make_validator(drive_class)
    return _VALIDATORS[drive_class](table, state, command, active, drive_state)


def _make_stepper(code: int, integrator: int, drive_class: type[Drive]):
    """The batch step of one friction law, integrator and drive, compiled on first use.

    The two codes are constants of the compiled function, so every branch on them folds away, and the drive's
    methods are inlined; a process compiles only the combinations it steps (numba caches each on disk by its
    constants and drive class).

    A stepper takes its inputs as valid: ``validate_batch`` checks them first (``step_batch``,
    ``Simulator.step_inplace``), unless the caller made them valid itself (``RobotBatch``), which then never
    compiles the check. It reports a step whose result is not finite or diverged (``NONFINITE_RESULT``,
    ``DIVERGED``).
    """

    @compiled
    def stepper(table, h, substeps, update_every, iterations, state, command, drive_state, active):  # pragma: no cover
        drive = drive_class()
        n = state.shape[0]
        implicit = _implicit_law(code)
        period = h * update_every
        first_bad = -1  # the flat state index of the first row, in row order, that left the finite
        # consecutive active rows two at a time, so that the processor overlaps their independent work
        # (the friction solve is a sequential sweep); an odd last row is paired with itself.
        # The rows are found by scanning rather than listed in an array: an array made here would
        # compile an allocation of its own on first use. Written out here rather than called: an
        # inlined call would copy all of it in numba's IR
        a = 0
        while True:
            while a < n and not active[a]:
                a += 1
            if a >= n:
                break
            b = a + 1
            while b < n and not active[b]:
                b += 1
            last = b >= n
            if last:
                b = a
            kp_a, kp_b = row_of(table, a), row_of(table, b)
            # the states and commands as numbers, not row views: a view costs a reference count
            # increment and decrement (atomic) per robot
            command_a = (command[a, 0], command[a, 1], command[a, 2])
            command_b = (command[b, 0], command[b, 1], command[b, 2])
            # an odd last row's second copy shares its drive's row, updated once a substep (below): the copy
            # would compute the same values from the same inputs. A copied row would compile an allocation
            drive_a, drive_b = drive_state[a], drive_state[b]
            drive.begin(command_a, drive_a)
            drive.begin(command_b, drive_b)
            qa, qb = _load_row(state, a), _load_row(state, b)
            # each heading's sine and cosine, computed once for the drive, the smooth part and the friction
            sa, ca, sb, cb = math.sin(qa[2]), math.cos(qa[2]), math.sin(qb[2]), math.cos(qb[2])
            for k in range(substeps):
                tick = k % update_every
                # written out per robot: a loop over the pair choosing each robot's row views counted a
                # reference up and down for every choice
                _drive_update(kp_a, drive, h, period, tick, qa, sa, ca, command_a, drive_a)
                if b != a:
                    _drive_update(kp_b, drive, h, period, tick, qb, sb, cb, command_b, drive_b)
                held_a = drive.held(drive_a, command_a[0], command_a[1], command_a[2])
                held_b = drive.held(drive_b, command_b[0], command_b[1], command_b[2])
                # a branch on a constant: numba drops the other before inlining, so it costs no compile time
                if integrator == RK4:
                    qa = _rk4_smooth(kp_a, code, drive, held_a, h, qa, sa, ca)
                    qb = _rk4_smooth(kp_b, code, drive, held_b, h, qb, sb, cb)
                    if implicit:  # the friction acts at the heading the smooth part reached
                        sa, ca, sb, cb = math.sin(qa[2]), math.cos(qa[2]), math.sin(qb[2]), math.cos(qb[2])
                else:  # whose smooth part leaves the heading as it was
                    qa = _euler_smooth(kp_a, code, drive, held_a, h, qa, sa, ca)
                    qb = _euler_smooth(kp_b, code, drive, held_b, h, qb, sb, cb)
                va, vb = (qa[3], qa[4], qa[5]), (qb[3], qb[4], qb[5])
                if implicit:
                    va, vb = implicit_friction_two(kp_a, kp_b, code, (sa, ca), va, (sb, cb), vb, h, iterations)
                qa, sa, ca = _finish_substep(kp_a, integrator, implicit, h, qa, va)
                qb, sb, cb = _finish_substep(kp_b, integrator, implicit, h, qb, vb)
            _store_row(state, a, qa)
            j = _first_diverged(qa)
            if j >= 0 and first_bad < 0:
                first_bad = a * 9 + j
            if b != a:
                _store_row(state, b, qb)
                j = _first_diverged(qb)
                if j >= 0 and first_bad < 0:
                    first_bad = b * 9 + j
            a = n if last else b + 1
        if first_bad >= 0:
            return NONFINITE_RESULT, first_bad
        return OK, -1

    return stepper


def _make_single_stepper(code: int, integrator: int, drive_class: type[Drive]):
    """The batch step of ``_make_stepper`` one robot at a time, for a batch of one, which the paired
    stepper would step alongside a copy of itself. ``step_one``'s steps, bit for bit, written out again
    rather than inlined from a shared function: numba does not fold the branches on the codes inside an
    inlined function, and the shared form compiled markedly slower."""

    @compiled
    def stepper(table, h, substeps, update_every, iterations, state, command, drive_state, active):  # pragma: no cover
        drive = drive_class()
        implicit = _implicit_law(code)
        period = h * update_every
        for i in range(state.shape[0]):
            if not active[i]:
                continue
            kp, ds, cmd = row_of(table, i), drive_state[i], command[i]
            drive.begin(cmd, ds)
            q = _load(state[i])
            s, c = math.sin(q[2]), math.cos(q[2])  # carried as in the paired stepper
            for k in range(substeps):
                _drive_update(kp, drive, h, period, k % update_every, q, s, c, cmd, ds)
                held = drive.held(ds, cmd[0], cmd[1], cmd[2])
                if integrator == RK4:
                    q = _rk4_smooth(kp, code, drive, held, h, q, s, c)
                    if implicit:
                        s, c = math.sin(q[2]), math.cos(q[2])
                else:
                    q = _euler_smooth(kp, code, drive, held, h, q, s, c)
                v = (q[3], q[4], q[5])
                if implicit:
                    v = implicit_friction(kp, code, s, c, q[3], q[4], q[5], h, iterations)
                q, s, c = _finish_substep(kp, integrator, implicit, h, q, v)
            _store(state[i], q)
            j = _first_diverged(state[i])
            if j >= 0:
                return NONFINITE_RESULT, i * 9 + j
        return OK, -1

    return stepper


def _make_slip_stepper(code: int, drive_class: type[Drive]):
    """The batch step under the slip contact for one friction law and drive, one robot at a time
    (``slip_substep`` per substep, the drive's work as in the rigid steppers, at the wheels' own speeds,
    which are kept in ``drive_state[:, WHEEL_RATE:]``)."""

    @compiled
    def stepper(table, h, substeps, update_every, iterations, state, command, drive_state, active):  # pragma: no cover
        drive = drive_class()
        period = h * update_every
        for i in range(state.shape[0]):
            if not active[i]:
                continue
            row, ds, cmd = row_of(table, i), drive_state[i], command[i]
            drive.begin(cmd, ds)
            q = _load(state[i])
            w = (ds[WHEEL_RATE], ds[WHEEL_RATE + 1], ds[WHEEL_RATE + 2])
            for k in range(substeps):
                drive.update(row, h, period, k % update_every, w, cmd, ds)
                held = drive.held(ds, cmd[0], cmd[1], cmd[2])
                t1, t2, t3 = drive.torques(row, held, w[0], w[1], w[2])
                q, w = slip_substep(row, code, h, iterations, q, w, t1, t2, t3)
            _store(state[i], q)
            for k in range(3):
                ds[WHEEL_RATE + k] = w[k]
            j = first_diverged_robot(state[i], w)
            if j >= 0:
                return NONFINITE_RESULT, i * 9 + j
        return OK, -1

    return stepper


_STEPPERS: dict[tuple[int, int, type[Drive], int, bool], Any] = {}


def _stepper(code: int, integrator: int, drive: Drive, contact: int = RIGID, paired: bool = True) -> Any:
    """The batch stepper of a friction law, integrator, drive and contact (the slip contact has integrators of
    its own, semi-implicit Euler and the multirate step, and steps one robot at a time), made and compiled on
    first use; ``paired`` False gives the rigid contact's one-robot stepper (``_make_single_stepper``)."""
    key = (int(code), int(integrator), type(drive), int(contact), bool(paired) or contact == SLIP)
    if key not in _STEPPERS:
        if contact == SLIP and integrator == MULTIRATE:
            _STEPPERS[key] = make_multirate_stepper(key[0], key[2])
        elif contact == SLIP:
            _STEPPERS[key] = _make_slip_stepper(key[0], key[2])
        elif paired:
            _STEPPERS[key] = _make_stepper(key[0], key[1], key[2])
        else:
            _STEPPERS[key] = _make_single_stepper(key[0], key[1], key[2])
    return _STEPPERS[key]


def _batch_stepper(code: int, integrator: int, drive: Drive, contact: int, rows: int) -> Any:
    """The stepper for a batch of ``rows``: paired from two robots on, the one-robot stepper for one
    (which compiles in about half the time: a single env's first step waits for no paired stepper)."""
    return _stepper(code, integrator, drive, contact, paired=rows > 1)


def step_batch(
    table, code, integrator, drive, h, substeps, update_every, iterations, state, command, drive_state, active,
    contact=RIGID, after_block=None,
):  # fmt: skip
    """Validate and advance a batch on one thread: ``state`` (N, 9) and ``drive_state`` (N, DRIVE_STATE_SIZE) in place.

    ``table`` (N, N_COLUMNS) holds each robot's parameters, or one row (1, N_COLUMNS) that all share;
    ``command`` (N, 3) the drive's commands. Rows where ``active`` (N,) bool is False are neither
    checked nor stepped.

    Returns ``(status, index)``: ``OK`` or the first offending flat index into ``command``
    (BAD_TORQUE, TORQUE_LIMIT, BAD_COMMAND) or ``state`` (BAD_STATE, NONFINITE_RESULT).
    Validation runs before any robot is stepped. ``after_block(0, N)``, if given, runs once every row
    stepped to a finite state (the one block of ``step_batch_threaded`` on one thread).
    """
    status, index = validate_batch(table, drive, state, command, active, drive_state)
    if status != OK:
        return status, index
    status, index = _batch_stepper(code, integrator, drive, contact, state.shape[0])(
        table, h, substeps, update_every, iterations, state, command, drive_state, active
    )
    if status == OK and after_block is not None:
        after_block(0, state.shape[0])
    return status, index


def step_batch_threaded(
    table, code, integrator, drive, h, substeps, update_every, iterations, state, command, drive_state, active, threads,
    contact=RIGID, timing=None, after_block=None, alongside=None, validate=True,
):  # fmt: skip
    """``step_batch`` on ``threads`` threads, each stepping a contiguous block of rows (``in_row_blocks``):
    the same result, bit for bit (a robot's step does not depend on which robot it is paired with).
    ``timing`` (``StageTiming``, the caller's) keeps the step on one thread while it is too cheap to split.
    ``after_block(lo, hi)``, if given, runs on each block's thread once its rows stepped to finite states.

    Validation of the whole batch comes first, as in ``step_batch`` (``validate`` False: the caller made the
    inputs valid itself); a non-finite result is reported at the first offending row.
    """
    if validate:
        status, index = validate_batch(table, drive, state, command, active, drive_state)
        if status != OK:
            return status, index
    stepper = _batch_stepper(code, integrator, drive, contact, state.shape[0])

    def block(lo: int, hi: int) -> tuple[int, int]:
        rows = table[lo:hi] if table.shape[0] > 1 else table
        status, index = stepper(
            rows, h, substeps, update_every, iterations, state[lo:hi], command[lo:hi], drive_state[lo:hi],
            active[lo:hi],
        )  # fmt: skip
        if status == OK and after_block is not None:
            after_block(lo, hi)
        return status, index

    for lo, (status, index) in in_row_blocks(state.shape[0], threads, block, timing, alongside):
        if status != OK:  # NONFINITE_RESULT: a flat index into the block's state, 9 entries a row
            return status, index + lo * 9
    return OK, -1
