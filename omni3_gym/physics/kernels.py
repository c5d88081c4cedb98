"""Compiled fast path of the robot's dynamics and its time stepping (numba).

The same closed form as ``dynamics.forward_dynamics`` (eq. 2.15), written per
robot with scalars so that one robot's step costs a few hundred nanoseconds and
a batch is a loop over robots. ``tests/physics/test_kernels.py`` holds every function
here against the NumPy reference.

Each robot's parameters are its own row of the parameter table (``params.Col``
names the columns; ``params.derive_columns`` computes ``x11 = X22``, ``x33``, the
coupling ``c = 3 I1 / (2 r²)`` and the reciprocals that turn the hot path's
divisions into multiplications), so the robots of one batch may all differ.

The drive turns each wheel's command into its torque inside the integration:
``IDEAL`` holds the command as the torque; ``MOTOR`` holds it as the motor voltage
and evaluates the DC motor's torque at every RK4 stage from that stage's wheel
speed; ``VELOCITY`` holds it as a wheel-speed setpoint that a discrete PI loop
turns into the motor voltage every ``update_every`` substeps.

Speed and compile time: each combination of friction law, integrator and drive gets its own batch
stepper (``_make_stepper``), compiled on first use, whose three codes are constants, so numba prunes
every branch on them and a process compiles only what it steps. The stepper steps robots two at a
time, so that the processor overlaps two independent dependency chains (the friction solve is a
sequential Gauss-Seidel sweep); a batch of one (the single env) gets a stepper of one robot at a time
instead, which compiles in half the time. ``step_one`` is the one-robot reference the tests hold both
to, bit for bit. The stages of a substep are inlined into the stepper by numba; the RK4 derivative is a
compiled call (LLVM inlines it where the codes are constants), since numba copies an inlined
function's whole IR at every call site. First use of a configuration compiles in seconds
(``bench/cold_start.py``); later processes load it from numba's cache.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from omni3_gym.codes import (
    BAD_COMMAND,
    BAD_SHAPE,
    BAD_STATE,
    BAD_TORQUE,
    COULOMB_ISO,
    IDEAL,
    IMPLICIT,
    IMPLICIT_ISO,
    IMPLICIT_LIMIT,
    MOTOR,
    NONE,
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
    TANH,
    TANH_ISO,
    TORQUE_LIMIT,
    VELOCITY,
)
from omni3_gym.jit import compiled, helper, inlined, larger, smaller
from omni3_gym.params import N_COLUMNS, Col

SQRT3_2 = math.sqrt(3.0) / 2.0

# drive state per robot, (N, DRIVE_STATE_SIZE): PI integrators (V), held motor voltages (V), currents (A),
# and the wheel speeds (rad/s), which are state of their own under the slip contact only
INTEGRAL, VOLTAGE, CURRENT, WHEEL_RATE = 0, 3, 6, 9
DRIVE_STATE_SIZE = 12

_jit = compiled
# the stages of a step: inlined by numba itself so that LLVM optimises each substep as one block
_inline = inlined


@helper
def jacobian_rows(s: float, c: float):  # pragma: no cover - compiled
    """The (x, y) columns of J(theta)'s three rows, eq. 2.7, from sin and cos of theta."""
    # sin(theta ± pi/3) and cos(theta ± pi/3) by angle addition
    sp = 0.5 * s + SQRT3_2 * c
    cp = 0.5 * c - SQRT3_2 * s
    sm = 0.5 * s - SQRT3_2 * c
    cm = 0.5 * c + SQRT3_2 * s
    return sp, -cp, -s, c, sm, -cm


@helper
def rim_speeds(s, c, L, xd, yd, thd):  # pragma: no cover - compiled
    """Rim speeds r psi_dot (m/s) of the three wheels, eq. 2.7, from sin and cos of the heading."""
    j11, j12, j21, j22, j31, j32 = jacobian_rows(s, c)
    return (
        j11 * xd + j12 * yd - L * thd,  # eq. 2.7
        j21 * xd + j22 * yd - L * thd,
        j31 * xd + j32 * yd - L * thd,
    )


@helper
def row_of(table, i):  # pragma: no cover - compiled
    """Robot ``i``'s parameter row: its own, or the one row of a table (1, N_COLUMNS) that all robots share
    (a batch of identical robots passes one row, and so reads no more memory per robot than a single one)."""
    return table[row_index(table, i)]


@helper
def row_index(table, i):  # pragma: no cover - compiled
    """The index of robot ``i``'s row in ``table`` (``row_of``), for kernels that read ``table[row, column]``
    rather than take the row as a view (a view per robot costs a reference count increment and decrement)."""
    return i if table.shape[0] > 1 else 0


@helper
def _sgn(u: float) -> float:  # pragma: no cover - compiled
    if u > 0.0:
        return 1.0
    if u < 0.0:
        return -1.0
    return 0.0


@inlined
def _implicit_law(code):  # pragma: no cover - compiled
    """Whether friction code ``code`` is one of ``params.IMPLICIT_FRICTION``."""
    return code == IMPLICIT or code == IMPLICIT_ISO or code == IMPLICIT_LIMIT


@helper
def _law(code: int, u: float, vs: float) -> float:  # pragma: no cover - compiled
    if code == TANH or code == TANH_ISO:
        return math.tanh(u / vs)
    return _sgn(u)


@helper
def _clip(value, bound):  # pragma: no cover - compiled
    return smaller(larger(value, -bound), bound)


@helper
def _current(voltage, wheel_rate, emf_per_rate, inv_resistance, limit):  # pragma: no cover - compiled
    return _clip((voltage - emf_per_rate * wheel_rate) * inv_resistance, limit)


@helper
def _torque(current, wheel_rate, torque_per_amp, viscous_per_rate):  # pragma: no cover - compiled
    return torque_per_amp * current - viscous_per_rate * wheel_rate


@_jit
def motor_current(row, voltage, wheel_rate):  # pragma: no cover - compiled
    """Armature current (A) with the inductance neglected: ``(V - k_e G psi_dot) / R``, clipped to the limit."""
    return _current(voltage, wheel_rate, row[Col.emf_per_rate], row[Col.inv_resistance], row[Col.current_limit])


@_jit
def motor_torque(row, current, wheel_rate):  # pragma: no cover - compiled
    """Wheel torque (N·m) of a motor at ``current`` (A) and wheel speed (rad/s): ``eta G (k_t i - b G psi_dot)``."""
    return _torque(current, wheel_rate, row[Col.torque_per_amp], row[Col.viscous_per_rate])


@helper
def acceleration(kp, code, th, xd, yd, thd, t1, t2, t3):  # pragma: no cover - compiled
    """World accelerations of one robot under wheel torques, eq. 2.15 closed form.

    The implicit friction models contribute nothing here: their forces are
    impulses applied by ``implicit_friction`` after the smooth part of a substep.
    """
    return _acceleration(kp, code, math.sin(th), math.cos(th), xd, yd, thd, t1, t2, t3)


@helper
def _motor_torques(
    emf, inv_resistance, limit, per_amp, viscous, inductive, v1, v2, v3, i1, i2, i3, r1, r2, r3
):  # pragma: no cover
    """The motors' wheel torques at wheel speeds (r1, r2, r3) rad/s under voltages (v1, v2, v3), or at
    the held currents (i1, i2, i3) where the inductance is kept."""
    if not inductive:
        i1 = _current(v1, r1, emf, inv_resistance, limit)
        i2 = _current(v2, r2, emf, inv_resistance, limit)
        i3 = _current(v3, r3, emf, inv_resistance, limit)
    return _torque(i1, r1, per_amp, viscous), _torque(i2, r2, per_amp, viscous), _torque(i3, r3, per_amp, viscous)


