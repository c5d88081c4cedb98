"""The body-velocity drive: an action is a body twist setpoint (vx, vy, omega) =
``(max_body_speed, max_body_speed, max_yaw_rate) a`` in the robot frame, turned into wheel-speed setpoints by
eq. 2.4 and tracked as by the wheel-velocity drive: how a Robotino is driven."""

from __future__ import annotations

from omni3_gym.actuators.wheel_velocity import WheelVelocityDrive
from omni3_gym.params import Col
from omni3_gym.physics.geometry import jacobian_rows


class BodyVelocityDrive(WheelVelocityDrive):
    """Body twist setpoints in the robot frame, as wheel-speed setpoints of the speed loop."""

    name = "body_velocity"
    action_unit = "(m/s, m/s, rad/s) / (max_body_speed, max_body_speed, max_yaw_rate)"

    def scale(self, row, a1, a2, a3):  # pragma: no cover - compiled
        vx, vy = row[Col.max_body_speed] * a1, row[Col.max_body_speed] * a2
        omega = row[Col.max_yaw_rate] * a3
        # eq. 2.4: r psi_dot = J_R v_body, J_R being eq. 2.7's J at theta = 0
        j11, j12, j21, j22, j31, j32 = jacobian_rows(0.0, 1.0)
        L, inv_r = row[Col.L], row[Col.inv_r]
        return (
            (j11 * vx + j12 * vy - L * omega) * inv_r,
            (j21 * vx + j22 * vy - L * omega) * inv_r,
            (j31 * vx + j32 * vy - L * omega) * inv_r,
        )
