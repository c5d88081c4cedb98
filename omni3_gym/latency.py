"""Exact delays of whole control periods, per robot: ring buffers of the last ``capacity`` entries.

Slot ``t % capacity`` holds what was sent (actions) or measured (observations) at step ``t`` of
the episode, slot 0 what the reset left (zero actions, the reset measurement), so a delay of
``k`` reads slot ``(t - k) % capacity``: the entry of step ``t - k``, or the reset's while
``t < k``. ``capacity`` is one more than the largest delay any robot of the batch can draw.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from omni3_gym.kernels import row_of
from omni3_gym.params import Col
from omni3_gym.tasks.base import RESET, SKIP


@nb.njit(cache=True)
def delay_rows(values, ring, steps, table, column, mode, out):  # pragma: no cover - compiled
    """Push ``values`` (N, K) of step ``steps[i]`` into ``ring`` (N, capacity, K) and write into ``out``
    the entry ``table[i, column]`` steps older. RESET rows fill their whole ring with ``values``."""
    capacity = ring.shape[1]
    for i in range(values.shape[0]):
        if mode[i] == SKIP:
            continue
        if mode[i] == RESET:
            for slot in range(capacity):
                ring[i, slot, :] = values[i]
            out[i, :] = values[i]
            continue
        t = steps[i]
        ring[i, t % capacity, :] = values[i]
        out[i, :] = ring[i, (t - int(row_of(table, i)[column])) % capacity]


ACTION_DELAY = int(Col.action_delay)
OBSERVATION_DELAY = int(Col.observation_delay)


def new_ring(n: int, capacity: int, size: int) -> np.ndarray:
    return np.zeros((n, capacity, size))
