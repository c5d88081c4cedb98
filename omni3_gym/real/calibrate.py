"""The whole calibration against the logged Robotino, in the order its stages depend on each other.

1. **Friction** per surface: every law of ``identify.FRICTION_LAWS`` fitted to the steady motor currents
   of the surface's fitting runs. The law kept is the one of those with a friction on the body
   (``GROUND_LAWS``) that fits them best, chosen on the fitting runs only so that the held-out figures
   stay held out: a law with friction on the wheel spins only puts no force on the ground, so under it
   the robot would never slip, and the camera shows it does.
2. **Speed controller**, shared by the surfaces: its proportional and feed-forward gains (at a 1 kHz
   loop, no integral) and the speed sensor's offset, fitted to the steady motor speeds of every
   surface's fitting runs under that surface's friction.
3. **Motor** from the step tests (``motor/``), wheels lifted: its Coulomb and viscous friction and the
   rotor's inertia under that controller, and the dead time between a logged setpoint and the motors
   (the direction runs' own is searched apart, on their fitting runs: ``_direction_run_dead_time``).
4. **Slip** per surface: the slip contact's stiffness, the point where the weight acts (which shares
   it, and so the traction, among the wheels), the wheels' misalignment and the yaw friction, fitted to
   the camera's speed over the ground and yaw rate on the fitting runs (``identify.fit_slip``), with
   stage 1's body friction as ``SLIP_FRICTION`` has it under the slip contact (the isotropic law's disk
   with its yaw coupled to the slide).
5. **Contact and friction together** per surface: from stage 4's values, the same fit with the steady
   motor currents added and the body's friction ``f2`` and each wheel's spin friction freed
   (``identify.CONTACT_FREE``). Stage 1's friction is a fit under the rigid contact, and the slip
   contact's yaw friction and misaligned wheels move the currents away from it (stage 4's are 10-25 %
   off the held-out logs); stage 5 makes the preset's currents and motion agree with the logs at once,
   at some cost to the motion (``docs/real_robot_report.md``).

The held-out runs (``identify.held_out``) score each stage (``SurfaceCalibration.held_out``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from omni3_gym.params import ParameterSet, SpeedControllerParams
from omni3_gym.real import identify, validate
from omni3_gym.real.logs import SPEED_SAMPLE_STEP, RobotinoRun, load_folder, load_run
from omni3_gym.real.presets import preset_values as preset_values  # where a calibration's preset is written out
from omni3_gym.real.replay import replay_batch, replay_simulator

SURFACES = ("gray", "green", "table")
"""The surfaces of the logs, each a folder of direction runs."""

CONTROLLER_START = SpeedControllerParams(
    period=0.001,
    proportional_gain=0.7,
    integral_gain=0.0,
    feedforward_gain=0.045,
    setpoint_step=SPEED_SAMPLE_STEP,
)
"""The controller the calibration starts from: a 1 kHz loop (the logs' speed quantisation, one encoder
tick per 1.1 ms, points to a loop of about that rate; at 100 Hz the fitted gain would make it unstable)
that takes its setpoints in the logs' speed steps, truncated toward zero: the logged speeds fall behind
the setpoints by amounts that jump by one step between setpoints a fraction of a step apart, and behind
the truncated setpoints by amounts that grow smoothly with the speed (``docs/real_robot_report.md``)."""

SLIP_FRICTION = {"implicit_isotropic": "implicit_limit_surface"}
"""Stage 1's body friction as the slip stages model it: the isotropic law's disk, with its yaw friction
coupled to the slide through the limit surface (``params.FRICTION_MODELS``). Under the rigid contact the
two are the same for these runs' straight drives, whose heading the wheels hold; a slipping robot turns,
and a body that slides on the ground meets a turn with a torque that grows with it rather than holding its
heading up to ``f3``. The logs' headings drift at rates that follow the direction of motion, which the
separate yaw term, a dead band, cuts off (``docs/real_robot_report.md``)."""

GROUND_LAWS = ("seed_eq_2_13", "isotropic")
"""The laws with a friction on the body, among which the calibration keeps one (see the module docstring)."""

FRICTION_START = {"f1": 0.1, "f2": 10.0, "viscous_friction": 1e-4}
MOTOR_START = {"coulomb_friction": 0.005, "viscous_friction": 1e-5, "rotor_inertia": 1e-5}
MOTOR_FIT_FILE = "data_for_identification_without_integral.csv"
MOTOR_VALIDATION_FILE = "validation_data.csv"


@dataclass
class SurfaceCalibration:
    """One surface: its runs, the fit of every friction law, the law kept and the parameters found,
    with and without slip, and the held-out figures (``held_out``)."""

    surface: str
    fitting: list[RobotinoRun]
    held: list[RobotinoRun]
    laws: dict[str, identify.FrictionFit] = field(default_factory=dict)
    law_held_out_error: dict[str, float] = field(default_factory=dict)
    law: str = ""
    parameters: ParameterSet | None = None  # the rigid contact
    camera_slip: identify.SlipFit | None = None  # stage 4: the slip contact fitted to the camera alone
    slip: identify.SlipFit | None = None  # stage 5: with the currents
    held_out: dict[str, float] = field(default_factory=dict)

    @property
    def contact_base(self) -> ParameterSet:
        """Stage 1's parameters as the slip stages (4, 5) start from them: its law's body friction as
        ``SLIP_FRICTION`` has it under the slip contact."""
        assert self.parameters is not None
        law = self.parameters.robot.friction
        robot = self.parameters.robot.replace(friction=SLIP_FRICTION.get(law, law))
        return dataclasses.replace(self.parameters, robot=robot)

    @property
    def camera_slipping(self) -> ParameterSet:
        """The parameters of stage 4, the slip contact fitted to the camera alone."""
        assert self.camera_slip is not None
        return identify.with_slip(self.contact_base, **self.camera_slip.values)

    @property
    def slipping(self) -> ParameterSet:
        assert self.slip is not None
        return identify.with_slip(self.contact_base, **self.slip.values)


@dataclass
class Calibration:
    """Every stage's result (see the module docstring)."""

    surfaces: dict[str, SurfaceCalibration]
    controller: identify.ControllerFit
    motor: identify.MotorFit
    motor_runs: dict[str, RobotinoRun]
    motor_figures: dict[str, dict[str, float]]
    direction_run_dead_time: float

    def preset(self, surface: str) -> ParameterSet:
        """The calibrated parameters of a surface: its friction law and slip, the shared controller and
        the motor's rotor inertia (the wheels' Coulomb friction, the motor's included, is in ``f1``)."""
        return identify.with_values(
            self.surfaces[surface].slipping, {"rotor_inertia": self.motor.values["rotor_inertia"]}
        )


