"""Commands run as parallel worker processes: on this machine, or on a Ray cluster.

Every job is a command line (``train/train.py ... --seed S``); its output goes to a log file beside
its run. Locally a pool of ``workers`` runs them, each as its own process with one thread for torch
and numba (the pool's processes share the machine's cores). With Ray (the ``ray`` extra), each job
is a task needing one CPU: ``ray.init()`` starts Ray on this machine, or ``address`` joins a cluster
(``auto`` or ``ray://head:10001``); the cluster's nodes must see the same run folder (a shared
filesystem) and have the package installed.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from omni3_gym.experiment.config import MAX_SEED

ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}


@dataclass(frozen=True)
class Job:
    """One command line, run in ``cwd`` with its output (stdout and stderr) appended to ``log``;
    ``name`` says which in messages (``seed_3``, ``ppo go_to_pose 0``)."""

    command: tuple[str, ...]
    log: Path
    cwd: Path
    name: str


@dataclass(frozen=True)
class Outcome:
    job: Job
    returncode: int


def parse_seeds(text: str) -> list[int]:
    """``"0-9"``, ``"0,3,7"`` or ``"0-4,10"``: the seeds, in order, each once. Raises ``ValueError``
    naming the part that is not a seed or a range of them."""
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        match = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not match:
            raise ValueError(f"--seeds: {part!r} is not a seed or a range of seeds (0-9, or 0,3,7)")
        low = int(match.group(1))
        high = int(match.group(2)) if match.group(2) is not None else low
        if high < low:
            raise ValueError(f"--seeds: the range {part!r} is empty (its end is below its start)")
        if high > MAX_SEED:
            raise ValueError(f"--seeds: {part!r} goes beyond the largest seed, 2**32 - 1 (NumPy's global seed)")
        seeds.extend(s for s in range(low, high + 1) if s not in seeds)
    return seeds


def available_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _run(job: Job) -> int:
    job.log.parent.mkdir(parents=True, exist_ok=True)
    with open(job.log, "ab") as log:
        completed = subprocess.run(
            list(job.command),
            cwd=job.cwd,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            env={**os.environ, **ONE_THREAD},
            check=False,
        )
    return completed.returncode


def run_jobs(jobs: Sequence[Job], workers: int, ray_address: str | None = None, use_ray: bool = False) -> list[Outcome]:
    """Run ``jobs`` with ``workers`` processes at a time (locally) or as Ray tasks of one CPU each;
    returns their outcomes in the jobs' order. A job that fails does not stop the others."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if not use_ray:
        with ThreadPoolExecutor(max_workers=workers) as pool:  # threads that wait on the processes
            codes = list(pool.map(_run, jobs))
        return [Outcome(job, code) for job, code in zip(jobs, codes, strict=True)]
    try:
        import ray
    except ImportError as error:
        raise RuntimeError("--ray needs Ray: pip install -e '.[ray]' (or pip install ray)") from error
    started_here = not ray.is_initialized()
    if started_here:
        # locally: as many CPUs as asked workers, so that Ray runs that many jobs at once
        ray.init(address=ray_address, num_cpus=None if ray_address else workers, include_dashboard=False,
                 log_to_driver=False)  # fmt: skip
    try:
        remote = ray.remote(num_cpus=1)(_run)
        codes = ray.get([remote.remote(job) for job in jobs])
    finally:
        if started_here:
            ray.shutdown()
    return [Outcome(job, int(code)) for job, code in zip(jobs, codes, strict=True)]


def report_failures(outcomes: Sequence[Outcome]) -> list[Outcome]:
    """The outcomes whose job failed, each named on stderr with its status and its log."""
    failed = [o for o in outcomes if o.returncode != 0]
    for outcome in failed:
        print(f"error: {outcome.job.name} exited with {outcome.returncode}; see {outcome.job.log}", file=sys.stderr)
    return failed


def python_command(module: str, *args: str) -> tuple[str, ...]:
    """``python -m module args...`` with this interpreter (a worker of a command-line tool)."""
    return (sys.executable, "-m", module, *args)
