"""Export: ONNX and TorchScript reproduce SB3's deterministic policy, VecNormalize included."""

import json
from pathlib import Path

import numpy as np
import pytest

from omni3_gym.experiment import config as config_module
from omni3_gym.experiment.evaluation import load_run
from omni3_gym.experiment.export import flat_observation, sample_observations, sb3_actions
from omni3_gym.experiment.training import train

onnxruntime = pytest.importorskip("onnxruntime")
ROOT = Path(__file__).resolve().parents[2]

from omni3_gym.cli import export as export_cli  # noqa: E402


def trained_run(tmp_path: Path, name: str, overrides: list[str]) -> Path:
    config = config_module.load(ROOT / "configs" / name, ["n_envs=4", "eval.freq=100000", "checkpoint.freq=100000",
                                                          *overrides])  # fmt: skip
    run = tmp_path / "run"
    train(config, run, progress_bar=False)
    return run


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    # 2,048 steps: the normalisation statistics are far from 0 and 1, so folding them in is tested
    return trained_run(tmp_path_factory.mktemp("ppo"), "ppo_go_to_pose_realistic.yaml",
                       ["total_timesteps=2048", "algo_kwargs.n_steps=128", "algo_kwargs.batch_size=128"])  # fmt: skip


def test_onnx_and_torchscript_match_sb3_to_1e5_on_1000_observations(ppo_run, tmp_path, capsys):
    out, scripted = tmp_path / "policy.onnx", tmp_path / "policy.pt"
    assert export_cli.main(["--run-dir", str(ppo_run), "--out", str(out), "--model", "final",
                            "--torchscript", str(scripted)]) == 0  # fmt: skip
    report = json.loads(capsys.readouterr().out)
    assert report["checked_observations"] == 1000 and report["vecnormalize_folded_in"]
    assert max(report["max_abs_difference"].values()) <= 1e-5
    assert json.loads(Path(f"{out}.json").read_text())["env_id"] == "Omni3GoToPoseRealistic-v0"
    # independently of the exporter's own check: fresh observations, any batch size
    trained = load_run(ppo_run, "final")
    assert not np.allclose(trained.normalizer.obs_rms.mean, 0.0)
    rng = np.random.default_rng(1)
    flat = sample_observations(trained.config, lambda obs: rng.uniform(-1, 1, (len(obs), 3)), 1000, seed=7)
    reference = sb3_actions(trained.model, trained.normalizer, flat)
    session = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    for batch in (flat, flat[:1], flat[:7]):
        actions = session.run(["action"], {"observation": batch})[0]
        assert actions.shape == (len(batch), 3) and actions.dtype == np.float32
        np.testing.assert_allclose(actions, reference[: len(batch)], atol=1e-5, rtol=0)
    assert np.all(np.abs(reference) <= 1.0) and np.abs(reference).max() > 0.05  # a policy that acts
    import warnings

    import torch

    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # torch.jit.load: TorchScript is asked for regardless
        np.testing.assert_allclose(torch.jit.load(str(scripted))(torch.as_tensor(flat)).numpy(), reference, atol=1e-5)


def test_a_goal_conditioned_policy_exports_with_its_dict_observation_flattened(tmp_path):
    from omni3_gym.experiment.export import export_run

    overrides = ["total_timesteps=600", "algo_kwargs.learning_starts=400", "algo_kwargs.batch_size=32"]
    run = trained_run(tmp_path, "sac_her_go_to_pose_goal.yaml", overrides)
    report = export_run(run, tmp_path / "her.onnx", "final")
    assert report["input"]["layout"] == ["achieved_goal", "desired_goal", "observation"]
    assert report["max_abs_difference"]["onnxruntime"] <= 1e-5
    obs = {"achieved_goal": np.ones(3), "desired_goal": np.zeros(3), "observation": np.arange(12.0)}
    assert flat_observation(obs, ("achieved_goal", "desired_goal", "observation")).shape == (1, 18)


def test_the_export_cli_names_a_wrong_file_or_run(tmp_path, capsys):
    with pytest.raises(SystemExit):
        export_cli.main(["--run-dir", str(tmp_path), "--out", str(tmp_path / "policy.bin")])
    assert "must name a .onnx file" in capsys.readouterr().err
    assert export_cli.main(["--run-dir", str(tmp_path / "none"), "--out", str(tmp_path / "p.onnx")]) == 2
    assert "no such config file" in capsys.readouterr().err


def test_an_export_that_fails_its_check_leaves_the_files_there_as_they_were(ppo_run, tmp_path):
    from omni3_gym.experiment.export import export_run

    out, scripted = tmp_path / "policy.onnx", tmp_path / "policy.pt"
    out.write_bytes(b"an earlier export")
    with pytest.raises(RuntimeError, match=r"differs from SB3's policy by .* \(> -1\) .* nothing was written"):
        export_run(ppo_run, out, "final", scripted, tolerance=-1.0)  # no export passes a negative tolerance
    assert out.read_bytes() == b"an earlier export"
    assert sorted(path.name for path in tmp_path.iterdir()) == ["policy.onnx"]  # no staged file, no TorchScript


def test_the_export_cli_refuses_bad_flags_before_exporting(tmp_path, capsys):
    out = str(tmp_path / "p.onnx")
    for argv, message in [
        (["--tolerance", "nan"], "--tolerance must be a finite number >= 0"),
        (["--tolerance=-1e-5"], "--tolerance must be a finite number >= 0"),
        (["--torchscript", out], f"--torchscript {out} would overwrite the ONNX export or its report"),
        (["--torchscript", f"{out}.json"], "would overwrite the ONNX export or its report"),
    ]:
        with pytest.raises(SystemExit) as stop:
            export_cli.main(["--run-dir", str(tmp_path), "--out", out, *argv])
        assert stop.value.code == 2 and message in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert export_cli.main(["--run-dir", str(tmp_path), "--out", str(blocker / "p.onnx")]) == 2
    assert f"--out {blocker / 'p.onnx'}: its folder {blocker} is a file" in capsys.readouterr().err
