"""Robotino parameters calibrated on the logged runs, one preset per surface.

Each is a ``ParameterSet`` (robot, motor, speed controller) written out from
``docs/real_robot/calibration.json``, which ``python bench/real_robot.py`` writes from the logs of
``../shared/data/robotino`` (the data set BrOleg5/research-wheel-slippage); ``docs/real_robot_report.md``
shows the fits and their held-out errors, and a test keeps these values equal to the JSON's.

What the logs fix (``omni3_gym.real.calibrate``): the friction law and its constants per surface (from
the steady motor currents), the speed controller (from the steady motor speeds, all surfaces), the rotor
inertia (from the motor step tests, wheels lifted) and the slip contact per surface (from the camera's
speed over the ground). What they do not fix is left at the ``robotino`` defaults: the mass and inertias
(the runs are steady, and their starts too short and coarsely sampled to weigh the robot), the yaw
friction ``f3`` (no run turns the robot), the gear efficiency (a current fixes only friction over it)
and the supply voltage. The logs' dead time of 0.12 s between a setpoint and the motors is the logging
rig's and is not part of a preset (``LatencyParams`` sets a delay).

The presets step with the slip contact, so a simulator needs ``integrator="semi_implicit_euler"``;
``simulator_kwargs(name)`` gives every argument.
"""

from __future__ import annotations

from typing import Any

from omni3_gym.params import DCMotorParams, ParameterSet, RobotParams, SpeedControllerParams
from omni3_gym.simulator import DEFAULT_DT

# shared by the surfaces: one robot, one controller
_MOTOR = DCMotorParams(rotor_inertia=5.334e-06)
_CONTROLLER = SpeedControllerParams(period=0.001, proportional_gain=0.7271, integral_gain=0.0, feedforward_gain=0.04292)


def _surface(f1: float, f2: float, slip_stiffness: float, load_offset_x: float, load_offset_y: float) -> ParameterSet:
    robot = RobotParams(
        friction="implicit_isotropic",
        f1=f1,
        f2=f2,
        contact="slip",
        slip_stiffness=slip_stiffness,
        load_offset_x=load_offset_x,
        load_offset_y=load_offset_y,
    )
    return ParameterSet(robot=robot, motor=_MOTOR, controller=_CONTROLLER)


ROBOTINO_GRAY = _surface(f1=0.1292, f2=25.07, slip_stiffness=50.37, load_offset_x=-0.0275, load_offset_y=-0.000302)
"""The gray carpet: isotropic body friction 25 N, slip ratio about 0.29 for a wheel pushing f2 / sqrt(3)."""

ROBOTINO_GREEN = _surface(f1=0.1856, f2=19.36, slip_stiffness=22.91, load_offset_x=-0.0275, load_offset_y=-0.000373)
"""The green carpet: isotropic body friction 19 N and the most slip, about 0.49 at f2 / sqrt(3)."""

ROBOTINO_TABLE = _surface(f1=0.1527, f2=1.535, slip_stiffness=7.381, load_offset_x=-0.005474, load_offset_y=-0.002052)
"""The table top: little body friction (1.5 N), slip about 0.12 at f2 / sqrt(3)."""

CALIBRATED: dict[str, ParameterSet] = {
    "robotino_gray": ROBOTINO_GRAY,
    "robotino_green": ROBOTINO_GREEN,
    "robotino_table": ROBOTINO_TABLE,
}
"""The calibrated presets by name."""


def calibrated(name: str) -> ParameterSet:
    """The calibrated preset ``name``; an unknown name is an error that lists them."""
    if name not in CALIBRATED:
        raise ValueError(f"unknown calibrated preset {name!r}; presets: {sorted(CALIBRATED)}")
    return CALIBRATED[name]


def simulator_kwargs(name: str, dt: float = DEFAULT_DT) -> dict[str, Any]:
    """The arguments of ``Simulator`` (and of the envs) for preset ``name`` at control period ``dt`` (s):
    robot, motor, controller, the velocity drive the Robotino is driven with, the slip contact's
    integrator, and one substep per tick of the 1 kHz speed loop (20 at the default 20 ms)."""
    preset = calibrated(name)
    ticks = dt / preset.controller.period
    if round(ticks) < 1 or abs(ticks - round(ticks)) > 1e-9 * ticks:
        raise ValueError(f"dt = {dt} s must be a whole number of the speed loop's {preset.controller.period} s")
    return {
        "robot": preset.robot,
        "motor": preset.motor,
        "controller": preset.controller,
        "actuator": "wheel_velocity",
        "integrator": "semi_implicit_euler",
        "dt": dt,
        "substeps": round(ticks),
    }
