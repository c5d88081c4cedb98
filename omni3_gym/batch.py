"""A batch of robots with one task: the arrays and the two operations every environment is built from.

``RobotBatch`` holds the simulator state, the task's buffers, observations and
metrics of N environments, and offers ``step`` (validate actions, step the
physics, score the step) and ``reset_rows`` (sample new episodes and observe
them). The single environment is a batch of one; the Gymnasium vector
environment and the Stable-Baselines3 VecEnv are batches of N that differ only
in when they reset.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numba as nb
import numpy as np

from omni3_gym import kernels
from omni3_gym.simulator import Simulator
from omni3_gym.tasks.base import FIRST_TERM, RESET, SKIP, STEP, SUCCESS, TERMINATED, Task


@nb.njit(cache=True)
def action_to_torque(action, tau_max, clipped, torque):  # pragma: no cover - compiled
    """Clip actions (N, 3) to [-1, 1] into ``clipped`` and scale by tau_max into ``torque``.

    Returns the flat index of the first non-finite entry, or -1.
    """
    for i in range(action.shape[0]):
        for j in range(3):
            a = action[i, j]
            if not math.isfinite(a):
                return i * 3 + j
            a = min(max(a, -1.0), 1.0)
            clipped[i, j] = a
            torque[i, j] = tau_max * a
    return -1


@nb.njit(cache=True)
def info_kernel(
    kp, state, torque, metrics, first_column, pose, velocity, wheel_speed, wheel_torque, columns
):  # pragma: no cover
    """The per-row info of a batch, in one pass into fresh arrays.

    ``pose``, ``velocity`` (world), ``wheel_speed`` (psi_dot, rad/s, eq. 2.7) and
    ``wheel_torque`` (N·m) are (N, 3); ``columns`` is a tuple of (N,) arrays that
    receive the metrics columns from ``first_column`` on.
    """
    n = state.shape[0]
    for i in range(n):
        for k in range(3):
            pose[i, k] = state[i, k]
            velocity[i, k] = state[i, 3 + k]
            wheel_torque[i, k] = torque[i, k]
        wheel_speed[i, 0], wheel_speed[i, 1], wheel_speed[i, 2] = kernels.wheel_rates(
            kp, state[i, 2], state[i, 3], state[i, 4], state[i, 5]
        )
    for k in range(len(columns)):  # one output stream at a time: fresh memory is written in order
        column = columns[k]
        for i in range(n):
            column[i] = metrics[i, first_column + k]


class RobotBatch:
    """N robots under one task. All arrays have a leading axis of N.

    Attributes:
        state: (N, 9) simulator state, ``simulator.STATE_SIZE`` layout.
        obs: (N, obs) float32, or a dict of such arrays for the goal-conditioned task.
        metrics: (N, 3 + terms + errors) float64, columns ``[reward, terminated, is_success, ...]``.
        action: (N, 3) the clipped actions of the last step; torque: (N, 3) N·m applied.
    """

    def __init__(self, simulator: Simulator, task: Task, n: int) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"the number of environments must be an integer >= 1, got {n!r}")
        self.simulator = simulator
        self.task = task
        self.n = int(n)
        self.tau_max = simulator.params.tau_max
        self.state = np.zeros((n, 9))
        self.buffers = task.new_buffers(n)
        self.obs = task.new_observation(n)
        self.metrics = np.zeros((n, task.metric_size))
        self.action = np.zeros((n, 3))
        self.torque = np.zeros((n, 3))
        self.wheel_speed = np.zeros((n, 3))
        self.mode = np.full(n, STEP, dtype=np.int8)
        self._stepping = np.full(n, STEP, dtype=np.int8)
        self._all_rows = np.ones(n, dtype=bool)
        self._kp = simulator.params.kernel_array()
        names = task.term_names
        self.term_columns = {f"reward_{name}": FIRST_TERM + k for k, name in enumerate(names)}
        self.error_columns = {name: FIRST_TERM + len(names) + k for k, name in enumerate(task.error_names)}

    def as_actions(self, action: Any) -> np.ndarray:
        """Actions as float64 (N, 3), or a ValueError that says what is wrong."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape == (3,) and self.n == 1:
            return a.reshape(1, 3)
        if a.shape != (self.n, 3):
            expected = "(3,)" if self.n == 1 else f"({self.n}, 3)"
            raise ValueError(f"action must have shape {expected} (one entry per wheel), got {a.shape}")
        return a

    def step(self, action: Any, active: np.ndarray | None = None) -> None:
        """Apply ``tau_max * clip(action, -1, 1)`` over dt to the rows in ``active`` (all by default) and score them."""
        a = self.as_actions(action)
        bad = action_to_torque(a, self.tau_max, self.action, self.torque)
        if bad >= 0:
            row, wheel = divmod(bad, 3)
            where = f"action[{wheel}]" if self.n == 1 else f"action[{row}, {wheel}]"
            raise ValueError(f"{where} (wheel {wheel + 1}) is not finite: {float(a[row, wheel])!r}")
        if active is None:
            self.simulator.step_inplace(self.state, self.torque, self._all_rows)
            mode = self._stepping
        else:
            self.simulator.step_inplace(self.state, self.torque, active)
            mode = self.mode
            mode[:] = np.where(active, STEP, SKIP)
        self.task.evaluate(self.state, self.action, self.buffers, mode, self.obs, self.metrics)

    def reset_rows(
        self, rows: Sequence[int] | np.ndarray, rngs: Sequence[np.random.Generator], options: Mapping[str, Any]
    ) -> None:
        """Start new episodes in ``rows``, sampling row ``rows[k]`` from ``rngs[k]``, and observe them."""
        mode = self.mode
        mode[:] = SKIP
        for i, rng in zip(rows, rngs, strict=True):
            self.state[i] = self.task.reset_row(rng, self.buffers, int(i), options)
            mode[i] = RESET
        finite = np.isfinite(self.state[rows]).all(axis=1)
        if not finite.all():
            i = int(np.asarray(rows)[np.flatnonzero(~finite)[0]])
            raise ValueError(f"reset produced a non-finite start state for environment {i}: {self.state[i].tolist()}")
        self.action[rows] = 0.0
        self.torque[rows] = 0.0
        self.task.evaluate(self.state, self.action, self.buffers, mode, self.obs, self.metrics)

    # --- read-outs ---------------------------------------------------------------------------
    @property
    def rewards(self) -> np.ndarray:
        return self.metrics[:, 0]

    @property
    def terminated(self) -> np.ndarray:
        return self.metrics[:, TERMINATED] > 0.0

    @property
    def success(self) -> np.ndarray:
        return self.metrics[:, SUCCESS] > 0.0

    def observation_rows(self, rows: Any = slice(None)) -> Any:
        """A copy of the observations of ``rows``."""
        if isinstance(self.obs, dict):
            return {key: value[rows].copy() for key, value in self.obs.items()}
        return self.obs[rows].copy()

    def update_wheel_speeds(self) -> np.ndarray:
        """Fill ``wheel_speed`` (N, 3), psi_dot in rad/s, from the current state (eq. 2.7) and return it."""
        kernels.wheel_rates_batch(self._kp, self.state, self.wheel_speed)
        return self.wheel_speed

    def info_arrays(self) -> dict[str, np.ndarray]:
        """Per-row quantities of the last step as fresh arrays: the keys of every env's ``info``."""
        # one small array per key rather than one block: arrays below the allocator's mmap threshold
        # come from recycled heap memory, a large block costs a page fault per 4 KiB on every step
        n = self.n
        pose, velocity, wheel_speed, wheel_torque = [np.empty((n, 3)) for _ in range(4)]
        columns = tuple([np.empty(n) for _ in range(self.metrics.shape[1] - FIRST_TERM)])
        blocks = (pose, velocity, wheel_speed, wheel_torque, columns)
        info_kernel(self._kp, self.state, self.torque, self.metrics, FIRST_TERM, *blocks)  # type: ignore[call-arg]
        info: dict[str, np.ndarray] = {
            "pose": pose,
            "velocity": velocity,
            "wheel_speed": wheel_speed,
            "wheel_torque": wheel_torque,
        }
        info["is_success"] = self.metrics[:, SUCCESS] > 0.0
        for key, column in self.term_columns.items():
            info[key] = columns[column - FIRST_TERM]
        for key, column in self.error_columns.items():
            info[key] = columns[column - FIRST_TERM]
        return info
