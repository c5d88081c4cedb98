"""A Stable-Baselines3 ``VecEnv`` over the batched robots.

SB3's own protocol: ``reset()`` returns observations only, ``step_wait`` returns
``dones = terminated | truncated`` and resets finished sub-envs at once, and each
sub-env's info dict carries ``terminal_observation`` (the last observation before
that reset) and ``TimeLimit.truncated``, as ``DummyVecEnv`` does. The physics,
the task, the time limit and the seeding are the native vector environment's
(``omni3_gym.envs.vector``), so both produce the same numbers.

Info dicts carry ``is_success`` and ``TimeLimit.truncated`` always, and the
further keys of the single env's ``info`` named in ``info_keys`` (building every
key for thousands of sub-envs each step would cost more than the physics).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from omni3_gym.envs.vector import Omni3VectorEnv, make_vector_env
from omni3_gym.params import is_integer


class Omni3SB3VecEnv(VecEnv):
    """SB3 VecEnv of ``num_envs`` robots; build it with ``make_sb3_vec_env``.

    Args:
        vector_env: the native vector environment whose batch it steps.
        info_keys: extra per-step info keys copied into every sub-env's info dict.
    """

    def __init__(self, vector_env: Omni3VectorEnv, info_keys: Sequence[str] = ()) -> None:
        self.native = vector_env
        known = set(vector_env.batch.term_columns) | set(vector_env.batch.error_columns)
        known |= {"pose", "velocity", "wheel_speed", "wheel_torque"}
        unknown = sorted(set(info_keys) - known)
        if unknown:
            raise ValueError(f"unknown info key(s) {unknown}; available: {sorted(known)}")
        self.info_keys = tuple(info_keys)
        super().__init__(vector_env.num_envs, vector_env.single_observation_space, vector_env.single_action_space)
        self._actions: np.ndarray | None = None

    # --- the SB3 protocol ---------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        native = self.native
        rows = np.arange(self.num_envs)
        native.seed_rows(list(self._seeds), rows)  # None keeps a sub-env's generator going
        options = self._options[0] if all(o == self._options[0] for o in self._options) else None
        if options is None:  # different options per sub-env: reset them one at a time
            for row in range(self.num_envs):
                options_row = native.task.check_options(self._options[row])
                native.batch.reset_rows([row], [native.rngs[row]], options_row)
        else:
            native.batch.reset_rows(rows, native.rngs, native.task.check_options(options))
        native.elapsed[:] = 0
        self.reset_infos = [{"is_success": False} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return native.batch.observation_rows()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        native, batch = self.native, self.native.batch
        batch.step(self._actions)
        native.elapsed += 1
        terminated = batch.terminated
        truncated = native.time_limit_reached()
        dones = terminated | truncated
        rewards = batch.rewards.astype(np.float32)
        success = batch.success
        time_limit = truncated & ~terminated
        # from Python lists: indexing an array for each of thousands of rows costs twice the dicts themselves
        infos: list[dict[str, Any]] = [
            {"is_success": s, "TimeLimit.truncated": t}
            for s, t in zip(success.tolist(), time_limit.tolist(), strict=True)
        ]
        if self.info_keys:
            arrays = batch.info_arrays()
            for key in self.info_keys:
                column = arrays[key]
                # a scalar per sub-env as a Python number, as the single env's info holds it; a (3,) row a view
                for info, value in zip(infos, column.tolist() if column.ndim == 1 else column, strict=True):
                    info[key] = value
        if dones.any():
            rows = np.flatnonzero(dones)
            terminal = batch.observation_rows(rows)
            for k, row in enumerate(rows.tolist()):
                infos[row]["terminal_observation"] = (
                    {key: value[k] for key, value in terminal.items()} if isinstance(terminal, dict) else terminal[k]
                )
            batch.reset_rows(rows, [native.rngs[i] for i in rows], {})
            native.elapsed[rows] = 0
        return batch.observation_rows(), rewards, dones, infos

    def close(self) -> None:
        self.native.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed sub-env ``i`` with ``seed + i`` at the next reset (SB3's protocol); ``seed`` must be an int."""
        if seed is not None and not is_integer(seed):
            raise TypeError(f"seed must be an int or None, got {type(seed).__name__} {seed!r}")
        return super().seed(None if seed is None else int(seed))

    def _get_indices(self, indices: VecEnvIndices) -> list[int]:
        """SB3's indices (None: all, an int, or a sequence), each checked against the number of sub-envs; a
        negative one counts from the end, as in ``DummyVecEnv``'s list of envs."""
        chosen = [int(i) for i in super()._get_indices(indices)]
        for i in chosen:
            if not -self.num_envs <= i < self.num_envs:
                raise IndexError(
                    f"indices: {i} is not a sub-environment (there are {self.num_envs}: 0 to {self.num_envs - 1})"
                )
        return [i % self.num_envs for i in chosen]

    # --- attributes and methods of the (identical) sub-environments ----------------------------
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.native, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """``Omni3VectorEnv.set_attr``: ``randomize`` for every sub-env from its next reset on; any other name is
        an error. Sub-environments share one configuration: only a value for all of them can be set."""
        if len(list(self._get_indices(indices))) != self.num_envs:
            raise ValueError("the sub-environments share one configuration; set_attr applies to all of them")
        self.native.set_attr(attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        method = getattr(self.native, method_name)
        result = method(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return [self.native.render_row(i) for i in range(self.num_envs)]


def make_sb3_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    monitor: bool = True,
    info_keys: Sequence[str] = (),
) -> VecEnv:
    """SB3 VecEnv of ``n_envs`` batched robots for a registered id, seeded ``seed + i`` per sub-env.

    With ``monitor`` (default) it is wrapped in ``VecMonitor`` so episode returns and lengths are logged.
    """
    if env_kwargs is not None and not isinstance(env_kwargs, Mapping):
        raise TypeError(f"env_kwargs must be a mapping of the env's arguments, got {type(env_kwargs).__name__}")
    native = make_vector_env(env_id, n_envs, **(env_kwargs or {}))
    venv: VecEnv = Omni3SB3VecEnv(native, info_keys=info_keys)
    if seed is not None:
        venv.seed(seed)
    if monitor:
        venv = VecMonitor(venv, info_keywords=("is_success",))
    return venv
