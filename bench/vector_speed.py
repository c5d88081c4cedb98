"""Native vector env throughput at one N, for comparing revisions of the package in one session.

Usage: python bench/vector_speed.py [--n 4096] [--steps 200] [--repeats 5] [--threads 1] [--resets R] [--ids ID ...]

Uses only ``gym.make_vec`` and the registered ids, so the same file times an older checkout
(``PYTHONPATH=CHECKOUT python bench/vector_speed.py``) beside this one. Prints the median
env-steps/s per id; pinned to one core unless ``--threads`` > 1.

From a common start no episode ends within the timed steps, so by default they hold no reset. ``--resets R``
starts R sub-envs' episodes anew in every timed step (R rows, drawn afresh each step, are marked for the
vector env's autoreset, as an ended episode marks its row), as a training run's steps do: at N = 4,096,
episodes of 2-10 s of 20 ms steps end 8-40 times a step.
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
    parser.add_argument("--resets", type=int, default=0, help="sub-envs whose episode starts anew each step")
    parser.add_argument("--ids", nargs="*")
    args = parser.parse_args()
    if args.threads == 1 and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    import gymnasium as gym
    import numpy as np

    import omni3_gym

    ids = args.ids or list(omni3_gym.ENV_IDS)
    if not 0 <= args.resets <= args.n:
        parser.error(f"--resets must be in [0, --n], got {args.resets}")
    actions = np.random.default_rng(0).uniform(-1, 1, size=(8, args.n, 3)).astype(np.float32)
    choice = np.random.default_rng(1)
    resetting = [np.isin(np.arange(args.n), choice.choice(args.n, args.resets, replace=False)) for _ in range(8)]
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
                if args.resets:
                    envs.autoreset |= resetting[k % 8]
                envs.step(actions[k % 8])
            rates.append(args.n * args.steps / (time.perf_counter() - start))
        print(
            f"{env_id}: {statistics.median(rates):,.0f} env-steps/s (N = {args.n}, threads = {args.threads}, "
            f"at least {args.resets} resets a step)"
        )
        sys.stdout.flush()


if __name__ == "__main__":
    main()
