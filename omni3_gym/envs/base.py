"""The environment layer: composes a simulator and a task; owns spaces, seeding and rendering.

It computes no physics and no task quantity: the simulator steps the robot, the
task observes and scores it, both as batched compiled calls (here a batch of one).
"""

from __future__ import annotations

import collections
import dataclasses
import inspect
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from omni3_gym.codes import TERMINATED
from omni3_gym.envs.batch import RobotBatch
from omni3_gym.envs.configuration import EnvConfig, configure
from omni3_gym.physics.simulator import (
    DEFAULT_DT,
)
from omni3_gym.tasks.base import Task

TRAIL_LENGTH = 250  # positions kept for drawing the trail (5 s at the default dt)


DRIVE_OPTIONS = """\
    ``actuator`` ("ideal": torque ``tau_max a``; "dc_motor": duty cycle of the supply voltage on a DC
    motor per wheel; "wheel_velocity": wheel-speed setpoints tracked by a PI loop; "body_velocity":
    robot-frame twist setpoints, eq. 2.4), ``motor`` and ``controller`` (their parameters: setting one
    the drive does not read is an error), ``action_delay`` and ``observation_delay`` (whole steps,
    exact, shorter than the episode), ``action_history`` (the last k actions appended to the
    observation, most recent first), ``noise`` (``NoiseParams``), ``odometry`` (the observed pose
    dead-reckoned from encoders and gyro), ``calibrated`` (a calibrated robot: a preset's
    name, ``real.presets``, a preset file of your own calibration or its ``ParameterSet``; its robot,
    motor and speed loop, the slip contact stepped at ``fidelity``, "fast" or "reference"),
    ``randomize`` (a preset or a mapping of parameter names to distributions, drawn at every reset; a
    preset leaves out what the drive lacks, and its absolute ranges on what is set beside it),
    ``num_threads``. Observations use the measured state; reward, success and ``info`` the true one.
    With a non-ideal drive ``info`` adds
    ``motor_voltage`` (V) and ``motor_current`` (A), with sensing ``measured_pose``, and the reset info
    of a randomised env ``parameters``."""
"""The section "Drive, latency, sensing, randomisation" of every env's docstring, where it says
``{drive_options}``: the options are the base class's, so they are written once."""

ACTION_SPACE = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
"""Every env's action: one entry per wheel, scaled by the drive."""


class BatchFrames:
    """Draws one row of a batch (a single env's, or a vector env's) in a configuration's render mode; the window
    or surface is made on the first frame."""

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self._renderer: Any = None

    def draw(self, batch: RobotBatch, row: int, trail: Any) -> np.ndarray | None:
        from omni3_gym.envs.rendering import Renderer

        config = self.config
        if self._renderer is None:
            self._renderer = Renderer(config.render_size, str(config.render_mode), 1.0 / config.dt)
        frame = self._renderer.draw(
            params=config.params,
            state=batch.state[row],
            torque=batch.torque[row],
            targets=config.task.render_targets(batch.buffers, row),
            trail=trail,
            half_width=config.task.view_bounds(batch.buffers, row),
        )
        return frame if config.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_renderer": None}  # a window or surface does not travel; it is made again


