"""First use of every environment id: its first ``gym.make(id).reset(); step()`` in a fresh process.

Usage: python bench/cold_start.py [--ids ID ...] [--warm-repeats 3] [--functions N] [--cores 1|2|both]
       [--num-envs N]
       PYTHONPATH=OLD_CHECKOUT python bench/cold_start.py ...   (another revision, for comparison)

Cold: a subprocess with an empty numba cache (``NUMBA_CACHE_DIR`` set to a new folder), so every
kernel the id uses compiles, as on a fresh install. Warm: the same with the cache that run left,
the median of ``--warm-repeats`` runs. Each figure is the time from before ``gym.make`` to after the
first ``step``; the import of the package is timed apart. ``--cores 1`` pins the probes to one core,
``--cores 2`` leaves them both cores (numba and LLVM compile on one thread, but the process's other threads
and the system get the second); ``both`` (the default) gives the two, probe by probe, in alternation. The ids
run one after the other. The machine's speed drifts by 20-40 % from minute to minute here, so each probe also
times a fixed pure-Python loop (``common.REFERENCE_LOOP``, before and after) and the cold figure is given in
those units too: compare revisions by that column, run alternately. ``--num-envs N`` (N > 1) probes
``gym.make_vec(id, N, vectorization_mode="vector_entry_point")`` instead, as a training run starts.
``--functions N`` also lists, per id, the N functions whose compilation took longest (each one's own
time, without the functions it compiled in turn), from numba's compile events.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

PROBE = """
import collections, json, sys, time
from numba.core import event

own = collections.Counter()  # s of compilation per function, the functions it compiled in turn left out
stack = []


class Timer(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        stack.append([f.__module__ + "." + f.__qualname__, time.perf_counter(), 0.0])

    def on_end(self, ev):
        name, begun, inner = stack.pop()
        total = time.perf_counter() - begun
        own[name] += total - inner
        if stack:
            stack[-1][2] += total


event.register("numba:compile", Timer())
REFERENCE_LOOP
reference = reference_loop()
start = time.perf_counter()
import gymnasium as gym
import omni3_gym
imported, cpu = time.perf_counter(), time.process_time()
num_envs = int(sys.argv[2])
if num_envs == 1:
    env = gym.make(sys.argv[1])
else:
    env = gym.make_vec(sys.argv[1], num_envs=num_envs, vectorization_mode="vector_entry_point")
env.reset(seed=0)
env.step(env.action_space.sample())
done = time.perf_counter()
cpu = time.process_time() - cpu
reference = (reference + reference_loop()) / 2
result = {"import": imported - start, "first_step": done - imported, "cpu": cpu, "reference": reference}
print(json.dumps(result | {"functions": own.most_common()}))
""".replace("REFERENCE_LOOP", common.REFERENCE_LOOP)


def probe(env_id: str, cache_dir: str, cores: set[int], num_envs: int = 1) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, OMNI3_GYM_QUIET="1")
    # run from the cache folder: with ``-c`` the working directory comes first on sys.path, and a checkout
    # there would shadow the one under test (``PYTHONPATH=OLD_CHECKOUT python bench/cold_start.py``)
    out = subprocess.run(
        [sys.executable, "-c", PROBE, env_id, str(num_envs)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=cache_dir,
        preexec_fn=lambda: os.sched_setaffinity(0, cores),
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    import omni3_gym

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ids", nargs="*", default=list(omni3_gym.ENV_IDS))
    parser.add_argument("--warm-repeats", type=int, default=3)
    parser.add_argument("--functions", type=int, default=0, help="list the N slowest functions to compile per id")
    parser.add_argument("--cores", choices=("1", "2", "both"), default="both")
    parser.add_argument("--num-envs", type=int, default=1, help="above 1, probe the native vector env of N")
    common.add_write_flag(parser)
    args = parser.parse_args()
    common.check_ids(parser, args.ids)
    common.check_at_least_one(parser, num_envs=args.num_envs, warm_repeats=args.warm_repeats)
    available = sorted(os.sched_getaffinity(0))
    settings = {"1": [1], "2": [2], "both": [1, 2]}[args.cores]
    if max(settings) > len(available):
        parser.error(f"--cores {args.cores}: this process may run on {len(available)} core(s) only")
    section = "first-use" if args.num_envs == 1 else "first-use-vector"
    with common.page_section(section, write=not args.no_write):
        measure(args, available, settings)


def measure(args: argparse.Namespace, available: list[int], settings: list[int]) -> None:
    what = "`gym.make(id)`" if args.num_envs == 1 else f"`gym.make_vec(id, {args.num_envs})`"
    print(
        f"{what}'s first reset and step in a fresh process, cold (an empty numba cache) and warm (the cache that "
        f"left; the median of {args.warm_repeats}), given {' and '.join(map(str, settings))} core(s) in turns:"
    )
    worst = {"cold": 0.0, "warm": 0.0}
    print("| id | cores | import, s | cold first step, s | cold, in reference loops | warm first step, s |")
    print("|---|---:|---:|---:|---:|---:|")
    for env_id in args.ids:
        for count in settings:
            cores = set(available[:count])
            with tempfile.TemporaryDirectory(prefix="omni3-numba-cache-") as cache_dir:
                cold = probe(env_id, cache_dir, cores, args.num_envs)
                warm = [probe(env_id, cache_dir, cores, args.num_envs) for _ in range(args.warm_repeats)]
            worst["cold"] = max(worst["cold"], cold["first_step"]) if count == 2 else worst["cold"]
            worst["warm"] = max(worst["warm"], statistics.median(w["first_step"] for w in warm))
            print(
                f"| {env_id} | {count} | {statistics.median(w['import'] for w in warm):.2f} "
                f"| {cold['first_step']:.1f} | {cold['first_step'] / cold['reference']:.0f} "
                f"| {statistics.median(w['first_step'] for w in warm):.2f} |",
                flush=True,
            )
            if args.functions:
                compiled = cold["functions"]
                listed = ", ".join(
                    f"{name.removeprefix('omni3_gym.')} {seconds:.2f}" for name, seconds in compiled[: args.functions]
                )
                total = sum(s for _, s in compiled)
                print(f"|   compiled here ({len(compiled)} functions, {total:.1f} s): {listed} | | | | | |")
    cold_target = (
        f"≤ 15 s cold on two cores: {common.verdict(worst['cold'] <= 15.0)} (at most {worst['cold']:.1f} s); "
        if 2 in settings
        else ""
    )
    print(f"Targets: {cold_target}≤ 1 s warm: {common.verdict(worst['warm'] <= 1.0)} (at most {worst['warm']:.2f} s).")


if __name__ == "__main__":
    main()
