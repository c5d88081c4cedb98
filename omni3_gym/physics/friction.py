"""The friction laws in compiled code: eq. 2.13's Coulomb friction and its smooth and implicit forms, the
latter a projected Gauss-Seidel solve of the wheels', the body's and the limit surface's impulses.
"""

from __future__ import annotations

import math

from omni3_gym.codes import (
    IMPLICIT,
    IMPLICIT_ISO,
    IMPLICIT_LIMIT,
    TANH,
    TANH_ISO,
)
from omni3_gym.jit import helper, inlined, larger, smaller
from omni3_gym.params import Col
from omni3_gym.physics.geometry import jacobian_rows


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


@inlined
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


@inlined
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


@inlined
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
