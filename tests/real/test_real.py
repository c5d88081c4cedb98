"""The Robotino log loader on the shipped subset (tests/fixtures/robotino): units, lengths, known values,
the conventions that tie the log to the model, and errors for files of another format."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from omni3_gym.params import F1_SCALES, MISALIGNMENTS, ROBOTINO, ParameterSet
from omni3_gym.real import (
    LogFormatError,
    RobotinoRun,
    body_to_motor,
    calibrate,
    identify,
    load_folder,
    load_run,
    logs,
    motor_to_body,
    presets,
    replay,
)
from omni3_gym.reference import kinematics

DATA = Path(__file__).parents[1] / "fixtures" / "robotino"


def test_direction_run_units_lengths_and_known_values():
    run = load_run(DATA / "gray" / "exp00.csv")
    assert len(run) == 577 and run.t.shape == (577,) and run.surface == "gray" and run.number == 0
    for field in ("motor_speed_set", "motor_speed", "motor_current", "encoder", "body_velocity_set", "pose"):
        assert getattr(run, field).shape == (577, 3), field
    # the file's first rows: t 0.0061 ms and 28.0666 ms; setpoints -34.641, 0, 34.641 rad/s; 0.025641 A
    assert run.t[0] == pytest.approx(6.1e-6) and run.t[1] == pytest.approx(0.0280666)
    np.testing.assert_allclose(run.motor_speed_set[0], [-34.641, 0.0, 34.641])
    np.testing.assert_allclose(run.motor_current[1], [0.025641] * 3)
    np.testing.assert_allclose(run.body_velocity_set[0], [0.1, 0.0, 0.0])
    assert run.speed == pytest.approx(0.1) and run.direction == pytest.approx(0.0)
    # about 31 ms between samples, for about 18 s
    assert np.median(np.diff(run.t)) == pytest.approx(0.031, abs=0.002) and 17.0 < run.t[-1] < 19.0
    # the logged speeds and currents are multiples of their quantisation steps
    assert np.allclose(
        run.motor_speed / logs.SPEED_SAMPLE_STEP, np.round(run.motor_speed / logs.SPEED_SAMPLE_STEP), atol=0.02
    )
    assert np.all(run.motor_current >= 0.0)


def test_camera_pose_is_metres_and_radians_in_the_start_frame():
    run = load_run(DATA / "gray" / "exp00.csv")
    still = slice(0, run.start_index)
    assert run.start_index > 0 and np.all(run.motor_speed[still] == 0.0)
    np.testing.assert_allclose(run.pose[still].mean(axis=0), 0.0, atol=1e-12)
    # the end, worked out by hand from the raw pixels: the floor's frame is (image x, -image y), and a
    # start marker angle of 359 degrees is a robot heading of 449 = 89 degrees in it
    start = run.camera[still].mean(axis=0)
    dx = (run.camera[-1, 0] - start[0]) * 1.8404619693756104e-3
    dy = -(run.camera[-1, 1] - start[1]) * 1.8371639251708984e-3
    heading = math.radians(start[2]) + math.pi / 2
    forward = dx * math.cos(heading) + dy * math.sin(heading)
    left = -dx * math.sin(heading) + dy * math.cos(heading)
    np.testing.assert_allclose(run.pose[-1, :2], [forward, left], atol=1e-12)
    # commanded along +x at 0.1 m/s: it went forward about 0.85 m, much less than 1.8 m
    assert 0.7 < run.pose[-1, 0] < 1.0 and abs(run.pose[-1, 1]) < 0.2
    assert run.pose[-1, 2] == pytest.approx(math.radians(run.camera[-1, 2] + 360.0 - start[2]), abs=1e-9)


@pytest.mark.parametrize("name", ["gray/exp100.csv", "green/exp36.csv"])
def test_camera_pose_agrees_with_the_loggers_own_robot_frame_increments(name):
    """The logger's ``dx``, ``dy`` columns (mm, robot frame) are its camera displacements turned by the
    heading: the loader's pose must give them back, to the camera's noise. Taken in the image's frame
    (y down, the floor mirrored) it would not: the tracks would bend against the heading's turn."""
    run = load_run(DATA / name)
    keys, data = logs._read_table(DATA / name)
    logged = data[1:, [keys.index("dx"), keys.index("dy")]] * 1e-3
    step = np.diff(run.pose[:, :2], axis=0)
    c, s = np.cos(run.pose[1:, 2]), np.sin(run.pose[1:, 2])

    def robot_frame(step_x: np.ndarray, step_y: np.ndarray) -> np.ndarray:
        return np.stack([c * step_x + s * step_y, -s * step_x + c * step_y], axis=1)

    def rms(error: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum(error**2, axis=1))))

    size = rms(logged)
    assert rms(robot_frame(step[:, 0], step[:, 1]) - logged) < 0.25 * size
    # mirrored, the same increments disagree
    assert rms(robot_frame(step[:, 0], -step[:, 1]) - logged) > 0.5 * size


