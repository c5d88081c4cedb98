"""Seeds in parallel: train.py --seeds as worker processes, or as Ray tasks."""

import json
from pathlib import Path

import pytest

from omni3_gym.experiment.parallel import parse_seeds

ROOT = Path(__file__).resolve().parents[2]

from omni3_gym.cli import train as train_cli  # noqa: E402
from tests.experiment.test_experiment import small  # noqa: E402

CONFIG = ROOT / "configs" / "ppo_go_to_pose.yaml"


def test_seed_lists_and_ranges():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("3,0,7") == [3, 0, 7]
    assert parse_seeds("0-2,10,1") == [0, 1, 2, 10]
    cases = [("a", "'a' is not a seed"), ("4-2", "is empty"), ("1,,2", "'' is not a seed")]
    cases.append(("-1", "'-1' is not a seed"))
    cases.append(("0,4294967295-4294967296", r"'4294967295-4294967296' goes beyond the largest seed, 2\*\*32 - 1"))
    for bad, message in cases:
        with pytest.raises(ValueError, match=message):
            parse_seeds(bad)


def run_seeds(tmp_path: Path, *flags: str) -> Path:
    run = tmp_path / "seeds"
    args = [str(CONFIG), "--seeds", "0-1", "--run-dir", str(run), "--timesteps", "256", *small(CONFIG), *flags]
    assert train_cli.main(args) == 0, [p.read_text()[-2000:] for p in run.glob("*.log")]
    return run


def check_two_seeds(run: Path) -> None:
    for seed in (0, 1):
        summary = json.loads((run / f"seed_{seed}" / "summary.json").read_text())
        assert summary["finished"] and summary["timesteps"] >= 256
        config = (run / f"seed_{seed}" / "config.yaml").read_text()
        assert f"seed: {seed}\n" in config


@pytest.mark.slow
def test_two_seeds_train_as_two_worker_processes_and_resume_skips_them(tmp_path, capsys):
    run = run_seeds(tmp_path, "--workers", "2")
    check_two_seeds(run)
    models = {s: (run / f"seed_{s}" / "model.zip").stat().st_mtime_ns for s in (0, 1)}
    assert train_cli.main(["--resume", str(run)]) == 0  # both finished: nothing to do
    assert "0 of 2 seeds to train" in capsys.readouterr().err
    assert {s: (run / f"seed_{s}" / "model.zip").stat().st_mtime_ns for s in (0, 1)} == models


def test_seeds_flags_are_checked(tmp_path, capsys):
    with pytest.raises(SystemExit):
        train_cli.main([str(CONFIG), "--seeds", "0-1", "--seed", "3"])
    assert "not both" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        train_cli.main([str(CONFIG), "--workers", "2"])
    assert "go with --seeds" in capsys.readouterr().err
    assert train_cli.main([str(CONFIG), "--seeds", "x", "--run-dir", str(tmp_path / "r")]) == 2
    assert "'x' is not a seed" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()  # nothing written before the checks


@pytest.mark.slow
def test_two_seeds_run_as_ray_tasks_on_this_machine(tmp_path):
    pytest.importorskip("ray", reason="the ray extra is not installed (pip install -e '.[ray]')")
    run = run_seeds(tmp_path, "--ray", "--workers", "2")
    check_two_seeds(run)
