"""Shared benchmark helpers: one core, medians of repeated timings, machine description."""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def pin_one_core() -> None:
    """Run this process on one CPU so figures are per-core."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


def check_ids(parser: argparse.ArgumentParser, ids: list[str] | None) -> None:
    """``--ids`` must name registered ids of this checkout (its ``omni3_gym.ENV_IDS``): a parser error otherwise."""
    import omni3_gym

    unknown = [env_id for env_id in ids or [] if env_id not in omni3_gym.ENV_IDS]
    if unknown:
        parser.error(f"--ids: unknown id(s) {unknown}; omni3_gym's ids: {list(omni3_gym.ENV_IDS)}")


def check_at_least_one(parser: argparse.ArgumentParser, **values: int | None) -> None:
    """Each given count (``--n``, ``--steps``...) must be >= 1: a parser error naming the flag otherwise."""
    for name, value in values.items():
        if value is not None and value < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {value}")


def median_seconds(fn: Callable[[], object], calls: int, repeats: int = 7, warmup: int = 1) -> float:
    """Median over ``repeats`` of the mean time of one ``fn()`` over ``calls`` calls, s."""
    for _ in range(warmup):
        for _ in range(max(1, calls // 10)):
            fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - start) / calls)
    return statistics.median(samples)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()} {platform.release()}"
    )


def verdict(met: bool) -> str:
    """How a target line reads: "met" or "**not met**"."""
    return "met" if met else "**not met**"


def table(headers: list[str], rows: list[list[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---:" for _ in headers) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


REFERENCE_LOOP = """
def reference_loop(iterations=3_000_000):
    # a fixed piece of pure-Python work: its time is the machine's speed of the moment
    begun = time.perf_counter()
    x = 0
    for i in range(iterations):
        x += i
    return time.perf_counter() - begun
"""
"""Source of ``reference_loop(iterations)`` for the scripts the benchmarks run in subprocesses (needs ``time``)."""

_SPIN = (
    """
import os, sys, time
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {int(sys.argv[1])})
"""
    + REFERENCE_LOOP
    + """
print(reference_loop(int(sys.argv[2])))
"""
)


_STEP_PHYSICS = """
import os, sys, time
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {int(sys.argv[1])})
import numpy as np
from omni3_gym.actuators.drives import new_drive_state
from omni3_gym.physics.simulator import Simulator
simulator = Simulator(actuator="body_velocity")  # the realistic ids' drive: the motors and the PI loop
robots = 2048
state, drive_state = np.zeros((robots, 9)), new_drive_state(robots)
command = np.random.default_rng(int(sys.argv[1])).uniform(-3.0, 3.0, size=(robots, 3))  # wheel speeds, rad/s
table = simulator.nominal_table(1)
for _ in range(3):  # loads the compiled stepper before the handshake
    simulator.step_inplace(state, command, table=table, drive_state=drive_state)
print("ready", flush=True)
sys.stdin.readline()
begun = time.perf_counter()
for _ in range(int(sys.argv[2])):
    simulator.step_inplace(state, command, table=table, drive_state=drive_state)
print(time.perf_counter() - begun, flush=True)
"""


def _steal_ticks() -> tuple[int, int]:
    """(steal, total) CPU ticks of the whole machine so far, from /proc/stat; (0, 0) where there is none."""
    try:
        with open("/proc/stat") as f:
            fields = [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def parallel_ceiling(iterations: int = 20_000_000, physics: bool = False) -> tuple[float, float]:
    """What two cores give here: ``(ratio, steal)``.

    ``ratio`` is the work two processes, one pinned to each of the first two CPUs, do per second
    against one process alone (2.0 on two free cores); ``steal`` is the share of CPU time the
    hypervisor gave to others while the two ran (``/proc/stat``). A thread-scaling figure can be no
    better than ``ratio``: on a virtual machine whose two CPUs share one physical core it is near 1.

    The work is a pure-Python loop of ``iterations``, or with ``physics`` the compiled physics step of the
    realistic drive on 2,048 robots, ``iterations`` // 100,000 steps (200 by default): what a thread split of
    the physics can at best get from the two CPUs, which may differ from the loop's (floating-point work shares
    a physical core's units less well). The processes load the package first and start together.
    """
    import subprocess
    import sys

    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0, 1]
    if len(cpus) < 2:
        return 1.0, 0.0
    script, count = (_STEP_PHYSICS, iterations // 100_000) if physics else (_SPIN, iterations)

    def start(cpu: int) -> subprocess.Popen[str]:
        command = [sys.executable, "-c", script, str(cpu), str(count)]
        process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        if physics and process.stdout is not None and process.stdout.readline().strip() != "ready":
            raise RuntimeError("the physics probe of parallel_ceiling did not start")
        return process

    def timed(processes: list[subprocess.Popen[str]]) -> float:
        outs = [p.communicate("go\n" if physics else None)[0] for p in processes]
        return max(float(out.strip()) for out in outs)

    alone = timed([start(cpus[0])])
    pair = [start(cpus[0]), start(cpus[1])]
    steal0, total0 = _steal_ticks()
    both = timed(pair)
    steal1, total1 = _steal_ticks()
    steal = (steal1 - steal0) / (total1 - total0) if total1 > total0 else 0.0
    return 2.0 * alone / both, steal


PERFORMANCE_PAGE = Path(__file__).resolve().parents[1] / "docs" / "performance.md"
"""The page the benchmarks write their results into, each in its own section."""


def add_write_flag(parser: argparse.ArgumentParser) -> None:
    """``--no-write``: print the results only, leaving ``PERFORMANCE_PAGE`` as it is."""
    parser.add_argument(
        "--no-write", action="store_true", help=f"print only; do not write the results into {PERFORMANCE_PAGE.name}"
    )


def _cpu_ticks() -> dict[int, tuple[int, int]]:
    """``{cpu: (busy, total)}`` ticks so far, from /proc/stat; empty where there is none."""
    out = {}
    try:
        with open("/proc/stat") as f:
            for line in f:
                name, *values = line.split()
                if name.startswith("cpu") and name != "cpu":
                    ticks = [int(v) for v in values[:8]]
                    idle = ticks[3] + (ticks[4] if len(ticks) > 4 else 0)  # idle + iowait
                    out[int(name[3:])] = (sum(ticks) - idle, sum(ticks))
    except (OSError, ValueError):
        return {}
    return out


def _reference_seconds() -> float:
    scope: dict[str, object] = {"time": time}
    exec(REFERENCE_LOOP, scope)
    return float(scope["reference_loop"]())  # type: ignore[operator]


def _revision() -> str:
    """The checkout's commit, with "+changes" where a file other than the page itself differs from it."""
    root = PERFORMANCE_PAGE.parents[1]

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=True).stdout.strip()

    try:
        commit = git("rev-parse", "--short=7", "HEAD")
        changed = git(
            "status", "--porcelain", "--untracked-files=no", "--", ".", f":!{PERFORMANCE_PAGE.relative_to(root)}"
        )
    except (OSError, subprocess.CalledProcessError):
        return "an unknown revision"
    return commit + ("+changes" if changed else "")


