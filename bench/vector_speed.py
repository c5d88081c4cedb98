"""Native vector env throughput at one N, for comparing revisions of the package in one session.

Usage: python bench/vector_speed.py [--n 4096] [--steps 200] [--repeats 5] [--threads 1] [--resets R] [--ids ID ...]
       python bench/vector_speed.py --against CHECKOUT [--pairs 30] [--steps 5] [--n 4096] [--resets R] [--ids ...]
       python bench/vector_speed.py --single [--against CHECKOUT] [--steps S] [--ids ...]   (gym.make(id))

Uses only ``gym.make_vec`` and the registered ids, so the same file times an older checkout
(``PYTHONPATH=CHECKOUT python bench/vector_speed.py``) beside this one. Prints the median
env-steps/s per id; pinned to one core unless ``--threads`` > 1.

From a common start no episode ends within the timed steps, so by default they hold no reset. ``--resets R``
starts R sub-envs' episodes anew in every timed step (R rows, drawn afresh each step, are marked for the
vector env's autoreset, as an ended episode marks its row), as a training run's steps do: at N = 4,096,
episodes of 2-10 s of 20 ms steps end 8-40 times a step.

``--single`` times the single env ``gym.make(id)`` instead (``--n`` is then 1): random actions, a reset where an
episode ends, steps/s; blocks of 1,000 steps with ``--against``, 20,000 a repeat without.

``--against CHECKOUT`` (a folder holding another revision's ``omni3_gym``) compares the two block by block:
one process of each revision, both on the same core, take turns at blocks of ``--steps`` steps, ``--pairs``
times (in alternating order), so that the machine's drift, which here moves the speed of a whole run by 20-40 %
within seconds, hits both alike. Prints each one's median and the median and quartiles of the per-pair ratio
of this checkout's speed to the other's. Their episodes run on across blocks (natural ends included).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

HERE = Path(__file__).resolve().parents[1]


def _actions_and_resets(n: int, resets: int):  # the same pre-drawn inputs in every process
    import numpy as np

    actions = np.random.default_rng(0).uniform(-1, 1, size=(8, n, 3)).astype(np.float32)
    choice = np.random.default_rng(1)
    resetting = [np.isin(np.arange(n), choice.choice(n, resets, replace=False)) for _ in range(8)]
    return actions, resetting


def _timed_block(envs, actions, resetting, resets: int, steps: int) -> float:
    """Seconds of ``steps`` steps, ``resets`` rows marked for the autoreset before each; a single env (``--single``)
    is reset where its episode ends."""
    start = time.perf_counter()
    if not hasattr(envs, "num_envs"):
        for k in range(steps):
            _, _, terminated, truncated, _ = envs.step(actions[k % 8][0])
            if terminated or truncated:
                envs.reset()
        return time.perf_counter() - start
    for k in range(steps):
        if resets:
            envs.autoreset |= resetting[k % 8]
        envs.step(actions[k % 8])
    return time.perf_counter() - start


def _make(env_id: str, n: int, threads: int, single: bool = False):
    import gymnasium as gym

    import omni3_gym  # noqa: F401 - registers the ids

    if single:
        env = gym.make(env_id)
        env.reset(seed=0)
        return env
    kwargs = {"num_threads": threads} if threads > 1 else {}
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    envs.reset(seed=0)
    return envs


def _serve(args: argparse.Namespace) -> None:
    """A worker of ``--against``: time one block for each ``go`` line on stdin, the seconds on stdout."""
    import omni3_gym

    envs = _make(args.ids[0], args.n, 1, args.single)
    actions, resetting = _actions_and_resets(args.n, args.resets)
    for _ in range(3):  # warm-up: compilation, caches
        _timed_block(envs, actions, resetting, args.resets, args.steps)
    print(f"ready {Path(omni3_gym.__file__).resolve().parent.parent}", flush=True)
    for line in sys.stdin:
        if line.strip() != "go":
            break
        print(_timed_block(envs, actions, resetting, args.resets, args.steps), flush=True)


def _compare(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    other = Path(args.against).resolve()
    if not (other / "omni3_gym" / "__init__.py").is_file():
        parser.error(f"--against {args.against}: no omni3_gym package in that folder")
    import omni3_gym

    resets = f"at least {args.resets} episodes restarted a step" if args.resets else "no resets"
    setting = "the single env" if args.single else f"N = {args.n}, {resets}"
    print(
        f"This checkout against {_describe(other)} ({setting}; one process of each on one core, taking turns at "
        f"{args.pairs} blocks of {args.steps} steps; the ratio is this checkout's speed over the other's, per pair):"
    )
    print(f"| id | here, {_unit(args)} | other, {_unit(args)} | ratio, median | quartiles |")
    print("|---|---:|---:|---:|---:|")
    lowest = None
    for env_id in args.ids or list(omni3_gym.ENV_IDS):
        workers = []
        for checkout in (other, HERE):
            command = [sys.executable, __file__, "--serve", "--ids", env_id, "--n", str(args.n)]
            command += ["--steps", str(args.steps), "--resets", str(args.resets)]
            command += ["--single"] if args.single else []
            worker = subprocess.Popen(
                command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                env=dict(os.environ, PYTHONPATH=str(checkout)), cwd=str(checkout),
            )  # fmt: skip
            assert worker.stdin is not None and worker.stdout is not None
            ready = worker.stdout.readline().split(maxsplit=1)
            if ready[:1] != ["ready"] or Path(ready[1].strip()) != checkout:
                raise SystemExit(f"the worker for {checkout} did not start on it (it said {ready!r})")
            workers.append(worker)
        times: list[list[float]] = [[], []]
        for pair in range(args.pairs):
            for k in (0, 1) if pair % 2 == 0 else (1, 0):
                stdin, stdout = workers[k].stdin, workers[k].stdout
                assert stdin is not None and stdout is not None
                stdin.write("go\n")
                stdin.flush()
                times[k].append(float(stdout.readline()))
        for worker in workers:
            worker.communicate("stop\n")
        ratios = sorted(old / new for old, new in zip(times[0], times[1], strict=True))
        quartiles = statistics.quantiles(ratios, n=4)
        rate_other, rate_here = (args.n * args.steps / statistics.median(t) for t in times)
        median = statistics.median(ratios)
        lowest = median if lowest is None else min(lowest, median)
        print(
            f"| {env_id} | {rate_here:,.0f} | {rate_other:,.0f} | {median:.3f} "
            f"| {quartiles[0]:.3f}–{quartiles[2]:.3f} |",
            flush=True,
        )
    if lowest is not None:
        print(f"Target: every id ≥ 0.95× the other revision: {common.verdict(lowest >= 0.95)} (lowest {lowest:.3f}×).")


def _describe(checkout: Path) -> str:
    """The checkout's git revision, or its path where it has none."""
    done = subprocess.run(
        ["git", "describe", "--always", "--dirty=+changes"], cwd=checkout, capture_output=True, text=True
    )
    return done.stdout.strip() if done.returncode == 0 else str(checkout)


