"""Environment stepping throughput on one core.

Usage: python bench/envs.py [--quick] [--ids ID ...] [--vector-ids ID ...] [--single-only | --navigation-only]

Each part writes its section of docs/performance.md (``--no-write``: print only; ``--quick`` never writes).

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
    parser.add_argument("--vector-ids", nargs="*", help="the ids of parts 2 and 3 (default: --ids)")
    parser.add_argument("--single-only", action="store_true", help="only the single-env comparison")
    parser.add_argument("--navigation-only", action="store_true", help="only the navigation target (part 4)")
    common.add_write_flag(parser)
    args = parser.parse_args()
    common.check_ids(parser, args.ids)
    common.check_ids(parser, args.vector_ids)
    repeats = 3 if args.quick else 5
    single_steps = 5_000 if args.quick else 40_000
    write = not (args.quick or args.no_write)
    if not args.navigation_only:
        with common.page_section("single-envs", write):
            single_envs(args.ids, single_steps, repeats)
        if not args.single_only:
            with common.page_section("vector-envs", write):
                vector_envs(args.ids if args.vector_ids is None else args.vector_ids, args.quick, repeats)
    if not args.single_only:
        with common.page_section("navigation", write):
            navigation(args.quick, repeats)


def single_envs(ids: list[str], single_steps: int, repeats: int) -> None:
    """Each id's ``gym.make(id).step`` in turns with ``Pendulum-v1``'s."""
    rates = single_env_rates(["Pendulum-v1", *ids], single_steps // 4, repeats * 4)
    pendulum = np.array(rates["Pendulum-v1"])
    rows = []
    for env_id, values in rates.items():
        v = np.array(values)
        rows.append([env_id, f"{np.median(v):,.0f}", f"{1e6 / np.median(v):.2f}", f"{np.median(v / pendulum):.2f}",
                     f"{np.min(v / pendulum):.2f}-{np.max(v / pendulum):.2f}"])  # fmt: skip
    print(f"`gym.make(id).step`, wrappers included, random actions with their resets, {repeats * 4} rounds in turns:")
    print(
        common.table(["env", "steps/s (median)", "µs/step", "ratio to Pendulum-v1 (median of rounds)", "range"], rows)
    )
    lowest = min(np.median(np.array(v) / pendulum) for i, v in rates.items() if i != "Pendulum-v1")
    print(
        f"Target: every single env at least as fast as Pendulum-v1: {common.verdict(lowest >= 1.0)} "
        f"(lowest {lowest:.2f})."
    )


def vector_envs(ids: list[str], quick: bool, repeats: int) -> None:
    """The native vector env and the SB3 VecEnv against Gymnasium's and SB3's vectors of single envs."""
    from stable_baselines3.common.env_util import make_vec_env

    from omni3_gym.sb3 import make_sb3_vec_env

    ratios = []
    for env_id in ids:
        makers = {
            "native": lambda k, i=env_id: gym.make_vec(i, num_envs=k, vectorization_mode="vector_entry_point"),
            "sync": lambda k, i=env_id: gym.make_vec(i, num_envs=k, vectorization_mode="sync"),
            "ours": lambda k, i=env_id: make_sb3_vec_env(i, k, seed=0, monitor=False),
            "dummy": lambda k, i=env_id: make_vec_env(i, n_envs=k, seed=0),
        }
        rows = []
        for n in SIZES:
            steps = max(10, (40_000 if not quick else 4_000) // n)
            native = vector_rate(makers["native"], n, steps * 4, repeats, False)
            sync = vector_rate(makers["sync"], n, steps, repeats, False)
            ours = vector_rate(makers["ours"], n, steps * 4, repeats, True)
            dummy = vector_rate(makers["dummy"], n, steps, repeats, True)
            rows.append([
                f"{n:,}", f"{native:,.0f}", f"{sync:,.0f}", f"{native / sync:,.1f}x",
                f"{ours:,.0f}", f"{dummy:,.0f}", f"{ours / dummy:,.1f}x",
            ])  # fmt: skip
        ratios.append((native / sync, native, env_id))
        print(f"**{env_id}**, env-steps/s:")
        headers = ["N", "native vector", "SyncVectorEnv", "ratio", "SB3 VecEnv (ours)", "DummyVecEnv", "ratio"]
        print(common.table(headers, rows))
    ideal = [r for r in ratios if "Realistic" not in r[2]]
    if ideal and not quick:
        print(
            f"Targets at N = 4,096, the ideal ids: ≥ 30× `SyncVectorEnv`: "
            f"{common.verdict(min(r[0] for r in ideal) >= 30)} "
            f"(lowest {min(r[0] for r in ideal):.1f}×); ≥ 1,000,000 env-steps/s: "
            f"{common.verdict(min(r[1] for r in ideal) >= 1e6)} (lowest {min(r[1] for r in ideal):,.0f})."
        )
    sys.stdout.flush()


NAVIGATION_SETTING = {"num_obstacles": 10, "range_sensor": {"beams": 32}}


def navigation(quick: bool, repeats: int) -> None:
    """The native navigation vector envs at N = 4,096 with 32 beams and 10 obstacles, random actions."""
    n = 4096
    steps = 20 if quick else 100
    rows, rates = [], []
    for env_id in ("Omni3Navigation-v0", "Omni3NavigationRealistic-v0", "Omni3NavigationGoal-v0"):

        def make(k: int, i: str = env_id) -> gym.vector.VectorEnv:
            return gym.make_vec(i, num_envs=k, vectorization_mode="vector_entry_point", **NAVIGATION_SETTING)

        rate = vector_rate(make, n, steps, repeats, False)
        rows.append([env_id, f"{rate:,.0f}", f"{1e9 / rate:,.0f}"])
        rates.append(rate)
    print("The native vector env, 32 beams, exactly 10 obstacles, N = 4,096, random actions:")
    print(common.table(["env", "env-steps/s (median)", "ns per env-step"], rows))
    print(f"Target: `Omni3Navigation-v0` ≥ 500,000 env-steps/s on one core: {common.verdict(rates[0] >= 5e5)}.")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