def _versions() -> str:
    from importlib import metadata

    return ", ".join(f"{name} {metadata.version(name)}" for name in ("numba", "numpy"))


class _Tee(io.TextIOBase):
    def __init__(self, out: io.TextIOBase) -> None:
        self.out, self.parts = out, []  # type: ignore[var-annotated]

    def write(self, text: str) -> int:
        self.parts.append(text)
        return self.out.write(text)

    def flush(self) -> None:
        self.out.flush()


def _as_markdown(text: str) -> str:
    """Printed lines as Markdown: a table's rows stay together, every other line is a paragraph of its own."""
    out: list[str] = []
    for line in text.strip().splitlines():
        if not line.strip():
            continue
        if out and not (line.startswith("|") and out[-1].startswith("|")):
            out.append("")
        out.append(line.rstrip())
    return "\n".join(out)


def replace_section(page: str, name: str, body: str) -> str:
    """``page`` with the text between ``<!-- bench:NAME -->`` and ``<!-- /bench:NAME -->`` replaced by ``body``."""
    begin, end = f"<!-- bench:{name} -->", f"<!-- /bench:{name} -->"
    start, stop = page.find(begin), page.find(end)
    if start < 0 or stop < start:
        raise SystemExit(f"{PERFORMANCE_PAGE}: no section {name!r} (a line {begin} and, after it, a line {end})")
    return page[: start + len(begin)] + "\n\n" + body.strip() + "\n\n" + page[stop:]


@contextlib.contextmanager
def page_section(name: str, write: bool = True) -> Iterator[None]:
    """Print as usual inside; at a normal end (and if ``write``), put what was printed into section ``name`` of
    ``PERFORMANCE_PAGE``, under a line that gives the command, the date, the revision, the machine, the cores the
    benchmark ran on and how busy the others were meanwhile, and the reference loop's time before and after (the
    machine's speed of the moment)."""
    if not write:
        yield
        return
    replace_section(PERFORMANCE_PAGE.read_text(), name, "")  # a missing section fails now, not after the run
    before, ticks = _reference_seconds(), _cpu_ticks()
    tee = _Tee(sys.stdout)  # type: ignore[arg-type]
    with contextlib.redirect_stdout(tee):
        yield
    after, ticks_after = _reference_seconds(), _cpu_ticks()
    ours = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    busy = []
    for cpu in sorted(set(ticks) & set(ticks_after) - set(ours)):
        spent, total = (b - a for a, b in zip(ticks[cpu], ticks_after[cpu], strict=True))
        busy.append(f"core {cpu} {100 * spent / max(total, 1):.0f} % busy meanwhile")
    cores = f"on core {ours[0]}" if len(ours) == 1 else "on cores " + ", ".join(map(str, ours))
    command = " ".join(["python", f"bench/{Path(sys.argv[0]).name}", *sys.argv[1:]])
    header = (
        f"*`{command}` on {datetime.date.today().isoformat()} at {_revision()}: {machine()}, {_versions()}; {cores}"
        + "".join(f", {b}" for b in busy)
        + f"; the reference loop took {before:.2f} s before and {after:.2f} s after.*"
    )
    page = PERFORMANCE_PAGE.read_text()
    PERFORMANCE_PAGE.write_text(replace_section(page, name, header + "\n\n" + _as_markdown("".join(tee.parts))))
    print(f"wrote section {name!r} of {PERFORMANCE_PAGE}")
