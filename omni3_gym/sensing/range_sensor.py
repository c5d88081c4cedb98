"""A batched 2D range sensor (a planar lidar) at the robot's centre, compiled like the other kernels.

Beam ``b`` of ``B`` points at ``heading + 2 pi b / B`` for a full circle (``fov = 2 pi``, beam 0 straight
ahead, counter-clockwise), or at ``heading - fov / 2 + fov b / (B - 1)`` for a narrower field of view.
Each beam reads the distance to the first wall or obstacle (``obstacles``) it meets, capped at
``max_range``. Noise: with probability ``dropout`` a beam returns no echo and reads ``max_range`` (as a
lidar reports a missing return); otherwise it reads the true range plus white Gaussian noise of
``noise_std``, clipped to [0, max_range] (documented, so the reading stays a range).

Cost: beams are intersected with an obstacle only within the angle its bounding disc subtends, so a
scan of B beams among M obstacles costs about B + M + (beams that see an obstacle) ray tests.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from omni3_gym.jit import as_int, compiled, inlined, larger, smaller
from omni3_gym.params import is_integer, is_real_number
from omni3_gym.sensing.sensors import standard_normals, uniform_open
from omni3_gym.tasks.obstacles import BOUND, NO_HIT, OBSTACLE_SIZE, X, Y, ray_shape, ray_walls

FULL_CIRCLE = 2.0 * math.pi


@dataclass(frozen=True)
class RangeSensorParams:
    """The range sensor: beams, field of view, range and noise (defaults: a 360° 32-beam planar lidar)."""

    beams: int = 32  # number of beams
    fov: float = FULL_CIRCLE  # rad, field of view, (0, 2 pi]
    max_range: float = 4.0  # m, the reading of a beam that hits nothing
    noise_std: float = 0.0  # m, white Gaussian noise per beam per scan
    dropout: float = 0.0  # probability, per beam per scan, of no echo (the beam reads max_range)

    def __post_init__(self) -> None:
        if not is_integer(self.beams) or self.beams < 1:
            raise ValueError(f"RangeSensorParams.beams must be an integer >= 1, got {self.beams!r}")
        object.__setattr__(self, "beams", int(self.beams))
        for name in ("fov", "max_range", "noise_std", "dropout"):
            value = getattr(self, name)
            if not is_real_number(value) or not math.isfinite(value):
                raise ValueError(f"RangeSensorParams.{name} must be a finite real number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not 0.0 < self.fov <= FULL_CIRCLE + 1e-12:
            raise ValueError(f"RangeSensorParams.fov must be in (0, 2 pi] rad, got {self.fov!r}")
        if self.max_range <= 0.0:
            raise ValueError(f"RangeSensorParams.max_range must be > 0 m, got {self.max_range!r}")
        if self.noise_std < 0.0:
            raise ValueError(f"RangeSensorParams.noise_std must be >= 0 m, got {self.noise_std!r}")
        if not 0.0 <= self.dropout <= 1.0:
            raise ValueError(f"RangeSensorParams.dropout must be in [0, 1], got {self.dropout!r}")

    @property
    def full_circle(self) -> bool:
        return self.fov >= FULL_CIRCLE - 1e-12

    def beam_layout(self) -> tuple[float, float]:
        """(first beam's angle, spacing), rad relative to the heading."""
        if self.full_circle or self.beams == 1:
            return (0.0, FULL_CIRCLE / self.beams) if self.full_circle else (0.0, FULL_CIRCLE)
        return -self.fov / 2.0, self.fov / (self.beams - 1)

    def beam_angles(self) -> np.ndarray:
        """(B,) rad: each beam's direction relative to the robot's heading."""
        first, spacing = self.beam_layout()
        return first + spacing * np.arange(self.beams)

    def replace(self, **changes: Any) -> RangeSensorParams:
        return dataclasses.replace(self, **changes)


ANGLE_MARGIN = 1e-4  # rad: widens each obstacle's beam window past the error of ``fast_atan2`` (1e-5 rad)


@inlined
def fast_atan2(y, x):  # pragma: no cover - compiled
    """atan2 within 1e-5 rad (a minimax polynomial on [0, 1] and the octant's symmetries): only for
    choosing the beams to test, with ``ANGLE_MARGIN`` to spare, never for a range."""
    ax, ay = abs(x), abs(y)
    if ax == 0.0 and ay == 0.0:
        return 0.0
    swap = ay > ax
    z = ax / ay if swap else ay / ax
    z2 = z * z
    a = z * (0.9998660 + z2 * (-0.3302995 + z2 * (0.1801410 + z2 * (-0.0851330 + z2 * 0.0208351))))
    if swap:
        a = 0.5 * math.pi - a
    if x < 0.0:
        a = math.pi - a
    return -a if y < 0.0 else a


def scan_scratch(beams: int, capacity: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scratch ``scan`` takes, once per batch call: ``directions`` (B, 2), ``normals`` (B,) and
    ``windows`` (capacity, 2) int64, ``capacity`` the obstacle rows of the layout. Allocated by the Python
    caller (a block of rows on each thread gets its own): allocations in compiled code cost a compilation
    per array type on first use."""
    return np.empty((beams, 2)), np.empty(beams), np.empty((capacity, 2), dtype=np.int64)


@compiled
def scan(
    obstacles, counts, half_arena, pose, first, spacing, wrap, max_range, noise_std, dropout, rng_state, mode, scratch,
    out,
):  # pragma: no cover  # fmt: skip
    """Ranges (m) of every row with ``mode[i] != 0`` into ``out`` (N, B), with noise from each row's
    ``rng_state`` (N,) uint64 stream (see the module docstring). ``pose`` (N, >= 3), ``obstacles``
    (N, M, OBSTACLE_SIZE) with ``counts`` (N,) real ones; ``scratch`` from ``scan_scratch(B, M)``.

    The one scan of the package: the navigation tasks call it once per batch, before their own loop over the
    robots, and ``scan_rows`` calls it for its callers."""
    directions, normals, windows = scratch
    beams = out.shape[1]
    # one robot's scan written out here, not in a function of its own: numba's inlining of one copied its
    # whole IR (0.8 s of a navigation id's first use), and a call per robot would cost more than the scan's
    # setup
    for i in range(pose.shape[0]):
        if mode[i] == 0:
            continue
        ranges, robot_obstacles, n = out[i], obstacles[i], counts[i]
        px, py, th = pose[i, 0], pose[i, 1], pose[i, 2]
        # beam b's direction by rotating beam 0's by ``spacing`` b times: two multiplications a beam, not a sine
        # and a cosine (the drift over 32 or even 1,000 rotations is a few ulps)
        c0, s0 = math.cos(th + first), math.sin(th + first)
        cd, sd = math.cos(spacing), math.sin(spacing)
        per_radian = 1.0 / spacing
        dx, dy = c0, s0
        for b in range(beams):
            directions[b, 0], directions[b, 1] = dx, dy
            ranges[b] = smaller(max_range, ray_walls(px, py, dx, dy, half_arena))
            dx, dy = dx * cd - dy * sd, dx * sd + dy * cd
        # first every obstacle's window of beams (independent iterations the processor overlaps), then the tests
        for j in range(n):
            ob = robot_obstacles[j]
            vx, vy = ob[X] - px, ob[Y] - py
            d2 = vx * vx + vy * vy
            bound = ob[BOUND]
            reach = max_range + bound
            if d2 >= reach * reach:
                lo, hi = 0, -1
            elif d2 <= bound * bound:  # within the bounding disc: every beam may hit
                lo, hi = 0, beams - 1
            else:
                # tan(asin(bound / d)) >= asin(bound / d): a window a little wide for near obstacles, no arcsine
                half = bound / math.sqrt(d2 - bound * bound) + ANGLE_MARGIN
                # the obstacle's bearing from beam 0, in [-pi, pi]
                centre = fast_atan2(c0 * vy - s0 * vx, c0 * vx + s0 * vy)
                lo = as_int(math.ceil((centre - half) * per_radian))
                hi = as_int(math.floor((centre + half) * per_radian))
                if not wrap:
                    lo, hi = larger(lo, 0), smaller(hi, beams - 1)
                elif hi - lo >= beams:
                    lo, hi = 0, beams - 1
            windows[j, 0], windows[j, 1] = lo, hi
        for j in range(n):
            ob = robot_obstacles[j]
            for k in range(windows[j, 0], windows[j, 1] + 1):
                # the window lies within one turn either side of beam 0 (|centre| <= pi): one wrap at most
                b = k + beams if k < 0 else k - beams if k >= beams else k
                t = ray_shape(ob, px, py, directions[b, 0], directions[b, 1])
                if t < ranges[b]:
                    ranges[b] = t
        if noise_std > 0.0:
            standard_normals(rng_state, i, normals)
        if noise_std > 0.0 or dropout > 0.0:
            for b in range(beams):
                if dropout > 0.0 and uniform_open(rng_state, i) < dropout:
                    ranges[b] = max_range
                elif noise_std > 0.0:
                    ranges[b] = smaller(max_range, larger(0.0, ranges[b] + noise_std * normals[b]))


def scan_rows(
    sensor: RangeSensorParams,
    obstacles: np.ndarray,
    counts: np.ndarray,
    half_arena: float,
    pose: np.ndarray,
    rng_state: np.ndarray | None = None,
) -> np.ndarray:
    """Ranges (N, B) m of robots at ``pose`` (N, 3) among ``obstacles`` (N, M, OBSTACLE_SIZE), ``counts`` (N,)
    of them real, in the arena of half-side ``half_arena`` m. Noise needs ``rng_state`` (N,) uint64."""
    pose = np.ascontiguousarray(pose, dtype=np.float64)
    obstacles = np.ascontiguousarray(obstacles, dtype=np.float64)
    counts = np.asarray(counts)
    # the compiled scan checks no bounds: every array must fit the N robots of ``pose``
    if pose.ndim != 2 or pose.shape[1] < 3:
        raise ValueError(f"pose must have shape (N, 3), got {pose.shape}")
    n = pose.shape[0]
    if obstacles.ndim != 3 or obstacles.shape[0] != n or obstacles.shape[2] != OBSTACLE_SIZE:
        raise ValueError(f"obstacles must have shape ({n}, M, {OBSTACLE_SIZE}), got {obstacles.shape}")
    whole = counts.dtype.kind in "iuf" and bool(np.all(np.isfinite(counts) & (counts == np.round(counts))))
    if counts.shape != (n,) or not whole or np.any((counts < 0) | (counts > obstacles.shape[1])):
        raise ValueError(f"counts must be {n} integers in [0, {obstacles.shape[1]}] (obstacle rows), got {counts!r}")
    if not is_real_number(half_arena) or not 0.0 < half_arena < math.inf:
        raise ValueError(f"half_arena must be a finite number > 0 (m), got {half_arena!r}")
    first, spacing = sensor.beam_layout()
    out = np.empty((n, sensor.beams))
    noisy = sensor.noise_std > 0.0 or sensor.dropout > 0.0
    if noisy and rng_state is None:
        raise ValueError("a noisy range sensor needs rng_state (N,) uint64")
    if rng_state is not None and (rng_state.shape != (n,) or rng_state.dtype != np.uint64):
        got = f"{rng_state.shape} {rng_state.dtype}"
        raise ValueError(f"rng_state must be ({n},) uint64 (a stream per robot), got {got}")
    state = rng_state if rng_state is not None else np.zeros(n, dtype=np.uint64)
    scan(
        obstacles, np.asarray(counts, dtype=np.int64), half_arena, pose, first, spacing, sensor.full_circle,
        sensor.max_range, sensor.noise_std if noisy else 0.0, sensor.dropout if noisy else 0.0, state,
        np.ones(n, dtype=np.int8), scan_scratch(sensor.beams, obstacles.shape[1]), out,
    )  # fmt: skip
    return out


__all__ = ["NO_HIT", "RangeSensorParams", "scan", "scan_rows", "scan_scratch"]