def _section(args: argparse.Namespace) -> str:
    """The section of the performance page this run's setting writes."""
    name = "single" if args.single else ("vector-resets" if args.resets else "vector")
    return name + ("-against" if args.against is not None else "")


def _unit(args: argparse.Namespace) -> str:
    return "steps/s" if args.single else "env-steps/s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=None, help="timed steps a repeat (200), or a block (5)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--resets", type=int, default=0, help="sub-envs whose episode starts anew each step")
    parser.add_argument("--ids", nargs="*")
    parser.add_argument("--against", metavar="CHECKOUT", help="compare with the omni3_gym in this folder")
    parser.add_argument("--pairs", type=int, default=30, help="with --against: blocks timed in each process")
    parser.add_argument("--single", action="store_true", help="time the single env gym.make(id) instead")
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    common.add_write_flag(parser)
    args = parser.parse_args()
    common.check_ids(parser, args.ids)
    common.check_at_least_one(parser, n=args.n, steps=args.steps, repeats=args.repeats, threads=args.threads)
    if args.single:
        if args.threads != 1 or args.resets:
            parser.error("--single times one env: leave --threads at 1 and --resets at 0")
        args.n = 1
    if not 0 <= args.resets <= args.n:
        parser.error(f"--resets must be in [0, --n], got {args.resets}")
    if args.against is not None and args.threads != 1:
        parser.error("--against compares on one core: leave --threads at 1")
    if args.pairs < 2:
        parser.error(f"--pairs must be >= 2, got {args.pairs}")
    if args.steps is None:
        paired = args.against is not None or args.serve
        args.steps = (1000 if paired else 20000) if args.single else (5 if paired else 200)
    if args.threads == 1 and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # the workers of --against inherit it
    if args.serve:
        _serve(args)
        return
    with common.page_section(_section(args), write=not args.no_write):
        if args.against is not None:
            _compare(args, parser)
        else:
            _measure(args)


def _measure(args: argparse.Namespace) -> None:
    import omni3_gym

    ids = args.ids or list(omni3_gym.ENV_IDS)
    resets = f"{args.resets} episodes restarted a step" if args.resets else "no resets"
    setting = f"N = {args.n}, {args.threads} thread(s), {resets}"
    setting = "the single env, a reset where an episode ends" if args.single else setting
    print(f"Random actions ({setting}); the median of {args.repeats} repeats of {args.steps} steps:")
    print(f"| id | {_unit(args)} | against the ideal id |")
    print("|---|---:|---:|")
    rates: dict[str, float] = {}
    actions, resetting = _actions_and_resets(args.n, args.resets)
    for env_id in ids:
        envs = _make(env_id, args.n, args.threads, args.single)
        _timed_block(envs, actions, resetting, args.resets, 20)  # warm-up: compilation, caches
        rates[env_id] = statistics.median(
            args.n * args.steps / _timed_block(envs, actions, resetting, args.resets, args.steps)
            for _ in range(args.repeats)
        )
        ideal = _ideal_id(env_id)
        against = f"{rates[env_id] / rates[ideal]:.2f}" if ideal != env_id and ideal in rates else ""
        print(f"| {env_id} | {rates[env_id]:,.0f} | {against} |", flush=True)
    calibrated = [rates[i] / rates[_ideal_id(i)] for i in rates if i.endswith("Realistic-v1") and _ideal_id(i) in rates]
    for kind, chosen in (
        ("ideal", [i for i in rates if _ideal_id(i) == i]),
        ("realistic (`...Realistic-v0`)", [i for i in rates if i.endswith("Realistic-v0")]),
    ):
        if chosen and not args.single and args.n == 4096 and args.threads == 1:
            lowest = min(rates[i] for i in chosen)
            print(
                f"Target: the {kind} ids ≥ 1,000,000 env-steps/s: {common.verdict(lowest >= 1e6)} "
                f"(lowest {lowest:,.0f})."
            )
    if calibrated and not args.single:
        print(f"Target: the `...Realistic-v1` ids ≥ 1/3 of their ideal id: {common.verdict(min(calibrated) >= 1 / 3)}.")


def _ideal_id(env_id: str) -> str:
    """The ideal id of a task's id: ``Omni3GoToPoseRealistic-v1`` -> ``Omni3GoToPose-v0``."""
    return env_id.replace("Realistic-v1", "-v0").replace("Realistic-v0", "-v0")


if __name__ == "__main__":
    main()