@_inline
def _drive_torques(row, drive, held, r1, r2, r3):  # pragma: no cover - compiled
    """Wheel torques at wheel speeds (r1, r2, r3) rad/s from what the drive holds over the substep,
    ``held`` = (e1, e2, e3, i1, i2, i3): the torques themselves (IDEAL, N·m), or the motors' torques
    under the voltages e (V), or at the currents i (A) where the inductance is kept."""
    e1, e2, e3, i1, i2, i3 = held
    if drive == IDEAL:
        return e1, e2, e3
    return _motor_torques(
        row[Col.emf_per_rate], row[Col.inv_resistance], row[Col.current_limit], row[Col.torque_per_amp],
        row[Col.viscous_per_rate], row[Col.inductance] > 0.0, e1, e2, e3, i1, i2, i3, r1, r2, r3,
    )  # fmt: skip


@_inline
def _held(drive, drive_state, t1, t2, t3):  # pragma: no cover - compiled
    """What the drive holds over a substep (``_drive_torques``): the commands as torques, or the
    motors' voltages and currents, read once so that the stages take scalars only."""
    if drive == IDEAL:
        return t1, t2, t3, 0.0, 0.0, 0.0
    return (
        drive_state[VOLTAGE], drive_state[VOLTAGE + 1], drive_state[VOLTAGE + 2],
        drive_state[CURRENT], drive_state[CURRENT + 1], drive_state[CURRENT + 2],
    )  # fmt: skip


@helper
def derivative(kp, code, drive, held, s, c, xd, yd, thd):  # pragma: no cover - compiled
    """Accelerations (eq. 2.15) and wheel speeds psi_dot (eq. 2.7) of one robot at the heading whose sine
    and cosine are ``s`` and ``c``.

    A compiled call rather than inlined: the four RK4 stages share one copy, and LLVM inlines it
    where the friction law and drive are constants (inlining it in numba's IR costs compile time)."""
    inv_r = kp[Col.inv_r]
    u1, u2, u3 = rim_speeds(s, c, kp[Col.L], xd, yd, thd)
    r1, r2, r3 = u1 * inv_r, u2 * inv_r, u3 * inv_r
    t1, t2, t3 = _drive_torques(kp, drive, held, r1, r2, r3)
    ax, ay, ath = _acceleration(kp, code, s, c, xd, yd, thd, t1, t2, t3)
    return ax, ay, ath, r1, r2, r3


@_inline
def _acceleration(kp, code, s, c, xd, yd, thd, t1, t2, t3):  # pragma: no cover - compiled
    L, cpl = kp[Col.L], kp[Col.coupling]
    inv_r, inv_x11, inv_x33 = kp[Col.inv_r], kp[Col.inv_x11], kp[Col.inv_x33]
    j11, j12, j21, j22, j31, j32 = jacobian_rows(s, c)
    w1, w2, w3 = t1, t2, t3
    fx, fy, fth = 0.0, 0.0, 0.0
    if code != NONE and not _implicit_law(code):
        f1, f2, f3, vs = kp[Col.wheel_friction], kp[Col.f2], kp[Col.f3], kp[Col.friction_velocity]
        u1, u2, u3 = rim_speeds(s, c, L, xd, yd, thd)
        w1 -= f1 * _law(code, u1, vs)  # eq. 2.13, F1
        w2 -= f1 * _law(code, u2, vs)
        w3 -= f1 * _law(code, u3, vs)
        if code == COULOMB_ISO or code == TANH_ISO:
            speed = math.sqrt(xd * xd + yd * yd)
            if speed > 0.0:
                mag = f2 * (math.tanh(speed / vs) if code == TANH_ISO else 1.0) / speed
                fx = -mag * xd
                fy = -mag * yd
        else:
            fx = -f2 * _law(code, xd, vs)  # eq. 2.13, F2
            fy = -f2 * _law(code, yd, vs)
        fth = -f3 * _law(code, L * thd, vs)
    # X q2dd = F2 + K^T M11 A1^-1 b - K^T (F1 + tau), eq. 2.15
    ax = (fx - cpl * thd * yd + (j11 * w1 + j21 * w2 + j31 * w3) * inv_r) * inv_x11
    ay = (fy + cpl * thd * xd + (j12 * w1 + j22 * w2 + j32 * w3) * inv_r) * inv_x11
    ath = (fth - L * (w1 + w2 + w3) * inv_r) * inv_x33
    return ax, ay, ath


@helper
def _friction_rows(kp, s, c, h):  # pragma: no cover - compiled
    """The six friction rows of one substep at the heading of sine ``s`` and cosine ``c``, as the tuple
    ``_friction_sweep`` reads.

    A compiled call rather than inlined: the paired stepper needs it twice, and one copy compiles 0.2 s
    faster at the same speed of the step (straight-line code, which LLVM inlines itself)."""
    L, x11, x33 = kp[Col.L], kp[Col.x11], kp[Col.x33]
    f1, f2, f3 = kp[Col.wheel_friction], kp[Col.f2], kp[Col.f3]
    inv_r, inv_x, inv_th = kp[Col.inv_r], kp[Col.inv_x11], kp[Col.inv_x33]
    j11, j12, j21, j22, j31, j32 = jacobian_rows(s, c)
    # wheel rows D_k = J_k / r, and their images X^-1 D_k^T
    a11, a12, a21, a22, a31, a32 = j11 * inv_r, j12 * inv_r, j21 * inv_r, j22 * inv_r, j31 * inv_r, j32 * inv_r
    dz = -L * inv_r
    b11, b12, b21, b22, b31, b32 = a11 * inv_x, a12 * inv_x, a21 * inv_x, a22 * inv_x, a31 * inv_x, a32 * inv_x
    bz = dz * inv_th
    # Delassus diagonal D_k X^-1 D_k^T, the same for the three wheels since |J_k[:2]| = 1
    inv_w = 1.0 / (inv_x * inv_r * inv_r + dz * dz * inv_th)
    a = (a11, a12, a21, a22, a31, a32, dz)
    b = (b11, b12, b21, b22, b31, b32, bz)
    return a, b, (inv_w, h * f1, h * f2, h * f3, x11, x33, inv_x, inv_th)


@helper
def _wheel_row(lam, ax, ay, bx, by, dz, bz, inv_w, bound, v0, v1, v2):  # pragma: no cover - compiled
    """One wheel's row: its impulse projected on [-bound, bound], the velocity after it, and |change|."""
    new = _clip(lam - (ax * v0 + ay * v1 + dz * v2) * inv_w, bound)
    dl = new - lam
    return new, v0 + bx * dl, v1 + by * dl, v2 + bz * dl, abs(dl)


