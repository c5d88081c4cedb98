"""Registration of every environment id, in one place."""

from __future__ import annotations

import gymnasium as gym

# id -> (entry point, vector entry point, max_episode_steps)
_SPECS: dict[str, tuple[str, str, int]] = {
    "Omni3GoToPose-v0": ("omni3_gym.envs:GoToPoseEnv", "omni3_gym.vector:GoToPoseVectorEnv", 500),
    "Omni3PathFollowing-v0": ("omni3_gym.envs:PathFollowingEnv", "omni3_gym.vector:PathFollowingVectorEnv", 3000),
    "Omni3GoToPoseGoal-v0": ("omni3_gym.envs:GoToPoseGoalEnv", "omni3_gym.vector:GoToPoseGoalVectorEnv", 200),
}

ENV_IDS: tuple[str, ...] = tuple(_SPECS)


def register_envs() -> None:
    for env_id, (entry_point, vector_entry_point, max_steps) in _SPECS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id, entry_point=entry_point, vector_entry_point=vector_entry_point, max_episode_steps=max_steps
            )