@pytest.mark.parametrize(
    "name", ["gray/exp00.csv", "gray/exp18.csv", "gray/exp100.csv", "green/exp36.csv", "table/exp00.csv"]
)
def test_setpoints_follow_eq_2_7_through_the_gear_with_the_logs_sign(name):
    run = load_run(DATA / name)
    np.testing.assert_allclose(body_to_motor(run.body_velocity_set), run.motor_speed_set, atol=2e-3)
    # the same through the package's kinematics: psi_dot = J(0) v / r, motor = -G psi_dot
    # and through the world-frame form at heading 0: psi_dot = J(0) v / r, motor = -G psi_dot
    wheel = kinematics.wheel_speeds(ROBOTINO, np.zeros(len(run)), run.body_velocity_set)
    np.testing.assert_allclose(-logs.GEAR_RATIO * wheel, run.motor_speed_set, atol=2e-3)
    np.testing.assert_allclose(run.wheel_speed_set, wheel, atol=2e-4)
    np.testing.assert_allclose(motor_to_body(run.motor_speed_set), run.body_velocity_set, atol=1e-4)


def test_motor_test_has_no_camera_and_its_setpoints_stand_for_a_rotation():
    run = load_run(DATA / "motor" / "validation_data.csv")
    assert len(run) == 1238 and run.pose is None and run.camera is None and run.axis_current is None
    np.testing.assert_allclose(run.motor_speed_set[0], [125.89] * 3)
    # equal motor speeds turn the robot in place: w = -motor r / (G L)... with the log's sign
    np.testing.assert_allclose(run.body_velocity_set[0], [0.0, 0.0, 125.89 * 0.040 / (16 * 0.125)], atol=1e-9)


def test_folder_is_read_in_run_order():
    runs = load_folder(DATA / "gray")
    assert [r.number for r in runs] == [0, 18, 100]
    with pytest.raises(FileNotFoundError, match="no folder"):
        load_folder(DATA / "nowhere")


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


def test_files_of_another_format_get_named_errors(tmp_path):
    lines = (DATA / "motor" / "validation_data.csv").read_text().splitlines()
    with pytest.raises(FileNotFoundError):
        load_run(tmp_path / "missing.csv")
    with pytest.raises(LogFormatError, match="three header rows"):
        load_run(_write(tmp_path, "\n".join(lines[:2]) + "\n"))
    with pytest.raises(LogFormatError, match="keys"):
        load_run(_write(tmp_path, "\n".join(lines[:2] + ["a;b;c;"] + lines[3:6])))
    with pytest.raises(LogFormatError, match="'t' is in 's'"):
        load_run(_write(tmp_path, "\n".join([lines[0], lines[1].replace("ms;", "s;", 1)] + lines[2:6])))
    with pytest.raises(LogFormatError, match="not a number"):
        load_run(_write(tmp_path, "\n".join(lines[:4] + [lines[4].replace("31.5999", "abc")])))
    with pytest.raises(LogFormatError, match="rows of"):
        load_run(_write(tmp_path, "\n".join(lines[:4] + ["1;2;3;"])))
    with pytest.raises(LogFormatError, match="do not increase"):
        load_run(_write(tmp_path, "\n".join(lines[:3] + [lines[4], lines[3]])))
    with pytest.raises(LogFormatError, match="no samples"):
        load_run(_write(tmp_path, "\n".join(lines[:3]) + "\n"))
    with pytest.raises(LogFormatError, match="non-finite"):
        load_run(_write(tmp_path, "\n".join(lines[:4] + [lines[4].replace("31.5999", "nan")])))


