"""The DC motor drive: an action entry is a duty cycle, the voltage ``V_supply a`` on a DC motor and gearbox per
wheel (``DCMotorParams``), whose torque the steppers evaluate at every stage from the wheel speed."""

from __future__ import annotations

from omni3_gym.actuators import motors
from omni3_gym.actuators.base import Drive
from omni3_gym.params import Col


class DCMotorDrive(Drive):
    """Motor voltages: the drive holds the commanded voltages, and the currents where the inductance is kept."""

    name = "dc_motor"
    action_unit = "V / supply_voltage (duty cycle)"

    def scale(self, row, a1, a2, a3):  # pragma: no cover - compiled
        v = row[Col.supply_voltage]
        return v * a1, v * a2, v * a3

    def command_limit(self, row):  # pragma: no cover - compiled
        return row[Col.supply_voltage] * (1.0 + 1e-12)

    def begin(self, command, drive_state):  # pragma: no cover - compiled
        for k in range(3):
            drive_state[motors.VOLTAGE + k] = command[k]

    def update(self, row, h, period, tick, rates, command, drive_state):  # pragma: no cover - compiled
        motors.update_currents(row, h, rates, drive_state)

    def held(self, drive_state, c1, c2, c3):  # pragma: no cover - compiled
        return motors.held_voltages_and_currents(drive_state)

    def torques(self, row, held, r1, r2, r3):  # pragma: no cover - compiled
        return motors.held_torques(row, held, r1, r2, r3)

    def tick_constants(self, row, tick):  # pragma: no cover - compiled
        return motors.tick_constants(row, tick)

    def tick(self, constants, held, feedforward, loop, w1, w2, w3):  # pragma: no cover - compiled
        return motors.tick_motors(constants, loop[0], held, loop[2], w1, w2, w3)