@helper
def limit_surface_impulse(u0, u1, u2, mass, inertia, move_bound, yaw_bound, guess):  # pragma: no cover - compiled
    """The body's friction impulse (px, py, pt) over one substep under ``implicit_limit_surface``.

    (u0, u1, u2) (m/s, m/s, rad/s) is the velocity the body would have without it, ``mass`` (kg) and
    ``inertia`` (kg m²) its translational mass and yaw inertia, ``move_bound`` (N s) and ``yaw_bound``
    (N m s) the impulses of a pure slide and a pure turn, ``h f2`` and ``h f3``. The impulses the limit
    surface allows fill the ellipsoid ``(|p_xy| / move_bound)² + (pt / yaw_bound)² <= 1``: inside it
    the impulse stops the body; else it lies on the surface, normal to it along the velocity it leaves
    (maximal dissipation), ``p_i = -B_i² u_i / (kappa + B_i² / M_i)`` with the one ``kappa > 0`` that
    puts it on the surface, found by Newton's method from a bound below (the sum is convex and falls
    in ``kappa``, so the iterates rise to the root and never pass it), or from ``guess`` where that is
    larger (a Gauss-Seidel sweep passes the last sweep's ``kappa``: from the right of the root the first
    step lands on its left, and the rest rise). This is the projection of the stopping impulse on the
    ellipsoid in the metric of the inverse mass, as projected Gauss-Seidel needs. Returns the impulse
    and ``kappa`` (0 where the body sticks).
    """
    bm, bt = move_bound * move_bound, yaw_bound * yaw_bound
    vm2, vt2 = u0 * u0 + u1 * u1, u2 * u2
    # stick when (m |u_xy|)² / bm + (I u2)² / bt <= 1; with a bound of zero, the search below stops at
    # kappa = 0 with that row's impulse zero and the other's the stopping one where that suffices
    if bm > 0.0 and bt > 0.0 and mass * mass * vm2 * bt + inertia * inertia * vt2 * bm <= bm * bt:
        return -mass * u0, -mass * u1, -inertia * u2, 0.0
    am, at = bm / mass, bt / inertia
    # each term alone is at most 1 at the root: a bound below it, where the sum is at least 1
    lowest = larger(larger(0.0, math.sqrt(bm * vm2) - am), math.sqrt(bt * vt2) - at)
    kappa = larger(lowest, guess)
    cm, ct = bm * vm2, bt * vt2
    for _ in range(60):
        # 1 / (kappa + a) of each row with a bound; a row without one adds nothing
        im = 1.0 / (kappa + am) if bm > 0.0 else 0.0
        it = 1.0 / (kappa + at) if bt > 0.0 else 0.0
        gm, gt = cm * im * im, ct * it * it
        excess = gm + gt - 1.0
        if excess <= 0.0 and kappa == lowest:
            break
        step = excess / (2.0 * (gm * im + gt * it))
        kappa = larger(kappa + step, lowest)
        if abs(step) <= 1e-15 * kappa:
            break
    im = 1.0 / (kappa + am) if bm > 0.0 else 0.0
    it = 1.0 / (kappa + at) if bt > 0.0 else 0.0
    pm, pt = -bm * im, -bt * u2 * it
    return pm * u0, pm * u1, pt, kappa


@_inline
def _friction_sweep(rows, code, l1, l2, l3, lx, ly, lt, v0, v1, v2):  # pragma: no cover - compiled
    """One projected Gauss-Seidel sweep over the six rows: impulses, velocity and the largest change."""
    (a11, a12, a21, a22, a31, a32, dz), (b11, b12, b21, b22, b31, b32, bz), constants = rows
    inv_w, b1, b2, b3, x11, x33, inv_x, inv_th = constants
    l1, v0, v1, v2, c1 = _wheel_row(l1, a11, a12, b11, b12, dz, bz, inv_w, b1, v0, v1, v2)
    l2, v0, v1, v2, c2 = _wheel_row(l2, a21, a22, b21, b22, dz, bz, inv_w, b1, v0, v1, v2)
    l3, v0, v1, v2, c3 = _wheel_row(l3, a31, a32, b31, b32, dz, bz, inv_w, b1, v0, v1, v2)
    change = larger(larger(larger(0.0, c1), c2), c3)
    if code == IMPLICIT_LIMIT:
        # translation and yaw as one block (``limit_surface_impulse``)
        u0, u1, u2 = v0 - inv_x * lx, v1 - inv_x * ly, v2 - inv_th * lt
        px, py, pt, _ = limit_surface_impulse(u0, u1, u2, x11, x33, b2, b3, 0.0)
        v0, v1, v2 = u0 + inv_x * px, u1 + inv_x * py, u2 + inv_th * pt
        change = larger(larger(larger(change, abs(px - lx)), abs(py - ly)), abs(pt - lt))
        return l1, l2, l3, px, py, pt, v0, v1, v2, change
    # translation
    if code == IMPLICIT_ISO:
        px = lx - v0 * x11
        py = ly - v1 * x11
        norm = math.sqrt(px * px + py * py)
        if norm > b2:
            px *= b2 / norm
            py *= b2 / norm
        v0 += inv_x * (px - lx)
        v1 += inv_x * (py - ly)
        change = larger(larger(change, abs(px - lx)), abs(py - ly))
        lx, ly = px, py
    else:
        new = _clip(lx - v0 * x11, b2)
        v0 += inv_x * (new - lx)
        change = larger(change, abs(new - lx))
        lx = new
        new = _clip(ly - v1 * x11, b2)
        v1 += inv_x * (new - ly)
        change = larger(change, abs(new - ly))
        ly = new
    # yaw
    new = _clip(lt - v2 * x33, b3)
    v2 += inv_th * (new - lt)
    change = larger(change, abs(new - lt))
    lt = new
    return l1, l2, l3, lx, ly, lt, v0, v1, v2, change


@_inline
def implicit_friction(kp, code, s, c, xd, yd, thd, h, iterations):  # pragma: no cover - compiled
    """Velocity after one substep's Coulomb friction impulses (eq. 2.13, resolved implicitly), at the heading
    of sine ``s`` and cosine ``c``.

    Finds impulses ``lam_k`` in ``[-h f_k, h f_k]`` on the six friction rows
    (three wheel spins ``D_k = J_k / r``, then x, y, yaw) with
    ``v+ = v + X^-1 D^T lam`` such that each row either slides against its full
    bound or sticks (``D_k v+ = 0``). Projected Gauss-Seidel from zero, at most
    ``iterations`` sweeps, stopping early once a sweep changes nothing. ``code`` is the friction
    law's: under ``IMPLICIT_ISO`` the x and y rows form one disk of radius ``h f2``, under
    ``IMPLICIT_LIMIT`` the x, y and yaw rows one ellipsoid (``limit_surface_impulse``).
    """
    rows = _friction_rows(kp, s, c, h)
    l1 = l2 = l3 = lx = ly = lt = 0.0
    v0, v1, v2 = xd, yd, thd
    for _ in range(iterations):
        l1, l2, l3, lx, ly, lt, v0, v1, v2, change = _friction_sweep(rows, code, l1, l2, l3, lx, ly, lt, v0, v1, v2)
        if change == 0.0:
            break
    return v0, v1, v2


@_inline
def implicit_friction_two(kp_a, kp_b, code, sc_a, va, sc_b, vb, h, iterations):  # pragma: no cover - compiled
    """``implicit_friction`` of two robots (headings' (sin, cos) ``sc_a``, ``sc_b`` and velocities ``va``, ``vb``
    as tuples), bit for bit.

    The two solves share one loop so that the processor overlaps their dependency chains.
    A sweep that changes nothing is a fixed point, so sweeping a converged robot on
    while the other finishes leaves its result exactly as it was.
    """
    rows_a = _friction_rows(kp_a, sc_a[0], sc_a[1], h)
    rows_b = _friction_rows(kp_b, sc_b[0], sc_b[1], h)
    a1 = a2 = a3 = ax = ay = at = 0.0
    b1 = b2 = b3 = bx = by = bt = 0.0
    u0, u1, u2 = va
    w0, w1, w2 = vb
    for _ in range(iterations):
        a1, a2, a3, ax, ay, at, u0, u1, u2, change_a = _friction_sweep(rows_a, code, a1, a2, a3, ax, ay, at, u0, u1, u2)
        b1, b2, b3, bx, by, bt, w0, w1, w2, change_b = _friction_sweep(rows_b, code, b1, b2, b3, bx, by, bt, w0, w1, w2)
        if change_a == 0.0 and change_b == 0.0:
            break
    return (u0, u1, u2), (w0, w1, w2)


@helper
def wheel_rates(kp, th, xd, yd, thd):  # pragma: no cover - compiled
    """Wheel speeds psi_dot (rad/s) of one robot, eq. 2.7."""
    return wheel_rates_at(kp, math.sin(th), math.cos(th), xd, yd, thd)


