"""The package's numba cache: a cached kernel is not reused after a change elsewhere in the package."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import omni3_gym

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
