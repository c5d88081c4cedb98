"""Both cores against one: the native vector env at N = 4,096 with ``num_threads=1`` and ``2``.

Usage: python bench/threads.py [--n 4096] [--steps 100] [--repeats 5] [--ids ID ...] [--anatomy]

The two settings take turns in each round, so the machine's drift hits both alike; prints the
median env-steps/s of each and the median of the per-round ratios. Not pinned: it needs both cores,
and nothing else should run during it. First it measures what the two cores give at all
(``common.parallel_ceiling``, before and after the ids, for a pure-Python loop and for the compiled physics
step): on a virtual machine the hypervisor may give two busy CPUs little more than one, and no thread split
can beat that.

``--anatomy`` also takes each id's physics step apart, on its env with two threads: the step of all rows
on one thread, then the two blocks of the split (``blocks.in_row_blocks``) with the time each block
takes while the other runs, how long after the call the worker's block starts, and how long the call
lasts after both blocks are done. A block slower than half the one-thread step is the CPUs slowing each
other; the start and the tail are the hand-over to the worker and back.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import omni3_gym

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402


def print_ceiling() -> None:
    ratio, steal = common.parallel_ceiling()
    physics, physics_steal = common.parallel_ceiling(physics=True)
    print(
        f"Two processes on the two CPUs: {ratio:.2f}× the work of one in a Python loop (steal while they ran: "
        f"{steal:.0%}), {physics:.2f}× in the compiled physics step (steal {physics_steal:.0%}).",
        flush=True,
    )


def physics_split_anatomy(env: Any, rounds: int = 60) -> dict[str, float]:
    """Medians (ms) of the physics step of ``env``'s batch on one thread and split in two blocks."""
    batch = env.batch
    sim = batch.simulator
    state, drive_state = batch.state.copy(), batch.drive_state.copy()  # stepped here, not the env's own
    table, command, active = batch.kernel_table, batch.command, np.ones(state.shape[0], dtype=bool)
    kernel_args = sim._kernel_args  # the friction, integrator and drive codes and the step's sizes

    def block(lo: int, hi: int) -> tuple[float, float]:
        begun = time.perf_counter()
        rows = table[lo:hi] if table.shape[0] > 1 else table
        omni3_gym.physics.stepper.step_batch(
            rows, *kernel_args, state[lo:hi], command[lo:hi], drive_state[lo:hi], active[lo:hi], sim.contact_code
        )  # type: ignore[call-arg]  # the codes and sizes unpacked
        return begun, time.perf_counter()

    one, total, first, second, start, tail = [], [], [], [], [], []
    for _ in range(rounds):
        begun, done = block(0, state.shape[0])
        one.append(done - begun)
        called = time.perf_counter()
        (_, (a0, a1)), (_, (b0, b1)) = omni3_gym.physics.blocks.in_row_blocks(
            state.shape[0], 2, block
        )  # no timing: split
        returned = time.perf_counter()
        total.append(returned - called)
        first.append(a1 - a0)
        second.append(b1 - b0)
        start.append(b0 - called)
        tail.append(returned - max(a1, b1))
    return {
        name: 1e3 * statistics.median(values)
        for name, values in (
            ("one thread", one),
            ("split", total),
            ("calling thread's block", first),
            ("worker's block", second),
            ("worker starts after", start),
            ("returns after both", tail),
        )
    }


def print_anatomy(env_ids: list[str], n: int) -> None:
    print("\nThe physics step split in two blocks (ms, medians of 60 rounds; both blocks of N / 2 rows):\n")
    rows = []
    for env_id in env_ids:
        env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", num_threads=2)
        env.reset(seed=0)
        actions = np.random.default_rng(0).uniform(-1, 1, size=(10, n, 3)).astype(np.float32)
        for action in actions:
            env.step(action)
        figures = physics_split_anatomy(env)
        slowdown = 2.0 * max(figures["calling thread's block"], figures["worker's block"]) / figures["one thread"]
        rows.append(
            [env_id]
            + [f"{value:.2f}" for value in figures.values()]
            + [f"{slowdown:.2f}", f"{figures['one thread'] / figures['split']:.2f}"]
        )
    print(
        common.table(
            [
                "id",
                "one thread",
                "split",
                "calling thread's block",
                "worker's block",
                "worker starts after",
                "returns after both",
                "block / half of one thread",
                "speed-up",
            ],
            rows,
        )  # fmt: skip
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--ids", nargs="*", default=list(omni3_gym.ENV_IDS))
    parser.add_argument("--anatomy", action="store_true", help="also take each id's physics split apart")
    common.add_write_flag(parser)
    args = parser.parse_args()
    common.check_ids(parser, args.ids)
    with common.page_section("threads", write=not args.no_write):
        measure(args)


def measure(args: argparse.Namespace) -> None:
    actions = np.random.default_rng(0).uniform(-1, 1, size=(8, args.n, 3)).astype(np.float32)
    print_ceiling()
    print(f"N = {args.n}, the median of {args.repeats} rounds of {args.steps} steps, the two settings in turns:")
    print("| id | 1 thread, env-steps/s | 2 threads, env-steps/s | ratio (median of rounds) |")
    print("|---|---:|---:|---:|")
    ratios_of: dict[str, float] = {}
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
        ratios_of[env_id] = statistics.median(ratios)
        print(
            f"| {env_id} | {statistics.median(rates[1]):,.0f} | {statistics.median(rates[2]):,.0f} "
            f"| {statistics.median(ratios):.2f} |",
            flush=True,
        )
    print_ceiling()
    met = [i for i, r in ratios_of.items() if r >= 1.7]
    print(
        f"Target: two cores ≥ 1.7× one: {common.verdict(len(met) == len(ratios_of))} "
        f"({len(met)} of {len(ratios_of)} ids)."
    )
    if args.anatomy:
        print_anatomy(args.ids, args.n)


if __name__ == "__main__":
    main()
