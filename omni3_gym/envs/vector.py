"""Native Gymnasium vector environments: N robots stepped as one array computation.

Registered as each id's ``vector_entry_point``::

    envs = gym.make_vec("Omni3GoToPose-v0", num_envs=1024, vectorization_mode="vector_entry_point")

The physics and the task are the single environment's own (``RobotBatch``); this
class adds the time limit and Gymnasium 1.x NEXT_STEP autoreset: the step after
an episode ends ignores that sub-env's action, resets it and returns the reset
observation with reward 0 and both flags false. ``reset(seed=s)`` seeds sub-env
``i`` with ``s + i``, so it plays the episodes of a single env seeded ``s + i``. A step
before every sub-env has had a reset raises ``gymnasium.error.ResetNeeded``.
"""

from __future__ import annotations

import collections
from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from omni3_gym.envs import GoToPoseEnv, GoToPoseGoalEnv, NavigationEnv, NavigationGoalEnv, PathFollowingEnv
from omni3_gym.envs.base import ACTION_SPACE, TRAIL_LENGTH, BatchFrames, GoalRewards, Omni3Env
from omni3_gym.envs.batch import RobotBatch
from omni3_gym.envs.configuration import configure
from omni3_gym.params import RobotParams, is_integer
from omni3_gym.tasks.base import Task


class Omni3VectorEnv(VectorEnv):
    """N sub-environments of one registered environment class, batched.

    Args:
        num_envs: number of sub-environments.
        max_episode_steps: a limit in steps on top of the env's ``time_limit`` (seconds): an episode ends
            at the earlier of the two, as ``gym.make(id, max_episode_steps=N)`` does for the single env.
        render_index: the sub-environment ``render()`` draws.
        **env_kwargs: the single environment's arguments (``robot``, ``dt``, task options, ``render_mode``...).
    """

    env_class: ClassVar[type[Omni3Env]]
    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": ["human", "rgb_array"],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self, num_envs: int, *, max_episode_steps: int | None = None, render_index: int = 0, **env_kwargs: Any
    ) -> None:
        single = self.env_class
        config = configure(single.task_class, single.default_time_limit, single.__name__, **env_kwargs)
        self.config = config = config.with_step_limit(max_episode_steps)
        self._env_kwargs, self._max_episode_steps = dict(env_kwargs), max_episode_steps
        self.batch = RobotBatch(config, num_envs)
        self.num_envs = self.batch.n
        self.max_episode_steps = config.max_episode_steps
        if not 0 <= render_index < self.num_envs:
            raise ValueError(f"render_index must be in [0, {self.num_envs}), got {render_index!r}")
        self.render_index = render_index
        self.render_mode = config.render_mode
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / config.dt}
        self.single_observation_space = config.observation_space()
        self.single_action_space = ACTION_SPACE
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self.elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self.autoreset = np.zeros(self.num_envs, dtype=bool)
        self._mask_names: tuple[str, ...] | None = None  # of the info's keys (``_info``)
        self._trail: collections.deque[tuple[float, float]] = collections.deque(maxlen=TRAIL_LENGTH)
        self._frames = BatchFrames(config)

    SETTABLE = ("randomize",)
    """What ``set_attr`` changes: the randomisation (each sub-env draws from it at its next reset)."""

    def set_attr(self, name: str, values: Any) -> None:
        """Change ``randomize`` for every sub-env, from each one's next reset on (a curriculum's change between
        episodes): ``values`` is the new ``randomize=`` (a preset name, a mapping, None), or a list of one per
        sub-env, all equal. It is checked as the env's own argument is. Every other setting is fixed once the env
        is made (the physics, the task and the buffers are built from it): a ValueError names it."""
        if name not in self.SETTABLE:
            raise ValueError(
                f"set_attr changes {list(self.SETTABLE)} (drawn at each sub-env's next reset); {name!r} is fixed "
                f"once the env is made: make a new env with {name}=..."
            )
        if isinstance(values, (list, tuple)):
            if len(values) != self.num_envs or any(value != values[0] for value in values):
                raise ValueError(
                    f"set_attr({name!r}, values): the sub-envs share one configuration, so values must be one value "
                    f"or {self.num_envs} equal ones"
                )
            values = values[0]
        single = self.env_class
        kwargs = {**self._env_kwargs, name: values}
        config = configure(single.task_class, single.default_time_limit, single.__name__, **kwargs)
        self.batch.use_randomization(config.with_step_limit(self._max_episode_steps))
        self._env_kwargs = kwargs
        self.config = self.batch.config

    @property
    def params(self) -> RobotParams:
        """The nominal robot."""
        return self.config.params

    @property
    def task(self) -> Task:
        return self.config.task

    @property
    def dt(self) -> float:
        """The control period, s."""
        return self.config.dt

    @property
    def drawn_parameters(self) -> dict[str, np.ndarray]:
        """Each sub-env's randomised parameters in its current episode, by name: (N,) arrays."""
        return self.batch.drawn_parameters()

    def seed_rows(self, seed: int | list[int | None] | None, rows: np.ndarray) -> None:
        """Give sub-env ``rows[k]`` the generator a single env gets from ``reset(seed=seed + rows[k])``."""
        if seed is None:
            return
        expected = f"an int, None, or a list of {self.num_envs} ints (None keeps a sub-env's generator)"
        if is_integer(seed):
            seeds: list[int | None] = [int(seed) + int(i) for i in rows]
        else:
            if not isinstance(seed, (list, tuple, np.ndarray)):
                raise TypeError(f"seed must be {expected}, got {type(seed).__name__} {seed!r}")
            if len(seed) != self.num_envs:
                raise ValueError(f"seed must be {expected}, got a list of {len(seed)}")
            for k, entry in enumerate(seed):
                if entry is not None and not is_integer(entry):
                    raise TypeError(f"seed[{k}] must be an int or None, got {type(entry).__name__} {entry!r}")
            given = [None if entry is None else int(entry) for entry in seed]
            seeds = [given[int(i)] for i in rows]
        for i, s in zip(rows, seeds, strict=True):
            if s is not None:
                self.rngs[int(i)] = seeding.np_random(s)[0]

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset all sub-envs, or those in ``options["reset_mask"]`` (N bools); other options go to each reset."""
        super().reset(seed=int(seed) if is_integer(seed) else None)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            rows = np.arange(self.num_envs)
        else:
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must be {self.num_envs} booleans, got shape {mask.shape}")
            rows = np.flatnonzero(mask)
        self.seed_rows(seed, rows)
        self.batch.reset_rows(rows, [self.rngs[i] for i in rows], self.task.check_options(options))
        self.elapsed[rows] = 0
        self.autoreset[rows] = False
        if self.render_index in rows:
            self._trail.clear()
        self._record_trail()
        return self.batch.observation_rows(), self._info()

    def step(self, actions: Any):
        resetting = self.autoreset
        if resetting.any():
            active = ~resetting
            rows = np.flatnonzero(resetting)
            self.batch.step_and_reset(actions, active, rows, [self.rngs[i] for i in rows])
            self.elapsed[active] += 1
            self.elapsed[rows] = 0
            if self.render_index in rows:
                self._trail.clear()
        else:
            active = None
            self.batch.step(actions)
            self.elapsed += 1
        terminated = self.batch.terminated  # zero for the rows just reset
        truncated = self.time_limit_reached()
        if active is not None:
            truncated &= active
        self.autoreset = terminated | truncated
        self._record_trail()
        return self.batch.observation_rows(), self.batch.rewards.copy(), terminated, truncated, self._info()

    def time_limit_reached(self) -> np.ndarray:
        """(N,) bool: the sub-envs whose episode has run ``max_episode_steps`` steps (the env's time limit,
        or the ``max_episode_steps`` given if shorter)."""
        if self.max_episode_steps is None:
            return np.zeros(self.num_envs, dtype=bool)
        return self.elapsed >= self.max_episode_steps

    def _info(self) -> dict[str, Any]:
        info: dict[str, Any] = self.batch.info_arrays()
        # every key is present for every sub-env; Gymnasium marks presence with "_key" masks
        masks = np.ones((len(info), self.num_envs), dtype=bool)  # one allocation; each key gets its row
        if self._mask_names is None:  # a batch's info has the same keys at every step: their masks' names, once
            self._mask_names = tuple(f"_{key}" for key in info)
        info.update(zip(self._mask_names, masks, strict=True))
        return info

    def _record_trail(self) -> None:
        if self.render_mode is not None:
            state = self.batch.state[self.render_index]
            self._trail.append((state[0], state[1]))

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """Draw sub-env ``render_index``: one frame in ``rgb_array`` mode (not a tuple of all sub-envs).

        Drawing thousands of sub-envs each step is never what a user of a batched env wants;
        choose the one to watch with ``render_index``.
        """
        if self.render_mode is None:
            return None
        return self.render_row(self.render_index, self._trail)

    def render_row(self, row: int, trail: Any = ()) -> np.ndarray | None:
        """Draw sub-env ``row`` in the render mode (an SB3 VecEnv's ``get_images`` draws each)."""
        return self._frames.draw(self.batch, row, trail)

    def close_extras(self, **kwargs: Any) -> None:
        self._frames.close()
        self.config.simulator.close()


def make_vector_env(env_id: str, num_envs: int, **env_kwargs: Any) -> Omni3VectorEnv:
    """The native vector env of a registered id (``gym.make_vec`` with ``vector_entry_point``), typed."""
    import gymnasium as gym

    from omni3_gym.registration import ENV_IDS

    try:
        envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **env_kwargs)
    except gym.error.UnregisteredEnv as error:  # an unknown name or version: say which ids there are
        raise ValueError(f"unknown environment id {env_id!r} ({error}); omni3_gym's ids: {list(ENV_IDS)}") from None
    if not isinstance(envs, Omni3VectorEnv):
        raise ValueError(f"{env_id!r} is not an omni3_gym environment")
    return envs


