"""The slip contact stepped at two rates (``integrator="multirate"``): the wheels, motors and speed loop at
every tick of the speed loop, the body at a few substeps.

The slip contact's reference (``physics.slip.slip_substep`` at every tick, ``integrator="semi_implicit_euler"``)
solves the body, its friction and the three traction rows together at every tick of the 1 kHz loop. What is
fast in that model is the wheel: its spin inertia (``I1`` with the rotor's) is a twentieth of the body's
share of a traction row, and the speed loop and the motor act on the spin within a tick. The body, whose
friction is the costly part of the solve (the limit surface's Newton search), moves on a time scale of tens
of milliseconds. So each substep of ``h`` here runs ``ticks`` ticks of ``tick = h / ticks`` s, the speed
loop's period:

* per tick, what the reference does for the wheels: the speed loop's update at the wheels' speeds (its
  setpoints truncated to whole steps, computed once a control period since the commands are held), the
  motors' currents and torques, the torques on the spins, each wheel's Coulomb friction on its spin; then
  the three traction rows, each solved implicitly against its wheel from the same body velocity (the body,
  twenty times the wheel's inertia along a row, takes the impulses after them), so that at a steady state
  every row's slip is the reference's ``g_k = eps_k lam_k`` exactly; the pose and the wheel angles advance
  by the tick's velocities (semi-implicit Euler);
* a traction row's compliance is the reference's, ``v_ref / (C n_k tick)`` with
  ``v_ref = max(|r psi_dot_k|, |v_c|, v0)``: the wheel's rim speed at the tick, the contact's speed over the
  ground ``v_c`` at the substep's start;
* the body's friction (eq. 2.13, F2 and F3; the limit surface) acts per tick as the impulse the last substep's
  solve found, spread evenly over its ticks (``BODY_FRICTION`` of the drive state, N·s and N·m·s per tick);
* at the substep's end that prediction is taken back and the friction solved once, exactly, on the velocity
  the substep would have reached without it, over the whole substep (``body_friction_impulse``): a body
  that sticks is stopped, one that slides is slowed by the whole bound along the limit surface's normal.

The rows of eq. 2.7 are taken at the substep's heading (a body turning at 3 rad/s turns 0.03 rad in 10 ms).
``tests/physics/test_multirate.py`` holds this step against the reference on random command sequences and
on the logged runs.
"""

from __future__ import annotations

import math

from omni3_gym.actuators.base import Drive
from omni3_gym.actuators.motors import BODY_FRICTION, CURRENT, INTEGRAL, VOLTAGE, WHEEL_RATE
from omni3_gym.codes import IMPLICIT_ISO, IMPLICIT_LIMIT, NONE, NONFINITE_RESULT, OK
from omni3_gym.jit import compiled, helper, larger
from omni3_gym.params import Col
from omni3_gym.physics.friction import _clip, limit_surface_impulse
from omni3_gym.physics.geometry import _load, _store, first_diverged_robot, jacobian_rows, row_of
from omni3_gym.physics.slip import _spin_row, _turned_row


@helper
def body_friction_impulse(kp, code, h, xd, yd, thd):  # pragma: no cover - compiled
    """The body's friction impulse (px, py, pt), N·s and N·m·s, over ``h`` s on a body alone whose velocity
    without it would be (xd, yd, thd) (world m/s and rad/s): eq. 2.13's F2 and F3 under the implicit law
    ``code``, solved exactly (a body alone has no rows to sweep). ``NONE`` gives zero."""
    mass, inertia = kp[Col.mass], kp[Col.yaw_inertia]
    move, yaw = h * kp[Col.f2], h * kp[Col.f3]
    if code == NONE:
        return 0.0, 0.0, 0.0
    if code == IMPLICIT_LIMIT:
        px, py, pt, _ = limit_surface_impulse(xd, yd, thd, mass, inertia, move, yaw, 0.0)
        return px, py, pt
    if code == IMPLICIT_ISO:
        px, py = -xd * mass, -yd * mass
        norm = math.sqrt(px * px + py * py)
        if norm > move:
            px *= move / norm
            py *= move / norm
    else:  # eq. 2.13, F2 on world x and y
        px, py = _clip(-xd * mass, move), _clip(-yd * mass, move)
    return px, py, _clip(-thd * inertia, yaw)