def _fit_friction(calibration: SurfaceCalibration, base: ParameterSet) -> None:
    measured = identify.measured_steady_currents(calibration.held)
    for name in identify.FRICTION_LAWS:
        fit = identify.fit_steady_currents(calibration.fitting, name, parameters=base, initial=FRICTION_START)
        calibration.laws[name] = fit
        predicted = identify.model_steady_currents(calibration.held, fit.parameters)[0]
        calibration.law_held_out_error[name] = float(np.median(identify.relative_current_error(predicted, measured)))
    calibration.law = min(GROUND_LAWS, key=lambda name: calibration.laws[name].fit_error)
    calibration.parameters = calibration.laws[calibration.law].parameters


def _fit_contact(calibration: SurfaceCalibration) -> identify.SlipFit:
    """Stage 5 (the module docstring), from stage 4's values."""
    assert calibration.camera_slip is not None
    found = calibration.camera_slip.values
    start = {
        **{name: found[name] for name in identify.SLIP_FREE if name in found},
        **identify.skew_of_misalignments(found),
    }
    return identify.fit_slip(
        calibration.fitting, calibration.contact_base, free=identify.CONTACT_FREE, initial=start, currents=True
    )


DIRECTION_RUN_DEAD_TIMES = (0.0, 0.03, 0.06, 0.09, 0.12)
"""s: the dead times searched for the direction runs (``_direction_run_dead_time``)."""


