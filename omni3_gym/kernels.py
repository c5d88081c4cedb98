"""Compiled fast path of the robot's dynamics and its time stepping (numba).

The same closed form as ``dynamics.forward_dynamics`` (eq. 2.15), written per
robot with scalars so that one robot's step costs a few hundred nanoseconds and
a batch is a loop over robots. ``tests/test_kernels.py`` holds every function
here against the NumPy reference.

Packed parameters ``kp`` (float64, from ``RobotParams.kernel_array``):
``[r, L, X11, X33, c, f1, f2, f3, v_s, tau_max, I1, m, Iz, 1/r, 1/X11, 1/X33]``
with ``X11 = X22`` and ``X33`` the constant diagonal of X and ``c = 3 I1 / (2 r²)``;
the reciprocals turn the hot path's divisions into multiplications.

Speed comes from two things the tests guard bit for bit: with the default friction
law and integrator, ``step_batch`` compiles its loop with both known, so every
branch on them folds away; and it steps robots in pairs (``step_two``), so the
processor overlaps two independent dependency chains (the friction solve is a
sequential Gauss-Seidel sweep). The cost is compile time on first use, once per
install (the kernels are cached): about 33 s on the machine of the README.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

SQRT3_2 = math.sqrt(3.0) / 2.0

# friction codes (params.FRICTION_MODELS)
NONE, COULOMB, COULOMB_ISO, TANH, TANH_ISO, IMPLICIT, IMPLICIT_ISO = 0, 1, 2, 3, 4, 5, 6
# integrator codes
SEMI_IMPLICIT_EULER, RK4 = 0, 1
INTEGRATORS: dict[str, int] = {"semi_implicit_euler": SEMI_IMPLICIT_EULER, "rk4": RK4}

# step status codes
OK, BAD_TORQUE, TORQUE_LIMIT, BAD_STATE, NONFINITE_RESULT = 0, 1, 2, 3, 4

_jit = nb.njit(cache=True, fastmath=False, nogil=True)
# the stages of a step: inlined by numba itself so that LLVM optimises each substep as one block
_inline = nb.njit(cache=True, fastmath=False, nogil=True, inline="always")


@_jit
def jacobian_rows(s: float, c: float):  # pragma: no cover - compiled
    """The (x, y) columns of J(theta)'s three rows, eq. 2.7, from sin and cos of theta."""
    # sin(theta ± pi/3) and cos(theta ± pi/3) by angle addition
    sp = 0.5 * s + SQRT3_2 * c
    cp = 0.5 * c - SQRT3_2 * s
    sm = 0.5 * s - SQRT3_2 * c
    cm = 0.5 * c + SQRT3_2 * s
    return sp, -cp, -s, c, sm, -cm


@_jit
def _sgn(u: float) -> float:  # pragma: no cover - compiled
    if u > 0.0:
        return 1.0
    if u < 0.0:
        return -1.0
    return 0.0


@_jit
def _law(code: int, u: float, vs: float) -> float:  # pragma: no cover - compiled
    if code == TANH or code == TANH_ISO:
        return math.tanh(u / vs)
    return _sgn(u)


@_jit
def acceleration(kp, code, th, xd, yd, thd, t1, t2, t3):  # pragma: no cover - compiled
    """World accelerations of one robot, eq. 2.15 closed form.

    The implicit friction models contribute nothing here: their forces are
    impulses applied by ``implicit_friction`` after the smooth part of a substep.
    """
    return _acceleration(kp, code, math.sin(th), math.cos(th), xd, yd, thd, t1, t2, t3)


@_inline
def derivative(kp, code, th, xd, yd, thd, t1, t2, t3):  # pragma: no cover - compiled
    """Accelerations (eq. 2.15) and wheel speeds psi_dot (eq. 2.7) of one robot, from one sin and cos."""
    s, c = math.sin(th), math.cos(th)
    ax, ay, ath = _acceleration(kp, code, s, c, xd, yd, thd, t1, t2, t3)
    L, inv_r = kp[1], kp[13]
    j11, j12, j21, j22, j31, j32 = jacobian_rows(s, c)
    return (
        ax,
        ay,
        ath,
        (j11 * xd + j12 * yd - L * thd) * inv_r,
        (j21 * xd + j22 * yd - L * thd) * inv_r,
        (j31 * xd + j32 * yd - L * thd) * inv_r,
    )


