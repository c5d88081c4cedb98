"""What the policy measures: sensor noise, encoder quantisation, odometry, per robot and compiled.

``sense_kernel``'s kernel turns the true state (N, 9) into a measurement (N, 9) in the layout the tasks observe::

    [x, y, theta, x_dot, y_dot, theta_dot, rim1, rim2, rim3]
     m  m  rad    m/s    m/s    rad/s      m/s (r psi_dot, eq. 2.7)

Noise (``NoiseParams``, a row of the parameter table per robot): white Gaussian per step on the
position, heading, body velocity (vx, vy), yaw rate and wheel speeds, plus a bias per episode
drawn at reset; the velocity noise is added in the robot frame (where a robot measures it) and the
result expressed in the world frame with the measured heading. ``encoder_ticks`` > 0 quantises the
wheel angles and measures the wheel speeds as tick counts over the control period.

With ``odometry`` the measured pose is dead reckoning: the heading integrates a gyro (the mean
rate over each control period, with its noise and bias), the position integrates the body
displacement of the wheel-angle increments (eq. 2.4 inverted: ``r d psi = J_R d s_body`` holds
exactly for any motion, ``J_R`` being constant) along the heading's arc (the SE(2) exponential:
exact for a constant body twist over the period). With no noise and no quantisation it is the
true pose to round-off for any translation and any constant twist, and otherwise drifts only
by the twist's variation within a period (second order in the period). With no noise at all,
every measured entry equals the true one exactly. Reward, success and ``info`` always use the true state.

Each robot draws from its own generator (splitmix64, seeded at reset from the row's
``np.random.Generator``), so a sub-env of a vector env measures what a single env does.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from omni3_gym.codes import RESET, SKIP
from omni3_gym.jit import as_int, compiled, helper, inlined
from omni3_gym.params import Col
from omni3_gym.physics.geometry import jacobian_rows, rim_speeds, row_index

MEASUREMENT_SIZE = 9
# per-robot sensor state (N, SENSOR_STATE_SIZE): biases of the 9 measured entries and the gyro,
# the last quantised wheel angles, the odometry pose and the last true heading
BIAS, GYRO_BIAS, LAST_ANGLE, ODOMETRY_POSE, LAST_HEADING = 0, 9, 10, 13, 16
SENSOR_STATE_SIZE = 17

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2^-53


@inlined
def _next_uint(rng_state, i):  # pragma: no cover - compiled
    """splitmix64: the next 64 random bits of robot ``i``'s stream."""
    z = rng_state[i] + _GOLDEN
    rng_state[i] = z
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@inlined
def uniform_open(rng_state, i):  # pragma: no cover - compiled
    """Uniform in (0, 1), never 0 (a log follows)."""
    return (float(_next_uint(rng_state, i) >> _S11) + 0.5) * _TO_UNIT


