"""SB3 PPO's training speed on go-to-pose and on each realistic id (``...Realistic-v0`` and ``-v1``), beside the
same PPO on Pendulum-v1.

Usage: python bench/training.py [--timesteps 131072] [--repeats 3]

Every run uses configs/ppo_go_to_pose.yaml's algorithm settings, n_envs and normalisation (the
goal-conditioned id its MultiInputPolicy); the omni3_gym ids step the batched SB3 VecEnv, Pendulum-v1
SB3's DummyVecEnv (its usual vectorisation). The figure is environment steps per second of
``model.learn`` (collection and gradient updates), the median of ``--repeats`` runs, all in the same
process, interleaved so that a change in the machine's load touches every id alike; the ratio is to
Pendulum-v1's median.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

from omni3_gym.experiment import config as config_module  # noqa: E402
from omni3_gym.registration import CALIBRATED_IDS, REALISTIC_IDS  # noqa: E402
from omni3_gym.sb3 import make_sb3_vec_env  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "ppo_go_to_pose.yaml"


def rate(venv, config: dict, timesteps: int) -> float:
    norm = config["normalize"]
    if norm:
        venv = VecNormalize(venv, norm_obs=norm["obs"], norm_reward=norm["reward"], clip_obs=norm["clip_obs"])
    policy = "MultiInputPolicy" if hasattr(venv.observation_space, "spaces") else config["policy"]
    model = PPO(policy, venv, seed=0, device="cpu", **config_module.sb3_kwargs(config))
    model.learn(min(timesteps, 8192))  # warm-up: compilation, first allocations
    start = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    return timesteps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--timesteps", type=int, default=131_072)
    parser.add_argument("--repeats", type=int, default=3)
    common.add_write_flag(parser)
    args = parser.parse_args()
    with common.page_section("training", write=not args.no_write):
        measure(args)


def measure(args: argparse.Namespace) -> None:
    config = config_module.load(CONFIG)
    n = config["n_envs"]
    print(
        f"PPO with the settings of `configs/{CONFIG.name}`, n_envs = {n}, {args.timesteps:,} steps, "
        f"the median of {args.repeats}:"
    )
    makers = {env_id: (lambda env_id=env_id: make_sb3_vec_env(env_id, n, seed=0, monitor=True))
              for env_id in (config["env"]["id"], *REALISTIC_IDS, *CALIBRATED_IDS)}  # fmt: skip
    makers["Pendulum-v1 (DummyVecEnv)"] = lambda: make_vec_env("Pendulum-v1", n_envs=n, seed=0)
    rates: dict[str, list[float]] = {name: [] for name in makers}
    for _ in range(args.repeats):
        for name, make in makers.items():
            rates[name].append(rate(make(), config, args.timesteps))
    medians = {name: statistics.median(values) for name, values in rates.items()}
    pendulum = medians["Pendulum-v1 (DummyVecEnv)"]
    rows = [[name, f"{value:,.0f}", f"{value / pendulum:.2f}"] for name, value in medians.items()]
    print(common.table(["env", "PPO env-steps/s (median)", "ratio to Pendulum-v1"], rows))
    lowest = min(v / pendulum for k, v in medians.items() if k in REALISTIC_IDS + CALIBRATED_IDS)
    print(
        f"Target: PPO on each realistic id at least as fast as on Pendulum-v1: {common.verdict(lowest >= 1.0)} "
        f"(lowest {lowest:.2f})."
    )


if __name__ == "__main__":
    main()
