"""The prefetch hint compiles for 3-d arrays, changes nothing, and refuses other arrays."""

import numba as nb
import numpy as np
import pytest

from omni3_gym.prefetch import prefetch_point


@nb.njit
def _sum_with_hints(table, rows, points):
    total = 0.0
    for k in range(rows.shape[0]):
        if k + 1 < rows.shape[0]:
            prefetch_point(table, rows[k + 1], points[k + 1])
        total += table[rows[k], points[k], 0]
    return total


@nb.njit
def _sum(table, rows, points):
    total = 0.0
    for k in range(rows.shape[0]):
        total += table[rows[k], points[k], 0]
    return total


def test_prefetch_is_only_a_hint():
    table = np.random.default_rng(0).normal(size=(64, 32, 2))
    rows = np.arange(64) % 64
    points = (np.arange(64) * 7) % 32
    assert _sum_with_hints(table, rows, points) == _sum(table, rows, points) != 0.0
    single = table.astype(np.float32)
    assert _sum_with_hints(single, rows, points) == _sum(single, rows, points)


def test_prefetch_refuses_other_ranks():
    @nb.njit
    def flat(table):
        prefetch_point(table, 0, 0)

    with pytest.raises(nb.core.errors.TypingError):
        flat(np.zeros(4))
