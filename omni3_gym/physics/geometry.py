"""The wheels' geometry in compiled code: J_R's rows (eq. 2.4), the rim speeds and wheel rates (eq. 2.7), and
robots' rows of the parameter table and of the state.
"""

from __future__ import annotations

import math

from omni3_gym.jit import helper, inlined
from omni3_gym.params import Col

SQRT3_2 = math.sqrt(3.0) / 2.0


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
def wheel_rates(kp, th, xd, yd, thd):  # pragma: no cover - compiled
    """Wheel speeds psi_dot (rad/s) of one robot, eq. 2.7."""
    return wheel_rates_at(kp, math.sin(th), math.cos(th), xd, yd, thd)


@helper
def wheel_rates_at(kp, s, c, xd, yd, thd):  # pragma: no cover - compiled
    """``wheel_rates`` at the heading of sine ``s`` and cosine ``c``."""
    inv_r = kp[Col.inv_r]
    u1, u2, u3 = rim_speeds(s, c, kp[Col.L], xd, yd, thd)
    return u1 * inv_r, u2 * inv_r, u3 * inv_r


@inlined
def _load(state):  # pragma: no cover - compiled
    return state[0], state[1], state[2], state[3], state[4], state[5], state[6], state[7], state[8]


@inlined
def _store(state, q):  # pragma: no cover - compiled
    for k in range(9):
        state[k] = q[k]


@inlined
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


@inlined
def _store_row(state, i, q):  # pragma: no cover - compiled
    for k in range(9):
        state[i, k] = q[k]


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


@helper
def first_diverged_robot(state_row, wheel_rates):  # pragma: no cover - compiled
    """``_first_diverged`` of a robot on the slip contact: of its state row (9,), then of its own wheel speeds
    (3,), each reported at its wheel's angle's entry (6 + k); -1 if every entry is finite and within bounds."""
    j = _first_diverged(state_row)
    if j >= 0:
        return j
    j = _first_diverged(wheel_rates)
    return 6 + j if j >= 0 else -1
