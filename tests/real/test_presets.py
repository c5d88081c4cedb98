"""Preset files: a calibration of one's own written out and taken back wherever a preset's name is."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from omni3_gym.params import ParameterSet, RobotParams
from omni3_gym.real import calibrate, presets


def test_a_saved_preset_loads_as_the_same_parameters(tmp_path):
    """``save`` then ``load`` gives the ``ParameterSet`` back, equal field for field; the file holds only the
    values that differ from the defaults, by group, under its format entry."""
    path = presets.save(presets.ROBOTINO_GREEN, tmp_path / "green.json")
    assert presets.load(path) == presets.ROBOTINO_GREEN
    written = json.loads(path.read_text())
    assert written["format"] == presets.PRESET_FORMAT
    assert written["robot"]["f2"] == presets.ROBOTINO_GREEN.robot.f2 and written["robot"]["contact"] == "slip"
    assert "mass" not in written["robot"]  # the default mass is not written
    assert presets.from_values({}) == ParameterSet()


def test_a_preset_file_or_parameter_set_stands_for_a_name(tmp_path):
    """``calibrated=`` and ``simulator_kwargs`` take a preset file or a ``ParameterSet`` as they take a name:
    the same robot, so the same observations step for step."""
    path = presets.save(presets.ROBOTINO_TABLE, tmp_path / "table.json")
    assert presets.simulator_kwargs(str(path)) == presets.simulator_kwargs("robotino_table")
    assert presets.simulator_kwargs(presets.ROBOTINO_TABLE, fidelity="reference") == presets.simulator_kwargs(
        "robotino_table", fidelity="reference"
    )
    runs = []
    for preset in ("robotino_table", str(path), path, presets.ROBOTINO_TABLE):
        env = gym.make("Omni3GoToPoseRealistic-v1", calibrated=preset, randomize=None)
        obs, _ = env.reset(seed=5)
        trace = [obs]
        for k in range(30):
            trace.append(env.step(np.array([0.8, -0.3, 0.2 * (-1) ** k], dtype=np.float32))[0])
        runs.append(np.array(trace))
        env.close()
    for other in runs[1:]:
        np.testing.assert_array_equal(other, runs[0])
    assert np.abs(runs[0][-1] - runs[0][0]).max() > 1e-3  # the robot moved


def test_a_bad_preset_names_what_is_wrong(tmp_path):
    with pytest.raises(ValueError, match=r"unknown calibrated preset 'robotino_ice'.*or a \.json preset file"):
        presets.calibrated("robotino_ice")
    with pytest.raises(FileNotFoundError, match="no preset file '.*missing.json'"):
        presets.calibrated(str(tmp_path / "missing.json"))
    (tmp_path / "broken.json").write_text("{robot")
    with pytest.raises(ValueError, match="broken.json' is not JSON"):
        presets.load(tmp_path / "broken.json")
    (tmp_path / "other.json").write_text(json.dumps({"robot": {"f2": 3.0}}))
    with pytest.raises(ValueError, match=r"other.json' is not a preset \(no \"format\""):
        presets.load(tmp_path / "other.json")
    with pytest.raises(ValueError, match=r"unknown group\(s\) \['wheels'\]"):
        presets.from_values({"wheels": {}})
    with pytest.raises(TypeError, match=r"unknown robot \(in the preset\) field\(s\) \['f7'\]; known fields"):
        presets.from_values({"robot": {"f7": 1.0}})
    with pytest.raises(TypeError, match=r"motor \(in preset file .*m.json'\) must be a DCMotorParams or a mapping"):
        presets.from_values({"motor": 3.0}, f"preset file {str(tmp_path / 'm.json')!r}")
    with pytest.raises(TypeError, match="a name, a preset file or a ParameterSet, got 3"):
        presets.calibrated(3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"calibrated=a ParameterSet sets the robot.*\['robot'\] beside it"):
        gym.make("Omni3GoToPose-v0", calibrated=presets.ROBOTINO_GRAY, robot=RobotParams())


def test_calibrate_names_a_missing_folder_or_motor_test_before_fitting(tmp_path):
    (tmp_path / "lab").mkdir()
    (tmp_path / "motor").mkdir()
    (tmp_path / "motor" / "steps.csv").write_text("")
    with pytest.raises(FileNotFoundError, match=r"missing \[.*/hall', .*/motor/validation_data.csv'\]"):
        calibrate.calibrate(tmp_path, surfaces=("lab", "hall"), motor_fit="steps.csv")


def test_evaluate_on_a_preset_file_as_on_a_name(tmp_path):
    """``omni3-evaluate --robot FILE``: ``on_calibrated_robot`` takes a preset file as it takes a name, and
    names a missing one."""
    from omni3_gym.experiment.evaluation import on_calibrated_robot

    path = presets.save(presets.ROBOTINO_GREEN, tmp_path / "green.json")
    by_file = on_calibrated_robot("Omni3GoToPoseRealistic-v1", {}, str(path), "reference")
    by_name = on_calibrated_robot("Omni3GoToPoseRealistic-v1", {}, "robotino_green", "reference")
    assert by_file == by_name | {"calibrated": str(path)}
    env = gym.make("Omni3GoToPoseRealistic-v1", **by_file)
    assert env.unwrapped.simulator.params.f2 == presets.ROBOTINO_GREEN.robot.f2
    env.close()
    with pytest.raises(FileNotFoundError, match="no preset file"):
        on_calibrated_robot("Omni3GoToPoseRealistic-v1", {}, str(tmp_path / "gone.json"), "fast")
