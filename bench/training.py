"""SB3 PPO's training speed on go-to-pose with the default config, beside the same PPO on Pendulum-v1.

Usage: python bench/training.py [--timesteps 131072]

Both runs use configs/ppo_go_to_pose.yaml's algorithm settings, n_envs and normalisation; go-to-pose
steps the batched SB3 VecEnv, Pendulum-v1 SB3's DummyVecEnv (its usual vectorisation). The figure is
environment steps per second of ``model.learn`` (collection and gradient updates), one run each,
the same process.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

from omni3_gym.experiment import config as config_module  # noqa: E402
from omni3_gym.sb3 import make_sb3_vec_env  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "ppo_go_to_pose.yaml"


def rate(venv, config: dict, timesteps: int) -> float:
    norm = config["normalize"]
    if norm:
        venv = VecNormalize(venv, norm_obs=norm["obs"], norm_reward=norm["reward"], clip_obs=norm["clip_obs"])
    model = PPO(config["policy"], venv, seed=0, device="cpu", **config_module.sb3_kwargs(config))
    model.learn(min(timesteps, 8192))  # warm-up: compilation, first allocations
    start = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    return timesteps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--timesteps", type=int, default=131_072)
    args = parser.parse_args()
    config = config_module.load(CONFIG)
    n = config["n_envs"]
    print(f"machine: {common.machine()}; PPO settings of {CONFIG.name}, n_envs={n}")
    ours = rate(make_sb3_vec_env(config["env"]["id"], n, seed=0, monitor=True), config, args.timesteps)
    pendulum = rate(make_vec_env("Pendulum-v1", n_envs=n, seed=0), config, args.timesteps)
    print()
    print(common.table(["env", "PPO env-steps/s", "ratio"], [
        [config["env"]["id"], f"{ours:,.0f}", f"{ours / pendulum:.2f}"],
        ["Pendulum-v1 (DummyVecEnv)", f"{pendulum:,.0f}", "1.00"],
    ]))  # fmt: skip


if __name__ == "__main__":
    main()
