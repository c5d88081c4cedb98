"""Robotino parameters calibrated on the logged runs, one preset per surface.

Each is a ``ParameterSet`` (robot, motor, speed controller) written out from
``docs/real_robot/calibration.json``, which ``python bench/real_robot.py`` writes from the logs of
``../shared/data/robotino`` (the data set BrOleg5/research-wheel-slippage); ``docs/real_robot_report.md``
shows the fits and their held-out errors, and a test keeps these values equal to the JSON's.

What the logs fix (``omni3_gym.real.calibrate``): the friction law per surface (from the steady motor
currents), the speed controller (from the steady motor speeds, all surfaces; it takes its setpoints in
the logs' speed steps of 2.8274 rad/s, truncated toward zero), the rotor inertia (from the
motor step tests, wheels lifted) and, per surface, the slip contact with the friction: its stiffness and
load offset, the wheels' misalignment, the yaw friction ``f3`` (coupled to the body's slide by the
limit surface, ``implicit_limit_surface``), the body's friction ``f2`` and each
wheel's spin friction ``f1 * f1_scale_k`` (from the camera's speed over the ground and the drift of its
heading, and the steady motor currents, together). What they do not fix is left at the ``robotino`` defaults: the
mass and inertias (the runs are steady, and their starts too short and coarsely sampled to weigh the
robot), the gear efficiency (a current fixes only friction over it) and the supply voltage. The logs'
dead time of 0.12 s between a setpoint and the motors is the logging rig's and is not part of a preset
(``LatencyParams`` sets a delay).

The presets step with the slip contact, stepped fast (``integrator="multirate"``) or as the reference
(``integrator="semi_implicit_euler"`` at every tick of the loop; ``FIDELITIES``); ``simulator_kwargs(name)``
gives every argument.

A calibration of your own (``omni3_gym.real.calibrate``) is kept as a preset file (``save``, ``load``): a JSON
object of the values that differ from the defaults, by group. Wherever a preset is taken (``calibrated=`` of the
envs, ``simulator_kwargs``), a name of ``CALIBRATED``, the path of such a file or a ``ParameterSet`` will do.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Union

from omni3_gym.params import (
    CALIBRATED_NAMES,
    F1_SCALES,
    MISALIGNMENTS,
    DCMotorParams,
    ParameterSet,
    RobotParams,
    SpeedControllerParams,
    as_parameters,
)
from omni3_gym.physics.simulator import DEFAULT_DT
from omni3_gym.real.logs import SPEED_SAMPLE_STEP

# shared by the surfaces: one robot, one controller
_MOTOR = DCMotorParams(rotor_inertia=5.64e-06)
_CONTROLLER = SpeedControllerParams(
    period=0.001, proportional_gain=0.7525, integral_gain=0.0, feedforward_gain=0.0496, setpoint_step=SPEED_SAMPLE_STEP
)


def _surface(
    f1: float,
    f2: float,
    f3: float,
    slip_stiffness: float,
    load_offset: tuple[float, float],
    misalignments: tuple[float, float, float],
    f1_scales: tuple[float, float, float],
) -> ParameterSet:
    robot = RobotParams(
        friction="implicit_limit_surface",
        f1=f1,
        f2=f2,
        f3=f3,
        contact="slip",
        slip_stiffness=slip_stiffness,
        load_offset_x=load_offset[0],
        load_offset_y=load_offset[1],
        **dict(zip(MISALIGNMENTS, misalignments, strict=True)),
        **dict(zip(F1_SCALES, f1_scales, strict=True)),
    )
    return ParameterSet(robot=robot, motor=_MOTOR, controller=_CONTROLLER)


ROBOTINO_GRAY = _surface(
    f1=0.08946,
    f2=27.03,
    f3=5.0,
    slip_stiffness=57.33,
    load_offset=(-0.01373, 0.000253),
    misalignments=(-0.05335, 0.004776, 0.04857),
    f1_scales=(1.197, 0.5, 1.303),
)
"""The gray carpet: isotropic body friction 27 N with its yaw friction coupled to the slide (the limit
surface; f3 at the fit's bound of 5 N·m), slip ratio about 0.27 for a wheel pushing f2 / sqrt(3); its
heading drift is the skewed wheels', the sliding body's and the truncated setpoints'. Wheel 2's spin
friction sits at the fit's bound, half the wheels' mean (held out: steady currents within 6 %, final
position within 13 % of the distance)."""

ROBOTINO_GREEN = _surface(
    f1=0.07998,
    f2=24.61,
    f3=4.311,
    slip_stiffness=29.95,
    load_offset=(-0.02803, -0.0002918),
    misalignments=(-0.03941, 0.0199, 0.01951),
    f1_scales=(1.266, 0.5, 1.234),
)
"""The green carpet: isotropic body friction 25 N with its yaw friction (4.3 N·m) coupled to the slide,
and the most slip, about 0.47 at f2 / sqrt(3); wheel 2's spin friction at the fit's bound, as on gray
(held out: steady currents within 5 %, ground speed within 5 %, final position within 15 % of the
distance)."""

ROBOTINO_TABLE = _surface(
    f1=0.09906,
    f2=4.119,
    f3=0.0,
    slip_stiffness=28.76,
    load_offset=(0.004031, 0.0001407),
    misalignments=(-0.004176, 0.006131, -0.001955),
    f1_scales=(1.129, 0.8167, 1.055),
)
"""The table top: little body friction (4 N), slip about 0.08 at f2 / sqrt(3), no yaw friction: its heading
drifts with its wheel speeds, through the truncated setpoints (held out: steady currents within 6 %, final
position within 5 % of the distance)."""

CALIBRATED: dict[str, ParameterSet] = dict(
    zip(CALIBRATED_NAMES, (ROBOTINO_GRAY, ROBOTINO_GREEN, ROBOTINO_TABLE), strict=True)
)
"""The calibrated presets by name (``params.CALIBRATED_NAMES``)."""


Preset = Union[str, "os.PathLike[str]", ParameterSet]
"""What names a calibrated robot: a name of ``CALIBRATED``, the path of a preset file (``save``), or the
``ParameterSet`` itself."""

PRESET_FORMAT = "omni3_gym preset 1"
"""The ``"format"`` entry of a preset file."""

_GROUPS = {"robot": RobotParams, "motor": DCMotorParams, "controller": SpeedControllerParams}


def preset_values(parameters: ParameterSet) -> dict[str, dict[str, Any]]:
    """The fields of ``parameters``' robot, motor and controller that differ from the defaults, by group: what a
    preset is (``from_values`` makes the ``ParameterSet`` again)."""
    default = ParameterSet()
    out: dict[str, dict[str, Any]] = {}
    for group in _GROUPS:
        mine, theirs = getattr(parameters, group), getattr(default, group)
        changed = {
            f.name: getattr(mine, f.name)
            for f in dataclasses.fields(mine)
            if getattr(mine, f.name) != getattr(theirs, f.name)
        }
        if changed:
            out[group] = changed
    return out


def from_values(values: Mapping[str, Any], source: str = "the preset") -> ParameterSet:
    """The ``ParameterSet`` of ``preset_values``' output: each group's fields over its defaults. An unknown group
    or field is an error that names it and ``source`` (``ValueError``, ``TypeError``)."""
    unknown = sorted(set(values) - set(_GROUPS))
    if unknown:
        raise ValueError(f"{source}: unknown group(s) {unknown}; a preset has {sorted(_GROUPS)}")
    groups = {
        group: as_parameters(kind, values.get(group, {}), f"{group} (in {source})") for group, kind in _GROUPS.items()
    }
    return ParameterSet(**groups)


def save(parameters: ParameterSet, path: str | os.PathLike[str]) -> Path:
    """Write ``parameters`` (robot, motor, controller) as a preset file at ``path``; the path."""
    path = Path(path)
    path.write_text(json.dumps({"format": PRESET_FORMAT, **preset_values(parameters)}, indent=2) + "\n")
    return path


def load(path: str | os.PathLike[str]) -> ParameterSet:
    """The ``ParameterSet`` of the preset file at ``path`` (written by ``save``)."""
    path = Path(path)
    try:
        values = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"no preset file {str(path)!r}") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"preset file {str(path)!r} is not JSON: {error}") from None
    if not isinstance(values, dict) or values.pop("format", None) != PRESET_FORMAT:
        raise ValueError(f'preset file {str(path)!r} is not a preset (no "format": {PRESET_FORMAT!r} entry)')
    return from_values(values, f"preset file {str(path)!r}")


def calibrated(preset: Preset) -> ParameterSet:
    """The ``ParameterSet`` of ``preset`` (``Preset``); an unknown name is an error that lists the names."""
    if isinstance(preset, ParameterSet):
        return preset
    if isinstance(preset, os.PathLike) or (isinstance(preset, str) and preset.endswith(".json")):
        return load(preset)
    if not isinstance(preset, str):
        raise TypeError(f"a calibrated preset is a name, a preset file or a ParameterSet, got {preset!r}")
    if preset not in CALIBRATED:
        raise ValueError(f"unknown calibrated preset {preset!r}; presets: {sorted(CALIBRATED)}, or a .json preset file")
    return CALIBRATED[preset]


def describe(preset: Preset) -> str:
    """``preset`` as an error message names it."""
    return "a ParameterSet" if isinstance(preset, ParameterSet) else repr(str(preset))


FIDELITIES = ("fast", "reference")
"""How the slip contact is stepped: ``"fast"``, the wheels, motors and speed loop at the loop's 1 kHz and the body
at substeps of at most ``FAST_BODY_STEP`` (``integrator="multirate"``, ``physics.multirate``); ``"reference"``,
everything together at every tick of the loop (``integrator="semi_implicit_euler"``), the model the calibration
fits. ``bench/fidelity.py`` compares the two on the logged runs and on random command sequences."""

FAST_BODY_STEP = 0.01
"""s, the longest body substep of the fast fidelity."""


def slip_integration(dt: float, period: float, fidelity: str = "fast") -> dict[str, Any]:
    """``integrator`` and ``substeps`` of a simulator of the slip contact at control period ``dt`` (s) with a
    speed loop of ``period`` (s), at ``fidelity`` (``FIDELITIES``). ``dt`` must be a whole number of periods."""
    if fidelity not in FIDELITIES:
        raise ValueError(f"fidelity must be one of {list(FIDELITIES)}, got {fidelity!r}")
    ticks = dt / period
    if round(ticks) < 1 or abs(ticks - round(ticks)) > 1e-9 * ticks:
        raise ValueError(f"dt = {dt} s must be a whole number of the speed loop's {period} s")
    ticks = round(ticks)
    if fidelity == "reference":
        return {"integrator": "semi_implicit_euler", "substeps": ticks}
    # the fewest substeps of whole ticks, each at most FAST_BODY_STEP long
    per_substep = max(1, math.floor(FAST_BODY_STEP / period + 1e-9))
    substeps = next(k for k in range(1, ticks + 1) if ticks % k == 0 and ticks // k <= per_substep)
    return {"integrator": "multirate", "substeps": substeps}


def simulator_kwargs(name: str, dt: float = DEFAULT_DT, fidelity: str = "fast") -> dict[str, Any]:
    """The arguments of ``Simulator`` (and of the envs) for preset ``name`` at control period ``dt`` (s):
    robot, motor, controller, the velocity drive the Robotino is driven with, and how the slip contact is
    stepped (``fidelity``, ``FIDELITIES``: 2 body substeps of 10 ms at the default 20 ms, or 20 of 1 ms)."""
    preset = calibrated(name)
    return {
        "robot": preset.robot,
        "motor": preset.motor,
        "controller": preset.controller,
        "actuator": "wheel_velocity",
        "dt": dt,
        **slip_integration(dt, preset.controller.period, fidelity),
    }
