"""Observations from a real robot's measurements, for a policy exported by ``train/export.py``.

``Observer`` computes, with the task's own compiled code, the observation the env would give for a
measured state, so that an exported policy sees on the robot what it saw in training::

    observer = Observer("Omni3GoToPoseRealistic-v0")
    observer.reset(goal=[1.0, 0.5, 0.0])            # the task's reset options: goal (and start pose)
    obs = observer(pose, velocity, wheel_speeds)     # (D,) float32, or the dict of the goal-conditioned env
    twist = observer.twist(action)                   # body_velocity drive: (vx, vy, omega) to send

``pose`` is (x m, y m, theta rad) in the task's world frame, ``velocity`` the world-frame
(x_dot, y_dot m/s, theta_dot rad/s), ``wheel_speeds`` the three wheels' speeds psi_dot in rad/s at the
wheel (eq. 2.7's sign and numbering). The env's noise, delay and randomisation are not applied:
the measurements are the robot's own. Where the env observes its last actions (``action_history``, as the
``...Realistic-v1`` ids do), the observer keeps the actions given to ``twist`` or ``command``: give it each action
sent, once, between two observations.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np

from omni3_gym.codes import RESET, STEP
from omni3_gym.envs.action_history import record_actions, with_history_buffer
from omni3_gym.sensing.sensors import MEASUREMENT_SIZE
from omni3_gym.shapes import real_array

_GOAL_TASKS = ("go_to_pose", "go_to_pose_goal")


def _finite_vector(name: str, value: Any) -> np.ndarray:
    array = real_array(name, value, "(3,)")
    if array.shape != (3,):
        raise ValueError(f"{name} must have 3 entries, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


class Observer:
    """The observation of env ``env_id`` (with ``env_kwargs``, e.g. a run's config's ``env.kwargs``)
    for measured states of a real robot; see the module docstring."""

    def __init__(self, env_id: str, **env_kwargs: Any) -> None:
        import gymnasium as gym

        self._env: Any = cast(Any, gym.make(env_id, **env_kwargs).unwrapped)  # the package's own env class
        self.task = self._env.task
        if self.task.name not in _GOAL_TASKS:
            navigation = self.task.name.startswith("navigation")
            keeps = "a range scan of obstacles the env keeps" if navigation else "a path the env keeps"
            raise ValueError(
                f"Observer builds go-to-pose observations ({', '.join(_GOAL_TASKS)}); {env_id} is a "
                f"{self.task.name} task, whose observation holds {keeps}"
            )
        self.env_id = env_id
        batch = self._env._batch
        self._table = batch.nominal_row.reshape(1, -1)  # the nominal robot: no randomisation on a real one
        self._radius = float(self._env.params.r)
        self._buffers: dict[str, np.ndarray] | None = None
        self._history = int(self._env.config.action_history)
        self._obs = with_history_buffer(self.task.new_observation(1), self._history)
        self._sent: np.ndarray | None = None  # the action sent since the last observation, clipped (1, 3)
        self._metrics = np.zeros((1, self.task.metric_size))
        self._measured = np.zeros((1, MEASUREMENT_SIZE))
        self._action = np.zeros((1, 3))
        self._first = True

    @classmethod
    def from_export(cls, report: str | Path) -> Observer:
        """The observer of an exported policy, from the JSON report ``train/export.py`` writes beside it
        (``policy.onnx.json``: the run's env id and arguments)."""
        import json

        values = json.loads(Path(report).read_text())
        return cls(values["env_id"], **values.get("env_kwargs", {}))

    @property
    def drive(self) -> str:
        """The env's drive (``actuator``): ``body_velocity`` takes ``twist(action)``, the others ``command(action)``."""
        return str(self._env._batch.drive.name)

    def reset(self, goal: Any, pose: Any = (0.0, 0.0, 0.0), **options: Any) -> None:
        """Start an episode towards ``goal`` (x, y, theta) from ``pose``: the env's reset options."""
        given: Mapping[str, Any] = {"goal": list(_finite_vector("goal", goal)),
                                    "pose": list(_finite_vector("pose", pose)), **options}  # fmt: skip
        self._env.reset(seed=0, options=dict(given))
        self._buffers = {key: value.copy() for key, value in self._env._batch.buffers.items()}
        self._first = True
        self._sent = None

    def __call__(self, pose: Any, velocity: Any, wheel_speeds: Any) -> Any:
        if self._buffers is None:
            raise RuntimeError("call reset(goal=...) first: the observation is relative to the goal")
        measured = self._measured
        measured[0, 0:3] = _finite_vector("pose", pose)
        measured[0, 3:6] = _finite_vector("velocity", velocity)
        measured[0, 6:9] = self._radius * _finite_vector("wheel_speeds", wheel_speeds)  # rim speeds, m/s
        state = measured.copy()  # scored only; the observation reads ``measured``
        mode = np.array([RESET if self._first else STEP], dtype=np.int8)
        if self._history and not self._first and self._sent is None:
            raise RuntimeError(
                f"{self.env_id} observes its last {self._history} actions: give each action sent to twist() or "
                "command() before the next observation"
            )
        self.task.evaluate(state, measured, self._action, self._table, self._buffers, mode, self._obs, self._metrics)
        record_actions(self._obs, self._history, self._sent if self._sent is not None else self._action, mode)
        self._first, self._sent = False, None
        if isinstance(self._obs, dict):
            return {key: value[0].copy() for key, value in self._obs.items()}
        return self._obs[0].copy()

    def command(self, action: Any) -> np.ndarray:
        """The drive's wheel commands (3,) for ``action`` (3,), clipped to [-1, 1] as the env clips it, by
        the env's own kernel: N·m (``ideal``), V (``dc_motor``), rad/s at the wheel (``wheel_velocity``;
        ``body_velocity``: the twist's wheel speeds by eq. 2.4)."""
        from omni3_gym.actuators.drives import action_to_command

        a = _finite_vector("action", action).reshape(1, 3)
        clipped, command = np.zeros((1, 3)), np.zeros((1, 3))
        action_to_command(self._env._batch.drive)(a, self._table, clipped, command)
        self._sent = clipped
        return command[0]

    def twist(self, action: Any) -> np.ndarray:
        """The body-velocity drive's setpoint (vx m/s, vy m/s, omega rad/s) in the robot frame for ``action``
        (3,), clipped to [-1, 1]: what a Robotino's omnidrive takes."""
        from omni3_gym.params import Col

        if self._env._batch.drive.name != "body_velocity":
            raise ValueError(
                f"twist() is for the body_velocity drive; {self.env_id} drives {self._env._batch.drive.name}"
            )
        a = np.clip(_finite_vector("action", action), -1.0, 1.0)
        self._sent = a.reshape(1, 3)
        row = self._table[0]
        return a * np.array([row[Col.max_body_speed], row[Col.max_body_speed], row[Col.max_yaw_rate]])

    def close(self) -> None:
        self._env.close()