@helper
def wheel_rates_at(kp, s, c, xd, yd, thd):  # pragma: no cover - compiled
    """``wheel_rates`` at the heading of sine ``s`` and cosine ``c``."""
    inv_r = kp[Col.inv_r]
    u1, u2, u3 = rim_speeds(s, c, kp[Col.L], xd, yd, thd)
    return u1 * inv_r, u2 * inv_r, u3 * inv_r


@_inline
def _rk4_smooth(kp, code, drive, held, h, q, s, c):  # pragma: no cover - compiled
    """RK4 over one substep of ``q`` = (x, y, th, xd, yd, thd, psi1, psi2, psi3), whose heading has sine ``s``
    and cosine ``c``, the drive's ``held`` inputs (``_held``) turned into torques at every stage."""
    x, y, th, xd, yd, thd, p1, p2, p3 = q
    # stage 1
    a1x, a1y, a1t, w1a, w1b, w1c = derivative(kp, code, drive, held, s, c, xd, yd, thd)
    # stage 2
    hh = 0.5 * h
    th2 = th + hh * thd
    xd2, yd2, thd2 = xd + hh * a1x, yd + hh * a1y, thd + hh * a1t
    a2x, a2y, a2t, w2a, w2b, w2c = derivative(kp, code, drive, held, math.sin(th2), math.cos(th2), xd2, yd2, thd2)
    # stage 3
    th3 = th + hh * thd2
    xd3, yd3, thd3 = xd + hh * a2x, yd + hh * a2y, thd + hh * a2t
    a3x, a3y, a3t, w3a, w3b, w3c = derivative(kp, code, drive, held, math.sin(th3), math.cos(th3), xd3, yd3, thd3)
    # stage 4
    th4 = th + h * thd3
    xd4, yd4, thd4 = xd + h * a3x, yd + h * a3y, thd + h * a3t
    a4x, a4y, a4t, w4a, w4b, w4c = derivative(kp, code, drive, held, math.sin(th4), math.cos(th4), xd4, yd4, thd4)
    h6 = h / 6.0
    return (
        x + h6 * (xd + 2.0 * xd2 + 2.0 * xd3 + xd4),
        y + h6 * (yd + 2.0 * yd2 + 2.0 * yd3 + yd4),
        th + h6 * (thd + 2.0 * thd2 + 2.0 * thd3 + thd4),
        xd + h6 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x),
        yd + h6 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y),
        thd + h6 * (a1t + 2.0 * a2t + 2.0 * a3t + a4t),
        p1 + h6 * (w1a + 2.0 * w2a + 2.0 * w3a + w4a),
        p2 + h6 * (w1b + 2.0 * w2b + 2.0 * w3b + w4b),
        p3 + h6 * (w1c + 2.0 * w2c + 2.0 * w3c + w4c),
    )


@_inline
def _euler_smooth(kp, code, drive, held, h, q, s, c):  # pragma: no cover - compiled
    """Semi-implicit Euler's smooth part of ``q``, whose heading has sine ``s`` and cosine ``c``: the velocity
    only (the pose follows from the velocity after friction, in ``_finish_substep``)."""
    x, y, th, xd, yd, thd, p1, p2, p3 = q
    t1, t2, t3 = held[0], held[1], held[2]  # the torques of the ideal drive
    if drive != IDEAL:
        inv_r = kp[Col.inv_r]
        u1, u2, u3 = rim_speeds(s, c, kp[Col.L], xd, yd, thd)
        t1, t2, t3 = _drive_torques(kp, drive, held, u1 * inv_r, u2 * inv_r, u3 * inv_r)
    ax, ay, at = _acceleration(kp, code, s, c, xd, yd, thd, t1, t2, t3)
    return x, y, th, xd + h * ax, yd + h * ay, thd + h * at, p1, p2, p3


@_inline
def _smooth_substep(kp, code, integrator, drive, drive_state, h, q, t1, t2, t3):  # pragma: no cover - compiled
    """The smooth part of one substep of ``q`` by ``integrator``; (t1, t2, t3) are the wheels' commands."""
    held = _held(drive, drive_state, t1, t2, t3)
    s, c = math.sin(q[2]), math.cos(q[2])
    if integrator == RK4:
        return _rk4_smooth(kp, code, drive, held, h, q, s, c)
    return _euler_smooth(kp, code, drive, held, h, q, s, c)


@_inline
def _finish_substep(kp, integrator, implicit, h, q, v):  # pragma: no cover - compiled
    """The substep's state from the smooth part ``q`` and the velocity ``v`` after friction, and the sine and
    cosine of its heading (which the next substep starts from: one sine and cosine less for each)."""
    x, y, th, xd, yd, thd, p1, p2, p3 = q
    nxd, nyd, nthd = v
    if integrator == RK4:
        if not implicit:
            return q, math.sin(th), math.cos(th)
        # the impulse is a constant force over the substep: it moves the pose by h dv / 2
        hh = 0.5 * h
        dxd, dyd, dthd = nxd - xd, nyd - yd, nthd - thd
        th += hh * dthd
        s, c = math.sin(th), math.cos(th)
        e1, e2, e3 = wheel_rates_at(kp, s, c, dxd, dyd, dthd)
        return (x + hh * dxd, y + hh * dyd, th, nxd, nyd, nthd, p1 + hh * e1, p2 + hh * e2, p3 + hh * e3), s, c
    th += h * nthd
    s, c = math.sin(th), math.cos(th)
    e1, e2, e3 = wheel_rates_at(kp, s, c, nxd, nyd, nthd)
    return (x + h * nxd, y + h * nyd, th, nxd, nyd, nthd, p1 + h * e1, p2 + h * e2, p3 + h * e3), s, c


@_inline
def _drive_update(row, drive, h, period, substep, q, s, c, command, drive_state):  # pragma: no cover - compiled
    """``_drive_update_at`` at the wheel speeds of the rigid contact, eq. 2.7 from ``q``, whose heading has
    sine ``s`` and cosine ``c``."""
    if drive == IDEAL:
        return
    x, y, th, xd, yd, thd, p1, p2, p3 = q
    _drive_update_at(row, drive, h, period, substep, wheel_rates_at(row, s, c, xd, yd, thd), command, drive_state)


@_inline
def _drive_update_at(row, drive, h, period, substep, rates, command, drive_state):  # pragma: no cover - compiled
    """The drive's work at the start of a substep, at wheel speeds ``rates`` (rad/s): the PI loop on its
    ticks, the current where the inductance is kept (exactly, for the wheel speed held over the substep)."""
    if drive == IDEAL:
        return
    supply = row[Col.supply_voltage]
    if drive == VELOCITY and substep == 0:
        gear = row[Col.gear_ratio]
        kp, ki, kff = row[Col.proportional_gain], row[Col.integral_gain], row[Col.feedforward_gain]
        step = row[Col.setpoint_step]
        for k in range(3):
            if step > 0.0:
                # the controller's setpoint in whole steps, truncated toward zero (motor side, rad/s); the
                # factor keeps a setpoint of whole steps whole against the division's round-off
                setpoint = np.trunc(gear * command[k] / step * (1.0 + 1e-12)) * step
                error = setpoint - gear * rates[k]
                feedforward = kff * setpoint
            else:
                error = gear * (command[k] - rates[k])  # motor side, rad/s
                feedforward = kff * gear * command[k]
            integral = _clip(drive_state[INTEGRAL + k] + ki * period * error, supply)
            drive_state[INTEGRAL + k] = integral
            drive_state[VOLTAGE + k] = _clip(kp * error + integral + feedforward, supply)
    if row[Col.inductance] > 0.0:
        # L di/dt = V - R i - k_e G psi_dot: first order with the wheel speed held, integrated exactly
        decay = math.exp(-h * row[Col.resistance] / row[Col.inductance])
        for k in range(3):
            steady = motor_current(row, drive_state[VOLTAGE + k], rates[k])
            current = steady + (drive_state[CURRENT + k] - steady) * decay
            drive_state[CURRENT + k] = _clip(current, row[Col.current_limit])


