"""The drive: the stage between an action in [-1, 1]³ and the wheel torques, chosen by name.

- ``ideal`` (default): an action entry is a torque ``tau_max a`` N·m, held over the control period.
- ``dc_motor``: a duty cycle, the voltage ``V_supply a`` on a DC motor and gearbox per wheel
  (``DCMotorParams``), whose torque the kernel evaluates at every stage from the wheel speed.
- ``wheel_velocity``: a wheel-speed setpoint ``max_wheel_speed a`` rad/s, tracked by a discrete PI
  loop (``SpeedControllerParams``) that drives the motors.
- ``body_velocity``: a body twist setpoint (vx, vy, omega) =
  ``(max_body_speed, max_body_speed, max_yaw_rate) a`` in the robot frame, turned into wheel
  setpoints by eq. 2.4 and tracked as ``wheel_velocity``: how a Robotino is driven.

A drive is a small class: its name, the kernel's drive code, whether the robot has motors, the
parameter groups it reads (``groups``: a setting of another group would change nothing, so it is an
error), and ``command``, which turns clipped actions into the kernel's commands. The drive's state
(PI integrators, held voltages, currents) is ``RobotBatch.drive_state``, reset with the episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from omni3_gym.actuators import motors
from omni3_gym.codes import IDEAL, MOTOR, SCALE_BODY_TWIST, SCALE_TORQUE, SCALE_VOLTAGE, SCALE_WHEEL_SPEED, VELOCITY
from omni3_gym.jit import compiled, larger, smaller
from omni3_gym.params import Col
from omni3_gym.physics.geometry import jacobian_rows, row_of


@compiled
def action_to_command(action, table, scaling, clipped, command):  # pragma: no cover - compiled
    """Clip actions (N, 3) to [-1, 1] into ``clipped`` and scale them by each robot's row into ``command``.

    Returns the flat index of the first non-finite entry, or -1.
    """
    for i in range(action.shape[0]):
        for j in range(3):
            a = action[i, j]
            if not math.isfinite(a):
                return i * 3 + j
            clipped[i, j] = smaller(larger(a, -1.0), 1.0)
        row = row_of(table, i)
        a0, a1, a2 = clipped[i, 0], clipped[i, 1], clipped[i, 2]
        if scaling == SCALE_TORQUE:
            tau = row[Col.tau_max]
            command[i, 0], command[i, 1], command[i, 2] = tau * a0, tau * a1, tau * a2
        elif scaling == SCALE_VOLTAGE:
            v = row[Col.supply_voltage]
            command[i, 0], command[i, 1], command[i, 2] = v * a0, v * a1, v * a2
        elif scaling == SCALE_WHEEL_SPEED:
            w = row[Col.max_wheel_speed]
            command[i, 0], command[i, 1], command[i, 2] = w * a0, w * a1, w * a2
        else:
            vx, vy = row[Col.max_body_speed] * a0, row[Col.max_body_speed] * a1
            omega = row[Col.max_yaw_rate] * a2
            # eq. 2.4: r psi_dot = J_R v_body, J_R being eq. 2.7's J at theta = 0
            j11, j12, j21, j22, j31, j32 = jacobian_rows(0.0, 1.0)
            L, inv_r = row[Col.L], row[Col.inv_r]
            command[i, 0] = (j11 * vx + j12 * vy - L * omega) * inv_r
            command[i, 1] = (j21 * vx + j22 * vy - L * omega) * inv_r
            command[i, 2] = (j31 * vx + j32 * vy - L * omega) * inv_r
    return -1


@dataclass(frozen=True)
class Drive:
    """What an action means to the wheels; see the module docstring for the four drives."""

    name: ClassVar[str]
    kernel_code: ClassVar[int]
    scaling: ClassVar[int]
    motorized: ClassVar[bool] = True
    """The robot has motors: their rotor inertia and friction join the wheels' (``derive_columns``)."""
    action_unit: ClassVar[str]
    groups: ClassVar[frozenset[str]] = frozenset({"robot", "motor", "latency", "noise"})
    """The parameter groups (``params.PARAMETER_GROUPS``) whose values change what this drive does."""


class IdealDrive(Drive):
    name = "ideal"
    kernel_code = IDEAL
    scaling = SCALE_TORQUE
    motorized = False
    action_unit = "N·m / tau_max"
    groups = frozenset({"robot", "latency", "noise"})


class DCMotorDrive(Drive):
    name = "dc_motor"
    kernel_code = MOTOR
    scaling = SCALE_VOLTAGE
    action_unit = "V / supply_voltage (duty cycle)"


class WheelVelocityDrive(Drive):
    name = "wheel_velocity"
    kernel_code = VELOCITY
    scaling = SCALE_WHEEL_SPEED
    action_unit = "rad/s / max_wheel_speed"
    groups = frozenset({"robot", "motor", "controller", "latency", "noise"})


class BodyVelocityDrive(Drive):
    name = "body_velocity"
    kernel_code = VELOCITY
    scaling = SCALE_BODY_TWIST
    action_unit = "(m/s, m/s, rad/s) / (max_body_speed, max_body_speed, max_yaw_rate)"
    groups = frozenset({"robot", "motor", "controller", "latency", "noise"})


DRIVES: dict[str, type[Drive]] = {
    cls.name: cls for cls in (IdealDrive, DCMotorDrive, WheelVelocityDrive, BodyVelocityDrive)
}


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
