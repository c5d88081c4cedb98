"""Native vector env throughput at one N, for comparing revisions of the package in one session.

Usage: python bench/vector_speed.py [--n 4096] [--steps 200] [--repeats 5] [--threads 1] [--ids ID ...]

Uses only ``gym.make_vec`` and the registered ids, so the same file times an older checkout
(``PYTHONPATH=CHECKOUT python bench/vector_speed.py``) beside this one. Prints the median
env-steps/s per id; pinned to one core unless ``--threads`` > 1.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--ids", nargs="*")
    args = parser.parse_args()
    if args.threads == 1 and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    import gymnasium as gym
    import numpy as np

    import omni3_gym

    ids = args.ids or list(omni3_gym.ENV_IDS)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(8, args.n, 3)).astype(np.float32)
    for env_id in ids:
        kwargs = {"num_threads": args.threads} if args.threads > 1 else {}
        envs = gym.make_vec(env_id, num_envs=args.n, vectorization_mode="vector_entry_point", **kwargs)
        envs.reset(seed=0)
        for k in range(20):  # warm-up: compilation, caches
            envs.step(actions[k % 8])
        rates = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            for k in range(args.steps):
                envs.step(actions[k % 8])
            rates.append(args.n * args.steps / (time.perf_counter() - start))
        print(f"{env_id}: {statistics.median(rates):,.0f} env-steps/s (N = {args.n}, threads = {args.threads})")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
