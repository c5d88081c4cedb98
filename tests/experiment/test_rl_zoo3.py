"""rl-baselines3-zoo trains on the registered ids with the shipped hyperparameters."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_rl_zoo3_trains_ppo_on_go_to_pose(tmp_path):
    # looked up, not imported: importing rl_zoo3 patches Gymnasium's TimeLimit for the rest of this process
    # (its step then adds "TimeLimit.truncated" to every info), which the later tests would see
    if importlib.util.find_spec("rl_zoo3") is None:
        pytest.skip("rl_zoo3 is not installed")
    command = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "Omni3GoToPose-v0",
        "--gym-packages", "omni3_gym", "-conf", str(ROOT / "configs" / "rl_zoo3" / "ppo.yml"),
        "-n", "1024", "--log-folder", str(tmp_path), "--eval-freq", "-1",
        "-params", "n_envs:4", "n_steps:64", "batch_size:64", "n_epochs:1",
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, timeout=600, cwd=tmp_path)
    assert result.returncode == 0, result.stderr.decode()[-2000:]
    runs = list((tmp_path / "ppo").glob("Omni3GoToPose-v0_*"))
    assert runs and (runs[0] / "Omni3GoToPose-v0.zip").exists()
