"""The benchmark runner: plans checked, cells claimed and resumed, the aggregates, the report."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from omni3_gym.experiment import benchmark
from omni3_gym.experiment.config import ConfigError

pytest.importorskip("scipy")
ROOT = Path(__file__).resolve().parents[2]

from omni3_gym.cli import benchmark as benchmark_cli  # noqa: E402

TINY = """
seeds: 0-1
episodes: 3
tasks: [go_to_pose, path_following_realistic]
algorithms:
  ppo: {timesteps: 256, set: [n_envs=4, algo_kwargs.n_steps=64, algo_kwargs.batch_size=64, algo_kwargs.n_epochs=1,
                             eval.freq=256, eval.episodes=2, env.kwargs.time_limit=1.0]}
  td3: {timesteps: 200, set: [n_envs=4, algo_kwargs.learning_starts=100, algo_kwargs.batch_size=32, eval.freq=200,
                             eval.episodes=2, env.kwargs.time_limit=1.0]}
"""


def tiny_plan(tmp_path: Path, text: str = TINY) -> Path:
    folder = tmp_path / "configs"
    folder.mkdir()
    for name in ("ppo_go_to_pose", "ppo_path_following_realistic", "td3_go_to_pose", "td3_path_following_realistic"):
        shutil.copy(ROOT / "configs" / f"{name}.yaml", folder)
    (folder / "plan.yaml").write_text(text)
    return folder / "plan.yaml"


def test_the_shipped_plan_names_four_algorithms_four_tasks_and_five_seeds():
    plan = benchmark.load_plan(ROOT / "configs" / "benchmark.yaml")
    assert set(plan.budgets) == {"ppo", "sac", "td3", "tqc"} and len(plan.seeds) >= 5
    assert set(plan.tasks) == {"go_to_pose", "go_to_pose_realistic", "path_following", "path_following_realistic"}
    assert len(plan.cells()) == 4 * 4 * len(plan.seeds)
    assert plan.cells()[:4] == [(a, "go_to_pose", 0) for a in ("ppo", "sac", "td3", "tqc")]  # seeds outermost


@pytest.mark.parametrize(
    "change, message",
    [
        (("seeds: 0-1", "seeds: 2-1"), "is empty"),
        (("episodes: 3", "episodes: 0"), "'episodes' must be an integer >= 1"),
        (("tasks: [go_to_pose,", "tasks: [parking,"), "'parking' is not a go_to_pose or path_following task"),
        (("  td3: {timesteps: 200,", "  a2c: {timesteps: 200,"), "'algorithms.a2c': not one of"),
        (("ppo: {timesteps: 256,", "ppo: {timesteps: -1,"), "'algorithms.ppo'.timesteps must be an integer"),
        (("algo_kwargs.n_epochs=1", "algo_kwargs.n_epochz=1"), None),  # checked when the run starts (SB3's signature)
        (("seeds: 0-1", "seeds: 0-1\ncolour: red"), "unknown ['colour']"),
        (("eval.freq=256", "eval.freq=0"), "'eval.freq' must be >= 1"),
    ],
)
def test_bad_plans_fail_naming_the_key(tmp_path, change, message):
    path = tiny_plan(tmp_path, TINY.replace(*change))
    if message is None:
        benchmark.load_plan(path)
        return
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]").replace("(", r"\(")):
        benchmark.load_plan(path)


def test_a_plan_naming_a_missing_config_fails_before_any_work(tmp_path):
    path = tiny_plan(tmp_path)
    (path.parent / "td3_go_to_pose.yaml").unlink()
    with pytest.raises(ConfigError, match="td3 on go_to_pose needs the config"):
        benchmark.load_plan(path)


def test_the_cli_names_a_bad_seed_and_an_out_or_doc_it_cannot_write_before_any_work(tmp_path, capsys):
    path = tiny_plan(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(SystemExit) as stop:
        benchmark_cli.main(["cell", "ppo", "go_to_pose", "abc", "--plan", str(path), "--out", str(tmp_path / "o")])
    assert stop.value.code == 2 and "SEED a whole number or 'none'; got 'abc'" in capsys.readouterr().err
    for argv, message in [
        (["run", "--out", str(blocker / "out")], f"--out {blocker / 'out'}: cannot create the folder"),
        (["cell", "ppo", "go_to_pose", "0", "--out", str(blocker / "out")], "cannot create the folder"),
        (["report", "--doc", str(blocker / "b.md")], f"--doc {blocker / 'b.md'}: its folder {blocker} is a file"),
    ]:
        assert benchmark_cli.main([*argv, "--plan", str(path)]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_aggregates_of_known_scores():
    runs = np.array([[1.0, 0.0], [1.0, 0.5], [1.0, 1.0], [1.0, 0.5]])
    scores = {"a": runs, benchmark.BASELINE: np.array([[0.5, 0.5]])}
    points, intervals = benchmark.interval_estimates(scores, reps=500)
    assert points["a"]["mean"] == pytest.approx(np.mean(scores["a"]))
    # IQM: the mean of the middle half of the 8 sorted scores 0, 0.5, [0.5, 1, 1, 1], 1, 1
    assert points["a"]["iqm"] == pytest.approx(0.875)
    assert points["a"]["optimality_gap"] == pytest.approx(1.0 - 0.75)
    assert intervals["a"]["mean"][0] <= points["a"]["mean"] <= intervals["a"]["mean"][1]
    assert intervals[benchmark.BASELINE]["mean"] == [0.5, 0.5]  # one run: nothing to resample
    improvement = benchmark.improvement_over_baseline(scores, reps=500)
    # task 0: every run beats 0.5 (P = 1); task 1: one below, two ties, one above (P = 0.5)
    assert improvement["a"]["probability"] == pytest.approx(0.75)
    profiles, _ = benchmark.performance_profiles(scores, np.array([0.0, 0.6]), reps=100)
    np.testing.assert_allclose(profiles["a"], [7 / 8, 5 / 8])


def test_a_cell_is_worked_by_one_process_and_a_dead_ones_claim_is_taken_over(tmp_path):
    with benchmark.claim(tmp_path / "cell") as mine:
        assert mine
        with benchmark.claim(tmp_path / "cell") as again:  # held by a live process (this one)
            assert not again
    assert not (tmp_path / "cell" / ".claim").exists()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (tmp_path / "cell" / ".claim").write_text(json.dumps({"host": os.uname().nodename, "pid": int(dead.stdout)}))
    with benchmark.claim(tmp_path / "cell") as mine:
        assert mine
    (tmp_path / "cell" / ".claim").write_text(json.dumps({"host": "another-machine", "pid": 1}))
    with benchmark.claim(tmp_path / "cell") as mine:
        assert not mine


@pytest.mark.slow
def test_a_tiny_benchmark_runs_resumes_and_reports(tmp_path, capsys):
    os.environ.setdefault("MPLBACKEND", "Agg")
    plan_path, out, doc = tiny_plan(tmp_path), tmp_path / "out", tmp_path / "docs" / "benchmark.md"
    # one cell run by hand first: the runner must skip it
    assert benchmark_cli.main(["cell", "ppo", "go_to_pose", "0", "--plan", str(plan_path), "--out", str(out)]) == 0
    first = (out / "ppo" / "go_to_pose" / "seed_0" / "result.json").stat().st_mtime_ns
    assert benchmark_cli.main(["run", "--plan", str(plan_path), "--out", str(out), "--workers", "2"]) == 0
    assert "9 of 10 cells to run" in capsys.readouterr().err
    assert (out / "ppo" / "go_to_pose" / "seed_0" / "result.json").stat().st_mtime_ns == first
    plan = benchmark.load_plan(plan_path)
    for algorithm, task, seed in plan.cells():
        result = json.loads((benchmark.cell_dir(out, algorithm, task, seed) / "result.json").read_text())
        assert result["summary"]["episodes"] == 3 and 0.0 <= result["success_rate"] <= 1.0
        assert result["precision"] is not None and result["train_seconds"] > 0
    baseline = json.loads((out / "baseline" / "go_to_pose" / "result.json").read_text())
    assert baseline["summary"]["episodes"] == 3 and baseline["seed"] is None
    assert baseline["summary"]["time_to_goal"]["max"] is None or baseline["summary"]["time_to_goal"]["max"] <= 1.0
    assert benchmark_cli.main(["run", "--plan", str(plan_path), "--out", str(out)]) == 0
    assert "0 of 10 cells to run" in capsys.readouterr().err
    assert benchmark_cli.main(["report", "--plan", str(plan_path), "--out", str(out), "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert "8 of 8 runs have finished (all of them)" in text and "IQM (%)" in text
    payload = json.loads(doc.with_suffix(".json").read_text())
    assert payload["aggregate_success"]["runs_per_task"] == {"ppo": 2, "td3": 2, "baseline": 1}
    assert set(payload["probability_of_improvement_over_baseline"]) == {"ppo", "td3"}
    for name in ("interval_estimates", "performance_profiles", "probability_of_improvement"):
        assert (doc.parent / "benchmark" / f"{name}.png").stat().st_size > 10_000