@_inline
def _load(state):  # pragma: no cover - compiled
    return state[0], state[1], state[2], state[3], state[4], state[5], state[6], state[7], state[8]


@_inline
def _store(state, q):  # pragma: no cover - compiled
    for k in range(9):
        state[k] = q[k]


@_inline
def _load_row(state, i):  # pragma: no cover - compiled
    """Row ``i`` of a batch state (N, 9) as a 9-tuple, read without a view of the row."""
    return (
        state[i, 0],
        state[i, 1],
        state[i, 2],
        state[i, 3],
        state[i, 4],
        state[i, 5],
        state[i, 6],
        state[i, 7],
        state[i, 8],
    )


@_inline
def _store_row(state, i, q):  # pragma: no cover - compiled
    for k in range(9):
        state[i, k] = q[k]


@_jit
def step_one(
    kp, code, integrator, drive, h, substeps, update_every, iterations, state, command, drive_state
):  # pragma: no cover
    """Advance one robot's state (9,) = [pose, velocity, wheel angles] in place by ``substeps * h``.

    Zero-order hold on the commands (3,) over the whole interval: torques in N·m (IDEAL),
    voltages in V (MOTOR) or wheel-speed setpoints in rad/s (VELOCITY, the PI loop running every
    ``update_every`` substeps); ``drive_state`` (DRIVE_STATE_SIZE,) is advanced alongside.

    The batch steppers (``_make_stepper``) step robots two at a time and compute each heading's sine and
    cosine once; this one-robot form, which computes them at every use, is the reference they are tested
    against bit for bit.
    """
    implicit = _implicit_law(code)
    if drive == MOTOR:
        for k in range(3):
            drive_state[VOLTAGE + k] = command[k]
    q = _load(state)
    period = h * update_every
    for k in range(substeps):
        # each sine and cosine computed where it is used: the batch steppers carry them from one use to the next
        _drive_update(kp, drive, h, period, k % update_every, q, math.sin(q[2]), math.cos(q[2]), command, drive_state)
        q = _smooth_substep(kp, code, integrator, drive, drive_state, h, q, command[0], command[1], command[2])
        v = (q[3], q[4], q[5])
        if implicit:
            v = implicit_friction(kp, code, math.sin(q[2]), math.cos(q[2]), q[3], q[4], q[5], h, iterations)
        q = _finish_substep(kp, integrator, implicit, h, q, v)[0]
    _store(state, q)


@helper
def _first_nonfinite(row):  # pragma: no cover - compiled
    """The index of the first entry of ``row`` (an array, or a tuple of floats such as a state ``q``) that is
    not finite, or -1."""
    for j in range(len(row)):
        if not math.isfinite(row[j]):
            return j
    return -1


DIVERGED = 1e10
"""A stepped state entry (m, rad, m/s, rad/s) of larger magnitude is a diverged integration, reported as a
non-finite one is: the bound MuJoCo puts on its positions, velocities and accelerations (``mjMAXVAL``) for
the same check. No robot of the model comes near it (a wheel turning at 100 rad/s takes three years), and it
keeps every observation finite in float32."""


@helper
def _first_diverged(row):  # pragma: no cover - compiled
    """The index of the first entry of ``row`` (an array, or a tuple of floats) that is not finite or is
    beyond ``DIVERGED``, or -1."""
    for j in range(len(row)):
        if not abs(row[j]) <= DIVERGED:  # False for nan too
            return j
    return -1


@_jit
def validate_batch(table, drive, state, command, active, drive_state):  # pragma: no cover - compiled
    """``(status, flat index)`` of the first bad command or state of the active rows, or ``(OK, -1)``;
    ``(BAD_SHAPE, SHAPE_OF_...)`` first if an array's shape does not fit the state's N rows."""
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
    for i in range(n):
        if not active[i]:
            continue
        row = row_of(table, i)
        if drive == IDEAL:
            limit = row[Col.tau_max] * (1.0 + 1e-12)
        elif drive == MOTOR:
            limit = row[Col.supply_voltage] * (1.0 + 1e-12)
        else:
            limit = np.inf
        for j in range(3):
            t = command[i, j]
            if not math.isfinite(t):
                return BAD_TORQUE if drive == IDEAL else BAD_COMMAND, i * 3 + j
            if abs(t) > limit:
                return TORQUE_LIMIT if drive == IDEAL else BAD_COMMAND, i * 3 + j
        j = _first_nonfinite(state[i])
        if j >= 0:
            return BAD_STATE, i * 9 + j
    return OK, -1


PARALLEL_MIN_ROWS = 64
"""Below this many rows per thread one thread steps the batch: handing out the blocks costs more than it saves."""


def _make_stepper(code: int, integrator: int, drive: int):
    """The batch step of one friction law, integrator and drive, compiled on first use.

    The three codes are constants of the compiled function, so every branch on them folds away and
    a process compiles only the combinations it steps (numba caches each on disk by its constants).

    A stepper takes its inputs as valid: ``validate_batch`` checks them first (``step_batch``,
    ``Simulator.step_inplace``), unless the caller made them valid itself (``RobotBatch``), which then never
    compiles the check. It reports a step whose result is not finite or diverged (``NONFINITE_RESULT``,
    ``DIVERGED``).
    """

    @compiled
    def stepper(table, h, substeps, update_every, iterations, state, command, drive_state, active):  # pragma: no cover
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
            if drive == MOTOR:
                for k in range(3):
                    drive_a[VOLTAGE + k] = command_a[k]
                    drive_b[VOLTAGE + k] = command_b[k]
            qa, qb = _load_row(state, a), _load_row(state, b)
            # each heading's sine and cosine, computed once for the drive, the smooth part and the friction
            sa, ca, sb, cb = math.sin(qa[2]), math.cos(qa[2]), math.sin(qb[2]), math.cos(qb[2])
            for k in range(substeps):
                tick = k % update_every
                if drive != IDEAL:
                    # written out per robot: a loop over the pair choosing each robot's row views counted a
                    # reference up and down for every choice
                    _drive_update(kp_a, drive, h, period, tick, qa, sa, ca, command_a, drive_a)
                    if b != a:
                        _drive_update(kp_b, drive, h, period, tick, qb, sb, cb, command_b, drive_b)
                held_a = _held(drive, drive_a, command_a[0], command_a[1], command_a[2])
                held_b = _held(drive, drive_b, command_b[0], command_b[1], command_b[2])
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


def _make_single_stepper(code: int, integrator: int, drive: int):
    """The batch step of ``_make_stepper`` one robot at a time, for a batch of one, which the paired
    stepper would step alongside a copy of itself. ``step_one``'s steps, bit for bit, written out again
    rather than inlined from a shared function: numba does not fold the branches on the codes inside an
    inlined function, and the shared form compiled 2.6 s against 1.6 s."""

    @compiled
    def stepper(table, h, substeps, update_every, iterations, state, command, drive_state, active):  # pragma: no cover
        implicit = _implicit_law(code)
        period = h * update_every
        for i in range(state.shape[0]):
            if not active[i]:
                continue
            kp, ds, cmd = row_of(table, i), drive_state[i], command[i]
            if drive == MOTOR:
                for k in range(3):
                    ds[VOLTAGE + k] = cmd[k]
            q = _load(state[i])
            s, c = math.sin(q[2]), math.cos(q[2])  # carried as in the paired stepper
            for k in range(substeps):
                _drive_update(kp, drive, h, period, k % update_every, q, s, c, cmd, ds)
                held = _held(drive, ds, cmd[0], cmd[1], cmd[2])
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