@helper
def multirate_substep(kp, code, drive, h, ticks, q, w, held, feedforward, loop):  # pragma: no cover - compiled
    """One substep of ``h`` s of a robot on the slip contact: ``ticks`` ticks of the wheels and the drive, the
    body's friction once (the module's docstring).

    ``q`` = (x, y, th, xd, yd, thd, psi1, psi2, psi3), ``w`` the wheel speeds (3,) rad/s, ``held`` and
    ``feedforward`` what ``Drive.loop_setpoints`` gives, ``loop`` the drive's state (integrators (3,) V,
    voltages (3,) V, currents (3,) A, the body friction's impulse per tick (3,)). Returns the new ``q``, ``w``
    and ``loop``."""
    x, y, th, xd, yd, thd, p1, p2, p3 = q
    w1, w2, w3 = w
    g, v, i, (fx, fy, ft) = loop
    tick = h / ticks
    L, r = kp[Col.L], kp[Col.r]
    spin = kp[Col.spin_inertia]
    inv_m, inv_iz, inv_i = 1.0 / kp[Col.mass], 1.0 / kp[Col.yaw_inertia], 1.0 / spin
    r_over_i = r * inv_i
    # eq. 2.7's rows at the substep's heading: as they are for the contact's speed, turned for the traction
    c11, c12, c21, c22, c31, c32 = jacobian_rows(math.sin(th), math.cos(th))
    j11, j12, l1 = _turned_row(kp, 0, c11, c12)
    j21, j22, l2 = _turned_row(kp, 1, c21, c22)
    j31, j32, l3 = _turned_row(kp, 2, c31, c32)
    spin_only = r * r_over_i
    n1, n2, n3 = kp[Col.load_share_1], kp[Col.load_share_2], kp[Col.load_share_3]
    floor = kp[Col.slip_speed_floor]
    # compliance over the tick per unit of reference speed: eps = v_ref / (C n_k tick)
    per_speed = 1.0 / (kp[Col.slip_stiffness] * tick)
    e_per1, e_per2, e_per3 = per_speed / n1, per_speed / n2, per_speed / n3
    bound = tick * kp[Col.traction_limit]
    spin_bound = tick * kp[Col.wheel_friction] if code != NONE else 0.0
    spin_bound1, spin_bound2, spin_bound3 = (
        spin_bound * kp[Col.f1_scale_1],
        spin_bound * kp[Col.f1_scale_2],
        spin_bound * kp[Col.f1_scale_3],
    )
    # the drive's constants, read once
    constants = drive.tick_constants(kp, tick)
    k_tick = tick * inv_i
    # each contact's speed over the ground, v - omega L (eq. 2.7's direction), at the substep's start
    turn = thd * L
    d1x, d1y = xd - turn * c11, yd - turn * c12
    d2x, d2y = xd - turn * c21, yd - turn * c22
    d3x, d3y = xd - turn * c31, yd - turn * c32
    o1 = larger(math.sqrt(d1x * d1x + d1y * d1y), floor)
    o2 = larger(math.sqrt(d2x * d2x + d2y * d2y), floor)
    o3 = larger(math.sqrt(d3x * d3x + d3y * d3y), floor)
    for _ in range(ticks):
        (g, v, i), (t1, t2, t3) = drive.tick(constants, held, feedforward, (g, v, i), w1, w2, w3)
        m1 = 1.0 / (spin_only + larger(abs(r * w1), o1) * e_per1)
        m2 = 1.0 / (spin_only + larger(abs(r * w2), o2) * e_per2)
        m3 = 1.0 / (spin_only + larger(abs(r * w3), o3) * e_per3)
        w1 += k_tick * t1
        w2 += k_tick * t2
        w3 += k_tick * t3
        if code != NONE:  # the wheels' own Coulomb friction (eq. 2.13, F1), each its own (f1_scale_k), before
            # the traction, which then sees the speed the wheel keeps (as the reference's joint solve does)
            _, w1, _ = _spin_row(0.0, w1, spin, inv_i, spin_bound1)
            _, w2, _ = _spin_row(0.0, w2, spin, inv_i, spin_bound2)
            _, w3, _ = _spin_row(0.0, w3, spin, inv_i, spin_bound3)
        # the three traction rows from the same velocity (Jacobi), each against the wheel and the body
        u1 = j11 * xd + j12 * yd - l1 * thd
        u2 = j21 * xd + j22 * yd - l2 * thd
        u3 = j31 * xd + j32 * yd - l3 * thd
        a1 = _clip((r * w1 - u1) * m1, bound * n1)
        a2 = _clip((r * w2 - u2) * m2, bound * n2)
        a3 = _clip((r * w3 - u3) * m3, bound * n3)
        w1 -= r_over_i * a1
        w2 -= r_over_i * a2
        w3 -= r_over_i * a3
        xd += (j11 * a1 + j21 * a2 + j31 * a3) * inv_m
        yd += (j12 * a1 + j22 * a2 + j32 * a3) * inv_m
        thd -= (l1 * a1 + l2 * a2 + l3 * a3) * inv_iz
        xd += fx * inv_m
        yd += fy * inv_m
        thd += ft * inv_iz
        x += tick * xd
        y += tick * yd
        th += tick * thd
        p1 += tick * w1
        p2 += tick * w2
        p3 += tick * w3
    # the friction predicted is taken back and solved over the substep (eq. 2.13, F2 and F3)
    xd, yd, thd = xd - ticks * fx * inv_m, yd - ticks * fy * inv_m, thd - ticks * ft * inv_iz
    px, py, pt = body_friction_impulse(kp, code, h, xd, yd, thd)
    return (
        (x, y, th, xd + px * inv_m, yd + py * inv_m, thd + pt * inv_iz, p1, p2, p3),
        (w1, w2, w3),
        (g, v, i, (px / ticks, py / ticks, pt / ticks)),
    )


