"""The layout of a run folder's checkpoints, which training writes and evaluation reads."""

from __future__ import annotations

import re
from pathlib import Path
from typing import NamedTuple


class CheckpointFiles(NamedTuple):
    """The files of the checkpoint at one step count, in a run's ``checkpoints/`` folder."""

    model: Path
    statistics: Path  # VecNormalize
    replay_buffer: Path  # off-policy algorithms


def checkpoint_files(checkpoints: Path, steps: int) -> CheckpointFiles:
    """The checkpoint files of ``steps``, named as SB3's CheckpointCallback names them
    (``latest_checkpoint`` finds the newest)."""
    return CheckpointFiles(
        checkpoints / f"model_{steps}_steps.zip",
        checkpoints / f"model_vecnormalize_{steps}_steps.pkl",
        checkpoints / f"model_replay_buffer_{steps}_steps.pkl",
    )


def latest_checkpoint(run_dir: Path) -> tuple[Path, int] | None:
    found = []
    for path in (run_dir / "checkpoints").glob("model_*_steps.zip"):
        match = re.fullmatch(r"model_(\d+)_steps\.zip", path.name)
        if match:
            found.append((int(match.group(1)), path))
    if not found:
        return None
    steps, path = max(found)
    return path, steps
