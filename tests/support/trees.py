"""Exact comparison of nested results (dicts, tuples, lists, arrays, scalars) for the equivalence tests."""

import numpy as np


def assert_identical(a, b):
    """Equal to the last bit, arrays of the same dtype, dicts with the same keys."""
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            assert_identical(a[key], b[key])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            assert_identical(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
        assert a.dtype == np.asarray(b).dtype
    else:
        assert a == b
