"""Configs, training, evaluation and recording end to end, in temporary folders."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from omni3_gym.experiment import config as config_module

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
sys.path.insert(0, str(ROOT / "train"))

import evaluate as evaluate_cli  # noqa: E402
import record as record_cli  # noqa: E402

import train as train_cli  # noqa: E402


def small(config_path: Path) -> list[str]:
    """Overrides that make a config train for a few hundred steps."""
    config = config_module.load(config_path)
    sets = [
        "n_envs=4",
        "eval.freq=256",
        "eval.episodes=2",
        "checkpoint.freq=256",
        "env.kwargs.max_episode_steps=60",
    ]
    if config["algo"] == "ppo":
        sets += ["algo_kwargs.n_steps=64", "algo_kwargs.batch_size=64", "algo_kwargs.n_epochs=1"]
    else:
        sets += ["algo_kwargs.learning_starts=300", "algo_kwargs.batch_size=32", "algo_kwargs.buffer_size=5000"]
    return [item for s in sets for item in ("--set", s)]


def test_there_are_the_five_documented_configs():
    names = {p.name for p in CONFIGS}
    assert {
        "ppo_go_to_pose.yaml",
        "sac_go_to_pose.yaml",
        "ppo_path_following.yaml",
        "sac_path_following.yaml",
        "sac_her_go_to_pose_goal.yaml",
    } <= names


@pytest.mark.slow
@pytest.mark.parametrize("config_path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_config_trains_evaluates_and_records(config_path, tmp_path, capsys):
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    run = tmp_path / "run"
    assert (
        train_cli.main(
            [str(config_path), "--run-dir", str(run), "--timesteps", "512", "--no-progress", *small(config_path)]
        )
        == 0
    )
    for name in ("config.yaml", "command.txt", "versions.json", "model.zip", "summary.json"):
        assert (run / name).exists(), name
    versions = json.loads((run / "versions.json").read_text())
    assert set(versions) == {"python", "omni3_gym", "stable_baselines3", "torch", "gymnasium", "numpy"}
    assert json.loads((run / "summary.json").read_text())["timesteps"] >= 512
    assert any((run / "checkpoints").glob("model_*_steps.zip"))
    assert any((run / "tb").iterdir())
    if (run / "best" / "best_model.zip").exists() and result_normalizes(run):
        assert (run / "best" / "vecnormalize.pkl").exists()  # the statistics that go with the best model
    assert evaluate_cli.main(["--run-dir", str(run), "--model", "final", "--episodes", "3", "--compare"]) == 0
    result = json.loads((run / "eval.json").read_text())
    assert set(result["results"]) == {f"{result_algo(run)} (final)", "baseline"}
    for summary in result["results"].values():
        assert summary["episodes"] == 3 and 0.0 <= summary["success_rate"] <= 1.0
    out = tmp_path / "rec"
    assert record_cli.main(["--run-dir", str(run), "--model", "final", "--out-dir", str(out), "--format", "gif"]) == 0
    assert (out / "scenario0.png").stat().st_size > 10_000
    assert list(out.glob("*.gif")) and list(out.glob("*.csv"))
    header = (next(out.glob("*.csv"))).read_text().splitlines()[0].split(",")
    assert header[:7] == ["t", "x", "y", "theta", "x_dot", "y_dot", "theta_dot"]


def result_normalizes(run: Path) -> bool:
    return bool(yaml.safe_load((run / "config.yaml").read_text())["normalize"])


def result_algo(run: Path) -> str:
    return yaml.safe_load((run / "config.yaml").read_text())["algo"]


@pytest.mark.parametrize(
    "change,message",
    [
        ({"n_env": 4}, "unknown key 'n_env'"),
        ({"eval": {"frequency": 4}}, "unknown key 'eval.frequency'"),
        ({"n_envs": "four"}, "'n_envs' must be a integer"),
        ({"algo": "dqn"}, "'algo' must be one of \\['ppo', 'sac'\\]"),
        ({"env": {"id": "CartPole-v1"}}, "'env.id' must be one of"),
        ({"total_timesteps": 0}, "'total_timesteps' must be >= 1"),
        ({"algo_kwargs": {"policy_kwargs": {"activation_fn": "nn.Tanh"}}}, "activation_fn' must be one of"),
        ({"normalize": {"obs": "yes"}}, "'normalize.obs' must be a boolean"),
    ],
)
def test_bad_configs_fail_naming_the_key_and_file(tmp_path, change, message):
    raw = yaml.safe_load((ROOT / "configs" / "ppo_go_to_pose.yaml").read_text())
    for key, value in change.items():
        if isinstance(value, dict) and isinstance(raw.get(key), dict):
            raw[key].update(value)
        else:
            raw[key] = value
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(config_module.ConfigError, match=message) as info:
        config_module.load(path)
    assert str(path) in str(info.value)


def test_the_cli_reports_a_bad_config_and_exits_2(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("env: {id: Omni3GoToPose-v0}\nalgo: ppo\nlearning_rate: 0.1\n")
    assert train_cli.main([str(path), "--run-dir", str(tmp_path / "run")]) == 2
    assert "unknown key 'learning_rate'" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_overrides_parse_yaml_values(tmp_path):
    config = config_module.load(ROOT / "configs" / "ppo_go_to_pose.yaml", ["algo_kwargs.gamma=0.95", "normalize=false"])
    assert config["algo_kwargs"]["gamma"] == 0.95 and config["normalize"] is False


def test_a_run_never_overwrites_another(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "something").write_text("x")
    assert train_cli.main([str(ROOT / "configs" / "ppo_go_to_pose.yaml"), "--run-dir", str(run)]) == 2


@pytest.mark.slow
def test_an_interrupted_run_resumes_to_the_same_total(tmp_path):
    run = tmp_path / "run"
    total = 6000
    args = [sys.executable, str(ROOT / "train" / "train.py"), str(ROOT / "configs" / "ppo_go_to_pose.yaml"),
            "--run-dir", str(run), "--timesteps", str(total), "--no-progress",
            *small(ROOT / "configs" / "ppo_go_to_pose.yaml")]  # fmt: skip
    process = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.time() + 240
    while time.time() < deadline and not any((run / "checkpoints").glob("model_*_steps.zip")):
        time.sleep(0.2)
    process.send_signal(signal.SIGTERM)
    output, _ = process.communicate(timeout=240)
    assert process.returncode == 130, output.decode()
    summary = json.loads((run / "summary.json").read_text())
    assert not summary["finished"] and summary["timesteps"] < total
    assert not (run / "model.zip").exists()
    resumed = subprocess.run([sys.executable, str(ROOT / "train" / "train.py"), "--resume", str(run), "--no-progress"],
                             cwd=ROOT, capture_output=True, timeout=300)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr.decode()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["finished"] and total <= summary["timesteps"] < total + 4 * 64
    assert (run / "model.zip").exists()
