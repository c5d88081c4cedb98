"""Random rollouts of vector envs that check every output stays finite."""

import numpy as np


def random_rollout_counts(envs, steps: int, seed: int = 0) -> tuple[int, int]:
    """Step ``envs`` (a native vector env, reset here) ``steps`` times under uniform random actions; raise on
    the first non-finite observation, reward or info entry. Returns (episodes ended, steps in collision)."""
    n = envs.num_envs
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    ends = collisions = 0
    for t in range(steps):
        obs, reward, terminated, truncated, info = envs.step(rng.uniform(-1, 1, (n, 3)).astype(np.float32))
        leaves = list(obs.values()) if isinstance(obs, dict) else [obs]
        leaves += [reward] + [value for key, value in info.items() if not key.startswith("_")]
        for leaf in leaves:
            if not np.all(np.isfinite(leaf)):
                raise AssertionError(f"non-finite output at step {t}")
        ends += int(np.sum(terminated | truncated))
        if "collision" in info:
            collisions += int(np.sum(info["collision"] > 0))
    return ends, collisions
