"""Blocks of rows on several threads: the process's worker pools, the split of a stage into blocks, and the
timing that keeps a split only where it pays.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

PARALLEL_MIN_ROWS = 64
"""Below this many rows per thread one thread steps the batch: handing out the blocks costs more than it saves."""

T = TypeVar("T")


def thread_pool(threads: int) -> ThreadPoolExecutor:
    """The process's pool of ``threads`` worker threads for blocks of rows (the simulator's and the batch's)."""
    if threads not in _POOLS:
        _POOLS[threads] = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="omni3-step")
    return _POOLS[threads]


_POOLS: dict[int, ThreadPoolExecutor] = {}
_HOLDERS: dict[int, int] = {}  # threads -> how many open simulators use that pool


def hold_pool(threads: int) -> None:
    """A simulator of ``threads`` threads is made: its pool stays until ``release_pool``."""
    _HOLDERS[threads] = _HOLDERS.get(threads, 0) + 1


def release_pool(threads: int) -> None:
    """A simulator of ``threads`` threads is closed: the last to close ends its pool's threads (``threads - 1``
    workers: the calling thread steps a block too)."""
    _HOLDERS[threads] = _HOLDERS.get(threads, 1) - 1
    if _HOLDERS[threads] <= 0:
        del _HOLDERS[threads]
        pool = _POOLS.pop(threads - 1, None)
        if pool is not None:
            pool.shutdown(wait=True)


def _forget_pools() -> None:
    """A forked child has none of its parent's worker threads: work handed to a pool it inherited would
    wait for ever, so its pools start again on first use."""
    _POOLS.clear()
    _HOLDERS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pools)


ALWAYS_SPLIT = False
"""True splits every stage that has ``PARALLEL_MIN_ROWS`` rows per thread, however cheap (the tests' way to
check that a split changes no result); False lets each stage's ``StageTiming`` choose."""

TIMED_RUNS = 5
"""Runs of a stage timed each way, on one thread and split, in turns, before choosing (the fastest of each
counts: the first run may compile a kernel, the first split one start the pool's threads, and the turns
put both ways in the same phases of the machine's drift)."""

RETIME_EVERY = 500
"""Runs of a stage after which it is timed both ways again: the machine's speed drifts, and with it the way
that is faster."""


@dataclass
class StageTiming:
    """Whether one stage of a batch (its physics step, the observation of its resets, its info) runs faster
    on one thread or split into blocks of rows (``in_row_blocks``), found by timing it: ``TIMED_RUNS`` runs each
    way, in turns (one thread first), then the faster way, until ``RETIME_EVERY`` runs later it is timed again.
    Handing a block to a worker and back costs 0.06-0.3 ms on the README's VM, and the two CPUs slow each
    other by a varying amount, so no fixed threshold on the one-thread time chose well: splitting a cheap stage
    (the info, 0.25 ms at 4,096 rows) made it 2-3x slower, while a ten-hand-over threshold kept a 2-3 ms physics
    step on one thread in the VM's slower phases. Owned by whoever runs the stage."""

    runs: int = 0  # since the timing last began
    whole: float = math.inf  # s, the fastest timed run on one thread
    split: float = math.inf  # s, the fastest timed run in blocks

    def begin_run(self) -> tuple[bool, bool]:
        """``(split, timed)`` for the next run of the stage, which this counts."""
        if self.runs >= 2 * TIMED_RUNS + RETIME_EVERY:
            self.runs, self.whole, self.split = 0, math.inf, math.inf
        run, self.runs = self.runs, self.runs + 1
        if run < 2 * TIMED_RUNS:
            return run % 2 == 1, True
        return self.split < self.whole, False

    def record(self, split: bool, seconds: float) -> None:
        if split:
            self.split = min(self.split, seconds)
        else:
            self.whole = min(self.whole, seconds)


def in_row_blocks(
    n: int,
    threads: int,
    work: Callable[[int, int], T],
    timing: StageTiming | None = None,
    alongside: Callable[[], object] | None = None,
) -> list[tuple[int, T]]:
    """``work(lo, hi)`` on contiguous blocks of ``n`` rows, one per thread of ``threads``, as
    ``[(lo, result)]``; a single block on this thread where fewer than ``PARALLEL_MIN_ROWS`` rows
    would fall to each, or where ``timing`` has found one thread faster for the stage (``StageTiming``).
    The compiled kernels release the GIL, so the blocks run at once. The result does not depend on
    the split: every row is computed alike in any block.

    The calling thread works the first block itself while the pool's ``threads - 1`` workers take the
    others: one hand-over fewer per call.

    ``alongside()``, if given, is other work of the calling thread (one that touches none of the rows
    ``work`` does): on one thread it runs after ``work``; on more, the rows go in ``ALONGSIDE_BLOCKS`` blocks a
    thread, which the workers take in turn while the calling thread does ``alongside()``, and then the
    calling thread too."""
    if threads <= 1 or n < PARALLEL_MIN_ROWS * threads:
        results = [(0, work(0, n))]
        if alongside is not None:
            alongside()
        return results
    if alongside is not None:
        return _shared_blocks(n, threads, work, alongside)
    if timing is None or ALWAYS_SPLIT:
        return _in_blocks(n, threads, work)
    split, timed = timing.begin_run()
    begun = time.perf_counter()
    results = _in_blocks(n, threads, work) if split else [(0, work(0, n))]
    if timed:
        timing.record(split, time.perf_counter() - begun)
    return results


def _in_blocks(n: int, threads: int, work: Callable[[int, int], T]) -> list[tuple[int, T]]:
    """``work`` on ``threads`` contiguous blocks of the ``n`` rows at once, the first on this thread."""
    bounds = [int(b) for b in np.linspace(0, n, threads + 1)]
    pool = thread_pool(threads - 1)
    futures = [pool.submit(work, lo, hi) for lo, hi in zip(bounds[1:-1], bounds[2:], strict=True)]
    try:
        first = work(bounds[0], bounds[1])
    finally:  # every block is done before this returns or raises: they all write into the caller's arrays
        wait(futures)
    return [(bounds[0], first)] + [(lo, future.result()) for lo, future in zip(bounds[1:-1], futures, strict=True)]


ALONGSIDE_BLOCKS = 4
"""Blocks of rows a thread when the calling thread has other work alongside (``in_row_blocks``)."""


def _shared_blocks(
    n: int, threads: int, work: Callable[[int, int], T], alongside: Callable[[], object]
) -> list[tuple[int, T]]:
    """``work`` on blocks of the ``n`` rows that the pool's workers and, once it has done ``alongside()``, the
    calling thread take in turn (the next block goes to whichever is free: ``next`` on a counter is atomic)."""
    count = max(1, min(threads * ALONGSIDE_BLOCKS, n // PARALLEL_MIN_ROWS))
    bounds = [int(b) for b in np.linspace(0, n, count + 1)]
    results: list[Any] = [None] * count
    turns = itertools.count()

    def take_blocks() -> None:
        while (k := next(turns)) < count:
            results[k] = work(bounds[k], bounds[k + 1])

    pool = thread_pool(threads - 1)
    futures = [pool.submit(take_blocks) for _ in range(threads - 1)]
    try:
        alongside()
        take_blocks()
    finally:  # every block is done before this returns or raises: they all write into the caller's arrays
        wait(futures)
    for future in futures:
        future.result()
    return [(bounds[k], results[k]) for k in range(count)]
