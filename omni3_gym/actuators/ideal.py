"""The ideal drive: an action entry is a wheel torque ``tau_max a`` N·m, held over the control period."""

from __future__ import annotations

from omni3_gym.actuators.base import Drive
from omni3_gym.codes import BAD_TORQUE, TORQUE_LIMIT
from omni3_gym.params import Col


class IdealDrive(Drive):
    """Wheel torques without motors: the robot has no drive state, and the command is the torque."""

    name = "ideal"
    motorized = False
    action_unit = "N·m / tau_max"
    groups = frozenset({"robot", "latency", "noise"})

    def scale(self, row, a1, a2, a3):  # pragma: no cover - compiled
        tau = row[Col.tau_max]
        return tau * a1, tau * a2, tau * a3

    def command_limit(self, row):  # pragma: no cover - compiled
        return row[Col.tau_max] * (1.0 + 1e-12)

    def command_statuses(self):  # pragma: no cover - compiled
        return BAD_TORQUE, TORQUE_LIMIT
