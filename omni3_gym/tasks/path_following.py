"""Path following: track a closed reference path at a reference speed, facing along it."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from omni3_gym.codes import FIRST_TERM, RESET, REWARD, SKIP, SUCCESS, TERMINATED
from omni3_gym.jit import as_int, compiled, helper, inlined, larger, smaller
from omni3_gym.params import Col, RobotParams, is_real_number
from omni3_gym.physics.geometry import row_of
from omni3_gym.tasks import paths
from omni3_gym.tasks.base import (
    POSE_LIMIT,
    START_SPEED_LIMIT,
    Task,
    check_positive,
    check_weights,
    option_vector,
    start_state,
    start_velocity,
    write_motion,
)

TERM_NAMES = ("progress", "cross_track", "tracking", "heading", "speed", "effort", "completion", "off_path")
ERROR_NAMES = ("cross_track_error", "heading_error", "progress", "along_track_speed")
DEFAULT_WEIGHTS = {
    "progress": 5.0,  # per metre advanced along the path
    "cross_track": 2.0,  # per metre of cross-track error, per step
    "tracking": 0.1,  # bonus exp(-(e / 2 cm)^2), per step
    "heading": 0.05,  # per radian of heading error, per step
    "speed": 0.5,  # per m/s of along-track speed error, per step
    "effort": 0.01,  # per unit of mean squared action, per step
    "completion": 10.0,  # once, on completing the laps
    "off_path": 10.0,  # once, on straying beyond max_cross_track_error
}
TRACKING_SCALE = 0.02  # m
SEARCH_WINDOW = 16  # most path segments walked either way from the last closest one per step
PATH_POINTS = 512
MIN_PATH_LENGTH = 0.01
"""m: the shortest path a reset option may give (a shorter one's points are too close for a direction)."""
FAMILY_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "circle": {"radius": (0.8, 1.5)},
    "figure_eight": {"size": (1.2, 2.0)},
    "rounded_square": {"side": (1.6, 2.4)},
    "random": {"radius": (0.8, 1.4)},
}


@inlined
def _segment_distance(path, i, j, k, x, y):  # pragma: no cover - compiled
    """Squared distance from (x, y) to segment j -> k of path i, and the position along it in [0, 1]."""
    ax, ay = path[i, j, 0], path[i, j, 1]
    sx, sy = path[i, k, 0] - ax, path[i, k, 1] - ay
    t = smaller(larger(((x - ax) * sx + (y - ay) * sy) / (sx * sx + sy * sy), 0.0), 1.0)
    px, py = ax + t * sx - x, ay + t * sy - y
    return px * px + py * py, t


@helper
def _closest(path, i, x, y, start, everywhere):  # pragma: no cover - compiled
    """Closest segment of path ``i`` to (x, y) and the position along it: everywhere (after a reset);
    otherwise walking from segment ``start`` while the distance falls (at most SEARCH_WINDOW segments),
    which also keeps the projection on its branch where a figure-eight crosses itself."""
    n_points = path.shape[1]
    if everywhere:
        best, bj, bt = np.inf, 0, 0.0
        for j in range(n_points):
            d2, t = _segment_distance(path, i, j, (j + 1) % n_points, x, y)
            if d2 < best:
                best, bj, bt = d2, j, t
    else:
        bj = start
        best, bt = _segment_distance(path, i, bj, (bj + 1) % n_points, x, y)
        for direction in (1, -1):
            j = bj
            for _ in range(SEARCH_WINDOW):
                j = (j + direction) % n_points
                d2, t = _segment_distance(path, i, j, (j + 1) % n_points, x, y)
                if d2 >= best:
                    break
                best, bj, bt = d2, j, t
    return bj, bt


@helper
def _path_frame(path, i, bj, bt, spacing, x, y, th, xd, yd):  # pragma: no cover - compiled
    """Tangent, arc length, cross-track error, heading error (sin, cos) and velocity along and across."""
    n_points = path.shape[1]
    k = (bj + 1) % n_points
    sx, sy = path[i, k, 0] - path[i, bj, 0], path[i, k, 1] - path[i, bj, 1]
    inv_seg = 1.0 / math.sqrt(sx * sx + sy * sy)
    tx, ty = sx * inv_seg, sy * inv_seg
    px, py = path[i, bj, 0] + bt * sx, path[i, bj, 1] + bt * sy
    s_now = (bj + bt) * spacing
    cross_track = tx * (y - py) - ty * (x - px)  # left of the path is positive
    c, s = math.cos(th), math.sin(th)
    sin_eth, cos_eth = ty * c - tx * s, tx * c + ty * s  # of (path heading - theta)
    v_along = xd * tx + yd * ty
    v_normal = -xd * ty + yd * tx
    return s_now, cross_track, c, s, sin_eth, cos_eth, v_along, v_normal


