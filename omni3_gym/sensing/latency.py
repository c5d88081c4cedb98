"""Exact delays of whole control periods, per robot: ring buffers of the last ``capacity`` entries.

Slot ``t % capacity`` holds what was sent (actions) or measured (observations) at step ``t`` of
the episode, slot 0 what the reset left (zero actions, the reset measurement), so a delay of
``k`` reads slot ``(t - k) % capacity``: the entry of step ``t - k``, or the reset's while
``t < k``. ``capacity`` is one more than the largest delay any robot of the batch can draw.
"""

from __future__ import annotations

import numpy as np

from omni3_gym.codes import RESET, SKIP, STEP
from omni3_gym.jit import as_int, compiled
from omni3_gym.params import Col
from omni3_gym.physics.geometry import row_of


@compiled
def count_steps(steps, mode):  # pragma: no cover - compiled
    """Advance the step count ``steps`` (N,) of the rows whose ``mode`` is STEP: the rings' clock (a NumPy
    in-place add costs four times this call on a batch of one)."""
    for i in range(steps.shape[0]):
        if mode[i] == STEP:
            steps[i] += 1


@compiled
def delay_rows(values, ring, steps, table, column, mode, out):  # pragma: no cover - compiled
    """Push ``values`` (N, K) of step ``steps[i]`` into ``ring`` (N, capacity, K) and write into ``out``
    the entry ``table[i, column]`` steps older. RESET rows fill their whole ring with ``values``."""
    capacity, size = ring.shape[1], ring.shape[2]
    # element loops rather than slice assignments: those compile a broadcasting check with its
    # error formatting, seconds of first-use compile time
    for i in range(values.shape[0]):
        if mode[i] == SKIP:
            continue
        if mode[i] == RESET:
            for j in range(size):
                for slot in range(capacity):
                    ring[i, slot, j] = values[i, j]
                out[i, j] = values[i, j]
            continue
        t = steps[i]
        now, then = t % capacity, (t - as_int(row_of(table, i)[column])) % capacity
        for j in range(size):
            ring[i, now, j] = values[i, j]
        for j in range(size):
            out[i, j] = ring[i, then, j]


ACTION_DELAY = int(Col.action_delay)
OBSERVATION_DELAY = int(Col.observation_delay)


def new_ring(n: int, capacity: int, size: int) -> np.ndarray:
    return np.zeros((n, capacity, size))
