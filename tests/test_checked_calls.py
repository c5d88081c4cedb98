"""The checked path: with ``OMNI3_GYM_CHECK_CALLS=1`` every call the package makes at a kernel's entry point is
checked against the types the entry was bound to (``jit.entry_point``), and a batch's physics validates its own
inputs. A call site that passed an array of another dtype or layout would otherwise read it wrongly without a
word; here every id runs so, single and vector, and gives the numbers of the unchecked path users run."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import omni3_gym
from omni3_gym.jit import CHECK_CALLS
from omni3_gym.sb3 import make_sb3_vec_env


def _rollout(env_id: str, num_envs: int, steps: int = 30) -> list[np.ndarray]:
    rng = np.random.default_rng(4)
    if num_envs == 1:
        env = gym.make(env_id)
        obs, _ = env.reset(seed=2)
        out = [np.concatenate([np.ravel(v) for v in (obs.values() if isinstance(obs, dict) else [obs])])]
        for _ in range(steps):
            obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
            flat = obs.values() if isinstance(obs, dict) else [obs]
            out.append(np.concatenate([*(np.ravel(v) for v in flat), [reward, terminated, truncated]]))
            if terminated or truncated:
                env.reset()
        return out
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=2)
    out = [np.concatenate([np.ravel(v) for v in (obs.values() if isinstance(obs, dict) else [obs])])]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = envs.step(rng.uniform(-1, 1, (num_envs, 3)).astype(np.float32))
        flat = obs.values() if isinstance(obs, dict) else [obs]
        out.append(np.concatenate([*(np.ravel(v) for v in flat), reward, terminated, truncated]))
    return out


@pytest.mark.parametrize("env_id", omni3_gym.ENV_IDS)
def test_every_id_runs_checked_with_the_numbers_of_the_unchecked_path(env_id, monkeypatch):
    monkeypatch.delenv(CHECK_CALLS, raising=False)
    unchecked = {n: _rollout(env_id, n) for n in (1, 5)}
    monkeypatch.setenv(CHECK_CALLS, "1")
    for n, rows in unchecked.items():
        for t, (checked_row, row) in enumerate(zip(_rollout(env_id, n), rows, strict=True)):
            np.testing.assert_array_equal(checked_row, row, err_msg=f"{env_id}, {n} env(s), step {t}")


def test_the_sb3_vec_env_runs_checked(monkeypatch):
    monkeypatch.setenv(CHECK_CALLS, "1")
    venv = make_sb3_vec_env("Omni3PathFollowingRealistic-v0", n_envs=4, seed=0)
    venv.reset()
    for _ in range(20):
        _, rewards, _, _ = venv.step(np.random.default_rng(0).uniform(-1, 1, (4, 3)).astype(np.float32))
    assert np.isfinite(rewards).all()
    venv.close()
