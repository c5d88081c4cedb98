"""The tasks' batched resets against their row-by-row reference."""

import numpy as np

from omni3_gym.tasks.base import Task


def assert_resets_rows_as_row_by_row(task: Task, rows: np.ndarray, size: int, options: dict) -> dict:
    """``task.reset_rows`` of ``rows`` in a batch of ``size``, row ``rows[k]`` drawn from ``default_rng(k)``,
    against ``reset_row`` one row after the other (``Task.reset_rows``): the same start states and buffers bit
    for bit, and every generator left where the reference leaves it. Returns the batched reset's buffers."""
    batched, by_row = task.new_buffers(size), task.new_buffers(size)
    rngs = [np.random.default_rng(k) for k in range(len(rows))]
    references = [np.random.default_rng(k) for k in range(len(rows))]
    states = task.reset_rows(rngs, rows, batched, options)
    expected = Task.reset_rows(task, references, rows, by_row, options)
    np.testing.assert_array_equal(states, expected, strict=True)
    for key in by_row:
        np.testing.assert_array_equal(batched[key], by_row[key], strict=True, err_msg=key)
    assert all(rng.random() == reference.random() for rng, reference in zip(rngs, references, strict=True))
    return batched
