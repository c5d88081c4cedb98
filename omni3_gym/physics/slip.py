"""The slip contact in compiled code: each wheel's traction against its own speed, integrated by
semi-implicit Euler with the friction solve.
"""

from __future__ import annotations

import math

from omni3_gym.codes import (
    IMPLICIT_ISO,
    IMPLICIT_LIMIT,
)
from omni3_gym.jit import helper, larger
from omni3_gym.params import Col
from omni3_gym.physics.friction import _clip, _implicit_law, limit_surface_impulse
from omni3_gym.physics.geometry import jacobian_rows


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
