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

ROOT = Path(__file__).resolve().parents[2]
# the run configs: not the benchmark's plan, nor the sweeps' search spaces beside the configs
CONFIGS = sorted(
    p for p in (ROOT / "configs").glob("*.yaml") if p.name != "benchmark.yaml" and not p.name.endswith(".sweep.yaml")
)

from omni3_gym.cli import evaluate as evaluate_cli  # noqa: E402
from omni3_gym.cli import record as record_cli  # noqa: E402
from omni3_gym.cli import train as train_cli  # noqa: E402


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


def small_run_command(run: Path, total: int) -> list[str]:
    """The command line of a small PPO go-to-pose run of ``total`` steps into ``run``."""
    config = ROOT / "configs" / "ppo_go_to_pose.yaml"
    return [sys.executable, str(ROOT / "train" / "train.py"), str(config), "--run-dir", str(run),
            "--timesteps", str(total), "--no-progress", *small(config)]  # fmt: skip


def test_there_is_a_config_per_algorithm_and_task_and_the_her_config():
    names = {p.name for p in CONFIGS}
    tasks = ("go_to_pose", "go_to_pose_realistic", "path_following", "path_following_realistic")
    assert {f"{a}_{t}.yaml" for a in config_module.ALGORITHMS for t in tasks} | {
        "sac_her_go_to_pose_goal.yaml"
    } <= names
    for path in CONFIGS:
        assert config_module.load(path)["algo"] == path.name.split("_")[0], path.name


# trained end to end: every algorithm on every ideal task, and one realistic config of each drive path
# (the realistic variants of the other algorithms differ from these only by the env id, which
# test_every_config_is_runnable builds)
TRAINED = [p for p in CONFIGS if "realistic" not in p.stem or p.stem == "ppo_go_to_pose_realistic"]


def test_every_config_is_runnable():
    for path in CONFIGS:
        config_module.check_runnable(config_module.load(path), str(path))


@pytest.mark.slow
@pytest.mark.parametrize("config_path", TRAINED, ids=[p.stem for p in TRAINED])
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
    assert set(result["results"]) == {f"{result_algo(run)} (model.zip)", "baseline"}
    for summary in result["results"].values():
        assert summary["episodes"] == 3 and 0.0 <= summary["success_rate"] <= 1.0
    # on an id of other observations, or with an argument the env lacks: named before any scenario runs
    env_id = yaml.safe_load((run / "config.yaml").read_text())["env"]["id"]
    other = "Omni3GoToPose-v0" if "PathFollowing" in env_id else "Omni3PathFollowing-v0"
    capsys.readouterr()
    for cli in (evaluate_cli, record_cli):
        assert cli.main(["--run-dir", str(run), "--model", "final", "--env", other]) == 2
        assert f"the run's policy ({env_id}) observes" in capsys.readouterr().err
    assert evaluate_cli.main(["--run-dir", str(run), "--model", "final", "--set", "foo=1"]) == 2
    assert "got unknown argument(s) ['foo']" in capsys.readouterr().err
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
        ({"n_envs": "four"}, "'n_envs' must be an integer"),
        ({"algo": "dqn"}, "'algo' must be one of \\['ppo', 'sac', 'td3', 'tqc'\\]"),
        ({"env": {"id": "CartPole-v1"}}, "'env.id' must be one of"),
        ({"total_timesteps": 0}, "'total_timesteps' must be >= 1"),
        ({"algo_kwargs": {"policy_kwargs": {"activation_fn": "nn.Tanh"}}}, "activation_fn' must be one of"),
        ({"normalize": {"obs": "yes"}}, "'normalize.obs' must be a boolean"),
        ({"algo_kwargs": {"action_noise": {"type": "normal", "std": 0.1}}}, "is for the off-policy algorithms"),
        ({"algo": "td3", "algo_kwargs": {"action_noise": {"type": "pink", "std": 0.1}}}, r"action_noise'.type must be"),
        ({"algo": "td3", "algo_kwargs": {"action_noise": {"type": "normal", "std": -1}}}, "std must be a positive"),
        ({"algo": "td3", "algo_kwargs": {"action_noise": 0.1}}, r"must be a mapping \{type: normal"),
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