def make_multirate_stepper(code: int, drive_class: type[Drive]):
    """The batch step under the slip contact at two rates for one friction law and drive, one robot at a time:
    ``substeps`` substeps of ``h`` (the body), each of ``update_every`` ticks (the wheels and the drive; the speed
    loop's period). The same arguments as the other steppers (``physics.stepper``); ``iterations`` is unused,
    since each solve here is exact."""

    @compiled
    def stepper(table, h, substeps, update_every, iterations, state, command, drive_state, active):  # pragma: no cover
        drive = drive_class()
        for i in range(state.shape[0]):
            if not active[i]:
                continue
            row, ds = row_of(table, i), drive_state[i]
            held, feedforward = drive.loop_setpoints(row, command[i])
            q = _load(state[i])
            w = (ds[WHEEL_RATE], ds[WHEEL_RATE + 1], ds[WHEEL_RATE + 2])
            loop = (
                (ds[INTEGRAL], ds[INTEGRAL + 1], ds[INTEGRAL + 2]),
                (ds[VOLTAGE], ds[VOLTAGE + 1], ds[VOLTAGE + 2]),
                (ds[CURRENT], ds[CURRENT + 1], ds[CURRENT + 2]),
                (ds[BODY_FRICTION], ds[BODY_FRICTION + 1], ds[BODY_FRICTION + 2]),
            )
            for _ in range(substeps):
                q, w, loop = multirate_substep(row, code, drive, h, update_every, q, w, held, feedforward, loop)
            _store(state[i], q)
            for k in range(3):
                ds[WHEEL_RATE + k] = w[k]
                ds[INTEGRAL + k] = loop[0][k]
                ds[VOLTAGE + k] = loop[1][k]
                ds[CURRENT + k] = loop[2][k]
                ds[BODY_FRICTION + k] = loop[3][k]
            j = first_diverged_robot(state[i], w)
            if j >= 0:
                return NONFINITE_RESULT, i * 9 + j
        return OK, -1

    return stepper
