"""Go to pose: drive from a start pose to a goal pose (position and heading) inside a square arena."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from omni3_gym.codes import FIRST_TERM, RESET, REWARD, SKIP, SUCCESS, TERMINATED
from omni3_gym.jit import compiled, inlined
from omni3_gym.params import Col, RobotParams
from omni3_gym.physics.geometry import row_of
from omni3_gym.tasks.base import (
    POSE_LIMIT,
    Task,
    check_positive,
    check_weights,
    option_vector,
    start_state,
    start_velocity,
    wrap_angle,
    write_motion,
)

TERM_NAMES = ("progress", "distance", "heading", "effort", "time", "success", "out_of_arena")
ERROR_NAMES = ("position_error", "heading_error", "speed")

DENSE_WEIGHTS = {
    "progress": 10.0,  # per metre (and per 5 rad of heading) of potential gained
    "distance": 0.05,  # per metre of distance, per step
    "heading": 0.01,  # per radian of heading error, per step
    "effort": 0.01,  # per unit of mean squared action, per step
    "time": 0.0,  # per step
    "success": 10.0,  # once, on success
    "out_of_arena": 10.0,  # once, on leaving the arena
}
SPARSE_WEIGHTS = {name: 0.0 for name in TERM_NAMES} | {"time": 1.0, "success": 1.0}
DEFAULT_TOLERANCES = {"position": 0.05, "heading": math.radians(5.0), "speed": 0.05}
HEADING_LENGTH = 0.2  # m per rad: how heading error weighs against distance in the potential
FINE_SCALE = 0.1  # m: the tanh channels resolve errors at this scale
OBSERVATION_SIZE = 12


@inlined
def pose_errors(state, goal):  # pragma: no cover - compiled
    """World-frame goal offset (dx, dy) m, heading error rad in [-pi, pi), distance m and speed m/s."""
    dx, dy = goal[0] - state[0], goal[1] - state[1]
    return dx, dy, wrap_angle(goal[2] - state[2]), math.sqrt(dx * dx + dy * dy), math.hypot(state[3], state[4])


@compiled
def go_to_pose_kernel(
    state,
    measured,
    exact,
    action,
    goal,
    potential,
    mode,
    table,
    weights,
    tolerances,
    half_arena,
    terminate_on_success,
    obs,
    metrics,
):  # pragma: no cover - compiled
    for i in range(state.shape[0]):
        if mode[i] == SKIP:
            continue
        L = row_of(table, i)[Col.L]
        x, y = state[i, 0], state[i, 1]
        dx, dy, eth, distance, speed = pose_errors(state[i], goal[i])
        # what the policy sees: the measurement (the true state when ``exact``)
        if exact:
            mdx, mdy, meth, th = dx, dy, eth, state[i, 2]
        else:
            mdx, mdy, meth, _, _ = pose_errors(measured[i], goal[i])
            th = measured[i, 2]
        c, s = math.cos(th), math.sin(th)
        ex, ey = c * mdx + s * mdy, -s * mdx + c * mdy  # goal in the body frame, eq. 2.5
        obs[i, 0] = ex
        obs[i, 1] = ey
        obs[i, 2] = math.sin(meth)
        obs[i, 3] = math.cos(meth)
        write_motion(obs, i, 4, c, s, measured[i], exact, L)
        obs[i, 10] = math.tanh(ex / FINE_SCALE)
        obs[i, 11] = math.tanh(ey / FINE_SCALE)
        success = distance < tolerances[0] and abs(eth) < tolerances[1] and speed < tolerances[2]
        outside = abs(x) > half_arena or abs(y) > half_arena
        phi = -(distance + HEADING_LENGTH * abs(eth))
        n_terms = weights.shape[0]
        e0 = FIRST_TERM + n_terms
        metrics[i, e0] = distance
        metrics[i, e0 + 1] = abs(eth)
        metrics[i, e0 + 2] = speed
        if mode[i] == RESET:
            potential[i] = phi
            for k in range(FIRST_TERM + n_terms):
                metrics[i, k] = 0.0
            continue
        effort = (action[i, 0] ** 2 + action[i, 1] ** 2 + action[i, 2] ** 2) / 3.0
        t = FIRST_TERM
        metrics[i, t] = weights[0] * (phi - potential[i])
        metrics[i, t + 1] = -weights[1] * distance
        metrics[i, t + 2] = -weights[2] * abs(eth)
        metrics[i, t + 3] = -weights[3] * effort
        metrics[i, t + 4] = -weights[4]
        metrics[i, t + 5] = weights[5] if success else 0.0
        metrics[i, t + 6] = -weights[6] if outside else 0.0
        total = 0.0
        for k in range(n_terms):
            total += metrics[i, t + k]
        metrics[i, REWARD] = total
        metrics[i, TERMINATED] = 1.0 if ((success and terminate_on_success) or outside) else 0.0
        metrics[i, SUCCESS] = 1.0 if success else 0.0
        potential[i] = phi


class GoToPose(Task):
    """Reach a goal pose and stop there.

    Args:
        params: the robot (from the environment).
        dt: the control period in s (from the environment).
        arena_size: side of the square arena in m, centred on the origin; leaving it terminates.
        reward_type: ``"dense"`` (shaped, the default) or ``"sparse"`` (-1 per step, 0 on success).
        reward_weights: overrides of the dense weights by term name (``DENSE_WEIGHTS``).
        tolerances: overrides of ``position`` (m), ``heading`` (rad), ``speed`` (m/s) for success.
        min_goal_distance: the sampled goal is at least this far from the start, m.
        start_margin: sampled start and goal keep this distance from the arena walls, m.
    """

    name = "go_to_pose"
    term_names: tuple[str, ...] = TERM_NAMES
    error_names = ERROR_NAMES
    option_keys = frozenset({"pose", "velocity", "goal"})
    unit_entries = (2, 3, 10, 11)
    terminate_on_success = True

    def __init__(
        self,
        params: RobotParams,
        dt: float,
        arena_size: float = 4.0,
        reward_type: str = "dense",
        reward_weights: Mapping[str, float] | None = None,
        tolerances: Mapping[str, float] | None = None,
        min_goal_distance: float = 0.3,
        start_margin: float = 0.5,
    ) -> None:
        super().__init__(params, dt)
        self.arena_size = check_positive("arena_size", arena_size)
        if reward_type not in ("dense", "sparse"):
            raise ValueError(f"reward_type must be 'dense' or 'sparse', got {reward_type!r}")
        self.reward_type = reward_type
        base = DENSE_WEIGHTS if reward_type == "dense" else SPARSE_WEIGHTS
        self.reward_weights = check_weights("reward weight", reward_weights, base)
        self.tolerances = check_weights("tolerance", tolerances, DEFAULT_TOLERANCES)
        for key, value in self.tolerances.items():
            check_positive(f"tolerances[{key!r}]", value)
        self.min_goal_distance = float(min_goal_distance)
        self.start_margin = float(start_margin)
        if not 0.0 <= self.start_margin < self.arena_size / 2:
            raise ValueError(f"start_margin must be in [0, arena_size/2), got {start_margin!r}")
        if not 0.0 <= self.min_goal_distance < self.arena_size - 2 * self.start_margin:
            raise ValueError(
                f"min_goal_distance must be in [0, {self.arena_size - 2 * self.start_margin}), "
                f"got {min_goal_distance!r}"
            )
        self._weights = np.array([self.reward_weights[n] for n in TERM_NAMES])
        self._tolerances = np.array([self.tolerances["position"], self.tolerances["heading"], self.tolerances["speed"]])

    @property
    def observation_size(self) -> int:
        return OBSERVATION_SIZE

    @property
    def half_arena(self) -> float:
        return self.arena_size / 2.0

    def new_buffers(self, n: int) -> dict[str, np.ndarray]:
        return {"goal": np.zeros((n, 3)), "potential": np.zeros(n)}

    def _pose_draws(self) -> tuple[np.ndarray, np.ndarray]:
        """The lows and spans (3,) that turn three uniforms in [0, 1) into a pose in the arena."""
        lim = self.half_arena - self.start_margin
        # numpy's uniform(low, high) is low + (high - low) u with one double u a draw: the same operations
        return np.array([-lim, -lim, -np.pi]), np.array([lim - -lim, lim - -lim, np.pi - -np.pi])

    def _check_inside(self, key: str, pose: np.ndarray) -> None:
        if abs(pose[0]) > self.half_arena or abs(pose[1]) > self.half_arena:
            raise ValueError(
                f"options[{key!r}] = {pose.tolist()} lies outside the arena (|x|, |y| <= {self.half_arena} m)"
            )

    def reset_row(
        self, rng: np.random.Generator, buffers: dict[str, np.ndarray], i: int, options: Mapping[str, Any]
    ) -> np.ndarray:
        return self.reset_rows((rng,), np.array([i]), buffers, options)[0]

    def reset_rows(
        self,
        rngs: Sequence[np.random.Generator],
        rows: np.ndarray,
        buffers: dict[str, np.ndarray],
        options: Mapping[str, Any],
    ) -> np.ndarray:
        bounds = (math.inf, math.inf, POSE_LIMIT)  # positions: the arena, checked below with its own message
        pose = option_vector(options, "pose", 3, bounds)
        velocity = start_velocity(options)
        goal = option_vector(options, "goal", 3, bounds)
        # draws are made in a fixed order whether or not an option replaces them, so an option changes only
        # what it names: a start pose and a goal pose from each row's generator, then a goal again until it
        # lies min_goal_distance from the start
        lows, spans = self._pose_draws()
        uniforms = np.empty((len(rows), 2, 3))
        for k, rng in enumerate(rngs):
            uniforms[k] = rng.random((2, 3))
        sampled = lows + spans * uniforms
        start = sampled[:, 0] if pose is None else np.broadcast_to(pose, (len(rows), 3))
        if pose is not None:
            self._check_inside("pose", pose)
        if goal is None:
            goals = sampled[:, 1]
            for row in np.flatnonzero(np.hypot(*(goals[:, :2] - start[:, :2]).T) < self.min_goal_distance):
                while np.hypot(*(goals[row, :2] - start[row, :2])) < self.min_goal_distance:
                    goals[row] = lows + spans * rngs[int(row)].random(3)
        else:
            self._check_inside("goal", goal)
            goals = np.broadcast_to(goal, (len(rows), 3))
        buffers["goal"][rows] = goals
        return start_state(start, velocity)

    def evaluate_call(self, state, measured, action, table, buffers, mode, obs, metrics):
        return go_to_pose_kernel, (
            state,
            measured,
            measured is state,
            action,
            buffers["goal"],
            buffers["potential"],
            mode,
            table,
            self._weights,
            self._tolerances,
            self.half_arena,
            self.terminate_on_success,
            obs,
            metrics,
        )

    def render_targets(self, buffers, i):
        return {"goal": buffers["goal"][i].copy()}

    def view_bounds(self, buffers, i) -> float:
        return self.half_arena
