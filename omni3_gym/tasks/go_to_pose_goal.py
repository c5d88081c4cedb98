"""Goal-conditioned go to pose, for hindsight experience replay.

Observation is a dict: ``observation`` (the robot alone, no goal), ``achieved_goal``
and ``desired_goal`` as ``(x, y, cos theta, sin theta)``. The reward is a
function of the two goals only (``compute_reward``), so a replay buffer can
relabel it; success is reaching the pose within the position and heading
tolerances, and the episode goes on after success (staying there is what earns
reward). No state is terminal, leaving the arena included: under a reward of -1
per step a terminal state would be a reward for reaching it (an early end saves
the remaining -1s), so episodes end only at the time limit.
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
from omni3_gym.tasks.base import OBSERVATION_LIMIT, goal_pairs, write_motion
from omni3_gym.tasks.go_to_pose import HEADING_LENGTH, GoToPose, pose_errors

OBSERVATION_SIZE = 10
GOAL_SIZE = 4


@helper
def goal_reward_one(a, g, tol_position, tol_heading, sparse):  # pragma: no cover - compiled
    """Reward and success of one (achieved, desired) pair of float32 goals (4,)."""
    dx = np.float64(a[0]) - np.float64(g[0])
    dy = np.float64(a[1]) - np.float64(g[1])
    ac, as_, gc, gs = np.float64(a[2]), np.float64(a[3]), np.float64(g[2]), np.float64(g[3])
    distance = math.sqrt(dx * dx + dy * dy)
    heading_error = abs(math.atan2(as_ * gc - ac * gs, ac * gc + as_ * gs))
    success = distance < tol_position and heading_error < tol_heading
    if sparse:
        return (0.0 if success else -1.0), success
    return -(distance + HEADING_LENGTH * heading_error), success


@compiled
def goal_reward_kernel(achieved, desired, tol_position, tol_heading, sparse, reward, success):  # pragma: no cover
    for i in range(achieved.shape[0]):
        reward[i], success[i] = goal_reward_one(achieved[i], desired[i], tol_position, tol_heading, sparse)


@compiled
def goal_kernel(
    state,
    measured,
    exact,
    goal,
    table,
    tol_position,
    tol_heading,
    sparse,
    mode,
    observation,
    achieved,
    desired,
    metrics,
):  # pragma: no cover - compiled
    """Dict observation and metrics rows: reward from the goals; never terminal (see the module docstring).

    ``observation`` is the measurement; the achieved goal is the true pose, since the reward is a
    function of the goals alone and reward and success score the true state.
    """
    for i in range(state.shape[0]):
        if mode[i] == SKIP:
            continue
        L = row_of(table, i)[Col.L]
        th = state[i, 2]
        c, s = math.cos(th), math.sin(th)
        if exact:
            mc, ms = c, s
        else:
            mc, ms = math.cos(measured[i, 2]), math.sin(measured[i, 2])
        observation[i, 0] = measured[i, 0]
        observation[i, 1] = measured[i, 1]
        observation[i, 2] = mc
        observation[i, 3] = ms
        write_motion(observation, i, 4, mc, ms, measured[i], exact, L)
        achieved[i, 0], achieved[i, 1], achieved[i, 2], achieved[i, 3] = state[i, 0], state[i, 1], c, s
        gc, gs = math.cos(goal[i, 2]), math.sin(goal[i, 2])
        desired[i, 0], desired[i, 1], desired[i, 2], desired[i, 3] = goal[i, 0], goal[i, 1], gc, gs
        # the reward of the float32 goals just written, exactly as compute_reward sees them
        reward, success = goal_reward_one(achieved[i], desired[i], tol_position, tol_heading, sparse)
        if mode[i] == RESET:
            reward, success = 0.0, False
        _, _, eth, distance, speed = pose_errors(state[i], goal[i])
        metrics[i, REWARD] = reward
        metrics[i, TERMINATED] = 0.0
        metrics[i, SUCCESS] = 1.0 if success else 0.0
        metrics[i, FIRST_TERM] = reward
        metrics[i, FIRST_TERM + 1] = distance
        metrics[i, FIRST_TERM + 2] = abs(eth)
        metrics[i, FIRST_TERM + 3] = speed


class GoToPoseGoal(GoToPose):
    """Go to pose with a dict observation and a goal-only reward (see the module docstring).

    Args: as ``GoToPose``, with ``reward_type`` ``"sparse"`` (default: -1 per step
    away from the goal, 0 at it) or ``"dense"`` (minus the distance plus 0.2 m/rad
    times the heading error). ``reward_weights`` and the speed tolerance do not apply.
    """

    name = "go_to_pose_goal"
    term_names: tuple[str, ...] = ("goal",)
    terminate_on_success = False

    def __init__(
        self,
        params: RobotParams,
        dt: float,
        arena_size: float = 4.0,
        reward_type: str = "sparse",
        tolerances: Mapping[str, float] | None = None,
        min_goal_distance: float = 0.3,
        start_margin: float = 0.5,
    ) -> None:
        if tolerances and "speed" in tolerances:
            raise ValueError("tolerances['speed'] does not apply to the goal-conditioned task (success is the pose)")
        super().__init__(params, dt, arena_size, reward_type, None, tolerances, min_goal_distance, start_margin)
        self._tolerances[2] = np.inf

    def observation_space(self) -> spaces.Dict:  # type: ignore[override]
        high = np.full(OBSERVATION_SIZE, OBSERVATION_LIMIT, dtype=np.float32)
        high[2:4] = 1.0
        box = spaces.Box(-high, high, dtype=np.float32)
        goal_high = np.array([OBSERVATION_LIMIT, OBSERVATION_LIMIT, 1.0, 1.0], dtype=np.float32)
        goal = spaces.Box(-goal_high, goal_high, dtype=np.float32)
        return spaces.Dict({"observation": box, "achieved_goal": goal, "desired_goal": goal})

    @property
    def metric_size(self) -> int:
        return FIRST_TERM + 1 + len(self.error_names)

    def new_observation(self, n: int) -> dict[str, np.ndarray]:  # type: ignore[override]
        return {
            "observation": np.zeros((n, OBSERVATION_SIZE), dtype=np.float32),
            "achieved_goal": np.zeros((n, GOAL_SIZE), dtype=np.float32),
            "desired_goal": np.zeros((n, GOAL_SIZE), dtype=np.float32),
        }

    def evaluate_call(self, state, measured, action, table, buffers, mode, obs, metrics):
        return goal_kernel, (
            state,
            measured,
            measured is state,
            buffers["goal"],
            table,
            self._tolerances[0],
            self._tolerances[1],
            self.reward_type == "sparse",
            mode,
            obs["observation"],
            obs["achieved_goal"],
            obs["desired_goal"],
            metrics,
        )

    def reward_and_success(self, achieved_goal: Any, desired_goal: Any) -> tuple[np.ndarray, np.ndarray]:
        """Reward and success (shaped like the goals' leading axes) from goals (..., 4)."""
        a2, g2, shape = goal_pairs(achieved_goal, desired_goal, GOAL_SIZE)
        reward = np.empty(a2.shape[0])
        success = np.empty(a2.shape[0], dtype=np.bool_)
        goal_reward_kernel(
            a2, g2, self._tolerances[0], self._tolerances[1], self.reward_type == "sparse", reward, success
        )
        return reward.reshape(shape), success.reshape(shape)
