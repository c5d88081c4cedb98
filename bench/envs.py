"""Environment stepping throughput on one core.

Usage: python bench/envs.py [--quick] [--ids ID ...] [--single-only | --navigation-only]

1. ``gym.make(id)`` single-env ``step`` for each id beside ``Pendulum-v1`` (the same loop:
   pre-drawn random actions, reset when an episode ends), and the ratio.
2. The native vector env (``vectorization_mode="vector_entry_point"``) at N = 1, 16, 256,
   4,096 beside Gymnasium's ``SyncVectorEnv`` of single envs at the same N (observations,
   rewards and autoreset included), and the ratio.
3. The SB3 VecEnv (``omni3_gym.sb3.make_sb3_vec_env``) beside SB3's ``DummyVecEnv``.
4. Navigation at its target's setting: the native vector env with 32 beams and exactly 10 obstacles at
   N = 4,096 (``--navigation-only`` runs this alone).

Every figure is the median of repeated timings in this one run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

common.pin_one_core()

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import omni3_gym  # noqa: E402

SIZES = (1, 16, 256, 4096)


def single_env_rates(env_ids: list[str], steps: int, repeats: int) -> dict[str, list[float]]:
    """Steps/s of each env in ``repeats`` rounds; within a round every env runs one block in turn,
    so the machine's drift hits all of them alike and per-round ratios compare like with like."""
    envs, actions = {}, {}
    for env_id in env_ids:
        env = gym.make(env_id)
        env.reset(seed=0)
        envs[env_id] = env
        actions[env_id] = (
            np.random.default_rng(0).uniform(-1, 1, size=(steps, env.action_space.shape[0])).astype(np.float32)
        )

    def run(env_id: str) -> float:
        env = envs[env_id]
        start = time.perf_counter()
        for a in actions[env_id]:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - start)

    for env_id in env_ids:  # warm-up: compilation, caches
        run(env_id)
    rates: dict[str, list[float]] = {env_id: [] for env_id in env_ids}
    for _ in range(repeats):
        for env_id in env_ids:
            rates[env_id].append(run(env_id))
    return rates


def vector_rate(make, n: int, steps: int, repeats: int, sb3: bool) -> float:
    envs = make(n)
    if sb3:
        envs.reset()
    else:
        envs.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(8, n, 3)).astype(np.float32)

    def run() -> None:
        for k in range(steps):
            envs.step(actions[k % 8])

    return n * steps / common.median_seconds(run, 1, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="short runs (for tests)")
    parser.add_argument("--ids", nargs="*", default=list(omni3_gym.ENV_IDS))
    parser.add_argument("--single-only", action="store_true", help="only the single-env comparison")
    parser.add_argument("--navigation-only", action="store_true", help="only the navigation target (part 4)")
    args = parser.parse_args()
    common.check_ids(parser, args.ids)
    repeats = 3 if args.quick else 5
    single_steps = 5_000 if args.quick else 40_000
    print(f"machine: {common.machine()}; one core")
    if args.navigation_only:
        navigation(args.quick, repeats)
        return

    rates = single_env_rates(["Pendulum-v1", *args.ids], single_steps // 4, repeats * 4)
    pendulum = np.array(rates["Pendulum-v1"])
    rows = []
    for env_id, values in rates.items():
        v = np.array(values)
        rows.append([env_id, f"{np.median(v):,.0f}", f"{1e6 / np.median(v):.2f}", f"{np.median(v / pendulum):.2f}",
                     f"{np.min(v / pendulum):.2f}-{np.max(v / pendulum):.2f}"])  # fmt: skip
    print("\n## single env, gym.make(id).step\n")
    print(
        common.table(["env", "steps/s (median)", "µs/step", "ratio to Pendulum-v1 (median of rounds)", "range"], rows)
    )

    if args.single_only:
        return
    from stable_baselines3.common.env_util import make_vec_env

    from omni3_gym.sb3 import make_sb3_vec_env

    for env_id in args.ids:
        makers = {
            "native": lambda k, i=env_id: gym.make_vec(i, num_envs=k, vectorization_mode="vector_entry_point"),
            "sync": lambda k, i=env_id: gym.make_vec(i, num_envs=k, vectorization_mode="sync"),
            "ours": lambda k, i=env_id: make_sb3_vec_env(i, k, seed=0, monitor=False),
            "dummy": lambda k, i=env_id: make_vec_env(i, n_envs=k, seed=0),
        }
        rows = []
        for n in SIZES:
            steps = max(10, (40_000 if not args.quick else 4_000) // n)
            native = vector_rate(makers["native"], n, steps * 4, repeats, False)
            sync = vector_rate(makers["sync"], n, steps, repeats, False)
            ours = vector_rate(makers["ours"], n, steps * 4, repeats, True)
            dummy = vector_rate(makers["dummy"], n, steps, repeats, True)
            rows.append([
                f"{n:,}", f"{native:,.0f}", f"{sync:,.0f}", f"{native / sync:,.1f}x",
                f"{ours:,.0f}", f"{dummy:,.0f}", f"{ours / dummy:,.1f}x",
            ])  # fmt: skip
        print(f"\n## {env_id}, env-steps/s\n")
        headers = ["N", "native vector", "SyncVectorEnv", "ratio", "SB3 VecEnv (ours)", "DummyVecEnv", "ratio"]
        print(common.table(headers, rows))
    print("\ntargets: single-env step ratio >= 1.0; native vector >= 1,000,000 env-steps/s at N = 4,096")
    print("and >= 30x SyncVectorEnv there")
    navigation(args.quick, repeats)
    sys.stdout.flush()


NAVIGATION_SETTING = {"num_obstacles": 10, "range_sensor": {"beams": 32}}


def navigation(quick: bool, repeats: int) -> None:
    """The native navigation vector envs at N = 4,096 with 32 beams and 10 obstacles, random actions."""
    n = 4096
    steps = 20 if quick else 100
    rows = []
    for env_id in ("Omni3Navigation-v0", "Omni3NavigationRealistic-v0", "Omni3NavigationGoal-v0"):

        def make(k: int, i: str = env_id) -> gym.vector.VectorEnv:
            return gym.make_vec(i, num_envs=k, vectorization_mode="vector_entry_point", **NAVIGATION_SETTING)

        rate = vector_rate(make, n, steps, repeats, False)
        rows.append([env_id, f"{rate:,.0f}", f"{1e9 / rate:,.0f}"])
    print("\n## navigation, 32 beams, 10 obstacles, N = 4,096, native vector env\n")
    print(common.table(["env", "env-steps/s (median)", "ns per env-step"], rows))
    print("\ntarget: >= 500,000 env-steps/s on one core for Omni3Navigation-v0")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
