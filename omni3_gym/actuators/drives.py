"""The drives, chosen by name: the stage between an action in [-1, 1]³ and the wheel torques.

- ``ideal`` (default, ``actuators.ideal``): an action entry is a torque ``tau_max a`` N·m, held over the control
  period.
- ``dc_motor`` (``actuators.dc_motor``): a duty cycle, the voltage ``V_supply a`` on a DC motor and gearbox per
  wheel (``DCMotorParams``), whose torque the steppers evaluate at every stage from the wheel speed.
- ``wheel_velocity`` (``actuators.wheel_velocity``): a wheel-speed setpoint ``max_wheel_speed a`` rad/s, tracked
  by a discrete PI loop (``SpeedControllerParams``) that drives the motors.
- ``body_velocity`` (``actuators.body_velocity``): a body twist setpoint (vx, vy, omega) =
  ``(max_body_speed, max_body_speed, max_yaw_rate) a`` in the robot frame, turned into wheel setpoints by
  eq. 2.4 and tracked as ``wheel_velocity``: how a Robotino is driven.

A drive is a class (``actuators.base.Drive``): its name, whether the robot has motors, the parameter groups it
reads (``groups``: a setting of another group would change nothing, so it is an error), and its compiled parts.
The drive's state (PI integrators, held voltages, currents) is ``RobotBatch.drive_state``, reset with the episode.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from omni3_gym.actuators import motors
from omni3_gym.actuators.base import Drive
from omni3_gym.actuators.body_velocity import BodyVelocityDrive
from omni3_gym.actuators.dc_motor import DCMotorDrive
from omni3_gym.actuators.ideal import IdealDrive
from omni3_gym.actuators.wheel_velocity import WheelVelocityDrive
from omni3_gym.jit import compiled, larger, smaller
from omni3_gym.params import Col
from omni3_gym.physics.geometry import row_of

DRIVE_CLASSES: tuple[type[Drive], ...] = (IdealDrive, DCMotorDrive, WheelVelocityDrive, BodyVelocityDrive)
"""Every drive, registered here: a new drive is its module and its entry in this line."""
DRIVES: dict[str, type[Drive]] = {cls.name: cls for cls in DRIVE_CLASSES}
"""The drives by name (the ``actuator`` argument)."""


def _make_action_to_command(drive_class: type[Drive]) -> Any:
    @compiled
    def action_to_command(action, table, clipped, command):  # pragma: no cover - compiled
        """Clip actions (N, 3) to [-1, 1] into ``clipped`` and scale them by each robot's row into ``command``.

        Returns the flat index of the first non-finite entry, or -1.
        """
        drive = drive_class()
        for i in range(action.shape[0]):
            for j in range(3):
                a = action[i, j]
                if not math.isfinite(a):
                    return i * 3 + j
                clipped[i, j] = smaller(larger(a, -1.0), 1.0)
            row = row_of(table, i)
            c1, c2, c3 = drive.scale(row, clipped[i, 0], clipped[i, 1], clipped[i, 2])
            command[i, 0], command[i, 1], command[i, 2] = c1, c2, c3
        return -1

    return action_to_command


_ACTION_TO_COMMAND: dict[type[Drive], Any] = {}


def action_to_command(drive: Drive) -> Any:
    """The compiled ``action_to_command(action, table, clipped, command)`` of ``drive``: actions (N, 3) clipped to
    [-1, 1] into ``clipped`` and scaled by each robot's parameter row of ``table`` into the commands ``command``
    (N, 3); it returns the flat index of the first non-finite action entry, or -1."""
    drive_class = type(drive)
    if drive_class not in _ACTION_TO_COMMAND:
        _ACTION_TO_COMMAND[drive_class] = _make_action_to_command(drive_class)
    return _ACTION_TO_COMMAND[drive_class]


GROUP_MEANING = {
    "motor": "the DC motors",
    "controller": "the speed loop and setpoint scales of the velocity drives",
}
"""What each parameter group that only some drives read describes, for messages."""


def unread_group_message(what: str, group: str, actuator: str) -> str:
    """The error for ``what`` (an argument, or a randomised parameter) of ``group``, which the drive ``actuator``
    does not read: what the group is, that it would change nothing, and the drives that read it."""
    readers = ", ".join(repr(name) for name, cls in DRIVES.items() if group in cls.groups)
    return (
        f"{what} sets {GROUP_MEANING[group]}, which actuator={actuator!r} does not have, so it would change "
        f"nothing: choose a drive that has them ({readers})"
    )


def as_drive(name: str | Drive | None) -> Drive:
    """A drive from its name (``DRIVES``) or an instance; None is ``ideal``."""
    if name is None:
        return IdealDrive()
    if isinstance(name, Drive):
        return name
    if not isinstance(name, str) or name not in DRIVES:
        raise ValueError(f"unknown actuator {name!r}; actuators: {sorted(DRIVES)}")
    return DRIVES[name]()


def new_drive_state(n: int) -> np.ndarray:
    """Zero drive state (n, DRIVE_STATE_SIZE): integrators, voltages, currents."""
    return np.zeros((n, motors.DRIVE_STATE_SIZE))


RK4_STABILITY_LIMIT = 2.785293563405289
"""Where RK4's stability region meets the negative real axis: the root of ``z³ - 4z² + 12z - 24``, at which
``|1 - z + z²/2 - z³/6 + z⁴/24| = 1``. A decay at rate lambda is stepped stably by RK4 for ``h lambda`` below it."""
HELD_CURRENT_STABILITY_LIMIT = 2.0
"""``h lambda`` below which a motor's damping is stepped stably when the substep holds the torque of a value
found before it: semi-implicit Euler's explicit velocity update, and a kept inductance, whose current is
integrated at the wheel speed the substep starts from (explicit Euler's bound, ``|1 - z| <= 1``; measured
so on a decaying spin for inductances of 3 mH-0.3 H)."""
DAMPING_PARAMETERS = (
    "m1", "m2", "I1", "I2", "r", "L",
    "gear_ratio", "gear_efficiency", "torque_constant", "back_emf_constant", "resistance", "viscous_friction",
    "rotor_inertia", "inductance",
)  # fmt: skip
"""The parameters ``motor_damping_rate`` and its stability bound depend on, each monotonically."""


def motor_damping_rate(table: np.ndarray, slip: bool = False) -> np.ndarray:
    """(N,) 1/s: how fast the motors' back-EMF damps the velocity of each robot of ``table`` (N, N_COLUMNS) on
    the rigid contact (``slip`` False), below the current limit; on the slip contact, the larger of that and a
    slipping wheel's own rate.

    With the inductance neglected a wheel's torque is ``eta G k_t (V - k_e G psi_dot) / R - eta G² b psi_dot``
    (``motors.motor_current``, ``motor_torque``): a damping ``c psi_dot`` with ``c = eta G² k_t k_e / R + eta G² b``
    N·m·s/rad. Through eq. 2.7 (``psi_dot = J q_dot / r``) it enters eq. 2.15 as ``-c J^T J / r² q_dot``, and for
    three wheels at 120° ``J^T J = diag(3/2, 3/2, 3 L²)`` at any heading, so the rates are those of the diagonal
    ``X^-1 c J^T J / r²``: ``3 c / (2 r² x11)`` for a translation, ``3 c L² / (r² x33)`` for a turn. This returns
    the larger. The other terms of eq. 2.15 (the coupling's rotation of the velocity, friction) damp nothing.

    On the slip contact (``slip.slip_substep``) a wheel that grips moves with the body, at those rates; one
    that slips is a body of its own, whose spin (inertia ``I1`` with the rotor's, ``spin_inertia``) the motor
    damps at ``c / spin_inertia``: 53.7 1/s for the ``robotino_gray`` preset's wheels, against 12.5 1/s gripping.
    """
    damping = table[:, Col.torque_per_amp] * table[:, Col.emf_per_rate] * table[:, Col.inv_resistance]
    damping = damping + table[:, Col.viscous_per_rate]
    per_r2 = damping * table[:, Col.inv_r] ** 2
    L = table[:, Col.L]
    rate = np.maximum(1.5 * per_r2 / table[:, Col.x11], 3.0 * L * L * per_r2 / table[:, Col.x33])
    return np.maximum(rate, damping / table[:, Col.spin_inertia]) if slip else rate


def motor_stability_limit(table: np.ndarray, integrator: str) -> np.ndarray:
    """(N,): the largest ``h * motor_damping_rate`` at which ``integrator`` steps each robot's motor damping
    stably: ``RK4_STABILITY_LIMIT`` for RK4 with the inductance neglected, else ``HELD_CURRENT_STABILITY_LIMIT``."""
    rk4 = integrator == "rk4"
    return np.where(rk4 & (table[:, Col.inductance] <= 0.0), RK4_STABILITY_LIMIT, HELD_CURRENT_STABILITY_LIMIT)