class Omni3Env(gym.Env):
    """Base of the robot's environments; see each registered environment for its documentation."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": round(1 / DEFAULT_DT)}  # noqa: RUF012
    task_class: ClassVar[type[Task]]
    default_time_limit: ClassVar[float]
    """Episode length in seconds when ``time_limit`` is not given."""
    _spec: EnvSpec | None = None  # what ``gym.make`` sets as ``spec``

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__doc__ and "{drive_options}" in cls.__doc__:
            cls.__doc__ = cls.__doc__.replace("    {drive_options}", DRIVE_OPTIONS)

    def __init__(self, **kwargs: Any) -> None:
        # the arguments are ``configure``'s, which resolves and checks them (``__init__.__signature__`` below)
        config = configure(self.task_class, self.default_time_limit, type(self).__name__, **kwargs)
        self.config = config
        self.simulator, self.task, self.params = config.simulator, config.task, config.params
        self.parameters, self.randomization, self.odometry = config.parameters, config.randomization, config.odometry
        self.time_limit, self.max_episode_steps = config.time_limit, config.max_episode_steps
        self.render_mode, self.render_size = config.render_mode, config.render_size
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / config.dt}
        self.action_space = ACTION_SPACE
        self.observation_space = config.observation_space()
        self._batch = RobotBatch(config, 1)
        self._row0 = np.zeros(1, dtype=np.int64)
        self._make_row_views()
        self._trail: collections.deque[tuple[float, float]] = collections.deque(maxlen=TRAIL_LENGTH)
        self._frames = BatchFrames(config)

    @property  # type: ignore[override]
    def spec(self) -> EnvSpec | None:
        """The ``EnvSpec`` ``gym.make`` gave, with ``max_episode_steps`` this env's own limit where the spec has
        none (the registrations carry none: the limit is in seconds, ``time_limit``), so that wrappers that read
        it (``TimeAwareObservation``) see the step at which this env truncates. ``gym.make`` adds no
        ``TimeLimit`` from it; one made again from this spec truncates at the same step as the env."""
        spec = self._spec
        if spec is not None and spec.max_episode_steps is None and self.max_episode_steps is not None:
            return dataclasses.replace(spec, max_episode_steps=self.max_episode_steps)
        return spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        self._spec = value

    # --- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        self._batch.reset_rows(self._row0, (self.np_random,), self.task.check_options(options))
        self._elapsed = 0
        self._trail.clear()
        self._trail.append((self._batch.state[0, 0], self._batch.state[0, 1]))
        if self.render_mode == "human":
            self.render()
        info = self._info()
        if self.randomization:
            info["parameters"] = self.drawn_parameters
        return self._observation(), info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        self._batch.step(action)
        self._elapsed += 1
        m = self._metrics
        if self.render_mode is not None:
            self._trail.append((self._batch.state[0, 0], self._batch.state[0, 1]))
            if self.render_mode == "human":
                self.render()
        truncated = self.max_episode_steps is not None and self._elapsed >= self.max_episode_steps
        return self._observation(), float(m[0]), bool(m[TERMINATED]), truncated, self._info()

    def _make_row_views(self) -> None:
        """Views of the batch's observation row (a dict of them for a dict observation) and metrics row, made once:
        a step reads them."""
        obs = self._batch.obs
        self._observed = {key: value[0] for key, value in obs.items()} if isinstance(obs, dict) else obs[0]
        self._metrics = self._batch.metrics[0]

    def _observation(self) -> Any:
        observed = self._observed
        if isinstance(observed, dict):
            return {key: value.copy() for key, value in observed.items()}
        return observed.copy()

    def _info(self) -> dict[str, Any]:
        return self._batch.single_info()

    # --- state access for evaluation and tests ------------------------------------------------
    @property
    def batch(self) -> RobotBatch:
        """The batch of one robot behind this env (state, task buffers, metrics); read, do not write."""
        return self._batch

    @property
    def state(self) -> np.ndarray:
        """A copy of the simulator state (9,): pose, world velocity, wheel angles."""
        return self._batch.state[0].copy()

    @property
    def dt(self) -> float:
        """The control period, s."""
        return self.simulator.dt

    @property
    def drawn_parameters(self) -> dict[str, float]:
        """This episode's randomised parameters by name (``randomize=``); empty without randomisation."""
        return {name: float(value[0]) for name, value in self._batch.drawn_parameters().items()}

    @property
    def robot_row(self) -> np.ndarray:
        """A copy of this episode's parameter row (N_COLUMNS,), ``params.Col`` names its entries."""
        return self._batch.table[0].copy()

    @property
    def task_buffers(self) -> dict[str, np.ndarray]:
        """The task's per-episode arrays (a batch of one), read-only views for controllers and evaluation."""
        out = {}
        for key, value in self._batch.buffers.items():
            view = value.view()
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
        return self.render_row(self._batch, 0, self._trail)

    def render_row(self, batch: RobotBatch, row: int, trail: Any) -> np.ndarray | None:
        """Draw environment ``row`` of ``batch`` (this env's own, or a vector env's) in this env's render mode."""
        return self._frames.draw(batch, row, trail)

    def close(self) -> None:
        self._frames.close()
        self.simulator.close()

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._make_row_views()  # a copied view is a copy: views of the copy's own batch


def _keyword_signature() -> inspect.Signature:
    """``Omni3Env.__init__``'s signature: ``configure``'s keyword arguments (what ``help`` and ``inspect`` show)."""
    taken = list(inspect.signature(configure).parameters.values())[3:]  # after task_class, default_time_limit, owner
    return inspect.Signature([inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD), *taken])


Omni3Env.__init__.__signature__ = _keyword_signature()  # type: ignore[attr-defined]


class GoalRewards:
    """``compute_reward``, ``compute_terminated`` and ``compute_truncated`` of a goal-conditioned task (dict
    observations, for HER's replay buffers), for the single and the vector env alike."""

    task: Any  # a task with ``reward_and_success(achieved_goal, desired_goal)``

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """Reward from goals (..., goal size); a float for one pair, an array for a batch. ``info`` is unused."""
        reward, _ = self.task.reward_and_success(achieved_goal, desired_goal)
        return float(reward) if np.ndim(reward) == 0 else reward.astype(np.float32)

    def compute_terminated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """Gymnasium-Robotics' ``GoalEnv`` termination from goals (..., goal size): never (no state of these
        tasks is terminal, success included); a bool for one pair, a bool array for a batch."""
        return self._never(achieved_goal, desired_goal)

    def compute_truncated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """Gymnasium-Robotics' ``GoalEnv`` truncation from goals: never; the time limit, which the goals do not
        hold, truncates the episode in ``step``."""
        return self._never(achieved_goal, desired_goal)

    def _never(self, achieved_goal: Any, desired_goal: Any) -> Any:
        _, success = self.task.reward_and_success(achieved_goal, desired_goal)  # checks the goals' shapes
        return False if np.ndim(success) == 0 else np.zeros_like(success)


class GoalConditionedEnv(GoalRewards, Omni3Env):
    """Base of the goal-conditioned envs (dict observations for HER): the task's goal-only reward."""