@_inline
def _acceleration(kp, code, s, c, xd, yd, thd, t1, t2, t3):  # pragma: no cover - compiled
    L, cpl = kp[1], kp[4]
    inv_r, inv_x11, inv_x33 = kp[13], kp[14], kp[15]
    j11, j12, j21, j22, j31, j32 = jacobian_rows(s, c)
    w1, w2, w3 = t1, t2, t3
    fx, fy, fth = 0.0, 0.0, 0.0
    if code != NONE and code != IMPLICIT and code != IMPLICIT_ISO:
        f1, f2, f3, vs = kp[5], kp[6], kp[7], kp[8]
        # rim speeds r psi_dot = J q2_dot, eq. 2.7
        u1 = j11 * xd + j12 * yd - L * thd
        u2 = j21 * xd + j22 * yd - L * thd
        u3 = j31 * xd + j32 * yd - L * thd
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


@_jit
def _clip(value, bound):  # pragma: no cover - compiled
    return min(max(value, -bound), bound)


@_inline
def _friction_rows(kp, th, h):  # pragma: no cover - compiled
    """The six friction rows of one substep at heading ``th``, as the tuple ``_friction_sweep`` reads."""
    L, x11, x33 = kp[1], kp[2], kp[3]
    f1, f2, f3 = kp[5], kp[6], kp[7]
    inv_r, inv_x, inv_th = kp[13], kp[14], kp[15]
    j11, j12, j21, j22, j31, j32 = jacobian_rows(math.sin(th), math.cos(th))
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


@_jit
def _wheel_row(lam, ax, ay, bx, by, dz, bz, inv_w, bound, v0, v1, v2):  # pragma: no cover - compiled
    """One wheel's row: its impulse projected on [-bound, bound], the velocity after it, and |change|."""
    new = _clip(lam - (ax * v0 + ay * v1 + dz * v2) * inv_w, bound)
    dl = new - lam
    return new, v0 + bx * dl, v1 + by * dl, v2 + bz * dl, abs(dl)


@_inline
def _friction_sweep(rows, isotropic, l1, l2, l3, lx, ly, lt, v0, v1, v2):  # pragma: no cover - compiled
    """One projected Gauss-Seidel sweep over the six rows: impulses, velocity and the largest change."""
    (a11, a12, a21, a22, a31, a32, dz), (b11, b12, b21, b22, b31, b32, bz), constants = rows
    inv_w, b1, b2, b3, x11, x33, inv_x, inv_th = constants
    l1, v0, v1, v2, c1 = _wheel_row(l1, a11, a12, b11, b12, dz, bz, inv_w, b1, v0, v1, v2)
    l2, v0, v1, v2, c2 = _wheel_row(l2, a21, a22, b21, b22, dz, bz, inv_w, b1, v0, v1, v2)
    l3, v0, v1, v2, c3 = _wheel_row(l3, a31, a32, b31, b32, dz, bz, inv_w, b1, v0, v1, v2)
    change = max(0.0, c1, c2, c3)
    # translation
    if isotropic:
        px = lx - v0 * x11
        py = ly - v1 * x11
        norm = math.sqrt(px * px + py * py)
        if norm > b2:
            px *= b2 / norm
            py *= b2 / norm
        v0 += inv_x * (px - lx)
        v1 += inv_x * (py - ly)
        change = max(change, abs(px - lx), abs(py - ly))
        lx, ly = px, py
    else:
        new = _clip(lx - v0 * x11, b2)
        v0 += inv_x * (new - lx)
        change = max(change, abs(new - lx))
        lx = new
        new = _clip(ly - v1 * x11, b2)
        v1 += inv_x * (new - ly)
        change = max(change, abs(new - ly))
        ly = new
    # yaw
    new = _clip(lt - v2 * x33, b3)
    v2 += inv_th * (new - lt)
    change = max(change, abs(new - lt))
    lt = new
    return l1, l2, l3, lx, ly, lt, v0, v1, v2, change


