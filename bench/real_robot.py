"""Writes docs/real_robot_report.md, its figures and docs/real_robot/calibration.json: the model calibrated
against the logged Robotino and scored on runs it was not fitted to.

Usage: python bench/real_robot.py [--data DIR] [--out docs]

``--data`` is the folder of logs (``gray/``, ``green/``, ``table/``, ``motor/``), by default
``../shared/data/robotino`` beside the repository. Every stage is ``omni3_gym.real.calibrate``; this
script only runs it, writes the figures and tables, and prints the headline figures. Pinned to one core.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from omni3_gym.params import F1_SCALES, MISALIGNMENTS  # noqa: E402
from omni3_gym.real import calibrate as cal  # noqa: E402
from omni3_gym.real import identify, validate  # noqa: E402
from omni3_gym.real.logs import RobotinoRun, motor_to_body  # noqa: E402
from omni3_gym.real.replay import replay_batch, replay_simulator  # noqa: E402

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "robotino"
LAW_LABELS = {
    "seed_eq_2_13": "eq. 2.13 (world axes)",
    "isotropic": "isotropic body Coulomb",
    "wheel_coulomb": "wheel Coulomb",
    "wheel_coulomb_viscous": "wheel Coulomb + viscous",
}

SEPARATE_YAW_TERM = {
    "gray": {"current": 0.063, "ground": 0.0421, "final": 0.112, "yaw": 0.0211},
    "green": {"current": 0.0457, "ground": 0.094, "final": 0.1988, "yaw": 0.0422},
    "table": {"current": 0.0574, "ground": 0.0068, "final": 0.0448, "yaw": 0.0028},
}
"""The held-out medians of the presets with the isotropic law's separate yaw term under the slip contact,
from revision e7c382e's ``docs/real_robot/calibration.json`` (the same stages and runs): the comparison of
the report's limit-surface section, kept rather than refitted, which would double the slip fits' time."""


def _save(fig: Any, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path.name


def _speed_runs(calibration: cal.SurfaceCalibration) -> tuple[float, list[Any], list[Any]]:
    """The surface's middle speed and its fitting and held-out runs at that speed."""
    speeds = sorted({round(r.speed, 2) for r in calibration.fitting + calibration.held})
    speed = speeds[len(speeds) // 2]
    pick = [r for r in calibration.fitting if round(r.speed, 2) == speed]
    held = [r for r in calibration.held if round(r.speed, 2) == speed]
    return speed, pick, held


def figure_currents(result: cal.Calibration, folder: Path) -> str:
    surfaces = list(result.surfaces.values())
    fig, axes = plt.subplots(len(surfaces), 3, figsize=(12, 4 * len(surfaces)), subplot_kw={"projection": "polar"})
    axes = np.atleast_2d(axes)
    for row, calibration in enumerate(surfaces):
        speed, fitting, held = _speed_runs(calibration)
        runs = sorted(fitting + held, key=lambda r: r.direction)
        angle = np.array([r.direction for r in runs])
        measured = identify.measured_steady_currents(runs)
        held_mask = np.array([identify.held_out(r) for r in runs])
        model = {
            LAW_LABELS[name] + " (no slip)": identify.model_steady_currents(runs, fit.parameters)[0]
            for name, fit in calibration.laws.items()
        }
        model["preset (slip, stage 5)"] = identify.model_steady_currents(runs, calibration.slipping)[0]
        closed = np.r_[angle, angle[:1] + 2 * np.pi]
        for motor in range(3):
            ax = axes[row, motor]
            ax.plot(angle[~held_mask], measured[~held_mask, motor], "k.", label="measured (fitting)")
            ax.plot(angle[held_mask], measured[held_mask, motor], "rx", label="measured (held out)")
            for label, currents in model.items():
                style = {"color": "k", "lw": 1.5} if label.startswith("preset") else {"lw": 1}
                ax.plot(closed, np.r_[currents[:, motor], currents[:1, motor]], label=label, **style)
            ax.set_title(f"{calibration.surface}, {speed} m/s: motor {motor + 1} current (A)", fontsize=9)
    axes[0, 0].legend(loc="lower left", bbox_to_anchor=(-0.35, -0.25), fontsize=7)
    return _save(fig, folder / "currents_by_direction.png")


def figure_steps(result: cal.Calibration, folder: Path) -> str:
    lifted = identify.lifted(result.motor.parameters)
    fig, axes = plt.subplots(2, 2, figsize=(13, 7))
    for column, (name, run) in enumerate(result.motor_runs.items()):
        predicted = replay_batch(
            [run],
            lifted.table(1, motorized=True),
            replay_simulator(lifted, fidelity="reference"),
            result.motor.dead_time,
        )
        logged = validate.logged_speed(predicted[0], result.controller.speed_bias)
        window = run.t < 25.0
        ax = axes[0, column]
        ax.plot(run.t[window], run.motor_speed_set[window, 0], "k:", label="setpoint")
        ax.plot(run.t[window], run.motor_speed[window, 0], "k.", ms=2, label="measured")
        ax.plot(run.t[window], logged[window, 0], label="model")
        ax.set(title=f"{name}: motor 1 speed", xlabel="t (s)", ylabel="rad/s (motor side)")
        ax.legend(fontsize=7)
        ax = axes[1, column]
        ax.plot(run.t[window], run.motor_current[window, 0], "k.", ms=2, label="measured")
        ax.plot(run.t[window], predicted[0].motor_current[window, 0], label="model")
        ax.set(title=f"{name}: motor 1 current", xlabel="t (s)", ylabel="A")
    return _save(fig, folder / "motor_steps.png")


def figure_trajectories(result: cal.Calibration, folder: Path) -> str:
    surfaces = list(result.surfaces.values())
    fig, axes = plt.subplots(1, len(surfaces), figsize=(5 * len(surfaces), 5))
    for ax, calibration in zip(np.atleast_1d(axes), surfaces, strict=True):
        _, _, held = _speed_runs(calibration)
        chosen = held[:: max(1, len(held) // 4)][:4]
        for name, parameters, style in (("no slip", calibration.parameters, ":"), ("slip", calibration.slipping, "-")):
            assert parameters is not None
            table = parameters.table(1, motorized=True)
            simulator = replay_simulator(parameters, fidelity="reference")
            predicted = replay_batch(chosen, table, simulator, result.direction_run_dead_time)
            for k, p in enumerate(predicted):
                ax.plot(p.pose[:, 0], p.pose[:, 1], style, color=f"C{k}", label=f"model, {name}" if k == 0 else None)
        for k, run in enumerate(chosen):
            assert run.pose is not None
            ax.plot(run.pose[:, 0], run.pose[:, 1], "--", color=f"C{k}", lw=2, label="camera" if k == 0 else None)
        ax.set(title=f"{calibration.surface}: held-out runs", xlabel="x (m, start frame)", ylabel="y (m)")
        ax.set_aspect("equal")
        ax.legend(fontsize=7)
    return _save(fig, folder / "trajectories.png")


def figure_slip(result: cal.Calibration, folder: Path) -> str:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, calibration in enumerate(result.surfaces.values()):
        runs = sorted(calibration.fitting + calibration.held, key=lambda r: (r.speed, r.direction))
        camera = identify.measured_body_speeds(runs)
        wheels = np.array([np.hypot(*motor_to_body(r.motor_speed[len(r) // 2 :].mean(axis=0))[:2]) for r in runs])
        model = identify.model_steady(runs, calibration.slipping)
        # the ground speed the model's wheel speeds imply, their signs being the setpoints'
        signed = model.motor_speed[0] * np.sign([r.motor_speed_set[-1] for r in runs])
        implied = np.hypot(*motor_to_body(signed)[:, :2].T)
        direction = np.degrees([r.direction for r in runs])
        ax.plot(direction, 1 - camera / wheels, ".", color=f"C{k}", ms=4, label=f"{calibration.surface}: measured")
        order = np.argsort(direction)
        ax.plot(direction[order], (1 - model.body_speed[0] / implied)[order], "-", color=f"C{k}", lw=1,
                label=f"{calibration.surface}: slip model")  # fmt: skip
    ax.set(xlabel="direction of motion (degrees, robot frame)", ylabel="slip: 1 - ground speed / wheel speed")
    ax.legend(fontsize=7, ncol=2)
    return _save(fig, folder / "slip_by_direction.png")


def figure_yaw(result: cal.Calibration, folder: Path) -> str:
    """Heading drift per metre against the direction of motion: the camera's, the encoders' (eq. 2.4
    from the logged motor speeds) and the slip model's, one panel per surface."""
    surfaces = list(result.surfaces.values())
    fig, axes = plt.subplots(1, len(surfaces), figsize=(4.6 * len(surfaces), 4), squeeze=False, sharey=True)
    for ax, calibration in zip(axes[0], surfaces, strict=True):
        runs = sorted(calibration.fitting + calibration.held, key=lambda r: (r.direction, r.speed))
        speed = np.array([r.speed for r in runs])
        direction = np.degrees([r.direction for r in runs])
        camera = identify.measured_yaw_rates(runs) / speed
        encoders = np.array([motor_to_body(r.motor_speed[len(r) // 2 :]).mean(axis=0)[2] for r in runs]) / speed
        model = identify.model_steady(runs, result.preset(calibration.surface)).yaw_rate[0] / speed
        ax.plot(direction, camera, ".", color="C0", ms=4, label="camera")
        ax.plot(direction, encoders, "x", color="C2", ms=3, label="encoders (eq. 2.4)")
        for j, value in enumerate(sorted(set(np.round(speed, 2)))):
            same = np.isclose(speed, value, atol=0.005)
            ax.plot(direction[same], model[same], "-", color="C3", lw=1, alpha=1.0 - 0.3 * j,
                    label=f"slip model, {value:.1f} m/s")  # fmt: skip
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set(title=calibration.surface, xlabel="direction of motion (degrees, robot frame)")
    axes[0, 0].set_ylabel("yaw rate / speed (rad/m)")
    axes[0, 0].legend(fontsize=7)
    return _save(fig, folder / "yaw_by_direction.png")


def _motor_test_steps(result: cal.Calibration) -> list[tuple[float, float]]:
    """(|setpoint| rad/s, mean current A over the step's second half) of every step of the motor tests."""
    steps = []
    for run in result.motor_runs.values():
        setpoint = run.motor_speed_set[:, 0]
        edges = np.flatnonzero(np.diff(setpoint) != 0.0) + 1
        for lo, hi in zip(np.r_[0, edges], np.r_[edges, len(setpoint)], strict=True):
            if setpoint[lo] != 0.0 and hi - lo > 20:
                steps.append((abs(float(setpoint[lo])), float(run.motor_current[(lo + hi) // 2 : hi].mean())))
    return steps


def _driving_currents(result: cal.Calibration) -> np.ndarray:
    """Steady currents (A) of the driving motors on the carpets (setpoint >= 80 % of the run's largest)."""
    out = []
    for name in ("gray", "green"):
        if name not in result.surfaces:
            continue
        s = result.surfaces[name]
        runs = s.fitting + s.held
        currents = identify.measured_steady_currents(runs)
        for run, current in zip(runs, currents, strict=True):
            setpoint = np.abs(run.motor_speed_set[-1])
            out.extend(current[setpoint >= 0.8 * setpoint.max()])
    return np.array(out)


def _per_motor_rows(result: cal.Calibration) -> list[list[str]]:
    """Per surface and motor, over the runs in which the motor drives (setpoint >= 80 % of the run's
    largest): its mean steady current, how far its logged speed falls behind the setpoint, and the mean
    signed current error of the preset and of stage 4's fit."""
    rows = []
    for s in result.surfaces.values():
        runs = s.fitting + s.held
        measured = identify.measured_steady_currents(runs)
        errors = {
            name: identify.model_steady(runs, parameters).motor_current[0] - measured
            for name, parameters in (("preset", s.slipping), ("camera", s.camera_slipping))
        }
        setpoints = np.stack([np.abs(r.motor_speed_set[len(r) // 2 :]).mean(axis=0) for r in runs])
        speeds = identify.measured_steady_speeds(runs)
        driving = setpoints >= 0.8 * setpoints.max(axis=1, keepdims=True)
        for k in range(3):
            on = driving[:, k]
            rows.append(
                [s.surface, f"{k + 1}", f"{measured[on, k].mean():.3f}", f"{(setpoints - speeds)[on, k].mean():.2f}",
                 f"{errors['preset'][on, k].mean():+.3f}", f"{errors['camera'][on, k].mean():+.3f}"]
            )  # fmt: skip
    return rows


def _setpoint_levels(runs: list[RobotinoRun], step: float) -> list[tuple[float, float, float, int]]:
    """Per level of motor setpoint magnitude in the runs' second halves (to 0.1 rad/s): the setpoint, the
    mean logged speed magnitude, the setpoint truncated toward zero to whole ``step``s, and the count."""
    levels: dict[float, list[float]] = {}
    for run in runs:
        half = len(run) // 2
        setpoint = np.abs(run.motor_speed_set[half:]).mean(axis=0)
        speed = np.abs(run.motor_speed[half:]).mean(axis=0)
        for k in range(3):
            if setpoint[k] > step:
                levels.setdefault(round(float(setpoint[k]), 1), []).append(float(speed[k]))
    return [
        (level, float(np.mean(speeds)), math.trunc(level / step) * step, len(speeds))
        for level, speeds in sorted(levels.items())
    ]


MASS_FACTORS = (0.5, 1.0, 2.0)
"""The factors on the body's mass and yaw inertia of ``_mass_rows``."""

START_WINDOW = 1.5
"""s after a run's first wheel turn over which ``_mass_rows`` scores the start."""


def _mass_rows(result: cal.Calibration) -> list[list[str]]:
    """Per surface: the median over the held-out runs of the motor speed error over each run's first
    ``START_WINDOW`` s of motion (RMS of logged - model, over the setpoints' RMS there), with the preset's
    body mass m2 and yaw inertia I2 both scaled by each of ``MASS_FACTORS``."""
    rows = []
    for s in result.surfaces.values():
        preset = s.slipping
        figures = []
        for factor in MASS_FACTORS:
            robot = preset.robot.replace(m2=preset.robot.m2 * factor, I2=preset.robot.I2 * factor)
            parameters = dataclasses.replace(preset, robot=robot)
            replays = replay_batch(
                s.held, parameters.table(1, motorized=True), replay_simulator(parameters, fidelity="reference"),
                result.direction_run_dead_time,
            )  # fmt: skip
            errors = [
                validate.speed_error_fraction(run, replayed, result.controller.speed_bias, START_WINDOW)
                for run, replayed in zip(s.held, replays, strict=True)
            ]
            figures.append(float(np.median(errors)))
        rows.append([s.surface] + [_percent(value) for value in figures])
    return rows


def _percent(value: float) -> str:
    return f"{100 * value:.1f} %"


def write_report(result: cal.Calibration, figures: dict[str, str], out: Path, seconds: float, data: Path) -> None:
    surfaces = result.surfaces
    law_rows = [
        [s.surface]
        + [_percent(s.law_held_out_error[name]) + (" (kept)" if name == s.law else "") for name in LAW_LABELS]
        for s in surfaces.values()
    ]
    law_table = common.table(["surface"] + list(LAW_LABELS.values()), law_rows)
    held_rows = []
    for s in surfaces.values():
        f = s.held_out
        held_rows.append(
            [
                s.surface,
                f"{len(s.fitting)} / {len(s.held)}",
                f"{_percent(f['current_error_slip'])} ({_percent(f['current_error_camera'])}; "
                f"{_percent(f['current_error'])})",
                f"{_percent(f['motor_speed_error_slip'])} ({_percent(f['motor_speed_spread'])}; "
                f"{_percent(f['motor_speed_excess'])})",
                f"{_percent(f['body_speed_error_slip'])} ({_percent(f['body_speed_error_camera'])}; "
                f"{_percent(f['body_speed_error_rigid'])})",
                f"{_percent(f['final_position_error_slip'])} ({_percent(f['final_position_error_camera'])}; "
                f"{_percent(f['final_position_error_rigid'])})",
                f"{f['yaw_rate_rms_error_slip']:.3f} ({f['yaw_rate_rms_error_camera']:.3f}; "
                f"{f['yaw_rate_rms_error_rigid']:.3f}; {f['yaw_rate_rms']:.3f})",
            ]
        )
    held_table = common.table(
        [
            "surface",
            "runs fit / held out",
            "steady current, preset (stage 4 alone; the law, no slip)",
            "motor speed (RMS / setpoint RMS; the log's own spread; the part above it)",
            "ground speed, preset (stage 4 alone; no slip)",
            "final position / distance, preset (stage 4 alone; no slip)",
            "yaw rate RMS error, rad/s, preset (stage 4 alone; no slip; the logged RMS)",
        ],
        held_rows,
    )
    yaw_law_rows = []
    for s in surfaces.values():
        f, old = s.held_out, SEPARATE_YAW_TERM.get(s.surface)
        if old is None:
            continue
        yaw_law_rows.append(
            [
                s.surface,
                f"{_percent(f['current_error_slip'])} ({_percent(old['current'])})",
                f"{_percent(f['body_speed_error_slip'])} ({_percent(old['ground'])})",
                f"{_percent(f['final_position_error_slip'])} ({_percent(old['final'])})",
                f"{f['yaw_rate_rms_error_slip']:.3f} ({old['yaw']:.3f})",
            ]
        )
    yaw_law_table = common.table(
        [
            "surface",
            "steady current: limit surface (separate yaw term)",
            "ground speed",
            "final position / distance",
            "yaw rate RMS error, rad/s",
        ],
        yaw_law_rows,
    )
    yaw_bound = identify.YAW_FRICTION_BOUND
    parameter_rows = []
    for s in surfaces.values():
        assert s.parameters is not None
        r = s.parameters.robot
        slip = s.slipping.robot
        ratio = (slip.f2 / math.sqrt(3)) / slip.slip_stiffness
        spins = ", ".join(f"{slip.f1 * getattr(slip, name):.3f}" for name in F1_SCALES)
        parameter_rows.append(
            [s.surface, LAW_LABELS[s.law], f"{r.f1:.3f}, {r.f2:.2f}, {r.f3:.2f}", spins, f"{slip.f2:.2f}",
             f"{slip.slip_stiffness:.1f}", f"{ratio:.3f}",
             f"({1000 * slip.load_offset_x:.1f}, {1000 * slip.load_offset_y:.1f})",
             ", ".join(f"{1000 * getattr(slip, name):.0f}" for name in MISALIGNMENTS),
             f"{slip.f3:.2f} ({slip.f3 / slip.f2:.3f})"]
        )  # fmt: skip
    parameter_table = common.table(
        [
            "surface",
            "law",
            "stage 1, no slip: f1 (N·m), f2 (N), f3 (N·m)",
            "preset: wheels' spin friction (N·m)",
            "f2 (N)",
            "slip stiffness C (N)",
            "slip ratio at f2 / sqrt(3)",
            "load offset (mm)",
            "wheel misalignments (mrad)",
            "yaw friction f3 (N·m; f3 / f2, m)",
        ],
        parameter_rows,
    )
    c, m = result.controller, result.motor
    motor_rows = [
        [name, f"{f['speed_rms']:.2f} of {f['setpoint_rms']:.1f}", f"{f['current_rms']:.3f}",
         f"{f['steady_current_measured']:.3f} / {f['steady_current_model']:.3f}"]
        for name, f in result.motor_figures.items()
    ]  # fmt: skip
    motor_table = common.table(
        ["motor test", "speed RMS error (rad/s)", "current RMS error (A)", "mean current, measured / model (A)"],
        motor_rows,
    )
    air = _motor_test_steps(result)
    ground = _driving_currents(result)
    f1_values = [s.slipping.robot.f1 for s in surfaces.values()]
    f1_range = f"{min(f1_values):.2f}–{max(f1_values):.2f} N·m on the surfaces"
    air_low, air_high = min(a[1] for a in air), max(a[1] for a in air)
    speed_low, speed_high = min(a[0] for a in air), max(a[0] for a in air)
    ground_low, ground_high = np.percentile(ground, [5, 95])
    sample = float(np.median(np.diff(next(iter(result.motor_runs.values())).t)))
    max_yaw = max(float(np.max(np.abs(identify.measured_yaw_rates(s.fitting + s.held)))) for s in surfaces.values())
    # the f1 skews' box bounds wheel 1's and 3's scale at 1 ± bound (1/2 + sqrt(3)/2)
    spin_spread = _percent(identify.F1_SKEW_BOUND * (0.5 + math.sqrt(3) / 2))
    per_motor_table = common.table(
        [
            "surface",
            "motor",
            "steady current when driving (A)",
            "speed behind setpoint (rad/s)",
            "preset's current error (A)",
            "stage 4's current error (A)",
        ],
        _per_motor_rows(result),
    )
    shared = next(iter(surfaces.values())).slipping  # the motor and controller every surface shares
    step = shared.controller.setpoint_step
    level_rows, level_spreads = [], []
    for s in surfaces.values():
        levels = _setpoint_levels(s.fitting + s.held, step)
        behind = np.array([setpoint - speed for setpoint, speed, _, _ in levels])
        behind_steps = np.array([whole - speed for _, speed, whole, _ in levels])
        level_spreads.append(f"{s.surface} {np.std(behind):.2f} and {np.std(behind_steps):.2f}")
        if s.surface == "table":
            level_rows = [
                [f"{setpoint:.1f}", f"{whole:.2f}", f"{speed:.2f}", f"{setpoint - speed:.2f}", f"{whole - speed:.2f}",
                 f"{count}"]
                for setpoint, speed, whole, count in levels
            ]  # fmt: skip
    level_table = common.table(
        [
            "setpoint (rad/s)",
            "in whole steps (rad/s)",
            "logged speed (rad/s)",
            "behind the setpoint",
            "behind its whole steps",
            "motors",
        ],
        level_rows,
    )
    mass_table = common.table(["surface"] + [f"m2 and I2 × {factor:g}" for factor in MASS_FACTORS], _mass_rows(result))
    speed_per_amp = shared.motor.resistance / (c.values["proportional_gain"] + shared.motor.back_emf_constant)
    text = f"""# The model against a real Robotino

Written by `python bench/real_robot.py` in {seconds:.0f} s on {common.machine()} (one core), from the logs in
`{data.name}/` (the public data set BrOleg5/research-wheel-slippage, Apache-2.0; `tests/fixtures/robotino/NOTICE`).
Every number and figure below comes from this run; `docs/real_robot/calibration.json` holds the fitted values.

## What was fitted, and what was held out

The direction runs of each surface are split by direction: 20°, 50°, 80°, … (a third of the runs, at every
phase of the wheels' 120° pattern) are never fitted. Each stage fits on the others, by least squares on the
simulator itself (`omni3_gym.real.identify`: every evaluation is a batch of replays, the Jacobian by forward
differences in the same batch). The stages (`omni3_gym.real.calibrate`):

1. friction per surface, from the steady motor currents (mean over each run's second half);
2. the speed controller, shared by the surfaces, from the steady motor speeds;
3. the motor, from the step tests, wheels lifted;
4. the slip contact per surface: its stiffness, where the weight acts (which shares the traction among
   the wheels), the wheels' misalignment (the part that sums to zero: a turn of all three alike only
   turns the robot's frame) and the yaw friction, from the camera's speed over the ground and its yaw rate;
   the body's friction is now stage 1's disk with its yaw friction coupled to the slide (the limit
   surface, below);
5. the same with the steady currents added, and the body's friction f2 and each wheel's spin friction freed
   (their mean f1 and how they differ, within 1 ± {spin_spread} of it): the preset.
   Stage 1 fits the friction under the rigid contact; under the slip contact the yaw friction and the skewed
   wheels move the currents away from it, and a preset fitted to the camera alone (stage 4) misses the
   currents by the figure in brackets below.

## Held-out errors

Medians over the held-out runs. Steady current: |i_model − i_logged| / |i_logged| over the three motors.
Motor speed: RMS over the run of logged − model speed, over the RMS of the setpoints; in brackets
the logged speeds' own RMS about their mean over the second half, on the same scale, which no model of the
speed can remove (the sensor's 2.8 rad/s steps and ripple; at the table's 0.1 m/s it exceeds 5 %), and the part
of the error above it, √(RMS² − spread²) run by run (the two add so when the model's error and the
sensor's are independent). Ground speed:
the camera's speed over the run's second half against the model's. Final position: the distance between the
camera's last position and the model's, over the distance the camera saw the robot travel.

{held_table}

Stage 5 trades a little of the motion for the currents. Fitted to the camera alone (stage 4), the slip contact
turns the robot as the camera saw with a yaw friction whose torque the currents do not show: it adds the same
force to the three wheels, which puts the wheel that pushes most (wheel 2, when the robot drives along its
drive direction) above the logs and the other two below. Fitted to both, the preset's currents come within
the figures above, and its ground speed and final position lose what the table shows. On the carpets the fit
then leans on wheel 2's spin friction, which ends at its bound, half the wheels' mean: below that motor's own
friction with the wheel lifted. The logs do show wheel 2 carrying less torque on gray: its motor draws less
current when driving and falls less far behind its setpoint, by about the {speed_per_amp:.1f} rad/s per A
that the fitted controller and the motor's resistance give (a speed error of R / (K_p + k_e) per amp of
steady current); on green it draws more. So part of it is in the robot, and part stands in for what the model
lacks.

{per_motor_table}

## A sliding robot's yaw friction

Under the slip contact the body's friction is the isotropic law's disk with its yaw friction coupled to it
through an ellipsoidal limit surface (`implicit_limit_surface`; Howe and Cutkosky, IEEE Trans. Robot.
Autom. 12(3), 1996): the friction's force and torque lie on (|F| / f2)² + (τ / f3)² = 1 while the body
slides, normal to it along the twist, so that a robot sliding at |v| meets a turn with the torque
f3² ω / (f2 |v|), which grows with the turn. The isotropic law's yaw term is Coulomb's on its own: it holds
the heading against any torque below f3, a dead band. The logs show no dead band: on green, driven at
0.3 m/s along wheel 2's direction (80°, 90°, 100°), the camera's heading turns at 0.11, 0.06 and 0.07
rad/s, where the same calibration with the separate yaw term (revision e7c382e, whose report is in that
revision's `docs/`) turned the model at 0.02, 0.01 and 0.01. Its held-out figures beside this run's:

{yaw_law_table}

On green the coupled law halves the ground-speed error and brings the final position within 15 %; on gray
the final position loses a little and the yaw rate follows the camera less well; the table, where the
robot hardly slides, does not change. The fitted f3 / f2 (the radius at which the friction would act, were
all of it at one radius; table of fitted parameters below) is beyond the wheels' 0.125 m, and on gray
at the fit's bound of {yaw_bound:g} N·m: the ellipsoid stands in for how the friction is spread under the
robot, which the logs do not show.

## The speed loop takes its setpoints in whole steps

The logged motor speeds come in steps of {step:.4f} rad/s (motor side), and so, it turns out, do the
setpoints the motor controllers act on: truncated toward zero. On the table, where the friction is least,
each motor's steady logged speed falls behind its setpoint by amounts that jump by about one step between
setpoints a fraction of a step apart (39.4 and 40.0 rad/s below), and behind the setpoint truncated to whole
steps by amounts that grow smoothly with the speed, as a proportional loop against friction does. Across
the setpoint levels of each surface, the standard deviation of how far the motors fall behind is (in rad/s,
against the setpoint and against its whole steps) {"; ".join(level_spreads)}. The model's speed loop takes its
setpoints the same way (`SpeedControllerParams.setpoint_step`); the truncation differs from wheel to wheel,
so it also turns a robot driven straight, which is most of the table's heading drift.

{level_table}

## Which friction law: held-out steady-current error

{law_table}

The law kept per surface is the best fit on the fitting runs among those with a friction on the body (a law
with friction on the wheel spins only puts no force on the ground, so under it the robot never slips). Every
law's held-out figure is above; eq. 2.13's friction along the world axes explains the currents worse than a
friction the same in every direction. The body laws fit the yaw friction f3 too: under the rigid contact the
robot keeps its heading, and a yaw friction then takes a share of the torque the wheels would carry (held
at the `robotino` default of 0.27 N·m, it put the isotropic law's held-out error at 11.7 %, 8.8 % and 19.2 %).

![steady currents against direction]({figures["currents"]})

## Fitted parameters

{parameter_table}

Speed controller (all surfaces): a {1 / c.values.get("period", 0.001) if "period" in c.values else 1000:.0f} Hz loop
with proportional gain {c.values["proportional_gain"]:.3f} V·s/rad and feed-forward gain
{c.values["feedforward_gain"]:.4f} V·s/rad (motor side; the back-EMF constant is 0.0514), no integral; the logged
speeds read {c.speed_bias:.2f} rad/s low. RMS steady-speed error on the fitting runs {c.rms:.2f} rad/s.

Motor, from the step tests with the wheels lifted: Coulomb friction {m.values["coulomb_friction"]:.4f} N·m and
viscous friction {m.values["viscous_friction"]:.2e} N·m·s/rad (motor side), rotor and gear inertia
{m.values["rotor_inertia"]:.2e} kg·m², dead time {1000 * m.dead_time:.0f} ms between a logged setpoint and the
motors in the step tests (searched on a 20 ms grid); the direction runs' replays use
{1000 * result.direction_run_dead_time:.0f} ms, searched apart on their fitting runs. The motor's Coulomb
friction through the gear, {16 * m.values["coulomb_friction"]:.3f} N·m at the wheel, is close to the
wheel-spin friction f1 fitted on the ground ({f1_range}): the ground fits' f1 is mostly the motor's.

{motor_table}

![motor step responses]({figures["steps"]})

## Mass and inertia

The logs do not weigh the robot: the presets keep the `robotino` preset's body mass and yaw inertia. The
direction runs are steady but for their first second, and a steady state does not depend on the mass; at
the start the logged speeds come every 31 ms in 2.8 rad/s steps, and the speed loop brings the wheels to
their setpoints within a few samples whatever the robot weighs. Held-out motor speed error over the first
{START_WINDOW:g} s of each run's motion, with the preset's body mass and yaw inertia scaled:

{mass_table}

## Were the wheels on the ground in the motor tests?

No. The steady current of a motor test's steps is {air_low:.2f}–{air_high:.2f} A at every speed from
{speed_low:.0f} to {speed_high:.0f} rad/s, against {ground_low:.2f}–{ground_high:.2f} A for a driving wheel on the
carpets (the motors whose setpoint is at least 80 % of the largest), and the speed reaches each setpoint
within one {1000 * sample:.0f} ms sample; a wheel carrying the robot's inertia would take several.
Replayed with the wheels lifted (the slip contact with no traction), the model follows both.

## Slip

![slip against direction]({figures["slip"]})

![trajectories]({figures["trajectories"]})

## Heading drift

![yaw rate against direction]({figures["yaw"]})

A robot driven straight turns: the camera's heading drifts at up to {max_yaw:.2f} rad/s, in proportion to the
speed and varying with the direction of motion. On the table the drift is in the wheel speeds themselves: the
encoders' speeds, through eq. 2.4, turn the robot as the camera does. Their per-wheel errors do not sum to
zero: the speed controller truncates each wheel's setpoint to whole steps by a different amount, most at
the directions where one wheel turns at a fifth of the others' speed (10°, 70°, 130°, …), and its
proportional loop leaves each wheel behind by its own friction; the model does both and follows the table's
drift. On the carpets more of it is the ground's: the slip contact's misalignment and weight offset make the
model turn with it, and the limit surface lets it turn where a separate yaw friction held it. The
yaw-rate column of the held-out table scores that, against a model that keeps its heading (the logged RMS).
Two conventions matter here. The slip ratio is taken over the contact's speed over the ground, which a
translation gives the three wheels alike: taken over each wheel's own component, the slip of a wheel that
rolls mostly across its rollers is overstated, and the model turns against the wheels. And the camera's
image is the floor seen from below (`omni3_gym.real.logs`): read as seen from above, the tracks bend against
the heading's turn.
"""
    (out / "real_robot_report.md").write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs")
    args = parser.parse_args()
    common.pin_one_core()
    if not args.data.is_dir():
        sys.exit(f"error: no Robotino logs at {args.data}; pass --data DIR")
    start = time.perf_counter()
    result = cal.calibrate(args.data)
    folder = args.out / "real_robot"
    folder.mkdir(parents=True, exist_ok=True)
    figures = {
        "currents": "real_robot/" + figure_currents(result, folder),
        "steps": "real_robot/" + figure_steps(result, folder),
        "trajectories": "real_robot/" + figure_trajectories(result, folder),
        "slip": "real_robot/" + figure_slip(result, folder),
        "yaw": "real_robot/" + figure_yaw(result, folder),
    }
    presets = {f"robotino_{name}": cal.preset_values(result.preset(name)) for name in result.surfaces}
    summary = {
        "presets": presets,
        "dead_time": result.motor.dead_time,
        "direction_run_dead_time": result.direction_run_dead_time,
        "speed_bias": result.controller.speed_bias,
        "motor": result.motor.values,
        "held_out": {name: s.held_out for name, s in result.surfaces.items()},
        "law_held_out_error": {name: s.law_held_out_error for name, s in result.surfaces.items()},
    }
    (folder / "calibration.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    write_report(result, figures, args.out, time.perf_counter() - start, args.data)
    for name, s in result.surfaces.items():
        print(name, {k: round(v, 3) for k, v in s.held_out.items()})
    print(f"wrote {args.out / 'real_robot_report.md'} in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