class GoToPoseVectorEnv(Omni3VectorEnv):
    """Batched ``Omni3GoToPose-v0``; see ``omni3_gym.envs.GoToPoseEnv``."""

    env_class = GoToPoseEnv


class PathFollowingVectorEnv(Omni3VectorEnv):
    """Batched ``Omni3PathFollowing-v0``; see ``omni3_gym.envs.PathFollowingEnv``."""

    env_class = PathFollowingEnv


class GoalConditionedVectorEnv(GoalRewards, Omni3VectorEnv):
    """A batched goal-conditioned env: its task's ``compute_reward``, for HER's replay buffers."""


class GoToPoseGoalVectorEnv(GoalConditionedVectorEnv):
    """Batched ``Omni3GoToPoseGoal-v0``; see ``omni3_gym.envs.GoToPoseGoalEnv``."""

    env_class = GoToPoseGoalEnv


class NavigationVectorEnv(Omni3VectorEnv):
    """Batched ``Omni3Navigation-v0``; see ``omni3_gym.envs.NavigationEnv``."""

    env_class = NavigationEnv


class NavigationGoalVectorEnv(GoalConditionedVectorEnv):
    """Batched ``Omni3NavigationGoal-v0``; see ``omni3_gym.envs.NavigationGoalEnv``."""

    env_class = NavigationGoalEnv