@_inline
def implicit_friction(kp, isotropic, th, xd, yd, thd, h, iterations):  # pragma: no cover - compiled
    """Velocity after one substep's Coulomb friction impulses (eq. 2.13, resolved implicitly).

    Finds impulses ``lam_k`` in ``[-h f_k, h f_k]`` on the six friction rows
    (three wheel spins ``D_k = J_k / r``, then x, y, yaw) with
    ``v+ = v + X^-1 D^T lam`` such that each row either slides against its full
    bound or sticks (``D_k v+ = 0``). Projected Gauss-Seidel from zero, at most
    ``iterations`` sweeps, stopping early once a sweep changes nothing. With
    ``isotropic`` the x and y rows form one disk of radius ``h f2``.
    """
    rows = _friction_rows(kp, th, h)
    l1 = l2 = l3 = lx = ly = lt = 0.0
    v0, v1, v2 = xd, yd, thd
    for _ in range(iterations):
        l1, l2, l3, lx, ly, lt, v0, v1, v2, change = _friction_sweep(
            rows, isotropic, l1, l2, l3, lx, ly, lt, v0, v1, v2
        )
        if change == 0.0:
            break
    return v0, v1, v2


@_inline
def implicit_friction_two(kp, isotropic, th_a, va, th_b, vb, h, iterations):  # pragma: no cover - compiled
    """``implicit_friction`` of two robots (velocities ``va``, ``vb`` as 3-tuples), bit for bit.

    The two solves share one loop so that the processor overlaps their dependency chains.
    A sweep that changes nothing is a fixed point, so sweeping a converged robot on
    while the other finishes leaves its result exactly as it was.
    """
    rows_a = _friction_rows(kp, th_a, h)
    rows_b = _friction_rows(kp, th_b, h)
    a1 = a2 = a3 = ax = ay = at = 0.0
    b1 = b2 = b3 = bx = by = bt = 0.0
    u0, u1, u2 = va
    w0, w1, w2 = vb
    for _ in range(iterations):
        a1, a2, a3, ax, ay, at, u0, u1, u2, change_a = _friction_sweep(
            rows_a, isotropic, a1, a2, a3, ax, ay, at, u0, u1, u2
        )
        b1, b2, b3, bx, by, bt, w0, w1, w2, change_b = _friction_sweep(
            rows_b, isotropic, b1, b2, b3, bx, by, bt, w0, w1, w2
        )
        if change_a == 0.0 and change_b == 0.0:
            break
    return (u0, u1, u2), (w0, w1, w2)


@_jit
def wheel_rates(kp, th, xd, yd, thd):  # pragma: no cover - compiled
    """Wheel speeds psi_dot (rad/s) of one robot, eq. 2.7."""
    L, inv_r = kp[1], kp[13]
    j11, j12, j21, j22, j31, j32 = jacobian_rows(math.sin(th), math.cos(th))
    return (
        (j11 * xd + j12 * yd - L * thd) * inv_r,  # eq. 2.7
        (j21 * xd + j22 * yd - L * thd) * inv_r,
        (j31 * xd + j32 * yd - L * thd) * inv_r,
    )


@_inline
def _smooth_substep(kp, code, integrator, h, q, t1, t2, t3):  # pragma: no cover - compiled
    """The smooth part of one substep of ``q`` = (x, y, th, xd, yd, thd, psi1, psi2, psi3).

    RK4 advances everything; semi-implicit Euler advances the velocity only (the pose
    follows from the velocity after friction, in ``_finish_substep``).
    """
    x, y, th, xd, yd, thd, p1, p2, p3 = q
    if integrator == RK4:
        # stage 1
        a1x, a1y, a1t, w1a, w1b, w1c = derivative(kp, code, th, xd, yd, thd, t1, t2, t3)
        # stage 2
        hh = 0.5 * h
        th2 = th + hh * thd
        xd2, yd2, thd2 = xd + hh * a1x, yd + hh * a1y, thd + hh * a1t
        a2x, a2y, a2t, w2a, w2b, w2c = derivative(kp, code, th2, xd2, yd2, thd2, t1, t2, t3)
        # stage 3
        th3 = th + hh * thd2
        xd3, yd3, thd3 = xd + hh * a2x, yd + hh * a2y, thd + hh * a2t
        a3x, a3y, a3t, w3a, w3b, w3c = derivative(kp, code, th3, xd3, yd3, thd3, t1, t2, t3)
        # stage 4
        th4 = th + h * thd3
        xd4, yd4, thd4 = xd + h * a3x, yd + h * a3y, thd + h * a3t
        a4x, a4y, a4t, w4a, w4b, w4c = derivative(kp, code, th4, xd4, yd4, thd4, t1, t2, t3)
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
    ax, ay, at = acceleration(kp, code, th, xd, yd, thd, t1, t2, t3)
    return x, y, th, xd + h * ax, yd + h * ay, thd + h * at, p1, p2, p3