def _direction_run_dead_time(
    calibrations: Mapping[str, SurfaceCalibration], controller: identify.ControllerFit
) -> float:
    """The dead time of ``DIRECTION_RUN_DEAD_TIMES`` under which the slip model's motor speeds best follow
    the fitting runs of every surface (the median of ``validate.speed_error_fraction``); the shortest of
    equals. Their logs may not share the motor tests' timing, so it is found apart."""
    scores = []
    for dead_time in DIRECTION_RUN_DEAD_TIMES:
        errors = []
        for calibration in calibrations.values():
            parameters = calibration.slipping
            runs = calibration.fitting
            simulator = replay_simulator(parameters, fidelity="reference")
            results = replay_batch(runs, parameters.table(1, motorized=True), simulator, dead_time)
            errors += [
                validate.speed_error_fraction(r, x, controller.speed_bias) for r, x in zip(runs, results, strict=True)
            ]
        scores.append(round(float(np.median(errors)), 4))
    return DIRECTION_RUN_DEAD_TIMES[int(np.argmin(scores))]


def _score(calibration: SurfaceCalibration, controller: identify.ControllerFit, dead_time: float) -> None:
    assert calibration.parameters is not None
    held = calibration.held
    figures = calibration.held_out
    figures["current_error"] = calibration.law_held_out_error[calibration.law]
    measured_yaw = identify.measured_yaw_rates(held)
    scored = (
        ("rigid", calibration.parameters),
        ("camera", calibration.camera_slipping),
        ("slip", calibration.slipping),
    )
    speed_errors = {}
    for name, parameters in scored:
        scores = held_out_figures(held, parameters, controller.speed_bias, dead_time, "reference")
        speed_errors[name] = scores.pop("motor_speed_errors")
        figures |= {f"{figure}_{name}": value for figure, value in scores.items()}
    figures["yaw_rate_rms"] = float(np.sqrt(np.mean(measured_yaw**2)))
    spreads = np.array([validate.speed_spread_fraction(r) for r in held])
    figures["motor_speed_spread"] = float(np.median(spreads))
    # the preset's speed error above what the log's own spread leaves to any model, run by run
    excess = np.sqrt(np.maximum(np.square(speed_errors["slip"]) - np.square(spreads), 0.0))
    figures["motor_speed_excess"] = float(np.median(excess))


def held_out_figures(
    runs: Sequence[RobotinoRun], parameters: ParameterSet, speed_bias: float, dead_time: float, fidelity: str
) -> dict[str, Any]:
    """The report's figures of ``parameters`` on ``runs`` (held out of the fit), replayed at ``fidelity``
    (``presets.FIDELITIES``) with ``dead_time`` (s): the medians over the runs of the motor speed error
    (``validate.speed_error_fraction``, the logged speeds ``speed_bias`` rad/s nearer zero), the steady ground
    speed's and currents' relative errors and the final position's error over the distance, the RMS error of
    the steady yaw rate (rad/s), and ``motor_speed_errors``, each run's speed error (an array)."""
    measured_speed = identify.measured_body_speeds(runs)
    measured_yaw = identify.measured_yaw_rates(runs)
    measured_current = identify.measured_steady_currents(runs)
    results = replay_batch(
        runs, parameters.table(1, motorized=True), replay_simulator(parameters, fidelity=fidelity), dead_time
    )
    speed = np.array([validate.speed_error_fraction(r, x, speed_bias) for r, x in zip(runs, results, strict=True)])
    final = [validate.final_position_error(r, x) for r, x in zip(runs, results, strict=True)]
    steady = identify.model_steady(runs, parameters, fidelity=fidelity)
    body = steady.body_speed[0]
    current = identify.relative_current_error(steady.motor_current[0], measured_current)
    return {
        "motor_speed_error": float(np.median(speed)),
        "body_speed_error": float(np.median(np.abs(body - measured_speed) / measured_speed)),
        "current_error": float(np.median(current)),
        "final_position_error": float(np.median(final)),
        "yaw_rate_rms_error": float(np.sqrt(np.mean((steady.yaw_rate[0] - measured_yaw) ** 2))),
        "motor_speed_errors": speed,
    }