def _commanded_run(direction_deg: float, speed: float) -> RobotinoRun:
    """A run with only its setpoints: ``speed`` m/s in ``direction_deg`` for 3.5 s, sampled every 31 ms."""
    t = np.arange(0.0, 3.5, 0.031)
    angle = np.radians(direction_deg)
    body = np.tile([speed * np.cos(angle), speed * np.sin(angle), 0.0], (t.shape[0], 1))
    zeros = np.zeros((t.shape[0], 3))
    return RobotinoRun(
        path=Path(f"exp{int(direction_deg // 10)}.csv"), surface="synthetic", t=t, motor_speed_set=body_to_motor(body),
        motor_speed=zeros, motor_current=zeros, encoder=zeros, body_velocity_set=body, pose=None, camera=None,
        axis_current=None,
    )  # fmt: skip


def test_steady_current_fit_recovers_known_friction_from_the_models_own_noisy_data():
    """Currents simulated by the model itself (isotropic law, f1 = 0.15 N·m and f2 = 30 N, near the
    values of the logs) for the logs' 36 directions at 0.2 m/s, with Gaussian noise of 0.01 A added
    (the spread of a logged run's second-half mean, from its block means): the fit finds both within
    2 %, and a law without body friction fits it far worse."""
    runs = [_commanded_run(direction, 0.2) for direction in range(0, 360, 10)]
    truth = identify.with_values(
        ParameterSet(robot=ROBOTINO.replace(friction="implicit_isotropic")), {"f1": 0.15, "f2": 30.0}
    )
    clean = identify.model_steady_currents(runs, truth)[0]
    measured = clean + np.random.default_rng(0).normal(0.0, 0.01, clean.shape)
    fit = identify.fit_steady_currents(runs, "isotropic", measured=measured, initial={"f1": 0.2, "f2": 10.0})
    assert fit.values["f1"] == pytest.approx(0.15, rel=0.02)
    assert fit.values["f2"] == pytest.approx(30.0, rel=0.02)
    assert fit.fit_error < 0.03
    wheel_only = identify.fit_steady_currents(runs, "wheel_coulomb", measured=measured, initial={"f1": 0.2})
    assert wheel_only.fit_error > 5 * fit.fit_error


def test_held_out_directions_are_every_third_ten_degree_step():
    runs = load_folder(DATA / "gray")  # 0, 90 and 140 degrees
    assert [identify.held_out(r) for r in runs] == [False, False, True]
    fitting, held = identify.split(runs)
    assert [r.number for r in fitting] == [0, 18] and [r.number for r in held] == [100]


def test_replay_predicts_the_run_on_its_time_base():
    """The no-slip model with the PI drive: on the run's time stamps, the wheels reach their setpoints,
    the robot moves in the commanded direction at the commanded speed, and a dead time shifts it all."""
    run = load_run(DATA / "gray" / "exp100.csv")  # 0.2 m/s at 140 degrees
    predicted = replay(run)
    assert predicted.t is run.t
    for field in ("motor_speed", "motor_current", "pose", "body_velocity", "motor_speed_set"):
        assert getattr(predicted, field).shape == (len(run), 3), field
    late = run.t > 2.0
    np.testing.assert_allclose(predicted.motor_speed[late], run.motor_speed_set[late], rtol=2e-3, atol=0.05)
    np.testing.assert_allclose(predicted.body_velocity[late], run.body_velocity_set[late], atol=1e-3)
    travelled = predicted.pose[-1, :2] - predicted.pose[np.flatnonzero(late)[0], :2]
    assert math.degrees(math.atan2(travelled[1], travelled[0])) == pytest.approx(140.0, abs=0.1)
    assert np.all(predicted.motor_current >= 0.0) and np.all(predicted.motor_current[late].mean(0) > 0.01)
    delayed = replay(run, dead_time=0.2)
    shifted = np.interp(run.t - 0.2, run.t, predicted.motor_speed[:, 0], left=0.0)
    assert np.max(np.abs(delayed.motor_speed[:, 0] - shifted)) < 0.05 * np.max(np.abs(run.motor_speed_set[:, 0]))
    with pytest.raises(ValueError, match="dead_time"):
        replay(run, dead_time=-1.0)