@_inline
def _finish_substep(kp, integrator, implicit, h, q, v):  # pragma: no cover - compiled
    """The substep's state from the smooth part ``q`` and the velocity ``v`` after friction."""
    x, y, th, xd, yd, thd, p1, p2, p3 = q
    nxd, nyd, nthd = v
    if integrator == RK4:
        if not implicit:
            return q
        # the impulse is a constant force over the substep: it moves the pose by h dv / 2
        hh = 0.5 * h
        dxd, dyd, dthd = nxd - xd, nyd - yd, nthd - thd
        th += hh * dthd
        e1, e2, e3 = wheel_rates(kp, th, dxd, dyd, dthd)
        return x + hh * dxd, y + hh * dyd, th, nxd, nyd, nthd, p1 + hh * e1, p2 + hh * e2, p3 + hh * e3
    th += h * nthd
    e1, e2, e3 = wheel_rates(kp, th, nxd, nyd, nthd)
    return x + h * nxd, y + h * nyd, th, nxd, nyd, nthd, p1 + h * e1, p2 + h * e2, p3 + h * e3


@_inline
def _load(state):  # pragma: no cover - compiled
    return state[0], state[1], state[2], state[3], state[4], state[5], state[6], state[7], state[8]


@_inline
def _store(state, q):  # pragma: no cover - compiled
    for k in range(9):
        state[k] = q[k]


@_inline
def step_one(kp, code, integrator, h, substeps, iterations, state, t1, t2, t3):  # pragma: no cover - compiled
    """Advance one robot's state (9,) = [pose, velocity, wheel angles] in place by ``substeps * h``.

    Zero-order hold on the torques (t1, t2, t3) N·m over the whole interval.
    """
    implicit = code == IMPLICIT or code == IMPLICIT_ISO
    q = _load(state)
    for _ in range(substeps):
        q = _smooth_substep(kp, code, integrator, h, q, t1, t2, t3)
        v = (q[3], q[4], q[5])
        if implicit:
            v = implicit_friction(kp, code == IMPLICIT_ISO, q[2], q[3], q[4], q[5], h, iterations)
        q = _finish_substep(kp, integrator, implicit, h, q, v)
    _store(state, q)


@_inline
def step_two(kp, code, integrator, h, substeps, iterations, state_a, torque_a, state_b, torque_b):  # pragma: no cover
    """``step_one`` of two robots at once, bit for bit: the two interleaved give the processor
    independent work to overlap (about 15 % faster per robot than one after the other)."""
    implicit = code == IMPLICIT or code == IMPLICIT_ISO
    qa, qb = _load(state_a), _load(state_b)
    for _ in range(substeps):
        qa = _smooth_substep(kp, code, integrator, h, qa, torque_a[0], torque_a[1], torque_a[2])
        qb = _smooth_substep(kp, code, integrator, h, qb, torque_b[0], torque_b[1], torque_b[2])
        va, vb = (qa[3], qa[4], qa[5]), (qb[3], qb[4], qb[5])
        if implicit:
            va, vb = implicit_friction_two(kp, code == IMPLICIT_ISO, qa[2], va, qb[2], vb, h, iterations)
        qa = _finish_substep(kp, integrator, implicit, h, qa, va)
        qb = _finish_substep(kp, integrator, implicit, h, qb, vb)
    _store(state_a, qa)
    _store(state_b, qb)


