"""The package's numba cache (a cached kernel is not reused after a change elsewhere in the package) and
its intrinsics for ``max``, ``min`` and ``int`` (the builtins' values, bit for bit)."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import omni3_gym
from omni3_gym.jit import as_int, larger, smaller

PROBE = """
import numpy as np
from omni3_gym import drives
from omni3_gym.params import ParameterSet
table = ParameterSet().table(1)
command = np.zeros((1, 3))
drives.action_to_command(np.ones((1, 3)), table, drives.SCALE_VOLTAGE, np.zeros((1, 3)), command)
print(command[0, 0])
"""


def _probe(root: Path) -> str:
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(root / "cache"), OMNI3_GYM_QUIET="1")
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=root, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_a_new_parameter_column_elsewhere_recompiles_the_cached_kernels(tmp_path):
    """``action_to_command`` (drives.py) freezes the column number of ``supply_voltage`` (params.py). A
    column added to params.py, drives.py untouched: numba alone would load the cached kernel and read
    the new column (99 V); stamped with the package's sources it compiles again and reads 24 V."""
    shutil.copytree(
        Path(omni3_gym.__file__).parent, tmp_path / "omni3_gym", ignore=shutil.ignore_patterns("__pycache__")
    )
    assert _probe(tmp_path) == "24.0"
    params = tmp_path / "omni3_gym" / "params.py"
    text = params.read_text()
    marker = "    supply_voltage: float = 24.0"
    assert marker in text
    params.write_text(text.replace(marker, "    extra_column: float = 99.0  # V\n" + marker))
    assert _probe(tmp_path) == "24.0"


@numba.njit
def _both_ways(a, b):  # pragma: no cover - compiled
    return larger(a, b), max(a, b), smaller(a, b), min(a, b)


@numba.njit
def _truncated(x):  # pragma: no cover - compiled
    return as_int(x), int(x)


SPECIAL = [0.0, -0.0, 1.5, -2.5, 1e-300, math.nan, math.inf, -math.inf]


def _same_bits(x: float, y: float) -> bool:
    return np.float64(x).tobytes() == np.float64(y).tobytes()


@pytest.mark.parametrize("a", SPECIAL)
def test_larger_and_smaller_are_max_and_min_to_the_bit(a):
    """Signed zeros and NaNs included: Python's rule keeps the first argument unless the second compares past it
    (``max(nan, 1.0)`` is nan, ``max(1.0, nan)`` is 1.0, ``max(0.0, -0.0)`` is 0.0)."""
    for b in SPECIAL:
        ours_max, builtin_max, ours_min, builtin_min = _both_ways(a, b)
        assert _same_bits(ours_max, builtin_max), (a, b)
        assert _same_bits(ours_min, builtin_min), (a, b)
    assert math.isnan(_both_ways(math.nan, 1.0)[0]) and _both_ways(1.0, math.nan)[0] == 1.0


def test_larger_and_smaller_unify_mixed_types_as_the_builtins_do():
    assert _both_ways(3, 2.5) == (3.0, 3.0, 2.5, 2.5)
    assert _both_ways(-4, 7) == (7, 7, -4, -4)
    assert isinstance(_both_ways(-4, 7)[0], int)


@pytest.mark.parametrize("x", [0.0, 1.9, -1.9, 2.5, -3.0, 1e15])
def test_as_int_truncates_toward_zero_as_int_does(x):
    ours, builtin = _truncated(x)
    assert ours == builtin == int(x)


def test_as_int_leaves_an_integer_as_it_is():
    assert _truncated(7) == (7, 7)
    assert _truncated(np.uint64(2**63 + 5)) == (2**63 + 5, 2**63 + 5)
