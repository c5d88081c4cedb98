"""Sweeps: search spaces checked, two workers sharing one Optuna study, the best trial as a config."""

from pathlib import Path

import pytest

from omni3_gym.experiment import config as config_module
from omni3_gym.experiment import sweep

optuna = pytest.importorskip("optuna")
ROOT = Path(__file__).resolve().parents[2]

from omni3_gym.cli import sweep as sweep_cli  # noqa: E402

CONFIG = ROOT / "configs" / "ppo_go_to_pose.yaml"
SPACE = """
metric: mean_reward
timesteps: 512
fixed: {n_envs: 4, eval.freq: 256, eval.episodes: 2, checkpoint.freq: 512, algo_kwargs.n_steps: 64,
        algo_kwargs.batch_size: 64, env.kwargs.max_episode_steps: 60}
pruner: {n_startup_trials: 1, n_warmup_evaluations: 0}
params:
  algo_kwargs.learning_rate: {type: float, low: 1.0e-4, high: 3.0e-3, log: true}
  algo_kwargs.n_epochs: {type: int, low: 1, high: 3}
  algo_kwargs.gamma: {type: categorical, choices: [0.98, 0.99]}
"""


def test_the_shipped_search_space_is_valid():
    space = sweep.load_space(sweep.space_path(CONFIG))
    sweep.check_space(config_module.load(CONFIG), space, str(CONFIG))
    assert "algo_kwargs.learning_rate" in space.params


@pytest.mark.parametrize(
    "text, message",
    [
        ("params: {}", "'params' must map"),
        ("colour: red\nparams: {gamma: {type: float, low: 0.9, high: 0.99}}", "unknown key"),
        ("params: {algo_kwargs.gamma: {type: float, low: 0.99, high: 0.9}}", "low must be below high"),
        ("params: {algo_kwargs.learning_rate: {type: float, low: 0, high: 1, log: true}}", "log-scale"),
        ("params: {algo_kwargs.n_epochs: {type: int, low: 1.5, high: 3}}", "finite integer"),
        ("params: {algo_kwargs.gamma: {type: normal}}", "float, int or categorical"),
        ("metric: loss\nparams: {algo_kwargs.gamma: {type: categorical, choices: [0.9]}}", "'metric' must be one of"),
    ],
)
def test_bad_search_spaces_name_the_key(tmp_path, text, message):
    path = tmp_path / "s.sweep.yaml"
    path.write_text(text)
    with pytest.raises(config_module.ConfigError, match=message):
        sweep.load_space(path)


@pytest.mark.parametrize(
    "text, message",
    [
        ("timesteps: 100\nparams: {algo_kwargs.n_epochs: {type: int, low: 1, high: 3}}", "eval.freq"),
        ("params: {algo_kwargs.n_epochz: {type: int, low: 1, high: 3}}", "unknown key 'algo_kwargs.n_epochz'"),
    ],
)
def test_a_space_that_cannot_run_fails_before_any_trial(tmp_path, capsys, text, message):
    path = tmp_path / "s.sweep.yaml"
    path.write_text(text)
    assert sweep_cli.main([str(CONFIG), "--trials", "2", "--space", str(path), "--dir", str(tmp_path / "d")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


@pytest.mark.slow
def test_two_workers_share_one_study_and_every_trial_runs_once(tmp_path, capsys):
    space, folder = tmp_path / "space.yaml", tmp_path / "sweep"
    space.write_text(SPACE)
    code = sweep_cli.main([str(CONFIG), "--trials", "5", "--workers", "2", "--space", str(space), "--dir",
                           str(folder), "--seed", "0"])  # fmt: skip
    assert code == 0, [p.read_text()[-2000:] for p in folder.glob("worker_*.log")]
    study = optuna.load_study(study_name=CONFIG.stem, storage=sweep.storage(folder, None))
    trials = study.get_trials()
    assert sorted(t.number for t in trials) == [0, 1, 2, 3, 4]  # five trials, each once
    assert all(t.state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED) for t in trials)
    assert sorted(p.name for p in folder.glob("trial_*")) == [f"trial_{n}" for n in range(5)]
    assert len({t.user_attrs["worker"] for t in trials}) == 2  # both workers took trials
    # the best trial as a config that train.py takes as it is, with the config's own budget
    best = config_module.load(folder / "best.yaml")
    config_module.check_runnable(best, "best.yaml")
    winner = max((t for t in trials if t.state == optuna.trial.TrialState.COMPLETE), key=lambda t: t.value)
    assert best["algo_kwargs"]["learning_rate"] == winner.params["algo_kwargs.learning_rate"]
    assert best["total_timesteps"] == config_module.load(CONFIG)["total_timesteps"]
    # run again: the study is full, nothing more is trained
    assert sweep_cli.main([str(CONFIG), "--trials", "5", "--space", str(space), "--dir", str(folder)]) == 0
    assert len(optuna.load_study(study_name=CONFIG.stem, storage=sweep.storage(folder, None)).trials) == 5


def test_a_seed_storage_or_folder_that_cannot_serve_is_named_before_any_trial(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    folder = ["--trials", "2", "--dir", str(tmp_path / "d")]
    for argv, message in [
        (["--seed", "-1"], "--seed must be in [0, 2**32 - 1]"),
        (
            ["--seed", str(2**32 - 1), "--workers", "2"],
            "--seed must be in [0, 2**32 - 2] (worker k's sampler: seed + k)",
        ),
    ]:
        with pytest.raises(SystemExit) as stop:
            sweep_cli.main([str(CONFIG), *folder, *argv])
        assert stop.value.code == 2 and message in capsys.readouterr().err
    for argv, message in [
        (["--storage", "nodb://x"], "--storage nodb://x: a database URL must start with one of"),
        (["--storage", f"sqlite:///{blocker}/x.db"], f"--storage sqlite:///{blocker}/x.db: cannot open the database"),
        (["--storage", str(blocker / "journal.log")], f"cannot write the study's journal {blocker / 'journal.log'}"),
        (["--dir", str(blocker / "d")], f"--dir {blocker / 'd'}: cannot create the folder"),
    ]:
        assert sweep_cli.main([str(CONFIG), *folder, *argv]) == 2
        assert message in capsys.readouterr().err
    assert sorted(path.name for path in tmp_path.iterdir()) == ["file"]