@helper
def _traction_row(lam, bound, eps_h, inv_w, w, jx, jy, lever, xd, yd, thd, body):  # pragma: no cover - compiled
    """One wheel's traction row: the impulse ``lam`` (N·s) moved to where ``g - eps_h lam = 0`` (``g`` the
    slip velocity ``r w - u``, m/s, ``eps_h`` the compliance over h), projected on [-bound, bound], and
    applied to the body along (jx, jy, -lever) and to the wheel speed ``w`` as ``-r lam``. ``inv_w`` =
    1 / (D M^-1 D^T + eps_h); ``body`` = (r, 1/m, 1/Iz, r/I). Returns the new impulse, the velocities
    (xd, yd, thd), the wheel speed and |change|."""
    r, inv_m, inv_iz, r_over_i = body
    g = r * w - (jx * xd + jy * yd - lever * thd)
    new = _clip(lam + (g - eps_h * lam) * inv_w, bound)
    d = new - lam
    return new, xd + jx * inv_m * d, yd + jy * inv_m * d, thd - lever * inv_iz * d, w - r_over_i * d, abs(d)


@helper
def _turned_row(kp, k, jx, jy):  # pragma: no cover - compiled
    """Wheel k's row of eq. 2.7, (jx, jy, lever), with its drive direction turned by its misalignment:
    the direction (jx, jy) rotated, the lever arm ``L cos d_k``; eq. 2.7's own row at zero, to the bit."""
    c, s = kp[Col.misalignment_cos_1 + k], kp[Col.misalignment_sin_1 + k]
    return c * jx - s * jy, s * jx + c * jy, kp[Col.L] * c


@helper
def _spin_row(impulse, w, spin, inv_spin, bound):  # pragma: no cover - compiled
    """One wheel's Coulomb friction on its spin (eq. 2.13, F1): the impulse (N·m·s) that stops ``w``,
    projected on [-bound, bound]; returns it, the wheel speed after it and |change|."""
    new = _clip(impulse - w * spin, bound)
    return new, w + (new - impulse) * inv_spin, abs(new - impulse)


@helper
def slip_substep(kp, code, h, iterations, q, w, t1, t2, t3):  # pragma: no cover - compiled
    """One semi-implicit Euler substep of a robot whose wheels slip (``CONTACT_MODELS['slip']``).

    ``q`` = (x, y, th, xd, yd, thd, psi1, psi2, psi3), ``w`` = the wheel speeds (3,) rad/s, (t1, t2, t3)
    the wheel torques (N·m). The body (mass ``3 m1 + m2``, yaw inertia ``3 m1 L² + I2``) and the three
    wheel spins (inertia ``I1``, with the rotor's) are separate bodies joined by the traction rows.

    The torques act first; then one projected Gauss-Seidel solve finds every impulse of the substep at
    once: per wheel, the traction (``g_k = r psi_dot_k - u_k`` the slip velocity, ``u_k`` the row of
    eq. 2.7 with the wheel's misalignment (``_turned_row``), the force ``C g / v_ref`` with
    ``v_ref = max(|r psi_dot|, |v_c|, v0)`` taken at the substep's start, ``v_c`` the contact's velocity
    over the ground, bounded by ``traction_limit``)
    and the wheel's Coulomb friction (bounded by ``h f1 f1_scale_k``); on the body, eq. 2.13's translation and yaw
    friction (``implicit``/``implicit_isotropic``/``implicit_limit_surface``; ``none`` leaves them out).
    Returns the new ``q`` and ``w``.
    """
    x, y, th, xd, yd, thd, p1, p2, p3 = q
    w1, w2, w3 = w
    L, r = kp[Col.L], kp[Col.r]
    spin = kp[Col.spin_inertia]
    inv_m, inv_iz, inv_i = 1.0 / kp[Col.mass], 1.0 / kp[Col.yaw_inertia], 1.0 / spin
    j11, j12, j21, j22, j31, j32 = jacobian_rows(math.sin(th), math.cos(th))
    # the speed of each wheel's contact over the ground, v + omega x p_k = v - omega L (eq. 2.7's direction)
    turn = thd * L
    v1 = math.hypot(xd - turn * j11, yd - turn * j12)
    v2 = math.hypot(xd - turn * j21, yd - turn * j22)
    v3 = math.hypot(xd - turn * j31, yd - turn * j32)
    j11, j12, l1 = _turned_row(kp, 0, j11, j12)
    j21, j22, l2 = _turned_row(kp, 1, j21, j22)
    j31, j32, l3 = _turned_row(kp, 2, j31, j32)
    # compliance of each traction row over h, from the speeds at the substep's start (before the torques):
    # the slip is taken over the contact's speed, which a translation gives every wheel alike, not over
    # its component along the wheel (a wheel rolling across its rollers would slip more for the same force)
    floor, stiffness = kp[Col.slip_speed_floor], kp[Col.slip_stiffness]
    # each wheel's stiffness and traction limit scale with its share of the weight
    n1, n2, n3 = kp[Col.load_share_1], kp[Col.load_share_2], kp[Col.load_share_3]
    e1 = larger(larger(abs(r * w1), v1), floor) / (stiffness * n1 * h)
    e2 = larger(larger(abs(r * w2), v2), floor) / (stiffness * n2 * h)
    e3 = larger(larger(abs(r * w3), v3), floor) / (stiffness * n3 * h)
    w1 += h * t1 * inv_i
    w2 += h * t2 * inv_i
    w3 += h * t3 * inv_i
    r_over_i = r * inv_i
    spin_and_mass = r * r_over_i + inv_m
    # D_k M^-1 D_k^T, the same for the three wheels unless they are misaligned
    inv_eff1, inv_eff2, inv_eff3 = (
        spin_and_mass + l1 * l1 * inv_iz,
        spin_and_mass + l2 * l2 * inv_iz,
        spin_and_mass + l3 * l3 * inv_iz,
    )
    body = (r, inv_m, inv_iz, r_over_i)
    bound = h * kp[Col.traction_limit]  # of an evenly loaded wheel
    spin_bound, move_bound, yaw_bound = h * kp[Col.wheel_friction], h * kp[Col.f2], h * kp[Col.f3]
    spin_bound1, spin_bound2, spin_bound3 = (
        spin_bound * kp[Col.f1_scale_1],
        spin_bound * kp[Col.f1_scale_2],
        spin_bound * kp[Col.f1_scale_3],
    )
    friction = _implicit_law(code)  # none: no friction anywhere
    a1 = a2 = a3 = 0.0  # traction impulses, N·s
    s1 = s2 = s3 = 0.0  # wheel friction impulses, N·m·s
    fx = fy = ft = 0.0  # body friction impulses
    kappa = 0.0  # the limit surface's multiplier of the last sweep (``limit_surface_impulse``)
    for _ in range(iterations):
        # traction: the impulse lam acts on the body along (j_k1, j_k2, -l_k) and on the wheel as -r lam
        a1, xd, yd, thd, w1, c1 = _traction_row(
            a1, bound * n1, e1, 1.0 / (inv_eff1 + e1), w1, j11, j12, l1, xd, yd, thd, body
        )
        a2, xd, yd, thd, w2, c2 = _traction_row(
            a2, bound * n2, e2, 1.0 / (inv_eff2 + e2), w2, j21, j22, l2, xd, yd, thd, body
        )
        a3, xd, yd, thd, w3, c3 = _traction_row(
            a3, bound * n3, e3, 1.0 / (inv_eff3 + e3), w3, j31, j32, l3, xd, yd, thd, body
        )
        change = larger(larger(c1, c2), c3)
        if friction:
            # the wheels' own Coulomb friction (eq. 2.13, F1) on their spins, each its own (f1_scale_k)
            s1, w1, c1 = _spin_row(s1, w1, spin, inv_i, spin_bound1)
            s2, w2, c2 = _spin_row(s2, w2, spin, inv_i, spin_bound2)
            s3, w3, c3 = _spin_row(s3, w3, spin, inv_i, spin_bound3)
            change = larger(larger(larger(change, c1 / r), c2 / r), c3 / r)
            # the body's (eq. 2.13, F2 and F3)
            mass = kp[Col.mass]
            if code == IMPLICIT_LIMIT:
                # translation and yaw as one block (``limit_surface_impulse``)
                u0, u1, u2 = xd - fx * inv_m, yd - fy * inv_m, thd - ft * inv_iz
                px, py, pt, kappa = limit_surface_impulse(
                    u0, u1, u2, mass, kp[Col.yaw_inertia], move_bound, yaw_bound, kappa
                )
                xd, yd, thd = u0 + px * inv_m, u1 + py * inv_m, u2 + pt * inv_iz
                change = larger(larger(larger(change, abs(px - fx)), abs(py - fy)), abs(pt - ft) / L)
                fx, fy, ft = px, py, pt
            else:
                if code == IMPLICIT_ISO:
                    px, py = fx - xd * mass, fy - yd * mass
                    norm = math.sqrt(px * px + py * py)
                    if norm > move_bound:
                        px *= move_bound / norm
                        py *= move_bound / norm
                else:  # eq. 2.13, F2 on world x and y
                    px, py = _clip(fx - xd * mass, move_bound), _clip(fy - yd * mass, move_bound)
                xd += (px - fx) * inv_m
                yd += (py - fy) * inv_m
                change = larger(larger(change, abs(px - fx)), abs(py - fy))
                fx, fy = px, py
                new = _clip(ft - thd * kp[Col.yaw_inertia], yaw_bound)
                thd += (new - ft) * inv_iz
                change = larger(change, abs(new - ft) / L)
                ft = new
        if change <= 1e-13:
            break
    th += h * thd
    return (
        (x + h * xd, y + h * yd, th, xd, yd, thd, p1 + h * w1, p2 + h * w2, p3 + h * w3),
        (w1, w2, w3),
    )


