"""Goal-conditioned navigation among obstacles, for hindsight experience replay.

Observation is a dict: ``observation`` (the robot's measured pose as x, y, cos, sin, its motion and the
range scan; no goal), ``achieved_goal`` (the robot's position) and ``desired_goal`` (the goal position),
both (x, y) m. The reward is a function of the two goals only (``compute_reward``), so that a replay
buffer can relabel it. No state is terminal: collisions are resolved as contacts (the robot stops at the
surface, and ``info["collision"]`` says so), because under a reward of -1 per step a collision that ended
the episode would be a way out; a contact costs the time it takes to get away from the surface.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from omni3_gym.codes import FIRST_TERM, RESET, REWARD, SKIP, SUCCESS, TERMINATED
from omni3_gym.jit import compiled, helper
from omni3_gym.params import Col, RobotParams
from omni3_gym.physics.geometry import row_of
from omni3_gym.sensing.range_sensor import scan, scan_scratch
from omni3_gym.tasks import obstacles as geometry
from omni3_gym.tasks.base import OBSERVATION_LIMIT, goal_pairs, write_motion
from omni3_gym.tasks.navigation import MOTION_SIZE, Navigation

GOAL_SIZE = 2
POSE_SIZE = 4  # x, y, cos, sin


@helper
def position_reward_one(a, g, tolerance, sparse):  # pragma: no cover - compiled
    """Reward and success of one (achieved, desired) pair of float32 positions (2,)."""
    dx = np.float64(a[0]) - np.float64(g[0])
    dy = np.float64(a[1]) - np.float64(g[1])
    distance = math.sqrt(dx * dx + dy * dy)
    success = distance < tolerance
    if sparse:
        return (0.0 if success else -1.0), success
    return -distance, success


@compiled
def position_reward_kernel(achieved, desired, tolerance, sparse, reward, success):  # pragma: no cover - compiled
    for i in range(achieved.shape[0]):
        reward[i], success[i] = position_reward_one(achieved[i], desired[i], tolerance, sparse)


@compiled
def navigation_goal_kernel(
    state, measured, exact, obstacles, counts, goal, ranges, rng_state, contact, mode, table, tolerance, sparse,
    half_arena, radius, first, spacing, wrap, max_range, noise_std, dropout, scratch, observation, achieved, desired,
    metrics,
):  # pragma: no cover  # fmt: skip
    beams = ranges.shape[1]
    # the scans from the true poses first, for the whole batch: the sensor's own noise is all they add
    scan(obstacles, counts, half_arena, state, first, spacing, wrap, max_range, noise_std, dropout, rng_state, mode,
         scratch, ranges)  # fmt: skip
    k0 = POSE_SIZE + MOTION_SIZE
    for i in range(state.shape[0]):
        if mode[i] == SKIP:
            continue
        L = row_of(table, i)[Col.L]
        th = state[i, 2] if exact else measured[i, 2]
        c, s = math.cos(th), math.sin(th)
        observation[i, 0] = measured[i, 0]
        observation[i, 1] = measured[i, 1]
        observation[i, 2] = c
        observation[i, 3] = s
        write_motion(observation, i, POSE_SIZE, c, s, measured[i], exact, L)
        for b in range(beams):
            observation[i, k0 + b] = ranges[i, b] / max_range
        achieved[i, 0], achieved[i, 1] = state[i, 0], state[i, 1]
        desired[i, 0], desired[i, 1] = goal[i, 0], goal[i, 1]
        # the reward of the float32 goals just written, exactly as compute_reward sees them
        reward, success = position_reward_one(achieved[i], desired[i], tolerance, sparse)
        if mode[i] == RESET:
            reward, success = 0.0, False
        dx, dy = goal[i, 0] - state[i, 0], goal[i, 1] - state[i, 1]
        clearance = geometry.nearest_surface(obstacles[i], counts[i], half_arena, state[i, 0], state[i, 1])[0] - radius
        metrics[i, REWARD] = reward
        metrics[i, TERMINATED] = 0.0
        metrics[i, SUCCESS] = 1.0 if success else 0.0
        metrics[i, FIRST_TERM] = reward
        metrics[i, FIRST_TERM + 1] = math.sqrt(dx * dx + dy * dy)
        metrics[i, FIRST_TERM + 2] = clearance
        metrics[i, FIRST_TERM + 3] = contact[i] if mode[i] != RESET else 0.0


class NavigationGoal(Navigation):
    """Navigation with a dict observation and a goal-only reward (see the module docstring).

    Args: as ``Navigation`` without ``collision`` (always ``"contact"``), ``reward_weights``,
    ``safety_distance`` and ``speed_limit``; ``reward_type`` ``"sparse"`` (default: -1 per step away from
    the goal, 0 within ``tolerances["position"]`` of it) or ``"dense"`` (minus the distance to the goal).
    """

    name = "navigation_goal"
    term_names: tuple[str, ...] = ("goal",)

    def __init__(
        self,
        params: RobotParams,
        dt: float,
        difficulty: str = "medium",
        num_obstacles: Any = None,
        circle_radius: Any = (0.15, 0.35),
        box_half_size: Any = (0.1, 0.4),
        box_fraction: float = 0.5,
        arena_size: float = 5.0,
        robot_radius: float = 0.185,
        min_goal_distance: float = 2.0,
        start_clearance: float = 0.1,
        grid_cell: float = 0.1,
        range_sensor: Any = None,
        reward_type: str = "sparse",
        tolerances: Mapping[str, float] | None = None,
    ) -> None:
        super().__init__(
            params, dt, difficulty, num_obstacles, circle_radius, box_half_size, box_fraction, arena_size,
            robot_radius, min_goal_distance, start_clearance, grid_cell, range_sensor, "contact", reward_type,
            None, tolerances,
        )  # fmt: skip

    @property
    def metric_size(self) -> int:
        return FIRST_TERM + 1 + len(self.error_names)

    @property
    def observation_size(self) -> int:
        return POSE_SIZE + MOTION_SIZE + self.beams

    def observation_space(self) -> spaces.Dict:  # type: ignore[override]
        low = np.full(self.observation_size, -OBSERVATION_LIMIT, dtype=np.float32)
        high = -low
        low[2:4], high[2:4] = -1.0, 1.0
        low[POSE_SIZE + MOTION_SIZE :], high[POSE_SIZE + MOTION_SIZE :] = 0.0, 1.0
        goal = spaces.Box(-self.half_arena, self.half_arena, shape=(GOAL_SIZE,), dtype=np.float32)
        return spaces.Dict(
            {"observation": spaces.Box(low, high, dtype=np.float32), "achieved_goal": goal, "desired_goal": goal}
        )

    def new_observation(self, n: int) -> dict[str, np.ndarray]:  # type: ignore[override]
        return {
            "observation": np.zeros((n, self.observation_size), dtype=np.float32),
            "achieved_goal": np.zeros((n, GOAL_SIZE), dtype=np.float32),
            "desired_goal": np.zeros((n, GOAL_SIZE), dtype=np.float32),
        }

    def evaluate_call(self, state, measured, action, table, buffers, mode, obs, metrics):
        return navigation_goal_kernel, (
            state, measured, measured is state, buffers["obstacles"], buffers["n_obstacles"], buffers["goal"],
            buffers["ranges"], buffers["range_rng"], buffers["contact"], mode, table, self.tolerance,
            self.reward_type == "sparse", self.half_arena, self.robot_radius, self._beam_first, self._beam_spacing,
            self.sensor.full_circle, self.sensor.max_range, self.sensor.noise_std, self.sensor.dropout,
            scan_scratch(self.beams, self.capacity), obs["observation"], obs["achieved_goal"], obs["desired_goal"],
            metrics,
        )  # fmt: skip

    def reward_and_success(self, achieved_goal: Any, desired_goal: Any) -> tuple[np.ndarray, np.ndarray]:
        """Reward and success (shaped like the goals' leading axes) from positions (..., 2)."""
        a2, g2, shape = goal_pairs(achieved_goal, desired_goal, GOAL_SIZE)
        reward = np.empty(a2.shape[0])
        success = np.empty(a2.shape[0], dtype=np.bool_)
        position_reward_kernel(a2, g2, self.tolerance, self.reward_type == "sparse", reward, success)
        return reward.reshape(shape), success.reshape(shape)
