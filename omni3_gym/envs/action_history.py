"""The last actions in the observation (``action_history=k``).

With delayed actions the state alone does not say what happens next: the actions sent but not yet applied
do. ``action_history=k`` appends the last ``k`` actions the policy sent (clipped to [-1, 1], the most recent
first, zero before the episode has them) to the task's observation: ``3 k`` entries after the task's own,
in the ``"observation"`` entry of a goal-conditioned task's dict.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from omni3_gym.codes import RESET, STEP


def check_action_history(value: Any) -> int:
    """``action_history`` as an int >= 0, or a ValueError that names it."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"action_history must be a whole number of actions >= 0, got {value!r}")
    return int(value)


def _observation_part(value: Any) -> Any:
    """The part of an observation (space or array) that the history extends: the array, or a dict's
    ``"observation"``."""
    return value["observation"] if isinstance(value, (dict, spaces.Dict)) else value


def with_history_space(space: spaces.Space, k: int) -> spaces.Space:
    """The task's observation space with ``3 k`` entries in [-1, 1] appended."""
    if k == 0:
        return space
    part = _observation_part(space)
    assert isinstance(part, spaces.Box)
    ones = np.ones(3 * k, dtype=np.float32)
    box = spaces.Box(np.concatenate([part.low, -ones]), np.concatenate([part.high, ones]), dtype=np.float32)
    if isinstance(space, spaces.Dict):
        return spaces.Dict({**space.spaces, "observation": box})
    return box


def with_history_buffer(obs: Any, k: int) -> Any:
    """The task's observation buffer (N, D) (or a dict holding one) with ``3 k`` zero columns appended."""
    if k == 0:
        return obs
    part = _observation_part(obs)
    wider = np.zeros((part.shape[0], part.shape[1] + 3 * k), dtype=part.dtype)
    return {**obs, "observation": wider} if isinstance(obs, dict) else wider


def record_actions(obs: Any, k: int, action: np.ndarray, mode: np.ndarray) -> None:
    """After the task observed the rows ``mode`` marks (N,): a ``STEP`` row's history moves back by one action
    and takes ``action`` (N, 3) first; a ``RESET`` row's is zero."""
    if k == 0:
        return
    history = _observation_part(obs)[:, -3 * k :]
    stepped = mode == STEP
    if stepped.all():
        history[:, 3:] = history[:, :-3].copy()
        history[:, :3] = action
        return
    rows = np.flatnonzero(stepped)
    if rows.size:
        history[rows, 3:] = history[rows, :-3]
        history[rows, :3] = action[rows]
    history[mode == RESET] = 0.0
