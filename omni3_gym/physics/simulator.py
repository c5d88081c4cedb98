"""Batched time stepping of the robot: pose, velocity and wheel angles under held torques.

State layout, shape (..., 9), float64::

    [x, y, theta, x_dot, y_dot, theta_dot, psi1, psi2, psi3]
     m  m  rad    m/s    m/s    rad/s      rad   rad   rad

Wheel speeds are not state: they follow from the pose velocity by eq. 2.7, so
the constraint ``r psi_dot = J q2_dot`` holds exactly at every step; the wheel
angles are integrated alongside by the same integrator.

One call of ``Simulator.step`` advances by the control period ``dt``, split into
``substeps`` equal substeps, with the drive's commands held (zero-order hold).
The plain NumPy twin of the step, the reference the kernels are tested against,
is ``omni3_gym.reference.numpy_reference``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from omni3_gym import codes
from omni3_gym.actuators import drives, motors
from omni3_gym.actuators.drives import Drive, as_drive, new_drive_state, unread_group_message
from omni3_gym.actuators.motors import DRIVE_STATE_SIZE
from omni3_gym.jit import entry_point
from omni3_gym.params import (
    CONTACT_MODELS,
    FRICTION_MODELS,
    IMPLICIT_FRICTION,
    N_COLUMNS,
    Col,
    DCMotorParams,
    ParameterSet,
    RobotParams,
    SpeedControllerParams,
    as_parameters,
    as_robot_params,
    is_integer,
)
from omni3_gym.physics import blocks, geometry, stepper
from omni3_gym.reference.kinematics import wheel_speeds
from omni3_gym.shapes import batch_shape, triples

STATE_SIZE = 9


def available_cores() -> int:
    """The cores this process may run on (its affinity, where the system has one)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


_FLOAT64 = np.dtype(np.float64)


def _check_float_arrays(**arrays: Any) -> None:
    """Raise naming the first of ``arrays`` that is not a 2-D float64 array (an ndarray subclass may be)."""
    for name, array in arrays.items():
        if not isinstance(array, np.ndarray) or array.dtype != np.float64 or array.ndim != 2:
            got = f"a {array.ndim}-D {array.dtype} array" if isinstance(array, np.ndarray) else type(array).__name__
            raise ValueError(f"{name} must be a 2-D float64 array, got {got}")


POSE = slice(0, 3)
VELOCITY = slice(3, 6)
WHEEL_ANGLE = slice(6, 9)

DEFAULT_DT = 0.02
DEFAULT_SUBSTEPS = 2
DEFAULT_INTEGRATOR = "rk4"
DEFAULT_FRICTION_ITERATIONS = 16
_SLIP_FRICTION = ("none", *IMPLICIT_FRICTION)

_STATE_NAMES = ("x", "y", "theta", "x_dot", "y_dot", "theta_dot", "psi1", "psi2", "psi3")


def make_state(pose: ArrayLike, velocity: ArrayLike | None = None, wheel_angle: ArrayLike | None = None) -> np.ndarray:
    """Pack pose (..., 3), velocity (..., 3) and wheel angles (..., 3) into a state (..., 9)."""
    (pose,) = triples(pose=pose)
    velocity = np.zeros_like(pose) if velocity is None else velocity
    wheel_angle = np.zeros_like(pose) if wheel_angle is None else wheel_angle
    pose, velocity, wheel_angle = triples(pose=pose, velocity=velocity, wheel_angle=wheel_angle)
    out = np.empty(batch_shape(pose=pose, velocity=velocity, wheel_angle=wheel_angle) + (STATE_SIZE,))
    out[..., POSE] = pose
    out[..., VELOCITY] = velocity
    out[..., WHEEL_ANGLE] = wheel_angle
    return out