def test_td3_action_noise_is_built_from_yaml():
    from stable_baselines3.common.noise import NormalActionNoise

    config = config_module.load(ROOT / "configs" / "td3_go_to_pose.yaml")
    noise = config_module.sb3_kwargs(config)["action_noise"]
    assert isinstance(noise, NormalActionNoise)
    assert noise._sigma.tolist() == [0.1, 0.1, 0.1] and noise._mu.tolist() == [0.0, 0.0, 0.0]


def test_evaluate_and_record_name_an_unknown_env_id_and_write_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # record's default folder would be made here
    assert evaluate_cli.main(["--policy", "baseline", "--env", "Omni3GoToPose-v7", "--episodes", "2"]) == 2
    assert "unknown environment id 'Omni3GoToPose-v7'" in capsys.readouterr().err
    assert record_cli.main(["--policy", "baseline", "--env", "Omni3Nope-v0"]) == 2
    err = capsys.readouterr().err
    assert "unknown environment id 'Omni3Nope-v0'" in err and "'Omni3GoToPose-v0'" in err
    assert list(tmp_path.iterdir()) == []


def test_evaluate_refuses_a_planner_it_would_ignore_and_an_out_it_cannot_write_before_any_scenario(
    tmp_path, capsys, monkeypatch
):
    ran = []
    monkeypatch.setattr(evaluate_cli, "run_scenarios", lambda *args, **kwargs: ran.append(args))
    baseline = ["--policy", "baseline", "--episodes", "2"]
    blocker = tmp_path / "file"
    blocker.write_text("x")
    cases = [
        ([*baseline, "--env", "Omni3GoToPose-v0", "--planner", "grid"], "planners are for the navigation tasks"),
        ([*baseline, "--env", "Omni3Navigation-v0", "--out", str(blocker / "e.json")], f"folder {blocker} is a file"),
        ([*baseline, "--env", "Omni3Navigation-v0", "--out", str(tmp_path)], "is a folder; give a file name"),
    ]
    for argv, message in cases:
        assert evaluate_cli.main(argv) == 2
        assert message in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        evaluate_cli.main(["--run-dir", str(tmp_path), "--planner", "grid"])
    assert stop.value.code == 2 and "--planner chooses the baseline's planner" in capsys.readouterr().err
    assert ran == []