def _make_slip_stepper(code: int, drive: int):
    """The batch step under the slip contact for one friction law and drive, one robot at a time
    (``slip_substep`` per substep, the drive's work as in the rigid steppers, at the wheels' own speeds,
    which are kept in ``drive_state[:, WHEEL_RATE:]``)."""

    @compiled
    def stepper(table, h, substeps, update_every, iterations, state, command, drive_state, active):  # pragma: no cover
        period = h * update_every
        for i in range(state.shape[0]):
            if not active[i]:
                continue
            row, ds, cmd = row_of(table, i), drive_state[i], command[i]
            if drive == MOTOR:
                for k in range(3):
                    ds[VOLTAGE + k] = cmd[k]
            q = _load(state[i])
            w = (ds[WHEEL_RATE], ds[WHEEL_RATE + 1], ds[WHEEL_RATE + 2])
            for k in range(substeps):
                _drive_update_at(row, drive, h, period, k % update_every, w, cmd, ds)
                held = _held(drive, ds, cmd[0], cmd[1], cmd[2])
                t1, t2, t3 = _drive_torques(row, drive, held, w[0], w[1], w[2])
                q, w = slip_substep(row, code, h, iterations, q, w, t1, t2, t3)
            _store(state[i], q)
            for k in range(3):
                ds[WHEEL_RATE + k] = w[k]
            j = _first_diverged(state[i])
            if j >= 0:
                return NONFINITE_RESULT, i * 9 + j
            j = _first_diverged(w)
            if j >= 0:  # a wheel's own speed: reported at its angle's entry
                return NONFINITE_RESULT, i * 9 + 6 + j
        return OK, -1

    return stepper


T = TypeVar("T")

_STEPPERS: dict[tuple[int, int, int, int, bool], Any] = {}


def _stepper(code: int, integrator: int, drive: int, contact: int = RIGID, paired: bool = True) -> Any:
    """The batch stepper of a friction law, integrator, drive and contact (the slip contact has one
    integrator of its own, semi-implicit Euler, and steps one robot at a time), made and compiled on
    first use; ``paired`` False gives the rigid contact's one-robot stepper (``_make_single_stepper``)."""
    key = (int(code), int(integrator), int(drive), int(contact), bool(paired) or contact == SLIP)
    if key not in _STEPPERS:
        if contact == SLIP:
            _STEPPERS[key] = _make_slip_stepper(key[0], key[2])
        elif paired:
            _STEPPERS[key] = _make_stepper(*key[:3])
        else:
            _STEPPERS[key] = _make_single_stepper(*key[:3])
    return _STEPPERS[key]


def _batch_stepper(code: int, integrator: int, drive: int, contact: int, rows: int) -> Any:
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


def thread_pool(threads: int) -> ThreadPoolExecutor:
    """The process's pool of ``threads`` worker threads for blocks of rows (the simulator's and the batch's)."""
    if threads not in _POOLS:
        _POOLS[threads] = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="omni3-step")
    return _POOLS[threads]


_POOLS: dict[int, ThreadPoolExecutor] = {}
_HOLDERS: dict[int, int] = {}  # threads -> how many open simulators use that pool


def hold_pool(threads: int) -> None:
    """A simulator of ``threads`` threads is made: its pool stays until ``release_pool``."""
    _HOLDERS[threads] = _HOLDERS.get(threads, 0) + 1


def release_pool(threads: int) -> None:
    """A simulator of ``threads`` threads is closed: the last to close ends its pool's threads (``threads - 1``
    workers: the calling thread steps a block too)."""
    _HOLDERS[threads] = _HOLDERS.get(threads, 1) - 1
    if _HOLDERS[threads] <= 0:
        del _HOLDERS[threads]
        pool = _POOLS.pop(threads - 1, None)
        if pool is not None:
            pool.shutdown(wait=True)


def _forget_pools() -> None:
    """A forked child has none of its parent's worker threads: work handed to a pool it inherited would
    wait for ever, so its pools start again on first use."""
    _POOLS.clear()
    _HOLDERS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pools)


ALWAYS_SPLIT = False
"""True splits every stage that has ``PARALLEL_MIN_ROWS`` rows per thread, however cheap (the tests' way to
check that a split changes no result); False lets each stage's ``StageTiming`` choose."""

TIMED_RUNS = 5
"""Runs of a stage timed each way, on one thread and split, in turns, before choosing (the fastest of each
counts: the first run may compile a kernel, the first split one start the pool's threads, and the turns
put both ways in the same phases of the machine's drift)."""

RETIME_EVERY = 500
"""Runs of a stage after which it is timed both ways again: the machine's speed drifts, and with it the way
that is faster."""


@dataclass
class StageTiming:
    """Whether one stage of a batch (its physics step, the observation of its resets, its info) runs faster
    on one thread or split into blocks of rows (``in_row_blocks``), found by timing it: ``TIMED_RUNS`` runs each
    way, in turns (one thread first), then the faster way, until ``RETIME_EVERY`` runs later it is timed again.
    Handing a block to a worker and back costs 0.06-0.3 ms on the README's VM, and the two CPUs slow each
    other by a varying amount, so no fixed threshold on the one-thread time chose well: splitting a cheap stage
    (the info, 0.25 ms at 4,096 rows) made it 2-3x slower, while a ten-hand-over threshold kept a 2-3 ms physics
    step on one thread in the VM's slower phases. Owned by whoever runs the stage."""

    runs: int = 0  # since the timing last began
    whole: float = math.inf  # s, the fastest timed run on one thread
    split: float = math.inf  # s, the fastest timed run in blocks

    def begin_run(self) -> tuple[bool, bool]:
        """``(split, timed)`` for the next run of the stage, which this counts."""
        if self.runs >= 2 * TIMED_RUNS + RETIME_EVERY:
            self.runs, self.whole, self.split = 0, math.inf, math.inf
        run, self.runs = self.runs, self.runs + 1
        if run < 2 * TIMED_RUNS:
            return run % 2 == 1, True
        return self.split < self.whole, False

    def record(self, split: bool, seconds: float) -> None:
        if split:
            self.split = min(self.split, seconds)
        else:
            self.whole = min(self.whole, seconds)