class Simulator:
    """Steps batches of robots; holds no state of its own.

    Args:
        robot: ``RobotParams``, a mapping of its fields, or a preset name.
        dt: control period in s (commands held over it).
        substeps: integration substeps per control period.
        integrator: ``"rk4"`` (4th order) or ``"semi_implicit_euler"`` (1st order, symplectic); for the slip
            contact also ``"multirate"``: the wheels, motors and speed loop at every tick of ``controller.period``,
            the body at the substeps, which must each be a whole number of ticks (``physics.multirate``).
        friction_iterations: projected Gauss-Seidel sweeps of the implicit friction models and of the slip
            contact (on the rigid contact the other laws solve nothing: a value other than the default is an error).
        actuator: the drive's name (``drives.DRIVES``): what a wheel command is.
        motor: ``DCMotorParams`` or a mapping of its fields (the motor drives).
        controller: ``SpeedControllerParams`` or a mapping of its fields (the velocity drives); its
            ``period`` must be a whole number of substeps.
        num_threads: threads that step a large batch, each a block of rows, where the step's timed runs
            found the split faster (``blocks.StageTiming``); the result does not depend on it. At most the
            cores this process may run on; ``close()`` ends the threads (with the last simulator using them).

    Each call takes an optional parameter table (N, N_COLUMNS), one row per robot; without one
    every robot has the nominal parameters given here. Its settings are read-only once made (make another
    simulator for others); it keeps, privately, the arrays and entry points of its calls on arrays not its own.
    """

    SETTINGS = ("robot", "dt", "substeps", "integrator", "friction_iterations", "actuator", "motor", "controller",
                "num_threads")  # fmt: skip

    params: RobotParams
    drive: Drive
    update_every: int
    contact_code: int

    def __init__(
        self,
        robot: Any = None,
        dt: float = DEFAULT_DT,
        substeps: int = DEFAULT_SUBSTEPS,
        integrator: str = DEFAULT_INTEGRATOR,
        friction_iterations: int = DEFAULT_FRICTION_ITERATIONS,
        actuator: Any = None,
        motor: Any = None,
        controller: Any = None,
        num_threads: int = 1,
    ) -> None:
        self.robot, self.dt, self.substeps, self.integrator = robot, dt, substeps, integrator
        self.friction_iterations, self.actuator, self.motor, self.controller = (
            friction_iterations, actuator, motor, controller
        )  # fmt: skip
        self.num_threads = num_threads
        self._own_arrays: dict[Any, Any] = {}  # nominal tables, masks, drive states and timings of foreign calls
        self._entries: dict[Any, Any] = {}  # the steppers' entry points (``own_arrays``), which do not pickle
        self._resolve()
        self._made = True
        self._holds_pool = self.num_threads > 1
        if self._holds_pool:
            blocks.hold_pool(self.num_threads)

    def replace(self, **changes: Any) -> Simulator:
        """A new simulator with these settings and ``changes`` (names of ``SETTINGS``), validated as any."""
        unknown = sorted(set(changes) - set(self.SETTINGS))
        if unknown:
            raise TypeError(f"unknown Simulator setting(s) {unknown}; settings: {list(self.SETTINGS)}")
        return Simulator(**{name: getattr(self, name) for name in self.SETTINGS} | changes)

    def close(self) -> None:
        """Let go of the worker threads (the last simulator of ``num_threads`` threads to close ends them)."""
        if self._holds_pool:
            self._holds_pool = False
            blocks.release_pool(self.num_threads)

    def __setattr__(self, name: str, value: Any) -> None:
        if getattr(self, "_made", False) and not name.startswith("_"):
            raise AttributeError(f"a Simulator's settings are read-only ({name}): make a new Simulator instead")
        super().__setattr__(name, value)

    def __repr__(self) -> str:
        settings = ", ".join(f"{name}={getattr(self, name)!r}" for name in self.SETTINGS)
        return f"Simulator({settings})"

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_entries": {}}  # a copy finds its own entry points on its first step

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self._holds_pool:  # a copy (another process's, perhaps) holds a pool of its own
            blocks.hold_pool(self.num_threads)

    def _resolve(self) -> None:
        """Validate the settings and derive what the kernels read from them."""
        self.params = as_robot_params(self.robot)
        self.robot = self.params
        self.motor = as_parameters(DCMotorParams, self.motor, "motor")
        self.controller = as_parameters(SpeedControllerParams, self.controller, "controller")
        self.drive = as_drive(self.actuator)
        self.actuator = self.drive.name
        for group, given, default in (
            ("motor", self.motor, DCMotorParams()),
            ("controller", self.controller, SpeedControllerParams()),
        ):
            # a setting the drive never reads would be silently without effect
            if group not in self.drive.groups and given != default:
                raise ValueError(unread_group_message(f"{group}=", group, self.actuator) + f", or leave {group}= out")
        if (
            isinstance(self.dt, bool)
            or not isinstance(self.dt, (int, float))
            or not np.isfinite(self.dt)
            or self.dt <= 0
        ):
            raise ValueError(f"dt must be a finite number > 0 (seconds), got {self.dt!r}")
        self.dt = float(self.dt)
        for name in ("substeps", "friction_iterations", "num_threads"):
            value = getattr(self, name)
            if not is_integer(value) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
            setattr(self, name, int(value))
        cores = available_cores()
        if self.num_threads > cores:
            raise ValueError(
                f"num_threads={self.num_threads} is more than the {cores} core(s) this process may run on: "
                f"threads beyond them only wait for one another; take num_threads <= {cores}"
            )
        if self.integrator not in codes.INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(codes.INTEGRATORS)}, got {self.integrator!r}")
        multirate = self.integrator == "multirate"
        update_every = self._ticks_per_substep() if multirate else self._substeps_per_tick(self.substeps)
        if update_every is None and multirate:
            raise ValueError(
                f"the multirate step runs the wheels at the speed loop's ticks: dt / substeps = {self.substep} s "
                f"must be a whole number of controller.period = {self.controller.period} s; change substeps"
            )
        if update_every is None:
            fitting = self._fitting_substeps(1)
            raise ValueError(
                f"controller.period = {self.controller.period} s must be a whole number of substeps "
                f"(dt / substeps = {self.substep} s) that divides the {self.substeps} substeps of a control "
                f"period; change substeps or the period"
                + (f" (substeps={fitting} fits)" if fitting is not None else "")
            )
        self.update_every = update_every
        self.contact_code = CONTACT_MODELS[self.params.contact]
        solved = self.params.friction in IMPLICIT_FRICTION or self.contact_code == codes.SLIP
        if not solved and self.friction_iterations != DEFAULT_FRICTION_ITERATIONS:
            raise ValueError(
                f"friction_iterations sets the sweeps of the solve of the implicit friction laws "
                f"{list(IMPLICIT_FRICTION)} and of the slip contact; friction={self.params.friction!r} on the rigid "
                f"contact has none, so it would change nothing: choose one of those laws, or leave "
                f"friction_iterations out"
            )
        if self.contact_code == codes.SLIP:
            if self.integrator not in ("semi_implicit_euler", "multirate"):
                raise ValueError(
                    "the slip contact is integrated by semi-implicit Euler (its traction is stiff), at every "
                    "substep or at two rates: pass integrator='semi_implicit_euler' or 'multirate', not "
                    f"{self.integrator!r}"
                )
            if self.params.friction not in _SLIP_FRICTION:
                raise ValueError(
                    f"the slip contact takes the friction models {list(_SLIP_FRICTION)}, "
                    f"got friction={self.params.friction!r}"
                )
        elif multirate:
            raise ValueError(
                "integrator='multirate' steps the slip contact's wheels apart from the body; the rigid contact "
                "has no wheels of their own: take robot contact='slip', or another integrator"
            )
        if self.drive.motorized:
            self.check_motor_stability(self.nominal_table(1))
        kernel_args = (
            FRICTION_MODELS[self.params.friction],
            codes.INTEGRATORS[self.integrator],
            self.drive,
            self.dt / self.substeps,
            self.substeps,
            update_every,
            self.friction_iterations,
        )
        self._kernel_args = kernel_args

    def _substeps_per_tick(self, substeps: int) -> int | None:
        """The substeps per tick of the velocity drives' PI loop with ``substeps`` a control period (1 for
        the other drives), or None where ``controller.period`` is not a whole number of them dividing ``substeps``."""
        if not self.drive.speed_loop:
            return 1
        ratio = self.controller.period / (self.dt / substeps)
        update_every = round(ratio)
        if update_every < 1 or abs(ratio - update_every) > 1e-9 * ratio or substeps % update_every:
            return None
        return update_every

    def _ticks_per_substep(self) -> int | None:
        """The speed loop's ticks in a substep of the multirate step, or None where a substep is not a whole
        number of ``controller.period``."""
        ratio = self.substep / self.controller.period
        ticks = round(ratio)
        if ticks < 1 or abs(ratio - ticks) > 1e-9 * ratio:
            return None
        return ticks

    @property
    def wheel_step(self) -> float:
        """The step (s) at which the wheels and motors are integrated: the substep, or under the multirate step
        the speed loop's tick."""
        return self.substep / self.update_every if self.integrator == "multirate" else self.substep

    def _fitting_substeps(self, least: int) -> int | None:
        """The fewest substeps, at least ``least``, that the PI loop's period fits (``_substeps_per_tick``),
        searched up to 100 times ``least`` and 10,000; None if none there does."""
        for substeps in range(least, max(100 * least, 10_000) + 1):
            if self._substeps_per_tick(substeps) is not None:
                return substeps
        return None

    def check_motor_stability(self, table: np.ndarray, robots: Sequence[str] = ("the robot",)) -> None:
        """A ValueError if the substep ``dt / substeps`` is too long for the integrator to step the motors'
        damping of a robot of ``table`` (N, N_COLUMNS) stably (``drives.motor_damping_rate``,
        ``motor_stability_limit``): beyond it the velocities oscillate with a growing amplitude, or are held
        at the current limit, and no result is a model of the robot. ``robots`` (N,) names the table's rows
        in the message. The motor drives check their nominal robot when made, and ``RobotBatch`` the extremes of
        its randomisation."""
        rate = drives.motor_damping_rate(table, slip=self.contact_code == codes.SLIP)
        limit = drives.motor_stability_limit(table, self.integrator)
        step = self.wheel_step
        worst = int(np.argmax(step * rate / limit))
        if not step * rate[worst] < limit[worst]:
            if self.integrator == "multirate":
                raise ValueError(
                    f"the speed loop's tick controller.period = {step:.6g} s is too long for {robots[worst]}: its "
                    f"motors damp its wheels at {rate[worst]:.4g} 1/s, which the multirate step follows stably only "
                    f"while tick × rate < {limit[worst]:.4g} (here {step * rate[worst]:.4g})"
                )
            least = math.floor(self.dt * rate[worst] / limit[worst]) + 1
            fitting = self._fitting_substeps(least) or least
            raise ValueError(
                f"dt / substeps = {self.dt} / {self.substeps} = {self.substep:.6g} s is too long a substep for "
                f"{robots[worst]}: its motors damp its velocity at {rate[worst]:.4g} 1/s (back-EMF), and "
                f"{self.integrator} steps such a decay stably only while substep × rate < {limit[worst]:.4g} (here "
                f"{self.substep * rate[worst]:.4g}); take substeps={fitting} or more (or a shorter dt)"
            )

    @property
    def nominal(self) -> ParameterSet:
        """The nominal parameters of every group the simulator reads."""
        return ParameterSet(robot=self.params, motor=self.motor, controller=self.controller)

    def nominal_table(self, n: int) -> np.ndarray:
        """(n, N_COLUMNS) rows of the nominal parameters (cached; read, do not write). The kernels take
        a table of one row as one row for all robots: ``nominal_table(1)`` serves any batch."""
        key = ("table", n)
        if key not in self._own_arrays:
            self._own_arrays[key] = self.nominal.table(n, self.drive.motorized)
        return self._own_arrays[key]

    def _all_active(self, n: int) -> np.ndarray:
        key = ("active", n)
        if key not in self._own_arrays:
            self._own_arrays[key] = np.ones(n, dtype=bool)
        return self._own_arrays[key]

    @property
    def substep(self) -> float:
        """Integration step h = dt / substeps, s."""
        return self.dt / self.substeps

    def step_inplace(
        self,
        state: np.ndarray,
        command: np.ndarray,
        active: np.ndarray | None = None,
        table: np.ndarray | None = None,
        drive_state: np.ndarray | None = None,
        after_block: Callable[[int, int], None] | None = None,
        alongside: Callable[[], object] | None = None,
        *,
        own_arrays: bool = False,
        validated: bool = False,
    ) -> None:
        """Advance ``state`` (N, 9) float64 C-contiguous in place by dt under ``command`` (N, 3).

        The command is the drive's: wheel torques in N·m for ``ideal``, motor voltages in V for
        ``dc_motor``, wheel-speed setpoints in rad/s for the velocity drives. ``active`` (N,) bool,
        if given, selects the rows to step; the others are left as they are. ``table``
        (N, N_COLUMNS) gives each robot's parameters (nominal by default); ``drive_state``
        (N, DRIVE_STATE_SIZE) is the drive's state, advanced in place (required but for ``ideal``).

        Raises ``ValueError`` naming the robot and entry for a non-finite command, table entry or state, a
        torque beyond ``tau_max`` or a voltage beyond the supply, or a step whose result would not be finite
        or diverged (``geometry.DIVERGED``; the state is then advanced: use ``step`` to keep it).

        ``after_block(lo, hi)``, if given, runs on the rows lo:hi once they are stepped, on the thread that
        stepped them (every row's step depends on its own row only): the batch measures and scores its
        rows there, so that a step on ``num_threads`` threads hands each block over once. It runs for
        every block whose rows all stepped to finite states, before the error of a block that did not.

        ``alongside()``, if given, is the caller's other work, on rows that are not stepped (the batch's resets):
        on ``num_threads`` threads this thread does it while the workers step the first blocks of rows
        (``blocks.in_row_blocks``); on one it runs after the step. After an error it may or may not have run.

        ``own_arrays`` True says that every array is the caller's own, of the types it made it with for good, as a
        ``RobotBatch``'s are: on one thread the stepper is then called at its entry point (``jit.entry_point``).
        ``validated`` True says that the caller made every input valid itself, as a ``RobotBatch`` does (commands from
        clipped finite actions, states that stepped or reset to finite values, arrays of its own shapes): the
        check of the commands and states (``stepper.validate_batch``) is then skipped, and never compiled. Like
        ``own_arrays``, it is for a caller's own arrays only: compiled code would read past an array of a wrong shape.
        """
        # numba would compile the step anew for any other type, and write a float state into an int array;
        # one expression on the hot path (a microsecond as a loop), the named error off it
        if not (
            state.__class__ is np.ndarray and command.__class__ is np.ndarray and state.dtype is _FLOAT64
            and command.dtype is _FLOAT64 and state.ndim == 2 and command.ndim == 2
        ):  # fmt: skip
            _check_float_arrays(state=state, command=command)
        n = state.shape[0]
        if active is None:
            active = self._all_active(n)
        if table is None:
            table = self.nominal_table(1)
        elif not validated and not np.isfinite(table).all():
            robot, column = (int(k) for k in np.argwhere(~np.isfinite(table))[0])
            raise ValueError(
                f"table[{robot}, Col.{Col(column).name}] (robot {robot}'s {Col(column).name}) is not finite: "
                f"{float(table[robot, column])!r}"
            )
        if drive_state is None:
            if self.drive.motorized:
                raise ValueError(f"the {self.drive.name} drive has state: pass drive_state (N, {DRIVE_STATE_SIZE})")
            if self.contact_code == codes.SLIP:
                raise ValueError(
                    f"the slip contact keeps the wheel speeds in drive_state: pass drive_state (N, {DRIVE_STATE_SIZE})"
                )
            key = ("drive_state", n)
            if key not in self._own_arrays:
                self._own_arrays[key] = new_drive_state(n)
            drive_state = self._own_arrays[key]
        if self.num_threads > 1:
            timing_key = ("timing", n)
            if timing_key not in self._own_arrays:
                self._own_arrays[timing_key] = blocks.StageTiming()
            status, index = stepper.step_batch_threaded(
                table, *self._kernel_args, state, command, drive_state, active, self.num_threads, self.contact_code,
                self._own_arrays[timing_key], after_block, alongside, not validated,
            )  # type: ignore[call-arg]  # fmt: skip
        else:
            # ``stepper.step_batch``'s work, with this configuration's stepper looked up once per simulator (its key
            # costs a microsecond): a single env's step is mostly such Python calls
            code, integrator, drive, h, substeps, update_every, iterations = self._kernel_args
            status = codes.OK
            if not validated:
                status, index = stepper.validate_batch(table, drive, state, command, active, drive_state)
            if status == codes.OK:
                args = (table, h, substeps, update_every, iterations, state, command, drive_state, active)
                steppers = self._entries if own_arrays else self._own_arrays
                advance = steppers.get(("stepper", n > 1))
                if advance is None:
                    advance = stepper._batch_stepper(code, integrator, drive, self.contact_code, n)
                    steppers["stepper", n > 1] = entry_point(advance, args) if own_arrays else advance
                status, index = advance(*args)
            if status == codes.OK:
                if after_block is not None:
                    after_block(0, n)
                if alongside is not None:
                    alongside()
        if status != codes.OK:
            self._raise(status, index, state, command, table, active, drive_state)

    def step(
        self,
        state: ArrayLike,
        command: ArrayLike,
        table: np.ndarray | None = None,
        drive_state: np.ndarray | None = None,
    ) -> np.ndarray:
        """Pure step: new state (..., 9) after dt from ``state`` (..., 9) under ``command`` (..., 3).

        ``table`` and ``drive_state`` as in ``step_inplace``, for the flattened batch; ``drive_state``
        is advanced in place.
        """
        state = np.asarray(state, dtype=np.float64)
        command = np.asarray(command, dtype=np.float64)
        if state.shape[-1:] != (STATE_SIZE,):
            raise ValueError(f"state must have shape (..., {STATE_SIZE}), got {state.shape}")
        if command.shape[-1:] != (3,):
            raise ValueError(f"command must have shape (..., 3), got {command.shape}")
        shape = batch_shape(state=state, command=command)
        new = np.ascontiguousarray(np.broadcast_to(state, shape + (STATE_SIZE,)).reshape(-1, STATE_SIZE)).copy()
        flat_command = np.ascontiguousarray(np.broadcast_to(command, shape + (3,)).reshape(-1, 3))
        if drive_state is None and (self.drive.motorized or self.contact_code == codes.SLIP):
            drive_state = self.rolling_drive_state(new)
        self.step_inplace(new, flat_command, None, table, drive_state)
        return new.reshape(shape + (STATE_SIZE,))

    def rollout(self, state: ArrayLike, commands: ArrayLike, table: np.ndarray | None = None) -> np.ndarray:
        """States (T + 1, ..., 9) from ``state`` (..., 9) under ``commands`` (T, ..., 3), one per dt."""
        commands = np.asarray(commands, dtype=np.float64)
        out = [np.asarray(state, dtype=np.float64)]
        drive_state = None
        if self.drive.motorized or self.contact_code == codes.SLIP:
            shape = batch_shape(state=out[0], command=np.broadcast_to(0.0, commands.shape[1:]))  # T may be 0
            drive_state = self.rolling_drive_state(
                np.broadcast_to(out[0], shape + (STATE_SIZE,)).reshape(-1, STATE_SIZE)
            )
        for command in commands:
            out.append(self.step(out[-1], command, table, drive_state))
        return np.stack(out)

    def wheel_speeds(self, state: ArrayLike, drive_state: np.ndarray | None = None) -> np.ndarray:
        """psi_dot (..., 3) rad/s of states (..., 9): eq. 2.7 under the rigid contact; under the slip
        contact the wheels' own speeds, kept in ``drive_state`` (..., DRIVE_STATE_SIZE)."""
        if self.contact_code == codes.SLIP:
            if drive_state is None:
                raise ValueError("under the slip contact the wheel speeds are in drive_state: pass it")
            return np.array(drive_state[..., motors.WHEEL_RATE : motors.WHEEL_RATE + 3])
        state = np.asarray(state, dtype=np.float64)
        return wheel_speeds(self.params, state[..., 2], state[..., VELOCITY])

    def rolling_drive_state(self, state: ArrayLike) -> np.ndarray:
        """A zero drive state (N, DRIVE_STATE_SIZE) for states (N, 9), with the wheel speeds of rolling
        without slip (eq. 2.7): where the slip contact starts from."""
        state = np.asarray(state, dtype=np.float64).reshape(-1, STATE_SIZE)
        drive_state = new_drive_state(state.shape[0])
        drive_state[:, motors.WHEEL_RATE : motors.WHEEL_RATE + 3] = wheel_speeds(
            self.params, state[:, 2], state[:, VELOCITY]
        )
        return drive_state

    def _raise(
        self,
        status: int,
        index: int,
        state: np.ndarray,
        command: np.ndarray,
        table: np.ndarray,
        active: np.ndarray | None = None,
        drive_state: np.ndarray | None = None,
    ) -> None:
        if status == codes.BAD_SHAPE:
            n = state.shape[0]
            expected = {
                codes.SHAPE_OF_STATE: ("state", state, f"(N, {STATE_SIZE})"),
                codes.SHAPE_OF_COMMAND: ("command", command, f"({n}, 3), one row per state row"),
                codes.SHAPE_OF_ACTIVE: ("active", active, f"({n},)"),
                codes.SHAPE_OF_TABLE: (
                    "table",
                    table,
                    f"(1, {N_COLUMNS})" + (f" or ({n}, {N_COLUMNS})" if n > 1 else ""),
                ),
                codes.SHAPE_OF_DRIVE_STATE: ("drive_state", drive_state, f"({n}, {DRIVE_STATE_SIZE})"),
            }
            name, array, shape = expected[index]
            raise ValueError(f"{name} must have shape {shape}, got {getattr(array, 'shape', None)}")
        if status in (codes.BAD_TORQUE, codes.TORQUE_LIMIT, codes.BAD_COMMAND):
            robot, wheel = divmod(index, 3)
            row = table[robot if table.shape[0] > 1 else 0]
            value = float(command[robot, wheel])
            where = f"wheel {wheel + 1} of robot {robot}"
            if status == codes.BAD_TORQUE:
                raise ValueError(f"torque[{robot}, {wheel}] ({where}) is not finite: {value!r}")
            if status == codes.TORQUE_LIMIT:
                raise ValueError(
                    f"torque[{robot}, {wheel}] = {value!r} N·m exceeds tau_max = {row[Col.tau_max]} N·m "
                    f"({where}); clip it before stepping"
                )
            if not np.isfinite(value):
                raise ValueError(f"command[{robot}, {wheel}] ({where}) is not finite: {value!r}")
            raise ValueError(
                f"voltage command[{robot}, {wheel}] = {value!r} V exceeds supply_voltage = "
                f"{row[Col.supply_voltage]} V ({where})"
            )
        robot, entry = divmod(index, STATE_SIZE)
        if status == codes.BAD_STATE:
            raise ValueError(
                f"state[{robot}, {entry}] ({_STATE_NAMES[entry]} of robot {robot}) is not finite: "
                f"{float(state[robot, entry])!r}"
            )
        value = float(state[robot, entry])
        if abs(value) <= geometry.DIVERGED:  # the slip contact's own wheel speed, flagged at its wheel's angle
            produced = f"a wheel speed psi_dot{entry - 5} that is not finite or beyond ±{geometry.DIVERGED:g} rad/s"
        elif np.isfinite(value):
            produced = f"{_STATE_NAMES[entry]} = {value:.6g}, beyond ±{geometry.DIVERGED:g}"
        else:
            produced = f"a non-finite {_STATE_NAMES[entry]} ({value!r})"
        raise ValueError(
            f"the step of robot {robot} produced {produced}: the integration diverged; the state or command is "
            f"outside what the integrator can follow at dt={self.dt}, substeps={self.substeps}: take more substeps"
        )
