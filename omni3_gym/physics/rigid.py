"""The rigid contact's dynamics in compiled code: eq. 2.15's accelerations per robot, the RK4 and
semi-implicit Euler substeps, and ``step_one``, the one-robot reference the steppers are held to.
"""

from __future__ import annotations

import math

from omni3_gym.codes import COULOMB_ISO, NONE, RK4, TANH_ISO
from omni3_gym.jit import compiled, helper, inlined
from omni3_gym.params import Col
from omni3_gym.physics.friction import _implicit_law, _law, implicit_friction
from omni3_gym.physics.geometry import _load, _store, jacobian_rows, rim_speeds, row_of, wheel_rates, wheel_rates_at


@helper
def acceleration(kp, code, th, xd, yd, thd, t1, t2, t3):  # pragma: no cover - compiled
    """World accelerations of one robot under wheel torques, eq. 2.15 closed form.

    The implicit friction models contribute nothing here: their forces are
    impulses applied by ``implicit_friction`` after the smooth part of a substep.
    """
    return _acceleration(kp, code, math.sin(th), math.cos(th), xd, yd, thd, t1, t2, t3)


@helper
def derivative(kp, code, drive, held, s, c, xd, yd, thd):  # pragma: no cover - compiled
    """Accelerations (eq. 2.15) and wheel speeds psi_dot (eq. 2.7) of one robot at the heading whose sine
    and cosine are ``s`` and ``c``.

    A compiled call rather than inlined: the four RK4 stages share one copy, and LLVM inlines it
    where the friction law and drive are constants (inlining it in numba's IR costs compile time)."""
    inv_r = kp[Col.inv_r]
    u1, u2, u3 = rim_speeds(s, c, kp[Col.L], xd, yd, thd)
    r1, r2, r3 = u1 * inv_r, u2 * inv_r, u3 * inv_r
    t1, t2, t3 = drive.torques(kp, held, r1, r2, r3)
    ax, ay, ath = _acceleration(kp, code, s, c, xd, yd, thd, t1, t2, t3)
    return ax, ay, ath, r1, r2, r3


@inlined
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


@inlined
def _rk4_smooth(kp, code, drive, held, h, q, s, c):  # pragma: no cover - compiled
    """RK4 over one substep of ``q`` = (x, y, th, xd, yd, thd, psi1, psi2, psi3), whose heading has sine ``s``
    and cosine ``c``, what the drive holds (``Drive.held``) turned into torques at every stage."""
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


@inlined
def _euler_smooth(kp, code, drive, held, h, q, s, c):  # pragma: no cover - compiled
    """Semi-implicit Euler's smooth part of ``q``, whose heading has sine ``s`` and cosine ``c``: the velocity
    only (the pose follows from the velocity after friction, in ``_finish_substep``)."""
    x, y, th, xd, yd, thd, p1, p2, p3 = q
    inv_r = kp[Col.inv_r]
    u1, u2, u3 = rim_speeds(s, c, kp[Col.L], xd, yd, thd)  # left out where the drive's command is the torque
    t1, t2, t3 = drive.torques(kp, held, u1 * inv_r, u2 * inv_r, u3 * inv_r)
    ax, ay, at = _acceleration(kp, code, s, c, xd, yd, thd, t1, t2, t3)
    return x, y, th, xd + h * ax, yd + h * ay, thd + h * at, p1, p2, p3


@inlined
def _drive_update(kp, drive, h, period, tick, q, s, c, command, drive_state):  # pragma: no cover - compiled
    """The drive's work at the start of a substep (``Drive.update``) at the wheel speeds of the rigid contact,
    eq. 2.7 from ``q``, whose heading has sine ``s`` and cosine ``c``."""
    drive.update(kp, h, period, tick, wheel_rates_at(kp, s, c, q[3], q[4], q[5]), command, drive_state)


@inlined
def _smooth_substep(kp, code, integrator, drive, drive_state, h, q, t1, t2, t3):  # pragma: no cover - compiled
    """The smooth part of one substep of ``q`` by ``integrator``; (t1, t2, t3) are the wheels' commands."""
    held = drive.held(drive_state, t1, t2, t3)
    s, c = math.sin(q[2]), math.cos(q[2])
    if integrator == RK4:
        return _rk4_smooth(kp, code, drive, held, h, q, s, c)
    return _euler_smooth(kp, code, drive, held, h, q, s, c)


@inlined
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


@compiled
def step_one(
    kp, code, integrator, drive, h, substeps, update_every, iterations, state, command, drive_state
):  # pragma: no cover
    """Advance one robot's state (9,) = [pose, velocity, wheel angles] in place by ``substeps * h``.

    Zero-order hold on the commands (3,) over the whole interval, the ``drive``'s (``actuators.base.Drive``):
    torques in N·m (ideal), voltages in V (dc_motor) or wheel-speed setpoints in rad/s (the velocity drives, the
    PI loop running every ``update_every`` substeps); ``drive_state`` (DRIVE_STATE_SIZE,) is advanced alongside.

    The batch steppers (``_make_stepper``) step robots two at a time and compute each heading's sine and
    cosine once; this one-robot form, which computes them at every use, is the reference they are tested
    against bit for bit.
    """
    implicit = _implicit_law(code)
    drive.begin(command, drive_state)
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


@compiled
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


@compiled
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


@compiled
def wheel_rates_batch(table, state, out):  # pragma: no cover - compiled
    """psi_dot (N, 3) rad/s of a batch of states (N, 9) into ``out``, eq. 2.7."""
    for i in range(state.shape[0]):
        a, b, c = wheel_rates(row_of(table, i), state[i, 2], state[i, 3], state[i, 4], state[i, 5])
        out[i, 0], out[i, 1], out[i, 2] = a, b, c