def test_replay_names_what_is_wrong_with_its_arguments():
    run = load_run(DATA / "gray" / "exp100.csv")
    with pytest.raises(TypeError, match=r"RobotinoRun from omni3_gym.real.load_run, got str \(a path: load it first"):
        replay(str(DATA / "gray" / "exp100.csv"))
    with pytest.raises(TypeError, match="got NoneType"):
        replay(None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"unknown robot 'robotino_grey'; calibrated presets: \['robotino_gray'"):
        replay(run, robot="robotino_grey")
    with pytest.raises(ValueError, match="dead_time must be a number of seconds"):
        replay(run, dead_time="60 ms")  # type: ignore[arg-type]


CALIBRATION = Path(__file__).parents[2] / "docs" / "real_robot" / "calibration.json"


@pytest.mark.parametrize("name", sorted(presets.CALIBRATED))
def test_calibrated_presets_are_the_reports_fit(name):
    """Each preset's values are the ones ``bench/real_robot.py`` last fitted (to the 4 digits written)."""
    fitted = json.loads(CALIBRATION.read_text())["presets"][name]
    preset = presets.calibrated(name)
    for group, values in fitted.items():
        for field, value in values.items():
            mine = getattr(getattr(preset, group), field)
            if isinstance(value, str):
                assert mine == value, (group, field)
            else:
                assert mine == pytest.approx(value, rel=1e-3, abs=1e-6), (group, field)
    assert set(calibrate.preset_values(preset)) == set(fitted)


def test_replay_with_a_calibrated_preset_slips_as_the_camera_saw():
    """gray/exp100.csv is held out of the fit: with the gray preset the replayed robot covers the ground
    the camera saw within 8 % (the report's median over the held-out runs is 5.5 %: the preset is fitted
    to the currents as well as to the camera), and without slip it would cover about 60 % more."""
    run = load_run(DATA / "gray" / "exp100.csv")
    measured = identify.measured_body_speeds([run])[0]
    slip = replay(run, "robotino_gray")
    rigid = replay(
        run,
        dataclasses.replace(
            presets.ROBOTINO_GRAY,
            robot=presets.ROBOTINO_GRAY.robot.replace(
                contact="rigid", **dict.fromkeys(MISALIGNMENTS, 0.0), **dict.fromkeys(F1_SCALES, 1.0)
            ),
        ),
    )
    half = len(run) // 2
    for result, low, high in ((slip, 0.92, 1.08), (rigid, 1.4, 1.8)):
        speed = np.hypot(result.body_velocity[half:, 0], result.body_velocity[half:, 1]).mean()
        assert low < speed / measured < high
    with pytest.raises(ValueError, match="unknown calibrated preset"):
        presets.calibrated("robotino_ice")


def test_slip_fit_recovers_stiffness_load_offset_and_skew_from_the_models_own_noisy_speeds():
    """Ground speeds and yaw rates simulated by the slip contact itself (C = 40 N, the weight 20 mm towards
    wheel 2, wheels skewed by (0.06, -0.04) rad, yaw friction 0.3 N·m) for 72 directions, with 0.5 mm/s
    and 0.5 mrad/s of Gaussian noise (far above what the camera's own, 0.02 mm a sample by
    ``logs.PIXEL_STD``, leaves in a run's means): the fit finds C, the skews and f3 within 2 % and the
    offset within 1 mm."""
    runs = [_commanded_run(direction, 0.2) for direction in range(0, 360, 5)]
    base = identify.with_values(
        ParameterSet(robot=ROBOTINO.replace(friction="implicit_isotropic")), {"f1": 0.15, "f2": 25.0}
    )
    skew = (0.06, -0.04)
    truth = identify.with_slip(
        base,
        slip_stiffness=40.0,
        load_offset_x=-0.02,
        load_offset_y=0.0,
        f3=0.3,
        **identify.misalignments_of_skew(*skew),
    )
    assert sum(getattr(truth.robot, name) for name in MISALIGNMENTS) == pytest.approx(0.0, abs=1e-15)
    clean = identify.model_steady(runs, truth)
    rng = np.random.default_rng(1)
    speeds = clean.body_speed[0] + rng.normal(0.0, 0.0005, len(runs))
    yaw_rates = clean.yaw_rate[0] + rng.normal(0.0, 0.0005, len(runs))
    assert 0.1 < np.ptp(clean.body_speed[0] / 0.2) < 0.3  # the offset makes the slip vary with the direction
    assert np.ptp(clean.yaw_rate[0]) > 0.02  # and the skew turns the robot
    fit = identify.fit_slip(runs, base, initial={"slip_stiffness": 100.0}, measured=(speeds, yaw_rates))
    assert fit.values["slip_stiffness"] == pytest.approx(40.0, rel=0.02)
    assert fit.values["load_offset_x"] == pytest.approx(-0.02, abs=1e-3)
    assert abs(fit.values["load_offset_y"]) < 1e-3
    assert fit.values["f3"] == pytest.approx(0.3, rel=0.02)
    for name, value in identify.misalignments_of_skew(*skew).items():
        assert fit.values[name] == pytest.approx(value, rel=0.02, abs=1e-3), name