@compiled
def path_following_kernel(
    state,
    measured,
    exact,
    action,
    path,
    length,
    index,
    measured_index,
    s_proj,
    progress,
    speed_ref,
    mode,
    table,
    weights,
    max_cross_track,
    laps,
    lookahead,
    obs,
    metrics,
):  # pragma: no cover - compiled
    n_points = path.shape[1]
    n_terms = weights.shape[0]
    n_rows = state.shape[0]
    for i in range(n_rows):
        if mode[i] == SKIP:
            continue
        L = row_of(table, i)[Col.L]
        x, y, th, xd, yd = state[i, 0], state[i, 1], state[i, 2], state[i, 3], state[i, 4]
        total = length[i]
        spacing = total / n_points
        inv_spacing = n_points / total
        bj, bt = _closest(path, i, x, y, index[i], mode[i] == RESET)
        s_true, cross_track, c, s, sin_eth, cos_eth, v_along, v_normal = _path_frame(
            path, i, bj, bt, spacing, x, y, th, xd, yd
        )
        eth = math.atan2(sin_eth, cos_eth)
        s_now = s_true
        true_along = v_along
        true_cross_track = cross_track
        if not exact:  # what the policy sees: the measured pose projected on the path
            x, y, th, xd, yd = measured[i, 0], measured[i, 1], measured[i, 2], measured[i, 3], measured[i, 4]
            mj, mt = _closest(path, i, x, y, measured_index[i], mode[i] == RESET)
            measured_index[i] = mj
            s_now, cross_track, c, s, sin_eth, cos_eth, v_along, v_normal = _path_frame(
                path, i, mj, mt, spacing, x, y, th, xd, yd
            )
        obs[i, 0] = cross_track
        obs[i, 1] = sin_eth
        obs[i, 2] = cos_eth
        obs[i, 3] = v_along - speed_ref[i]
        obs[i, 4] = v_normal
        write_motion(obs, i, 5, c, s, measured[i], exact, L)
        obs[i, 11] = speed_ref[i]
        for m in range(lookahead.shape[0]):
            u = (s_now + lookahead[m]) * inv_spacing
            fl = math.floor(u)
            f = u - fl
            j = as_int(fl)
            while j >= n_points:
                j -= n_points
            k = j + 1 if j + 1 < n_points else 0
            qx = path[i, j, 0] + f * (path[i, k, 0] - path[i, j, 0]) - x
            qy = path[i, j, 1] + f * (path[i, k, 1] - path[i, j, 1]) - y
            obs[i, 12 + 2 * m] = c * qx + s * qy  # in the robot frame, eq. 2.5
            obs[i, 13 + 2 * m] = -s * qx + c * qy
        index[i] = bj
        s_now, cross_track, v_along = s_true, true_cross_track, true_along
        e0 = FIRST_TERM + n_terms
        if mode[i] == RESET:
            s_proj[i] = s_now
            progress[i] = 0.0
            for q in range(e0):
                metrics[i, q] = 0.0
        else:
            ds = s_now - s_proj[i]  # wrapped into [-total/2, total/2): the path is closed
            if ds >= 0.5 * total:
                ds -= total
            elif ds < -0.5 * total:
                ds += total
            s_proj[i] = s_now
            progress[i] += ds
            completed = progress[i] >= laps * total
            off = abs(cross_track) > max_cross_track
            effort = (action[i, 0] ** 2 + action[i, 1] ** 2 + action[i, 2] ** 2) / 3.0
            t0 = FIRST_TERM
            metrics[i, t0] = weights[0] * ds
            metrics[i, t0 + 1] = -weights[1] * abs(cross_track)
            metrics[i, t0 + 2] = weights[2] * math.exp(-((cross_track / TRACKING_SCALE) ** 2))
            metrics[i, t0 + 3] = -weights[3] * abs(eth)
            metrics[i, t0 + 4] = -weights[4] * abs(v_along - speed_ref[i])
            metrics[i, t0 + 5] = -weights[5] * effort
            metrics[i, t0 + 6] = weights[6] if completed else 0.0
            metrics[i, t0 + 7] = -weights[7] if off else 0.0
            reward = 0.0
            for q in range(n_terms):
                reward += metrics[i, t0 + q]
            metrics[i, REWARD] = reward
            metrics[i, TERMINATED] = 1.0 if (completed or off) else 0.0
            metrics[i, SUCCESS] = 1.0 if completed else 0.0
        metrics[i, e0] = cross_track
        metrics[i, e0 + 1] = abs(eth)
        metrics[i, e0 + 2] = progress[i] / (laps * total)
        metrics[i, e0 + 3] = v_along


