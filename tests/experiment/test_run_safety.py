"""Hostile and damaged run folders: opening a run never runs code from it, a finished run is never overwritten,
and every damaged file is a one-line error with exit status 2.

One small PPO run is trained once for the module; each test works on a copy of it. The payloads create a marker
file when unpickled: a ``vecnormalize.pkl`` whose ``__reduce__`` calls ``os.system``, and the same call
cloudpickled into the ``:serialized:`` entry of ``model.zip``'s ``data`` (``lr_schedule``), where SB3's ``load``
would unpickle it.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from omni3_gym.experiment import config as config_module
from omni3_gym.experiment import run_files

ROOT = Path(__file__).resolve().parents[2]

from omni3_gym.cli import evaluate as evaluate_script  # noqa: E402
from omni3_gym.cli import export as export_script  # noqa: E402
from omni3_gym.cli import record as record_script  # noqa: E402
from omni3_gym.cli import train as train_script  # noqa: E402

SMALL = [
    "--set", "n_envs=4", "--set", "eval.freq=256", "--set", "eval.episodes=2", "--set", "checkpoint.freq=100000",
    "--set", "env.kwargs.max_episode_steps=60", "--set", "algo_kwargs.n_steps=64", "--set", "algo_kwargs.batch_size=64",
    "--set", "algo_kwargs.n_epochs=1",
]  # fmt: skip


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run = tmp_path_factory.mktemp("trained") / "run"
    config = str(ROOT / "configs" / "ppo_go_to_pose.yaml")
    status = train_script.main([config, "--run-dir", str(run), "--timesteps", "512", "--no-progress", *SMALL])
    assert status == 0
    return run


@pytest.fixture
def run(trained, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(trained, copy)
    return copy


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _poison_statistics(run: Path, marker: Path) -> list[Path]:
    """Every VecNormalize pickle of the run replaced by the payload."""
    pickles = sorted(run.rglob("*vecnormalize*.pkl"))
    assert pickles
    for path in pickles:
        path.write_bytes(pickle.dumps(_Payload(marker)))
    return pickles


def _poison_model(path: Path, marker: Path) -> None:
    """``lr_schedule``'s ``:serialized:`` entry in the zip's ``data`` replaced by the payload, cloudpickled."""
    import cloudpickle

    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(members["data"])
    assert ":serialized:" in data["lr_schedule"]
    data["lr_schedule"][":serialized:"] = base64.b64encode(cloudpickle.dumps(_Payload(marker))).decode()
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)


def _commands(run: Path, out: Path) -> dict[str, tuple]:
    return {
        "evaluate": (evaluate_script.main, ["--run-dir", str(run), "--model", "final", "--episodes", "2",
                                            "--out", str(out / "eval.json")]),
        "record": (record_script.main, ["--run-dir", str(run), "--model", "final", "--out-dir", str(out / "rec"),
                                        "--no-video"]),
        "export": (export_script.main, ["--run-dir", str(run), "--model", "final", "--out", str(out / "p.onnx")]),
    }  # fmt: skip


def test_the_two_payloads_fire_where_a_pickle_is_loaded(tmp_path):
    """The payloads are real: loading them the way SB3 and VecNormalize do creates the marker."""
    marker = tmp_path / "PWNED"
    pickle.loads(pickle.dumps(_Payload(marker)))
    assert marker.exists()


@pytest.mark.parametrize("command", ["evaluate", "record", "export"])
def test_a_poisoned_run_folder_runs_no_code_and_still_works_from_its_safe_files(run, tmp_path, command, capsys):
    marker = tmp_path / "PWNED"
    _poison_statistics(run, marker)
    for model in (run / "model.zip", run / "best" / "best_model.zip"):
        _poison_model(model, marker)
    main, argv = _commands(run, tmp_path)[command]
    assert main(argv) == 0, capsys.readouterr().err
    assert not marker.exists()


def test_the_exported_policy_of_a_poisoned_run_deploys_without_running_code(run, tmp_path):
    """Deployment reads the export (ONNX and its JSON report) and builds observations with ``deploy.Observer``."""
    import onnxruntime

    from omni3_gym.deploy import Observer

    marker = tmp_path / "PWNED"
    _poison_statistics(run, marker)
    _poison_model(run / "model.zip", marker)
    assert export_script.main(["--run-dir", str(run), "--model", "final", "--out", str(tmp_path / "p.onnx")]) == 0
    report = json.loads((tmp_path / "p.onnx.json").read_text())
    observer = Observer(report["env_id"])
    observer.reset(goal=[1.0, 0.5, 0.0])
    obs = observer(np.zeros(3), np.zeros(3), np.zeros(3))
    action = onnxruntime.InferenceSession(str(tmp_path / "p.onnx")).run(["action"], {"observation": obs[None]})[0]
    assert action.shape == (1, 3) and np.isfinite(action).all()
    assert not marker.exists()


@pytest.mark.parametrize("command", ["evaluate", "record", "export"])
def test_a_run_with_pickled_statistics_only_needs_trust_pickles_and_says_why(run, tmp_path, command, capsys):
    """A folder from before .npz statistics (the payload in its pickles): refused, naming --trust-pickles."""
    marker = tmp_path / "PWNED"
    for path in run.rglob("*vecnormalize*.npz"):
        path.unlink()
    _poison_statistics(run, marker)
    main, argv = _commands(run, tmp_path)[command]
    assert main(argv) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "--trust-pickles" in error[0] and "runs whatever code it holds" in error[0]
    assert not marker.exists()


def test_resume_refuses_a_tampered_checkpoint_by_the_manifest(run, tmp_path, capsys):
    marker = tmp_path / "PWNED"
    _poison_model(run / "checkpoints" / "model_512_steps.zip", marker)
    assert train_script.main(["--resume", str(run), "--timesteps", "768", "--no-progress"]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "differs from what this package wrote" in error[0]
    assert not marker.exists()


def test_resume_refuses_a_folder_without_a_manifest_unless_its_pickles_are_trusted(run, capsys):
    (run / "manifest.json").unlink()
    assert train_script.main(["--resume", str(run), "--timesteps", "768", "--no-progress"]) == 2
    assert "no manifest.json" in capsys.readouterr().err
    assert train_script.main(["--resume", str(run), "--timesteps", "768", "--no-progress", "--trust-pickles"]) == 0
    assert json.loads((run / "summary.json").read_text())["timesteps"] == 768


def _hashes(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.rglob("*")
            if p.is_file()}  # fmt: skip


def test_resume_of_a_finished_run_changes_nothing_and_more_steps_are_asked_for_explicitly(run, capsys):
    before = _hashes(run)
    assert train_script.main(["--resume", str(run)]) == 0
    assert "finished at 512 steps; nothing was changed" in capsys.readouterr().err
    assert train_script.main(["--resume", str(run), "--timesteps", "512"]) == 0
    assert _hashes(run) == before
    assert train_script.main(["--resume", str(run), "--timesteps", "768", "--no-progress"]) == 0
    assert json.loads((run / "summary.json").read_text())["timesteps"] == 768
    assert (run / "checkpoints" / "model_768_steps.zip").exists()


def test_a_run_shorter_than_its_checkpoint_interval_has_one_before_its_end_and_one_at_it(run):
    """checkpoint.freq is 100,000 and the run 512 steps: a checkpoint at half the run, and the final one."""
    assert sorted(p.name for p in (run / "checkpoints").glob("*.zip")) == ["model_256_steps.zip", "model_512_steps.zip"]
    manifest = json.loads((run / "manifest.json").read_text())["files"]
    assert {"model.zip", "vecnormalize.npz", "checkpoints/model_512_steps.zip", "config.yaml"} <= set(manifest)


LENGTHS = 20


def _cuts(size: int) -> list[int]:
    return sorted({int(round(k)) for k in np.linspace(0, size - 1, LENGTHS)})


@pytest.mark.slow
def test_a_truncated_model_or_checkpoint_is_a_one_line_error_with_status_2(run, tmp_path, capsys):
    """model.zip and the latest checkpoint cut to 20 lengths from 0 to the full size less a byte: evaluate and
    --resume exit with status 2 and one line on stderr, at every length."""
    targets = {"final": run / "model.zip", "latest": run / "checkpoints" / "model_512_steps.zip"}
    whole = {which: path.read_bytes() for which, path in targets.items()}
    failures = []
    for which, path in targets.items():
        for cut in _cuts(len(whole[which])):
            path.write_bytes(whole[which][:cut])
            commands = [(evaluate_script.main, ["--run-dir", str(run), "--model", which, "--episodes", "1",
                                                "--out", str(tmp_path / "e.json")])]  # fmt: skip
            if which == "latest":
                commands.append((train_script.main, ["--resume", str(run), "--timesteps", "768", "--no-progress"]))
            for main, argv in commands:
                status = main(argv)
                lines = capsys.readouterr().err.strip().splitlines()
                if status != 2 or len(lines) != 1 or not lines[0].startswith("error: "):
                    failures.append((which, cut, main.__module__, status, lines))
        path.write_bytes(whole[which])
    assert not failures, failures[:3]


def test_statistics_of_the_wrong_shape_or_type_are_named(run, tmp_path, capsys):
    stats = run / "vecnormalize.npz"
    with np.load(stats) as data:
        arrays = {name: data[name] for name in data.files}
    arrays["obs/mean"] = np.zeros(5)
    np.savez(stats, **arrays)
    argv = ["--run-dir", str(run), "--model", "final", "--episodes", "1", "--out", str(tmp_path / "e.json")]
    assert evaluate_script.main(argv) == 2
    error = capsys.readouterr().err
    assert "statistics of shape (5,), but the run's observations are (12,)" in error
    stats.write_bytes(b"not an npz")
    assert evaluate_script.main(argv) == 2
    assert "not normalisation statistics this package wrote" in capsys.readouterr().err
    stats.unlink()
    (run / "vecnormalize.pkl").write_bytes(pickle.dumps(7))
    assert evaluate_script.main([*argv, "--trust-pickles"]) == 2
    assert "holds a int, not VecNormalize statistics" in capsys.readouterr().err


@pytest.mark.parametrize("content", [bytes(range(256)), b"\xff\xfe\x00a: 1\n"])
def test_a_binary_or_non_utf8_config_is_a_named_error(tmp_path, content, capsys):
    config = tmp_path / "binary.yaml"
    config.write_bytes(content)
    with pytest.raises(config_module.ConfigError, match=r"binary\.yaml: not a YAML config \(not UTF-8 text"):
        config_module.load(config)
    assert train_script.main([str(config), "--run-dir", str(tmp_path / "run")]) == 2
    assert capsys.readouterr().err.startswith(f"error: {config}: not a YAML config")


def test_the_safe_statistics_normalise_as_vecnormalize_does(trained):
    vec_normalize = pickle.loads((trained / "vecnormalize.pkl").read_bytes())  # the test's own run: trusted
    from omni3_gym.sb3 import make_sb3_vec_env

    config = config_module.load(trained / "config.yaml")
    space = make_sb3_vec_env(config["env"]["id"], 1, env_kwargs=config["env"]["kwargs"]).observation_space
    safe = run_files.load_statistics(trained / "vecnormalize.npz", space)
    obs = np.random.default_rng(0).normal(size=(64, 12)).astype(np.float32) * 3
    np.testing.assert_array_equal(safe.normalize_obs(obs), vec_normalize.normalize_obs(obs), strict=True)


@pytest.mark.parametrize("every", [0.0, 5.0])
def test_progress_into_a_log_file_is_a_plain_line_each_five_percent_at_most(tmp_path, capsys, monkeypatch, every):
    """stderr not a terminal (here captured): lines of "progress: ...", at most one per 5 % of the run and one per
    ``PROGRESS_EVERY`` seconds, and the last; no progress bar's carriage returns."""
    from omni3_gym.experiment import training

    monkeypatch.setattr(training, "PROGRESS_EVERY", every)
    config = str(ROOT / "configs" / "ppo_go_to_pose.yaml")
    assert train_script.main([config, "--run-dir", str(tmp_path / "run"), "--timesteps", "1024", *SMALL]) == 0
    error = capsys.readouterr().err
    lines = [line for line in error.splitlines() if line.startswith("progress: ")]
    assert "\r" not in error
    assert lines[-1].startswith("progress: 1,024 of 1,024 steps (100 %)")
    assert 2 <= len(lines) <= 21 if every == 0.0 else len(lines) <= 3
