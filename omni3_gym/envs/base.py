"""The environment layer: composes a simulator and a task; owns spaces, seeding and rendering.

It computes no physics and no task quantity: the simulator steps the robot, the
task observes and scores it, both as batched compiled calls (here a batch of one).
"""

from __future__ import annotations

import collections
import inspect
import math
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numba as nb
import numpy as np
from gymnasium import spaces

from omni3_gym import kernels
from omni3_gym.simulator import DEFAULT_DT, DEFAULT_FRICTION_ITERATIONS, DEFAULT_INTEGRATOR, DEFAULT_SUBSTEPS, Simulator
from omni3_gym.tasks.base import FIRST_TERM, SUCCESS, TERMINATED, Task

TRAIL_LENGTH = 250  # positions kept for drawing the trail (5 s at the default dt)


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


def as_action_batch(action: Any, n: int) -> np.ndarray:
    """Actions as a float64 (n, 3) array, or a ValueError that says what is wrong."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape == (3,) and n == 1:
        return a.reshape(1, 3)
    if a.shape != (n, 3):
        expected = "(3,)" if n == 1 else f"({n}, 3)"
        raise ValueError(f"action must have shape {expected} (one entry per wheel), got {a.shape}")
    return a


def raise_bad_action(action: np.ndarray, flat_index: int, batched: bool) -> None:
    row, wheel = divmod(flat_index, 3)
    where = f"action[{row}, {wheel}]" if batched else f"action[{wheel}]"
    raise ValueError(f"{where} (wheel {wheel + 1}) is not finite: {float(action[row, wheel])!r}")


def split_task_kwargs(task_class: type[Task], kwargs: dict[str, Any], owner: str) -> dict[str, Any]:
    """The keyword arguments the task accepts; any other name raises a TypeError naming it."""
    accepted = set(inspect.signature(task_class.__init__).parameters) - {"self", "params", "dt"}
    unknown = sorted(set(kwargs) - accepted)
    if unknown:
        raise TypeError(f"{owner} got unknown argument(s) {unknown}; task arguments: {sorted(accepted)}")
    return kwargs


class Omni3Env(gym.Env):
    """Base of the robot's environments; see each registered environment for its documentation."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": round(1 / DEFAULT_DT)}  # noqa: RUF012
    task_class: ClassVar[type[Task]]

    def __init__(
        self,
        *,
        robot: Any = None,
        dt: float = DEFAULT_DT,
        substeps: int = DEFAULT_SUBSTEPS,
        integrator: str = DEFAULT_INTEGRATOR,
        friction_iterations: int = DEFAULT_FRICTION_ITERATIONS,
        render_mode: str | None = None,
        render_size: int = 512,
        **task_kwargs: Any,
    ) -> None:
        self.simulator = Simulator(robot, dt, substeps, integrator, friction_iterations)
        self.params = self.simulator.params
        self.task = self.task_class(
            self.params, self.simulator.dt, **split_task_kwargs(self.task_class, task_kwargs, type(self).__name__)
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if isinstance(render_size, bool) or not isinstance(render_size, int) or render_size < 64:
            raise ValueError(f"render_size must be an integer >= 64 (pixels), got {render_size!r}")
        self.render_mode = render_mode
        self.render_size = render_size
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.simulator.dt}
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.observation_space = self.task.observation_space()
        self._state = np.zeros((1, 9))
        self._buffers = self.task.new_buffers(1)
        self._obs = self.task.new_observation(1)
        self._metrics = np.zeros((1, self.task.metric_size))
        self._action = np.zeros((1, 3))
        self._torque = np.zeros((1, 3))
        self._wheel_speed = np.zeros((1, 3))
        self._stepping = np.zeros(1, dtype=bool)
        self._resetting = np.ones(1, dtype=bool)
        self._kp = self.params.kernel_array()
        names = self.task.term_names
        self._term_keys = tuple((f"reward_{name}", FIRST_TERM + k) for k, name in enumerate(names))
        self._error_keys = tuple((name, FIRST_TERM + len(names) + k) for k, name in enumerate(self.task.error_names))
        self._trail: collections.deque[tuple[float, float]] = collections.deque(maxlen=TRAIL_LENGTH)
        self._renderer: Any = None

    # --- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(self.task.check_options(options))
        start = self.task.reset_row(self.np_random, self._buffers, 0, options)
        self._state[0] = start
        self._action[:] = 0.0
        self._torque[:] = 0.0
        self.task.evaluate(self._state, self._action, self._buffers, self._resetting, self._obs, self._metrics)
        self._trail.clear()
        self._trail.append((start[0], start[1]))
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        a = as_action_batch(action, 1)
        bad = action_to_torque(a, self.params.tau_max, self._action, self._torque)
        if bad >= 0:
            raise_bad_action(a, bad, batched=False)
        self.simulator.step_inplace(self._state, self._torque)
        self.task.evaluate(self._state, self._action, self._buffers, self._stepping, self._obs, self._metrics)
        m = self._metrics[0]
        if self.render_mode is not None:
            self._trail.append((self._state[0, 0], self._state[0, 1]))
            if self.render_mode == "human":
                self.render()
        return self._observation(), float(m[0]), bool(m[TERMINATED]), False, self._info()

    def _observation(self) -> Any:
        if isinstance(self._obs, dict):
            return {key: value[0].copy() for key, value in self._obs.items()}
        return self._obs[0].copy()

    def _info(self) -> dict[str, Any]:
        s = self._state[0]
        m = self._metrics[0]
        kernels.wheel_rates_batch(self._kp, self._state, self._wheel_speed)
        info: dict[str, Any] = {
            "pose": s[0:3].copy(),
            "velocity": s[3:6].copy(),
            "wheel_speed": self._wheel_speed[0].copy(),
            "wheel_torque": self._torque[0].copy(),
            "is_success": bool(m[SUCCESS]),
        }
        for key, column in self._term_keys:
            info[key] = float(m[column])
        for key, column in self._error_keys:
            info[key] = float(m[column])
        return info

    # --- state access for evaluation and tests ------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """A copy of the simulator state (9,): pose, world velocity, wheel angles."""
        return self._state[0].copy()

    @property
    def targets(self) -> dict[str, np.ndarray]:
        """The task's target of the current episode (``goal`` (3,) or ``path`` (P, 2))."""
        return self.task.render_targets(self._buffers, 0)

    @property
    def task_buffers(self) -> dict[str, np.ndarray]:
        """The task's per-episode arrays (row 0), read-only views for controllers and evaluation."""
        out = {}
        for key, value in self._buffers.items():
            view = value[0:1].view()
            view.flags.writeable = False
            out[key] = view
        return out

    # --- rendering ----------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or 'human' to gym.make"
            )
            return None
        from omni3_gym.rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.render_size, self.render_mode, self.metadata["render_fps"])
        frame = self._renderer.draw(
            params=self.params,
            state=self._state[0],
            torque=self._torque[0],
            targets=self.task.render_targets(self._buffers, 0),
            trail=self._trail,
            half_width=self.task.view_bounds(self._buffers, 0),
        )
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a window or surface does not travel; it is made again on render()
        return state