def calibrate(
    data: str | Path,
    surfaces: tuple[str, ...] = SURFACES,
    motor_fit: str = MOTOR_FIT_FILE,
    motor_validation: str = MOTOR_VALIDATION_FILE,
) -> Calibration:
    """Run every stage on the logs in ``data``: a folder of one sub-folder of direction runs per surface (each
    name of ``surfaces``) and ``motor/``, which holds the wheels-lifted step tests ``motor_fit`` (fitted) and
    ``motor_validation`` (scored). A missing folder or file is an error that names it."""
    data = Path(data)
    missing = [data / s for s in surfaces if not (data / s).is_dir()]
    missing += [data / "motor" / f for f in (motor_fit, motor_validation) if not (data / "motor" / f).is_file()]
    if missing:
        raise FileNotFoundError(f"calibrate: missing {[str(m) for m in missing]}")
    base = ParameterSet(controller=CONTROLLER_START)
    calibrations = {}
    for surface in surfaces:
        fitting, held = identify.split(load_folder(data / surface))
        calibrations[surface] = SurfaceCalibration(surface, fitting, held)
        _fit_friction(calibrations[surface], base)
    controller = identify.fit_controller(
        [(c.fitting, c.parameters) for c in calibrations.values() if c.parameters is not None],
        initial={**{k: base.value(k) for k in ("proportional_gain", "feedforward_gain")}, identify.SPEED_BIAS: 0.5},
    )
    motor_runs = {name: load_run(data / "motor" / name) for name in (motor_fit, motor_validation)}
    motor = identify.fit_motor_test(
        [motor_runs[motor_fit]],
        identify.with_values(base, controller.values),
        free=tuple(MOTOR_START),
        initial=MOTOR_START,
        dead_times=tuple(np.round(np.arange(0.04, 0.161, 0.02), 3)),
    )
    for calibration in calibrations.values():
        assert calibration.parameters is not None
        calibration.parameters = identify.with_values(calibration.parameters, controller.values)
        calibration.camera_slip = identify.fit_slip(calibration.fitting, calibration.contact_base)
        calibration.slip = _fit_contact(calibration)
    dead_time = _direction_run_dead_time(calibrations, controller)
    for calibration in calibrations.values():
        _score(calibration, controller, dead_time)
    return Calibration(
        calibrations, controller, motor, motor_runs, _motor_figures(motor, motor_runs, controller), dead_time
    )


def _motor_figures(
    motor: identify.MotorFit, runs: Mapping[str, RobotinoRun], controller: identify.ControllerFit
) -> dict[str, dict[str, float]]:
    lifted = identify.lifted(motor.parameters)
    out = {}
    for name, run in runs.items():
        result = replay_batch(
            [run], lifted.table(1, motorized=True), replay_simulator(lifted, fidelity="reference"), motor.dead_time
        )[0]
        on = np.any(run.motor_speed_set != 0.0, axis=1)
        speed_error = run.motor_speed - validate.logged_speed(result, controller.speed_bias)
        out[name] = {
            "speed_rms": float(np.sqrt(np.mean(speed_error**2))),
            "setpoint_rms": float(np.sqrt(np.mean(run.motor_speed_set**2))),
            "current_rms": float(np.sqrt(np.mean((run.motor_current - result.motor_current) ** 2))),
            "steady_current_measured": float(run.motor_current[on].mean()),
            "steady_current_model": float(result.motor_current[on].mean()),
        }
    return out