def _ziggurat_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ziggurat of the standard normal's density f(x) = exp(-x²/2) (Marsaglia and Tsang, J. Stat.
    Softw. 5(8), 2000), in the 52-bit form NumPy's generator uses: 256 strips of equal area ``v`` under f
    (``ZIGGURAT_R`` is the base strip's edge for 256), the base strip holding the tail beyond it. Returns
    (k (256,) uint64: a draw of strip i whose 52-bit magnitude is below k[i] lies under f at once; w (256,):
    2^-52 times the strip's right edge, the scale of a draw; f (256,): the density at each strip's right edge)."""
    layers = 256
    r = ZIGGURAT_R
    # the strips' common area: the base strip's rectangle and the tail beyond r
    area = r * math.exp(-0.5 * r * r) + math.sqrt(0.5 * math.pi) * math.erfc(r / math.sqrt(2.0))
    scale = 2.0**52
    k, w, f = np.zeros(layers, dtype=np.uint64), np.zeros(layers), np.zeros(layers)
    q = area / math.exp(-0.5 * r * r)  # the width of a rectangle of the base strip's area at height f(r)
    k[0] = int(r / q * scale)
    w[0], w[-1] = q / scale, r / scale
    f[0], f[-1] = 1.0, math.exp(-0.5 * r * r)
    edge = outer = r
    for i in range(layers - 2, 0, -1):
        edge = math.sqrt(-2.0 * math.log(area / edge + math.exp(-0.5 * edge * edge)))
        k[i + 1] = int(edge / outer * scale)
        outer = edge
        f[i] = math.exp(-0.5 * edge * edge)
        w[i] = edge / scale
    return k, w, f


ZIGGURAT_R = 3.6541528853610088
"""Right edge of the base strip of the 256-strip ziggurat: where its tail begins."""
_ZIG_K, _ZIG_W, _ZIG_F = _ziggurat_tables()
_LOW8, _LOW52 = np.uint64(0xFF), np.uint64((1 << 52) - 1)
_S1, _S8 = np.uint64(1), np.uint64(8)


@inlined
def _unit(rng_state, i):  # pragma: no cover - compiled
    """Uniform in [0, 1) from robot ``i``'s stream."""
    return float(_next_uint(rng_state, i) >> _S11) * _TO_UNIT


@helper
def standard_normals(rng_state, i, out):  # pragma: no cover - compiled
    """Fill ``out`` with standard normal draws of robot ``i``'s stream, by the ziggurat (``_ziggurat_tables``):
    one 64-bit draw per normal 99 % of the time (its low 8 bits pick the strip, the next the sign, the
    next 52 the magnitude), a rejection test against f in the strips' edges, and Marsaglia's exact tail
    beyond ``ZIGGURAT_R``; 8 ns a draw on the README's machine, against 26 for the Box-Muller transform."""
    for k in range(out.shape[0]):
        while True:
            bits = _next_uint(rng_state, i)
            strip = as_int(bits & _LOW8)
            bits >>= _S8
            negative = (bits & _S1) != 0
            magnitude = (bits >> _S1) & _LOW52
            x = float(magnitude) * _ZIG_W[strip]
            if negative:
                x = -x
            if magnitude < _ZIG_K[strip]:
                break
            if strip == 0:  # the tail beyond r: x = r + e1 / r, kept with probability exp(-x'^2/2) by e2
                while True:
                    tail = -math.log1p(-_unit(rng_state, i)) / ZIGGURAT_R
                    if -2.0 * math.log1p(-_unit(rng_state, i)) > tail * tail:
                        break
                x = -(ZIGGURAT_R + tail) if negative else ZIGGURAT_R + tail
                break
            # the strip's part outside the rectangle under f: kept where a uniform height lies below f(x)
            if (_ZIG_F[strip - 1] - _ZIG_F[strip]) * _unit(rng_state, i) + _ZIG_F[strip] < math.exp(-0.5 * x * x):
                break
        out[k] = x


@inlined
def _quantise(angle, tick):  # pragma: no cover - compiled
    return math.floor(angle / tick) * tick


@inlined
def _with(triple, k, value):  # pragma: no cover - compiled
    """``triple`` with entry ``k`` replaced: a per-robot array would be allocated on the heap."""
    if k == 0:
        return value, triple[1], triple[2]
    if k == 1:
        return triple[0], value, triple[2]
    return triple[0], triple[1], value


def _make_sense(odometry: bool, slip: bool) -> Any:
    """The sensors' kernel with dead-reckoning ``odometry`` or not, and the wheel speeds of the ``slip`` contact
    or the rigid one's: constants of the compiled function, so that a configuration compiles only the branches
    it takes (numba caches each pair apart)."""

    @compiled
    def sense(table, state, mode, dt, rng_state, sensor_state, measured, own_rates, normals):  # pragma: no cover
        """Measure every row not SKIPped into ``measured`` (N, 9); RESET rows draw their biases first.

        ``own_rates`` (N, 3) rad/s are the wheels' speeds under the slip contact (empty (0, 3) under the rigid
        one, whose wheel speeds follow from the state by eq. 2.7). ``normals`` (MEASUREMENT_SIZE + 1,) is scratch
        (``new_normals``): allocated by the caller, as an allocation here would cost its own compilation."""
        for i in range(state.shape[0]):
            if mode[i] == SKIP:
                continue
            # the parameter and sensor rows by index, not as views: a view per robot cost a reference count
            # increment and decrement each
            p = row_index(table, i)
            stds = (
                table[p, Col.position_std],
                table[p, Col.position_std],
                table[p, Col.heading_std],
                table[p, Col.velocity_std],
                table[p, Col.velocity_std],
                table[p, Col.yaw_rate_std],
                table[p, Col.wheel_speed_std],
                table[p, Col.wheel_speed_std],
                table[p, Col.wheel_speed_std],
            )
            x, y, th, xd, yd, thd = state[i, 0], state[i, 1], state[i, 2], state[i, 3], state[i, 4], state[i, 5]
            s, c = math.sin(th), math.cos(th)
            L, r, inv_r = table[p, Col.L], table[p, Col.r], table[p, Col.inv_r]
            ticks = table[p, Col.encoder_ticks]
            tick = 2.0 * math.pi / ticks if ticks > 0.0 else 0.0
            if mode[i] == RESET:
                biases = (
                    table[p, Col.position_bias],
                    table[p, Col.position_bias],
                    table[p, Col.heading_bias],
                    table[p, Col.velocity_bias],
                    table[p, Col.velocity_bias],
                    table[p, Col.yaw_rate_bias],
                    table[p, Col.wheel_speed_bias],
                    table[p, Col.wheel_speed_bias],
                    table[p, Col.wheel_speed_bias],
                    table[p, Col.gyro_bias],
                )
                standard_normals(rng_state, i, normals)
                for k in range(MEASUREMENT_SIZE + 1):
                    sensor_state[i, BIAS + k] = biases[k] * normals[k]
                for k in range(3):
                    angle = state[i, 6 + k]
                    sensor_state[i, LAST_ANGLE + k] = _quantise(angle, tick) if tick > 0.0 else angle
                sensor_state[i, ODOMETRY_POSE] = x
                sensor_state[i, ODOMETRY_POSE + 1] = y
                sensor_state[i, ODOMETRY_POSE + 2] = th
                sensor_state[i, LAST_HEADING] = th
            standard_normals(rng_state, i, normals)
            # wheel speeds: true (eq. 2.7, or the slip contact's own), or tick counts over the period
            if slip:
                rates = (own_rates[i, 0], own_rates[i, 1], own_rates[i, 2])
                u1, u2, u3 = r * rates[0], r * rates[1], r * rates[2]
            else:
                u1, u2, u3 = rim_speeds(s, c, L, xd, yd, thd)
                rates = (u1 * inv_r, u2 * inv_r, u3 * inv_r)
            increments = (0.0, 0.0, 0.0)
            for k in range(3):
                angle = state[i, 6 + k]
                if tick > 0.0:
                    angle = _quantise(angle, tick)
                if mode[i] == RESET:
                    increment = rates[k] * dt
                    if tick > 0.0:
                        increment = round(increment / tick) * tick
                else:
                    increment = angle - sensor_state[i, LAST_ANGLE + k]
                increments = _with(increments, k, increment)
                sensor_state[i, LAST_ANGLE + k] = angle
            for k in range(3):
                # exact (eq. 2.7's rim speed itself) when there is nothing to add
                rim = r * (increments[k] / dt) if tick > 0.0 else (u1, u2, u3)[k]
                measured[i, 6 + k] = rim + r * (sensor_state[i, BIAS + 6 + k] + stds[6 + k] * normals[6 + k])
            # pose
            if odometry:
                if mode[i] != RESET:
                    gyro_noise = sensor_state[i, BIAS + GYRO_BIAS] + table[p, Col.gyro_std] * normals[9]
                    gyro = (th - sensor_state[i, LAST_HEADING]) / dt + gyro_noise
                    turn = gyro * dt
                    # body displacement of the wheel increments: J_R^-1 = diag(2/3, 2/3, 1/(3 L²)) J_R^T (eq. 2.4)
                    j11, j12, j21, j22, j31, j32 = jacobian_rows(0.0, 1.0)
                    d1, d2, d3 = r * increments[0], r * increments[1], r * increments[2]
                    bx = (2.0 / 3.0) * (j11 * d1 + j21 * d2 + j31 * d3)
                    by = (2.0 / 3.0) * (j12 * d1 + j22 * d2 + j32 * d3)
                    if abs(turn) > 1e-9:
                        a, b = math.sin(turn) / turn, (1.0 - math.cos(turn)) / turn
                    else:
                        a, b = 1.0 - turn * turn / 6.0, 0.5 * turn
                    ox, oy = a * bx - b * by, b * bx + a * by  # along the arc, in the frame at the period's start
                    h0 = sensor_state[i, ODOMETRY_POSE + 2]
                    cs, sn = math.cos(h0), math.sin(h0)
                    sensor_state[i, ODOMETRY_POSE] += cs * ox - sn * oy
                    sensor_state[i, ODOMETRY_POSE + 1] += sn * ox + cs * oy
                    sensor_state[i, ODOMETRY_POSE + 2] = h0 + turn
                measured[i, 0] = sensor_state[i, ODOMETRY_POSE]
                measured[i, 1] = sensor_state[i, ODOMETRY_POSE + 1]
                measured[i, 2] = sensor_state[i, ODOMETRY_POSE + 2]
            else:
                measured[i, 0] = x + sensor_state[i, BIAS] + stds[0] * normals[0]
                measured[i, 1] = y + sensor_state[i, BIAS + 1] + stds[1] * normals[1]
                measured[i, 2] = th + sensor_state[i, BIAS + 2] + stds[2] * normals[2]
            sensor_state[i, LAST_HEADING] = th
            # velocity: noise in the robot frame (eq. 2.5), the result in the world with the measured heading
            nx = sensor_state[i, BIAS + 3] + stds[3] * normals[3]
            ny = sensor_state[i, BIAS + 4] + stds[4] * normals[4]
            th_m = measured[i, 2]
            sm, cm = math.sin(th_m), math.cos(th_m)
            if th_m == th:  # R(th_m) R(th)^T is the identity: the true velocity stays exact
                measured[i, 3] = xd + (cm * nx - sm * ny)
                measured[i, 4] = yd + (sm * nx + cm * ny)
            else:
                vx, vy = c * xd + s * yd + nx, -s * xd + c * yd + ny
                measured[i, 3] = cm * vx - sm * vy
                measured[i, 4] = sm * vx + cm * vy
            measured[i, 5] = thd + sensor_state[i, BIAS + 5] + stds[5] * normals[5]

    return sense


@functools.cache
def sense_kernel(odometry: bool, slip: bool) -> Any:
    """The compiled sensors (``_make_sense``) of a configuration, made once: called as
    ``sense(table, state, mode, dt, rng_state, sensor_state, measured, own_rates, normals)``."""
    return _make_sense(bool(odometry), bool(slip))


def new_sensor_state(n: int) -> np.ndarray:
    return np.zeros((n, SENSOR_STATE_SIZE))


def new_normals() -> np.ndarray:
    """The scratch of the sensors (``sense_kernel``): one draw per measured quantity and the gyro's."""
    return np.empty(MEASUREMENT_SIZE + 1)
