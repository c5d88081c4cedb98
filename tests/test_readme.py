"""The README's tour runs as written (from the repository's root, where its fixture path is)."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_readmes_tour_runs(monkeypatch):
    text = (ROOT / "README.md").read_text()
    tour = text[text.index("## A tour") :]
    block = tour[tour.index("```python") + len("```python") : tour.index("```", tour.index("```python") + 9)]
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(block, "README.md (tour)", "exec"), namespace)  # noqa: S102 - the README's own code
    assert namespace["predicted"].pose.shape[1] == 3 and namespace["venv"].num_envs == 32
    assert namespace["env"].unwrapped.config.simulator.params.slip_stiffness == 29.95  # robotino_green


def _tour_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    tour = text[text.index("## A tour") :]
    start = tour.index("```bash") + len("```bash")
    lines = tour[start : tour.index("```", start)].strip().splitlines()
    return [line.split("  #")[0].strip() for line in lines]


@pytest.mark.slow
def test_the_readmes_tour_commands_run_as_written(tmp_path):
    """The tour's shell commands, in a fresh folder, as written: the training for 2,048 steps instead of its full
    length (the one change), then evaluation on a calibrated surface, recording and export of that run."""
    commands = _tour_commands()
    assert commands[0].startswith("omni3-train ppo_go_to_pose_calibrated") and len(commands) == 3
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "OMNI3_GYM_QUIET": "1"}
    bin_dir = Path(sys.executable).parent
    for k, command in enumerate(commands):
        if k == 0:
            command += " --timesteps 2048 --no-progress"
        for part in command.split("&&"):
            words = shlex.split(part)
            done = subprocess.run(
                [str(bin_dir / words[0]), *words[1:]], cwd=tmp_path, env=env, capture_output=True, text=True
            )
            assert done.returncode == 0, (part, done.stderr[-2000:])
    assert (tmp_path / "runs" / "ppo_v1" / "policy.onnx").is_file()
    assert json.loads((tmp_path / "runs" / "ppo_v1" / "eval.json").read_text())["env_kwargs"]["calibrated"] == (
        "robotino_green"
    )