class PathFollowing(Task):
    """Follow a closed path at a reference speed, facing along its tangent.

    Args:
        params: the robot (from the environment).
        dt: the control period in s (from the environment).
        path_families: families sampled at reset (``circle``, ``figure_eight``,
            ``rounded_square``, ``random``), uniformly.
        speed: reference speed in m/s, or a ``(low, high)`` range sampled at reset.
        laps: laps of the path that complete an episode.
        max_cross_track_error: straying farther than this (m) terminates the episode.
        lookahead: arc-length offsets (m) of the path points observed in the robot frame.
        start_noise: standard deviations of the start pose about the path start (m, rad).
        reward_weights: overrides of ``DEFAULT_WEIGHTS`` by term name.
    """

    name = "path_following"
    term_names = TERM_NAMES
    error_names = ERROR_NAMES
    option_keys = frozenset({"pose", "velocity", "path", "speed"})
    unit_entries = (1, 2)

    def __init__(
        self,
        params: RobotParams,
        dt: float,
        path_families: Sequence[str] = ("circle", "figure_eight", "rounded_square", "random"),
        speed: float | Sequence[float] = (0.2, 0.8),
        laps: float = 1.0,
        max_cross_track_error: float = 0.5,
        lookahead: Sequence[float] = (0.1, 0.2, 0.3, 0.45, 0.6),
        start_noise: Sequence[float] = (0.02, 0.05),
        reward_weights: Mapping[str, float] | None = None,
    ) -> None:
        super().__init__(params, dt)
        families = (path_families,) if isinstance(path_families, str) else tuple(path_families)
        if not families:
            raise ValueError("path_families must name at least one family")
        for family in families:
            if family not in paths.FAMILIES:
                raise ValueError(f"unknown path family {family!r} in path_families; families: {sorted(paths.FAMILIES)}")
        self.path_families = families
        if isinstance(speed, (int, float)):
            self.speed_range = (check_positive("speed", speed),) * 2
        else:
            lo, hi = (check_positive("speed", v) for v in speed)
            if lo > hi:
                raise ValueError(f"speed range must be (low, high) with low <= high, got {tuple(speed)!r}")
            self.speed_range = (lo, hi)
        self.laps = check_positive("laps", laps)
        self.max_cross_track_error = check_positive("max_cross_track_error", max_cross_track_error)
        self.lookahead = np.array([check_positive("lookahead entry", v) for v in lookahead], dtype=np.float64)
        self.start_noise = tuple(float(v) for v in start_noise)
        if len(self.start_noise) != 2 or min(self.start_noise) < 0:
            raise ValueError(f"start_noise must be two numbers >= 0 (m, rad), got {start_noise!r}")
        self._noise_scale = np.array([self.start_noise[0], self.start_noise[0], self.start_noise[1]])
        self.reward_weights = check_weights("reward weight", reward_weights, DEFAULT_WEIGHTS)
        self._weights = np.array([self.reward_weights[n] for n in TERM_NAMES])
        # per family of path_families: its code, the range of its one parameter, and the uniform draws of a
        # reset (the parameter, the shape, the angle, the reversal, the speed)
        self._family_codes = np.array([paths.FAMILY_CODES[f] for f in families])
        ranges = [tuple(FAMILY_RANGES[f].values()) for f in families]
        assert all(len(r) == 1 for r in ranges), "the batched reset draws one parameter a family"
        self._scale_lows = np.array([r[0][0] for r in ranges])
        self._scale_spans = np.array([r[0][1] - r[0][0] for r in ranges])
        self._uniforms_per_family = np.array([1 + paths.shape_draws(f) + 3 for f in families])

    @property
    def observation_size(self) -> int:
        return 12 + 2 * len(self.lookahead)

    def new_buffers(self, n: int) -> dict[str, np.ndarray]:
        return {
            "path": np.zeros((n, PATH_POINTS, 2)),
            "length": np.ones(n),
            "index": np.zeros(n, dtype=np.int64),
            "measured_index": np.zeros(n, dtype=np.int64),
            "s_proj": np.zeros(n),
            "progress": np.zeros(n),
            "speed_ref": np.full(n, self.speed_range[0]),
        }

    def _path_from_option(self, rng: np.random.Generator, spec: Any, out: np.ndarray) -> float:
        if isinstance(spec, str):
            spec = {"family": spec}
        if not isinstance(spec, Mapping):
            raise ValueError(
                f"options['path'] must be a family name or a mapping with 'family' or 'points', got {spec!r}"
            )
        spec = dict(spec)
        rotation = spec.pop("rotation", 0.0)
        if not is_real_number(rotation) or not math.isfinite(rotation) or abs(rotation) > POSE_LIMIT:
            raise ValueError(
                f"options['path']['rotation'] must be a finite angle within ±{POSE_LIMIT:g} rad, got {rotation!r}"
            )
        reverse = spec.pop("reverse", False)
        if not isinstance(reverse, (bool, np.bool_)):
            raise ValueError(f"options['path']['reverse'] must be True or False, got {reverse!r}")
        offset = spec.pop("offset", None)
        if offset is not None:
            entries = list(offset) if isinstance(offset, (list, tuple, np.ndarray)) else []
            if len(entries) != 2 or not all(is_real_number(e) and math.isfinite(e) for e in entries):
                raise ValueError(f"options['path']['offset'] must be two finite numbers (x, y) in m, got {offset!r}")
        if "points" in spec:
            given = spec.pop("points")
            if spec:
                raise ValueError(f"unknown key(s) {sorted(spec)} in options['path'] with 'points'")
            try:
                points = np.asarray(given, dtype=np.float64)
            except (TypeError, ValueError):  # strings, ragged rows, objects
                points = np.empty((0, 0))
            if points.ndim != 2 or points.shape[1] != 2 or len(points) < 3 or not np.all(np.isfinite(points)):
                raise ValueError(
                    f"options['path']['points'] must be a finite (P, 2) array of x, y in m with P >= 3, got {given!r}"
                )
            polyline, _, length = paths._resample(points, PATH_POINTS)
        else:
            family = spec.pop("family", None)
            if family is None:
                raise ValueError("options['path'] needs 'family' or 'points'")
            polyline, _, length = paths.make_path(family, rng, PATH_POINTS, **spec)
        if not math.isfinite(length):
            raise ValueError(f"options['path'] is too long to measure ({length} m); keep it within ±{POSE_LIMIT:g} m")
        if length < MIN_PATH_LENGTH:
            raise ValueError(
                f"options['path'] is {length:g} m long; a path must be at least {MIN_PATH_LENGTH:g} m (points that "
                "nearly coincide leave no direction to follow)"
            )
        paths.transform(polyline, float(rotation), offset, bool(reverse), out=out)
        reach = float(np.max(np.abs(out)))
        if not reach <= POSE_LIMIT:
            raise ValueError(
                f"options['path'] reaches {reach:g} m from the origin on an axis; keep it within ±{POSE_LIMIT:g} m"
            )
        return length

    def _sample_path(self, rng: np.random.Generator, out: np.ndarray) -> float:
        """Draw a path into ``out`` (PATH_POINTS, 2); returns its length in m."""
        family = self.path_families[int(rng.integers(len(self.path_families)))]
        parameters = {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in FAMILY_RANGES[family].items()}
        return paths.sample_into(out, family, parameters, rng)

    @staticmethod
    def _speed_option(options: Mapping[str, Any]) -> float | None:
        if "speed" not in options:
            return None
        speed = check_positive("options['speed']", options["speed"])
        if speed > START_SPEED_LIMIT:
            raise ValueError(f"options['speed'] = {speed!r} m/s is beyond its bound of {START_SPEED_LIMIT:g} m/s")
        return speed

    def reset_row(
        self, rng: np.random.Generator, buffers: dict[str, np.ndarray], i: int, options: Mapping[str, Any]
    ) -> np.ndarray:
        pose = option_vector(options, "pose", 3, (POSE_LIMIT, POSE_LIMIT, POSE_LIMIT))
        velocity = start_velocity(options)
        polyline = buffers["path"][i]
        if "path" in options:
            length = self._path_from_option(rng, options["path"], polyline)
        else:
            length = self._sample_path(rng, polyline)
        speed = float(rng.uniform(*self.speed_range))
        speed_option = self._speed_option(options)
        if speed_option is not None:
            speed = speed_option
        noise = rng.normal(size=3) * self._noise_scale
        buffers["length"][i] = length
        buffers["speed_ref"][i] = speed
        if pose is None:  # at the path's start, facing along it
            x0, y0, x1, y1 = polyline[0, 0], polyline[0, 1], polyline[1, 0], polyline[1, 1]
            pose = np.array([x0 + noise[0], y0 + noise[1], math.atan2(y1 - y0, x1 - x0) + noise[2]])
        return start_state(pose, velocity)

    def reset_rows(
        self,
        rngs: Sequence[np.random.Generator],
        rows: np.ndarray,
        buffers: dict[str, np.ndarray],
        options: Mapping[str, Any],
    ) -> np.ndarray:
        # a path given as an option is checked and placed row by row; and a single env keeps to reset_row,
        # whose kernels compile only for the families it draws, where the batched one compiles all four
        if "path" in options or buffers["length"].shape[0] == 1:
            return super().reset_rows(rngs, rows, buffers, options)
        pose = option_vector(options, "pose", 3, (POSE_LIMIT, POSE_LIMIT, POSE_LIMIT))
        velocity = start_velocity(options)
        speed_option = self._speed_option(options)
        # reset_row's draws, as few generator calls a row: the family, then its parameter, its shape, angle,
        # reversal and the speed, all uniform (one call), then the start noise
        n = len(rows)
        chosen = np.empty(n, dtype=np.intp)
        uniforms = np.empty((n, self._uniforms_per_family.max()))
        normals = np.empty((n, 3))
        for k, rng in enumerate(rngs):
            family = int(rng.integers(len(self.path_families)))
            chosen[k] = family
            count = self._uniforms_per_family[family]
            uniforms[k, :count] = rng.random(count)
            normals[k] = rng.normal(size=3)
        speed_draws = uniforms[np.arange(n), self._uniforms_per_family[chosen] - 1]
        scales = self._scale_lows[chosen] + self._scale_spans[chosen] * uniforms[:, 0]
        lengths, headings = paths.sample_rows_into(
            buffers["path"], rows, self._family_codes[chosen], scales, uniforms[:, 1:]
        )
        speed_low, speed_high = self.speed_range
        speeds = speed_low + (speed_high - speed_low) * speed_draws
        buffers["length"][rows] = lengths
        buffers["speed_ref"][rows] = speeds if speed_option is None else speed_option
        if pose is None:  # at each path's start, facing along it
            noise = normals * self._noise_scale
            starts = np.empty((n, 3))
            starts[:, :2] = buffers["path"][rows, 0] + noise[:, :2]
            starts[:, 2] = headings + noise[:, 2]
            return start_state(starts, velocity)
        return start_state(np.broadcast_to(pose, (n, 3)), velocity)

    def evaluate_call(self, state, measured, action, table, buffers, mode, obs, metrics):
        return path_following_kernel, (
            state,
            measured,
            measured is state,
            action,
            buffers["path"],
            buffers["length"],
            buffers["index"],
            buffers["measured_index"],
            buffers["s_proj"],
            buffers["progress"],
            buffers["speed_ref"],
            mode,
            table,
            self._weights,
            self.max_cross_track_error,
            self.laps,
            self.lookahead,
            obs,
            metrics,
        )

    def render_targets(self, buffers, i):
        return {"path": buffers["path"][i].copy()}

    def view_bounds(self, buffers, i) -> float:
        return float(np.abs(buffers["path"][i]).max()) + 0.5