def in_row_blocks(
    n: int,
    threads: int,
    work: Callable[[int, int], T],
    timing: StageTiming | None = None,
    alongside: Callable[[], object] | None = None,
) -> list[tuple[int, T]]:
    """``work(lo, hi)`` on contiguous blocks of ``n`` rows, one per thread of ``threads``, as
    ``[(lo, result)]``; a single block on this thread where fewer than ``PARALLEL_MIN_ROWS`` rows
    would fall to each, or where ``timing`` has found one thread faster for the stage (``StageTiming``).
    The compiled kernels release the GIL, so the blocks run at once. The result does not depend on
    the split: every row is computed alike in any block.

    The calling thread works the first block itself while the pool's ``threads - 1`` workers take the
    others: one hand-over fewer per call.

    ``alongside()``, if given, is other work of the calling thread (one that touches none of the rows
    ``work`` does): on one thread it runs after ``work``; on more, the rows go in ``ALONGSIDE_BLOCKS`` blocks a
    thread, which the workers take in turn while the calling thread does ``alongside()``, and then the
    calling thread too."""
    if threads <= 1 or n < PARALLEL_MIN_ROWS * threads:
        results = [(0, work(0, n))]
        if alongside is not None:
            alongside()
        return results
    if alongside is not None:
        return _shared_blocks(n, threads, work, alongside)
    if timing is None or ALWAYS_SPLIT:
        return _in_blocks(n, threads, work)
    split, timed = timing.begin_run()
    begun = time.perf_counter()
    results = _in_blocks(n, threads, work) if split else [(0, work(0, n))]
    if timed:
        timing.record(split, time.perf_counter() - begun)
    return results


def _in_blocks(n: int, threads: int, work: Callable[[int, int], T]) -> list[tuple[int, T]]:
    """``work`` on ``threads`` contiguous blocks of the ``n`` rows at once, the first on this thread."""
    bounds = [int(b) for b in np.linspace(0, n, threads + 1)]
    pool = thread_pool(threads - 1)
    futures = [pool.submit(work, lo, hi) for lo, hi in zip(bounds[1:-1], bounds[2:], strict=True)]
    try:
        first = work(bounds[0], bounds[1])
    finally:  # every block is done before this returns or raises: they all write into the caller's arrays
        wait(futures)
    return [(bounds[0], first)] + [(lo, future.result()) for lo, future in zip(bounds[1:-1], futures, strict=True)]


ALONGSIDE_BLOCKS = 4
"""Blocks of rows a thread when the calling thread has other work alongside (``in_row_blocks``)."""


def _shared_blocks(
    n: int, threads: int, work: Callable[[int, int], T], alongside: Callable[[], object]
) -> list[tuple[int, T]]:
    """``work`` on blocks of the ``n`` rows that the pool's workers and, once it has done ``alongside()``, the
    calling thread take in turn (the next block goes to whichever is free: ``next`` on a counter is atomic)."""
    count = max(1, min(threads * ALONGSIDE_BLOCKS, n // PARALLEL_MIN_ROWS))
    bounds = [int(b) for b in np.linspace(0, n, count + 1)]
    results: list[Any] = [None] * count
    turns = itertools.count()

    def take_blocks() -> None:
        while (k := next(turns)) < count:
            results[k] = work(bounds[k], bounds[k + 1])

    pool = thread_pool(threads - 1)
    futures = [pool.submit(take_blocks) for _ in range(threads - 1)]
    try:
        alongside()
        take_blocks()
    finally:  # every block is done before this returns or raises: they all write into the caller's arrays
        wait(futures)
    for future in futures:
        future.result()
    return [(bounds[k], results[k]) for k in range(count)]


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


@_jit
def accelerations_batch(table, code, pose, velocity, torque, out):  # pragma: no cover - compiled
    """Smooth-part accelerations (N, 3) of a batch under wheel torques into ``out``; for tests and controllers."""
    for i in range(pose.shape[0]):
        ax, ay, at = acceleration(
            row_of(table, i),
            code,
            pose[i, 2],
            velocity[i, 0],
            velocity[i, 1],
            velocity[i, 2],
            torque[i, 0],
            torque[i, 1],
            torque[i, 2],
        )
        out[i, 0], out[i, 1], out[i, 2] = ax, ay, at


@_jit
def full_accelerations_batch(table, code, pose, velocity, torque, out):  # pragma: no cover - compiled
    """All six accelerations (N, 6) = [psi_ddot, q2_ddot] into ``out``: eq. 2.15, both lines.

    q1 line: ``psi_ddot = A1^-1 b - K q2_ddot = (J_dot q2_dot + J q2_ddot) / r``.
    """
    for i in range(pose.shape[0]):
        kp = row_of(table, i)
        L, inv_r = kp[Col.L], kp[Col.inv_r]
        th, xd, yd, thd = pose[i, 2], velocity[i, 0], velocity[i, 1], velocity[i, 2]
        ax, ay, at = acceleration(kp, code, th, xd, yd, thd, torque[i, 0], torque[i, 1], torque[i, 2])
        s, c = math.sin(th), math.cos(th)
        j11, j12, j21, j22, j31, j32 = jacobian_rows(s, c)
        # dJ/dtheta of the (x, y) columns, times theta_dot
        k11, k12, k21, k22, k31, k32 = -j12 * thd, j11 * thd, -j22 * thd, j21 * thd, -j32 * thd, j31 * thd
        out[i, 0] = (k11 * xd + k12 * yd + j11 * ax + j12 * ay - L * at) * inv_r
        out[i, 1] = (k21 * xd + k22 * yd + j21 * ax + j22 * ay - L * at) * inv_r
        out[i, 2] = (k31 * xd + k32 * yd + j31 * ax + j32 * ay - L * at) * inv_r
        out[i, 3], out[i, 4], out[i, 5] = ax, ay, at


@_jit
def wheel_rates_batch(table, state, out):  # pragma: no cover - compiled
    """psi_dot (N, 3) rad/s of a batch of states (N, 9) into ``out``, eq. 2.7."""
    for i in range(state.shape[0]):
        a, b, c = wheel_rates(row_of(table, i), state[i, 2], state[i, 3], state[i, 4], state[i, 5])
        out[i, 0], out[i, 1], out[i, 2] = a, b, c


@helper
def motor_current_at(row, held_current, voltage, wheel_rate):  # pragma: no cover - compiled
    """One wheel's armature current (A): the held current where the inductance is kept, otherwise that of
    the held voltage (V) at this wheel speed (rad/s).

    Scalars from the drive state rather than its row: a row view passed into this branching function cost
    a reference count increment and decrement per call (0.5 ms of the info's 0.65 at 4,096 robots)."""
    if row[Col.inductance] > 0.0:
        return held_current
    return motor_current(row, voltage, wheel_rate)


@_jit
def motor_currents_at_rates(table, rates, drive_state, out):  # pragma: no cover - compiled
    """Armature currents (N, 3) A of a batch at given wheel speeds ``rates`` (N, 3) rad/s (the slip
    contact's own), into ``out``."""
    for i in range(rates.shape[0]):
        row = row_of(table, i)
        for k in range(3):
            out[i, k] = motor_current_at(row, drive_state[i, CURRENT + k], drive_state[i, VOLTAGE + k], rates[i, k])
