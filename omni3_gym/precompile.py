"""Compile the kernels of environment ids ahead of their first use, into numba's on-disk cache.

Usage::

    python -m omni3_gym.precompile                      # every registered id, one after the other
    python -m omni3_gym.precompile --ids Omni3GoToPose-v0 Omni3PathFollowingRealistic-v0 --jobs 2
    python -m omni3_gym.precompile --clear              # remove the package's cached kernels

For images and CI that want compilation done up front. Each id is compiled as a single env and as a vector env
(a batch of one robot and a batch of several step with different kernels), by a first reset and step in a fresh
process. ``--jobs N`` compiles in N processes: the kernels every id shares first, then one task per process (so
that no two processes write the cache of one function at once, which numba's cache does not guard against).
``--clear`` removes the cache files of the package's functions, as after editing a module whose constants
compiled code reads (numba recompiles a function only when its own file changes).
"""

from __future__ import annotations

import argparse
import importlib
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

_WARM_UP = """
import sys, gymnasium as gym, omni3_gym
for env_id in sys.argv[1:]:
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    envs.step(envs.action_space.sample())
"""


def _task_of(env_id: str) -> str:
    """The task family of an id, the part its ideal and realistic variants share."""
    return env_id.split("-")[0].removesuffix("Realistic")


def groups(env_ids: Sequence[str]) -> tuple[list[str], list[list[str]]]:
    """The ids compiled first, one after the other (an ideal and a realistic one: the kernels every id shares),
    and then the rest in groups of one task each, which may compile at the same time."""
    first: list[str] = []
    for wanted in (False, True):
        found = next((i for i in env_ids if ("Realistic" in i) == wanted), None)
        if found is not None:
            first.append(found)
    by_task: dict[str, list[str]] = {}
    for env_id in env_ids:
        if env_id not in first:
            by_task.setdefault(_task_of(env_id), []).append(env_id)
    return first, list(by_task.values())


def _compile(env_ids: Sequence[str]) -> float:
    """Compile ``env_ids`` in a fresh process; the seconds it took. Raises with the process's stderr on failure."""
    start = time.perf_counter()
    run = subprocess.run(
        [sys.executable, "-c", _WARM_UP, *env_ids],
        env=dict(os.environ, OMNI3_GYM_QUIET="1"),
        capture_output=True,
        text=True,
    )
    if run.returncode != 0:
        raise RuntimeError(f"compiling {', '.join(env_ids)} failed:\n{run.stderr.strip()}")
    return time.perf_counter() - start


def precompile(env_ids: Sequence[str], jobs: int = 1) -> dict[str, float]:
    """Compile the kernels of ``env_ids`` into the cache, in ``jobs`` processes; seconds per group of ids."""
    first, rest = groups(env_ids)
    timings: dict[str, float] = {}
    if jobs == 1:
        for env_id in env_ids:
            timings[env_id] = _compile([env_id])
        return timings
    for env_id in first:
        timings[env_id] = _compile([env_id])
    with ThreadPoolExecutor(max_workers=jobs) as pool:  # each thread waits on its own process
        for group, seconds in zip(rest, pool.map(_compile, rest), strict=True):
            timings[", ".join(group)] = seconds
    return timings


COMPILED_MODULES = (
    "omni3_gym.envs",
    "omni3_gym.baselines.controllers",
    "omni3_gym.baselines.planner",
    "omni3_gym.real",
)
"""Modules that import, between them, every module of the package that defines compiled functions."""


def _dispatchers() -> list[Any]:
    for name in COMPILED_MODULES:
        importlib.import_module(name)
    from omni3_gym import jit

    return jit.DISPATCHERS


def cache_folders() -> list[Path]:
    """The folders where numba caches the package's functions (none when it compiles in memory)."""

    folders = set()
    for dispatcher in _dispatchers():
        cache_path = getattr(getattr(dispatcher, "stats", None), "cache_path", None)
        if cache_path:
            folders.add(Path(cache_path))
    return sorted(folders)


def clear() -> int:
    """Remove the cache files (``.nbi``, ``.nbc``) of the package's functions; how many were removed."""
    # every module's name, not only those of the functions made at import: the steppers, the validation and the
    # drives' action scaling are made per configuration, in the same folders
    stems = {path.stem for path in Path(__file__).parent.rglob("*.py")}
    removed = 0
    for folder in cache_folders():
        for path in folder.glob("*.nb[ic]"):
            if path.name.split(".")[0] in stems:
                path.unlink(missing_ok=True)
                removed += 1
    return removed


def main(argv: Sequence[str] | None = None) -> None:
    import omni3_gym

    parser = argparse.ArgumentParser(prog="python -m omni3_gym.precompile", description=__doc__.split("\n\n")[0])
    parser.add_argument("--ids", nargs="+", default=list(omni3_gym.ENV_IDS), metavar="ID", help="default: every id")
    parser.add_argument("--jobs", type=int, default=1, metavar="N", help="processes compiling at once (default 1)")
    parser.add_argument("--clear", action="store_true", help="remove the package's cached kernels and stop")
    args = parser.parse_args(argv)
    if args.clear:
        print(f"removed {clear()} cache files of omni3_gym's functions")
        return
    unknown = sorted(set(args.ids) - set(omni3_gym.ENV_IDS))
    if unknown:
        parser.error(f"unknown id(s) {unknown}; registered ids: {', '.join(omni3_gym.ENV_IDS)}")
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {args.jobs}")
    start = time.perf_counter()
    try:
        timings = precompile(args.ids, args.jobs)
    except RuntimeError as error:
        parser.exit(1, f"{error}\n")
    for what, seconds in timings.items():
        print(f"{seconds:6.1f} s  {what}")
    print(f"{time.perf_counter() - start:6.1f} s  in all, {args.jobs} job(s)")


if __name__ == "__main__":
    main()
