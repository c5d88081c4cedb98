"""Both cores against one: the native vector env at N = 4,096 with ``num_threads=1`` and ``2``.

Usage: python bench/threads.py [--n 4096] [--steps 100] [--repeats 5] [--ids ID ...]

The two settings take turns in each round, so the machine's drift hits both alike; prints the
median env-steps/s of each and the median of the per-round ratios. Not pinned: it needs both cores,
and nothing else should run during it. First it measures what the two cores give at all
(``common.parallel_ceiling``, before and after the ids): on a virtual machine the hypervisor may
give two busy CPUs little more than one, and no thread split can beat that.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import omni3_gym

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402


def print_ceiling() -> None:
    ratio, steal = common.parallel_ceiling()
    print(
        f"two processes on the two CPUs: {ratio:.2f}x the work of one (steal while they ran: {steal:.0%})",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--ids", nargs="*", default=list(omni3_gym.ENV_IDS))
    args = parser.parse_args()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(8, args.n, 3)).astype(np.float32)
    print(f"machine: {common.machine()}")
    print_ceiling()
    print("| id | 1 thread, env-steps/s | 2 threads, env-steps/s | ratio (median of rounds) |")
    print("|---|---:|---:|---:|")
    for env_id in args.ids:
        envs = {
            t: gym.make_vec(env_id, num_envs=args.n, vectorization_mode="vector_entry_point", num_threads=t)
            for t in (1, 2)
        }
        rates: dict[int, list[float]] = {1: [], 2: []}
        for env in envs.values():
            env.reset(seed=0)
            for k in range(10):
                env.step(actions[k % 8])
        for _ in range(args.repeats):
            for t, env in envs.items():
                start = time.perf_counter()
                for k in range(args.steps):
                    env.step(actions[k % 8])
                rates[t].append(args.n * args.steps / (time.perf_counter() - start))
        ratios = [b / a for a, b in zip(rates[1], rates[2], strict=True)]
        print(
            f"| {env_id} | {statistics.median(rates[1]):,.0f} | {statistics.median(rates[2]):,.0f} "
            f"| {statistics.median(ratios):.2f} |",
            flush=True,
        )
    print_ceiling()


if __name__ == "__main__":
    main()