@pytest.mark.parametrize(("law", "f3"), [("implicit_isotropic", 0.3), ("implicit_limit_surface", 3.0)])
def test_contact_fit_with_currents_recovers_each_wheels_spin_friction_and_the_body_friction(law, f3):
    """Stage 5 of the calibration (``fit_slip(..., currents=True)``) on data simulated by the slip contact
    itself: each wheel's spin friction (mean 0.15 N·m, f1 skew (0.2, -0.1): 0.152, 0.120 and 0.178 N·m),
    f2 = 25 N and the slip contact of the test above, with the noise above and 0.01 A on each steady
    current; under the separate yaw term (f3 = 0.3 N·m) and under the limit surface of the calibrated
    presets (f3 = 3 N·m). From f1 = 0.1 N·m, f2 = 20 N and no skew, the fit finds every wheel's spin
    friction and f2 within 2 %, and the contact's parameters as the camera-only fit does."""
    runs = [_commanded_run(direction, 0.2) for direction in range(0, 360, 5)]
    base = identify.with_values(ParameterSet(robot=ROBOTINO.replace(friction=law)), {"f1": 0.1, "f2": 20.0})
    skew, f1_skew = (0.06, -0.04), (0.2, -0.1)
    truth = identify.with_slip(
        identify.with_values(base, {"f1": 0.15, "f2": 25.0}),
        slip_stiffness=40.0,
        load_offset_x=-0.02,
        load_offset_y=0.0,
        f3=f3,
        **identify.misalignments_of_skew(*skew),
        **identify.f1_scales_of_skew(*f1_skew),
    )
    spins = [truth.robot.f1 * getattr(truth.robot, name) for name in F1_SCALES]
    np.testing.assert_allclose(spins, [0.152010, 0.12, 0.177990], rtol=1e-5)
    clean = identify.model_steady(runs, truth)
    rng = np.random.default_rng(2)
    speeds = clean.body_speed[0] + rng.normal(0.0, 0.0005, len(runs))
    yaw_rates = clean.yaw_rate[0] + rng.normal(0.0, 0.0005, len(runs))
    currents = clean.motor_current[0] + rng.normal(0.0, 0.01, clean.motor_current[0].shape)
    fit = identify.fit_slip(
        runs,
        base,
        free=identify.CONTACT_FREE,
        initial={"slip_stiffness": 100.0},
        measured=(speeds, yaw_rates),
        currents=True,
        measured_currents=currents,
    )
    found = [fit.values["f1"] * fit.values[name] for name in F1_SCALES]
    np.testing.assert_allclose(found, spins, rtol=0.02)
    assert fit.values["f2"] == pytest.approx(25.0, rel=0.02)
    assert fit.values["slip_stiffness"] == pytest.approx(40.0, rel=0.02)
    assert fit.values["load_offset_x"] == pytest.approx(-0.02, abs=1e-3)
    assert fit.values["f3"] == pytest.approx(f3, rel=0.02)
    assert fit.current_error is not None and fit.current_error < 0.03


@pytest.mark.parametrize("name", sorted(presets.CALIBRATED))
def test_envs_take_a_calibrated_preset(name):
    """``presets.simulator_kwargs(name)`` builds an env: Gymnasium's checker passes, its speed loop takes
    setpoints in the logs' steps, and 200 steps of random wheel-speed setpoints stay finite."""
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    kwargs = presets.simulator_kwargs(name)
    env = gym.make("Omni3GoToPose-v0", **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.simulator.controller.setpoint_step == pytest.approx(logs.SPEED_SAMPLE_STEP)
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        if terminated or truncated:
            env.reset()
    env.close()