@_jit
def _first_nonfinite(row):  # pragma: no cover - compiled
    for j in range(row.shape[0]):
        if not math.isfinite(row[j]):
            return j
    return -1


@_jit
def step_batch(kp, code, integrator, h, substeps, iterations, state, torque, active):  # pragma: no cover - compiled
    """Validate and advance a batch: ``state`` (N, 9) in place, ``torque`` (N, 3) N·m.

    Rows where ``active`` (N,) bool is False are neither checked nor stepped. With the
    default friction law and integrator, active rows are stepped two at a time
    (``step_two``), which gives the same result as one at a time.

    Returns ``(status, index)``: ``OK`` or the first offending flat index into
    ``torque`` (BAD_TORQUE, TORQUE_LIMIT) or ``state`` (BAD_STATE,
    NONFINITE_RESULT). Validation runs before any robot is stepped; on
    NONFINITE_RESULT the robots after the offending one (or its pair) are left unstepped.
    """
    n = state.shape[0]
    limit = kp[9] * (1.0 + 1e-12)
    for i in range(n):
        if not active[i]:
            continue
        for j in range(3):
            t = torque[i, j]
            if not math.isfinite(t):
                return BAD_TORQUE, i * 3 + j
            if abs(t) > limit:
                return TORQUE_LIMIT, i * 3 + j
        j = _first_nonfinite(state[i])
        if j >= 0:
            return BAD_STATE, i * 9 + j
    if code == IMPLICIT and integrator == RK4:
        # the default: robots two at a time, compiled with the friction law and integrator known
        return _step_pairs(kp, IMPLICIT, RK4, h, substeps, iterations, state, torque, active)
    for i in range(n):
        if not active[i]:
            continue
        step_one(kp, code, integrator, h, substeps, iterations, state[i], torque[i, 0], torque[i, 1], torque[i, 2])
        j = _first_nonfinite(state[i])
        if j >= 0:
            return NONFINITE_RESULT, i * 9 + j
    return OK, -1


@_inline
def _step_pairs(kp, code, integrator, h, substeps, iterations, state, torque, active):  # pragma: no cover - compiled
    """The stepping loop of ``step_batch``, consecutive active rows two at a time (``step_two``)."""
    rows = np.flatnonzero(active)
    spare = np.empty(9)  # partner of an odd last row: a copy of it, stepped alike and dropped
    for p in range(0, rows.shape[0], 2):
        a = rows[p]
        b = rows[p + 1] if p + 1 < rows.shape[0] else -1
        if b >= 0:
            partner, partner_torque = state[b], torque[b]
        else:
            spare[:] = state[a]
            partner, partner_torque = spare, torque[a]
        step_two(kp, code, integrator, h, substeps, iterations, state[a], torque[a], partner, partner_torque)
        j = _first_nonfinite(state[a])
        if j >= 0:
            return NONFINITE_RESULT, a * 9 + j
        j = _first_nonfinite(partner)
        if j >= 0 and b >= 0:
            return NONFINITE_RESULT, b * 9 + j
    return OK, -1


@_jit
def accelerations_batch(kp, code, pose, velocity, torque, out):  # pragma: no cover - compiled
    """Smooth-part accelerations (N, 3) of a batch into ``out``; for tests and controllers."""
    for i in range(pose.shape[0]):
        ax, ay, at = acceleration(
            kp,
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
def full_accelerations_batch(kp, code, pose, velocity, torque, out):  # pragma: no cover - compiled
    """All six accelerations (N, 6) = [psi_ddot, q2_ddot] into ``out``: eq. 2.15, both lines.

    q1 line: ``psi_ddot = A1^-1 b - K q2_ddot = (J_dot q2_dot + J q2_ddot) / r``.
    """
    L, inv_r = kp[1], kp[13]
    for i in range(pose.shape[0]):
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
def wheel_rates_batch(kp, state, out):  # pragma: no cover - compiled
    """psi_dot (N, 3) rad/s of a batch of states (N, 9) into ``out``, eq. 2.7."""
    for i in range(state.shape[0]):
        a, b, c = wheel_rates(kp, state[i, 2], state[i, 3], state[i, 4], state[i, 5])
        out[i, 0], out[i, 1], out[i, 2] = a, b, c