def test_record_refuses_bad_scenarios_options_and_out_dir_before_writing(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    baseline = ["--policy", "baseline", "--env", "Omni3GoToPose-v0", "--no-video"]
    out = ["--out-dir", str(tmp_path / "rec")]
    for argv, message in [
        ([*baseline, *out, "--scenarios", "-1"], "--scenarios are evaluation scenario numbers, 0 or more; got -1"),
        ([*baseline, *out, "--scenarios", "0", "3", "0"], "--scenarios lists [0] more than once"),
    ]:
        with pytest.raises(SystemExit) as stop:
            record_cli.main(argv)
        assert stop.value.code == 2 and message in capsys.readouterr().err
    assert record_cli.main([*baseline, *out, "--speed", "2"]) == 2
    assert "unknown reset option(s) ['speed'] for go_to_pose" in capsys.readouterr().err
    assert record_cli.main([*baseline, "--out-dir", str(blocker / "rec")]) == 2
    assert f"--out-dir {blocker / 'rec'}: cannot create the folder" in capsys.readouterr().err
    assert sorted(path.name for path in tmp_path.iterdir()) == ["file"]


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
    args = small_run_command(run, total)
    process = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.time() + 240
    while time.time() < deadline and not any((run / "checkpoints").glob("model_*_steps.zip")):
        time.sleep(0.2)
    process.send_signal(signal.SIGTERM)
    output, _ = process.communicate(timeout=240)
    assert process.returncode == 128 + signal.SIGTERM, output.decode()
    summary = json.loads((run / "summary.json").read_text())
    assert not summary["finished"] and summary["timesteps"] < total
    assert not (run / "model.zip").exists()
    resumed = subprocess.run([sys.executable, str(ROOT / "train" / "train.py"), "--resume", str(run), "--no-progress"],
                             cwd=ROOT, capture_output=True, timeout=300)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr.decode()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["finished"] and total <= summary["timesteps"] < total + 4 * 64
    assert (run / "model.zip").exists()


@pytest.mark.parametrize(
    ("text", "overrides", "message"),
    [
        ("algo_kwargs: {n_stepz: 128}", [], r"unknown key 'algo_kwargs.n_stepz' for ppo; did you mean 'n_steps'\?"),
        ("algo_kwargs: {gamma: high}", [], r"'algo_kwargs.gamma' must be a number, got 'high'"),
        ("algo_kwargs: {n_steps: 6.5}", [], r"'algo_kwargs.n_steps' must be an integer, got 6.5"),
        ("policy: BigPolicy", [], r"'policy' must be one of \['CnnPolicy', 'MlpPolicy', 'MultiInputPolicy'\]"),
        ("env: {id: Omni3GoToPose-v0, kwargs: {dt: 0}}", [], r"'env.kwargs' are not accepted .* dt must be"),
        ("env: {id: Omni3GoToPose-v0, kwargs: {friction: coulomb}}", [], r"pass robot=\{'friction': ...\}"),
        ("", ["--set", "algo_kwargs.seed=3"], r"'algo_kwargs.seed' is set by the training script"),
        ("algo_kwargs: {gamma: 1.5}", [], r"'algo_kwargs.gamma' must be in \[0, 1\], got 1.5"),
        ("", ["--set", "algo_kwargs.n_steps=-5"], r"'algo_kwargs.n_steps' must be in \[1, inf\), got -5"),
        ("algo_kwargs: {learning_rate: 0}", [], r"'algo_kwargs.learning_rate' must be in \(0, inf\), got 0"),
        ("algo_kwargs: {batch_size: 1}", [], r"'algo_kwargs.batch_size' must be in \[2, inf\), got 1"),
        ("algo: sac\nalgo_kwargs: {tau: 0.0}", [], r"'algo_kwargs.tau' must be in \(0, 1\], got 0.0"),
        ("algo: sac\nalgo_kwargs: {gradient_steps: 0}", [], r"'algo_kwargs.gradient_steps' must be -1 .* got 0"),
        ("", ["--seed", "-1"], r"'seed' must be in \[0, 2\*\*32 - 1\] \(NumPy's global seed\), got -1"),
        ("algo_kwargs: {policy_kwargs: {net_arc: [64]}}", [], r"'algo_kwargs.policy_kwargs.net_arc' .* 'net_arch'\?"),
        ("algo: tqc\nalgo_kwargs: {top_quantiles_to_drop_per_net: 25}", [], r"below n_quantiles \(25\), got 25"),
        ("algo: sac\nalgo_kwargs: {train_freq: [1, epoch]}", [], r"\[n, episode\] with n >= 1, got \[1, 'epoch'\]"),
        ("algo: sac\nalgo_kwargs: {train_freq: [1, episode]}", [], r"takes with one env only: set n_envs to 1"),
        ("normalize: {clip_obs: 0}", [], r"'normalize.clip_obs' must be a finite number > 0, got 0"),
        ("algo: sac\nalgo_kwargs: {ent_coef: auto0.1}", [], r"'auto' or 'auto_<start>', got 'auto0.1'"),
        ("algo: sac\nalgo_kwargs: {target_entropy: high}", [], r"must be a number or 'auto', got 'high'"),
        ("seed: 4294967296", [], r"'seed' must be in \[0, 2\*\*32 - 1\] .* got 4294967296"),
    ],
)
def test_the_whole_config_is_checked_before_any_work(tmp_path, capsys, text, overrides, message):
    path = tmp_path / "bad.yaml"
    path.write_text("env: {id: Omni3GoToPose-v0}\nalgo: ppo\n" + text + "\n")
    run = tmp_path / "run"
    assert train_cli.main([str(path), "--run-dir", str(run), *overrides]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "Traceback" not in err
    assert __import__("re").search(message, err), err
    assert not run.exists()


@pytest.mark.parametrize("flags", [[], ["--seeds", "0-1"]])
def test_a_run_folder_that_cannot_be_made_is_named_with_the_flag_to_change(tmp_path, capsys, flags):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    run = blocker / "run"  # under a file: no folder can be made there
    assert train_cli.main([str(ROOT / "configs" / "ppo_go_to_pose.yaml"), "--run-dir", str(run), *flags]) == 2
    err = capsys.readouterr().err
    assert f"--run-dir {run}: cannot create the folder (Not a directory)" in err, err


def test_an_episodic_train_freq_reaches_sb3_as_the_tuple_it_takes():
    config = config_module.load(
        ROOT / "configs" / "sac_go_to_pose.yaml", ["n_envs=1", "algo_kwargs.train_freq=[2, episode]"]
    )
    config_module.check_runnable(config, "sac_go_to_pose.yaml")
    assert config_module.sb3_kwargs(config)["train_freq"] == (2, "episode")  # a YAML list, which SB3 refuses


def test_a_her_start_before_the_first_episode_ends_is_a_config_error(tmp_path, capsys):
    """SB3's HER raises mid-run when it samples before an episode has ended; measured: learning_starts 156 runs
    with 4 sub-envs of 40-step episodes, 155 does not. A run that never samples (too short) is let through."""
    config = ROOT / "configs" / "sac_her_go_to_pose_goal.yaml"  # dt 0.1 s: 40 steps in its 4 s, 4 sub-envs
    run = tmp_path / "run"
    cases = [
        (["--set", "algo_kwargs.learning_starts=155"], "must be at least (episode steps - 1) x n_envs = (40 - 1) x 4"),
        (["--set", "env.kwargs.time_limit=.inf"], "Omni3GoToPoseGoal-v0's never end here (time_limit is infinite)"),
    ]
    for flags, message in cases:
        assert train_cli.main([str(config), "--run-dir", str(run), *flags]) == 2
        assert message in capsys.readouterr().err
    assert not run.exists()
    short = config_module.load(config, ["env.kwargs.time_limit=.inf", "total_timesteps=2000"])  # starts at 2,000
    config_module.check_runnable(short, str(config))


def test_scientific_notation_is_a_number_in_the_file_and_in_set(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("env: {id: Omni3GoToPose-v0}\nalgo: ppo\nalgo_kwargs: {learning_rate: 3e-4}\n")
    assert config_module.load(path)["algo_kwargs"]["learning_rate"] == 3e-4
    config = config_module.load(path, ["algo_kwargs.learning_rate=1e-3", "total_timesteps=2e5"])
    assert config["algo_kwargs"]["learning_rate"] == 1e-3
    assert config["total_timesteps"] == 200_000 and isinstance(config["total_timesteps"], int)
    with pytest.raises(config_module.ConfigError, match="'total_timesteps' must be an integer, got 2.5"):
        config_module.load(path, ["total_timesteps=2.5"])


@pytest.mark.parametrize("flags", [["--seed", "1"], ["--timesteps", "100"], ["--set", "n_envs=2"], []])
def test_a_config_that_is_not_a_mapping_is_an_error_naming_the_file(tmp_path, capsys, flags):
    path = tmp_path / "list.yaml"
    path.write_text("- env\n- algo\n")
    assert train_cli.main([str(path), "--run-dir", str(tmp_path / "run"), *flags]) == 2
    assert f"{path}: the config must be a mapping of keys to values, got a list" in capsys.readouterr().err


def test_a_resumed_evaluation_keeps_the_history_and_the_best_score(tmp_path):
    import numpy as np
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import EvalCallback

    from omni3_gym.experiment.training import _resumable_eval_callback
    from omni3_gym.sb3 import make_sb3_vec_env

    (tmp_path / "eval").mkdir()
    np.savez(
        tmp_path / "eval" / "evaluations.npz",
        timesteps=[100, 200, 300],
        results=[[1.0, 2.0], [25.76, 25.76], [3.0, 3.0]],
        ep_lengths=[[5, 5], [6, 6], [7, 7]],
        successes=[[False, True], [True, True], [False, False]],
    )
    venv = make_sb3_vec_env("Omni3GoToPose-v0", 2, seed=0)
    callback = _resumable_eval_callback(EvalCallback)(venv, log_path=str(tmp_path / "eval"), resumed_at=200)
    callback.init_callback(PPO("MlpPolicy", venv, n_steps=8, batch_size=8, device="cpu"))
    assert callback.best_mean_reward == 25.76  # a worse evaluation will not replace the best model
    assert callback.evaluations_timesteps == [100, 200]  # the one after the checkpoint is redone
    assert callback.evaluations_results == [[1.0, 2.0], [25.76, 25.76]]
    assert callback.evaluations_successes == [[False, True], [True, True]]


@pytest.mark.slow
def test_interrupted_twice_the_run_keeps_every_evaluation_checkpoint_and_the_best_model(tmp_path):
    import numpy as np
    from stable_baselines3 import PPO

    run = tmp_path / "run"
    total = 9000
    first = small_run_command(run, total)
    resume = [sys.executable, str(ROOT / "train" / "train.py"), "--resume", str(run), "--no-progress"]
    seen_checkpoints: set[str] = set()
    evaluations_before = 0
    for session, (args, sig) in enumerate([(first, signal.SIGINT), (resume, signal.SIGTERM), (resume, None)]):
        process = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        if sig is not None:
            deadline = time.time() + 240
            while (
                time.time() < deadline
                and len(set((run / "checkpoints").glob("model_*_steps.zip"))) <= len(seen_checkpoints) + 1
            ):
                time.sleep(0.2)
            process.send_signal(sig)
        output, _ = process.communicate(timeout=300)
        assert process.returncode == (0 if sig is None else 128 + sig), (session, output.decode())
        checkpoints = {p.name for p in (run / "checkpoints").glob("model_*_steps.zip")}
        assert seen_checkpoints <= checkpoints, f"session {session} lost {seen_checkpoints - checkpoints}"
        seen_checkpoints = checkpoints
        with np.load(run / "eval" / "evaluations.npz") as data:
            timesteps, results = data["timesteps"], data["results"]
        assert len(timesteps) > evaluations_before, session  # every session adds, none replaces
        assert np.all(np.diff(timesteps) > 0)
        evaluations_before = len(timesteps)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["finished"] and total <= summary["timesteps"]
    best = PPO.load(run / "best" / "best_model.zip", device="cpu")
    assert best.num_timesteps == timesteps[int(np.argmax(results.mean(axis=1)))]  # the best over all sessions
    assert (run / "model.zip").exists()


def test_a_folder_left_by_a_failed_start_is_resumed_from_step_zero(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    config = config_module.load(
        ROOT / "configs" / "ppo_go_to_pose.yaml",
        [s for s in small(ROOT / "configs" / "ppo_go_to_pose.yaml") if s != "--set"],
    )
    config_module.dump(config, run / "config.yaml")  # what a start that failed before its first checkpoint leaves
    (run / "command.txt").write_text("train/train.py ...\n")
    assert train_cli.main([str(ROOT / "configs" / "ppo_go_to_pose.yaml"), "--run-dir", str(run)]) == 2
    assert f"continue it with --resume {run}" in capsys.readouterr().err
    assert train_cli.main(["--resume", str(run), "--timesteps", "256", "--no-progress"]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["finished"] and summary["timesteps"] >= 256
    assert (run / "model.zip").exists()


def test_a_config_the_algorithm_refuses_when_built_is_a_named_error_and_its_folder_resumes(tmp_path, capsys):
    """A combination only SB3 checks, as it builds the model (PPO: n_steps * n_envs > 1), comes after the run
    folder exists: exit 2 naming the run's config.yaml and the way on, without a traceback; corrected there,
    ``--resume`` starts it from step 0 (and checks the edited config first)."""
    config = ROOT / "configs" / "ppo_go_to_pose.yaml"
    run = tmp_path / "run"
    sets = ["--set", "n_envs=1", "--set", "algo_kwargs.n_steps=1", "--set", "algo_kwargs.batch_size=2"]
    assert train_cli.main([str(config), "--run-dir", str(run), "--no-progress", *small(config), *sets]) == 2
    err = capsys.readouterr().err
    expected = (
        f"error: {run / 'config.yaml'}: 'algo_kwargs' (with n_envs = 1) are not accepted by ppo: `n_steps * n_envs` "
        f"must be greater than 1. Currently n_steps=1 and n_envs=1; correct the config, then --resume {run}"
    )
    assert expected in err and "Traceback" not in err
    text = (run / "config.yaml").read_text()
    (run / "config.yaml").write_text(text.replace("gamma: 0.99", "gamma: 1.5"))
    assert train_cli.main(["--resume", str(run), "--no-progress"]) == 2
    assert f"{run / 'config.yaml'}: 'algo_kwargs.gamma' must be in [0, 1], got 1.5" in capsys.readouterr().err
    (run / "config.yaml").write_text(text.replace("n_steps: 1\n", "n_steps: 64\n"))
    assert train_cli.main(["--resume", str(run), "--timesteps", "128", "--no-progress"]) == 0
    assert json.loads((run / "summary.json").read_text())["finished"]


@pytest.mark.slow
def test_ctrl_c_during_start_up_exits_130_without_a_traceback(tmp_path):
    run = tmp_path / "run"
    args = [sys.executable, str(ROOT / "train" / "train.py"), str(ROOT / "configs" / "ppo_go_to_pose.yaml"),
            "--run-dir", str(run), "--no-progress"]  # fmt: skip
    process = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(1.5)  # importing torch and checking the config take longer than this
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGINT, err.decode()
    assert b"Traceback" not in err


def test_corrupted_run_files_are_named_errors(tmp_path):
    from omni3_gym.experiment.evaluation import DamagedFileError, load_run_policy

    run = tmp_path / "run"
    assert train_cli.main([str(ROOT / "configs" / "ppo_go_to_pose.yaml"), "--run-dir", str(run), "--timesteps", "256",
                           "--no-progress", *small(ROOT / "configs" / "ppo_go_to_pose.yaml")]) == 0  # fmt: skip
    stats = run / "vecnormalize.npz"
    stats.write_bytes(stats.read_bytes()[:100])  # truncated
    with pytest.raises(DamagedFileError, match=r"vecnormalize.npz: not normalisation statistics this package wrote"):
        load_run_policy(run, "final")
    stats.unlink()
    pickled = run / "vecnormalize.pkl"
    pickled.write_bytes(pickled.read_bytes()[:100])  # truncated, and loaded only when trusted
    with pytest.raises(DamagedFileError, match=r"vecnormalize.pkl: the VecNormalize statistics cannot be read"):
        load_run_policy(run, "final", trust_pickles=True)
    (run / "model.zip").write_bytes(b"not a zip file")
    with pytest.raises(DamagedFileError, match=r"model.zip: the model cannot be read"):
        load_run_policy(run, "final")
    with pytest.raises(FileNotFoundError, match="no checkpoint in .*checkpoints"):
        import shutil

        shutil.rmtree(run / "checkpoints")
        load_run_policy(run, "latest")


def test_the_progress_bar_counts_the_steps_the_session_really_runs(tmp_path, capsys):
    from omni3_gym.experiment.training import expected_steps

    ppo = config_module.load(ROOT / "configs" / "ppo_go_to_pose.yaml", ["n_envs=16", "algo_kwargs.n_steps=128"])
    assert expected_steps(ppo, 1_500_000) == 1_501_184  # 733 rollouts of 16 x 128, as SB3 runs them
    sac = config_module.load(ROOT / "configs" / "sac_go_to_pose.yaml", ["n_envs=4"])
    assert expected_steps(sac, 1001) == 1004
    run = tmp_path / "run"
    flags = ["--run-dir", str(run), "--timesteps", "300", *small(ROOT / "configs" / "ppo_go_to_pose.yaml")]
    assert train_cli.main([str(ROOT / "configs" / "ppo_go_to_pose.yaml"), *flags]) == 0
    out, err = capsys.readouterr()
    # on stderr (not a terminal here: plain lines), to the real total: two rollouts of 4 x 64
    assert "progress: 512 of 512 steps (100 %)" in err and "progress: " not in out


def test_ctrl_c_while_the_learners_import_is_raised_once_they_are_imported(tmp_path, monkeypatch):
    """A SIGINT in the middle of the import (where torch's C++ would abort on a KeyboardInterrupt) lets the
    import finish, then comes as a KeyboardInterrupt; the handler before it is back in place."""
    from omni3_gym.experiment.imports import import_learners

    fake = tmp_path / "stable_baselines3"
    fake.mkdir()
    (fake / "__init__.py").write_text(
        "import os, signal, time\nos.kill(os.getpid(), signal.SIGINT)\ntime.sleep(0.2)\nfinished = True\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "stable_baselines3", raising=False)
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        import_learners()
    assert sys.modules["stable_baselines3"].finished  # the module's body ran to its end
    assert signal.getsignal(signal.SIGINT) is before
    import_learners()  # imported: nothing held back, nothing raised
