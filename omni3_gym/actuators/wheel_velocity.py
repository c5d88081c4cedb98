"""The wheel-velocity drive: an action entry is a wheel-speed setpoint ``max_wheel_speed a`` rad/s, tracked by a
discrete PI loop (``SpeedControllerParams``) that sets the DC motors' voltages on its own period."""

from __future__ import annotations

import numpy as np

from omni3_gym.actuators import motors
from omni3_gym.actuators.dc_motor import DCMotorDrive
from omni3_gym.jit import helper, inlined
from omni3_gym.params import Col
from omni3_gym.physics.friction import _clip


@inlined
def _whole_steps(gear, step, command):  # pragma: no cover - compiled
    """The controller's setpoint (motor side, rad/s) for the wheel-speed command ``command`` (rad/s), in whole
    ``step`` steps truncated toward zero; the factor keeps a setpoint of whole steps whole against the
    division's round-off."""
    return np.trunc(gear * command / step * (1.0 + 1e-12)) * step


@helper
def _loop_error(gear, step, kff, command, rate):  # pragma: no cover - compiled
    """One wheel's speed error (motor side, rad/s) and feed-forward (V) for its setpoint ``command`` at wheel speed
    ``rate`` (rad/s). A compiled call (LLVM inlines it) rather than numba's inlining, whose copy of the variables
    set in both branches numba's own checks take for undefined."""
    if step > 0.0:
        setpoint = _whole_steps(gear, step, command)
        return setpoint - gear * rate, kff * setpoint
    return gear * (command - rate), kff * gear * command


@inlined
def _speed_loop(row, period, rates, command, drive_state):  # pragma: no cover - compiled
    """The PI loop's tick, at the wheel speeds ``rates`` (rad/s): its integrators and the motors' voltages."""
    supply, gear = row[Col.supply_voltage], row[Col.gear_ratio]
    kp, ki, kff = row[Col.proportional_gain], row[Col.integral_gain], row[Col.feedforward_gain]
    step = row[Col.setpoint_step]
    for k in range(3):
        error, feedforward = _loop_error(gear, step, kff, command[k], rates[k])
        integral = _clip(drive_state[motors.INTEGRAL + k] + ki * period * error, supply)
        drive_state[motors.INTEGRAL + k] = integral
        drive_state[motors.VOLTAGE + k] = _clip(kp * error + integral + feedforward, supply)


class WheelVelocityDrive(DCMotorDrive):
    """Wheel-speed setpoints: the DC motors under a PI speed loop with feed-forward, whose setpoints may be
    quantised (``setpoint_step``)."""

    name = "wheel_velocity"
    speed_loop = True
    action_unit = "rad/s / max_wheel_speed"
    groups = frozenset({"robot", "motor", "controller", "latency", "noise"})

    def scale(self, row, a1, a2, a3):  # pragma: no cover - compiled
        w = row[Col.max_wheel_speed]
        return w * a1, w * a2, w * a3

    def command_limit(self, row):  # pragma: no cover - compiled
        return np.inf

    def begin(self, command, drive_state):  # pragma: no cover - compiled
        return  # the speed loop sets the voltages

    def update(self, row, h, period, tick, rates, command, drive_state):  # pragma: no cover - compiled
        if tick == 0:
            _speed_loop(row, period, rates, command, drive_state)
        motors.update_currents(row, h, rates, drive_state)

    def loop_setpoints(self, row, command):  # pragma: no cover - compiled
        # the setpoints as ``update`` takes them, motor side (rad/s), and their feed-forward (V)
        c1, c2, c3 = command[0], command[1], command[2]
        gear, step, kff = row[Col.gear_ratio], row[Col.setpoint_step], row[Col.feedforward_gain]
        if step > 0.0:
            s1, s2, s3 = _whole_steps(gear, step, c1), _whole_steps(gear, step, c2), _whole_steps(gear, step, c3)
        else:
            s1, s2, s3 = gear * c1, gear * c2, gear * c3
        return (s1, s2, s3), (kff * s1, kff * s2, kff * s3)

    def tick_constants(self, row, tick):  # pragma: no cover - compiled
        loop = row[Col.supply_voltage], row[Col.gear_ratio], row[Col.proportional_gain], row[Col.integral_gain] * tick
        return motors.tick_constants(row, tick), loop

    def tick(self, constants, held, feedforward, loop, w1, w2, w3):  # pragma: no cover - compiled
        # the speed loop's tick at the wheels' speeds (motor side), then the motors
        motor, (supply, gear, kp_gain, ki_tick) = constants
        (g1, g2, g3), s = loop[0], held
        e1, e2, e3 = s[0] - gear * w1, s[1] - gear * w2, s[2] - gear * w3
        g1 = _clip(g1 + ki_tick * e1, supply)
        g2 = _clip(g2 + ki_tick * e2, supply)
        g3 = _clip(g3 + ki_tick * e3, supply)
        v1 = _clip(kp_gain * e1 + g1 + feedforward[0], supply)
        v2 = _clip(kp_gain * e2 + g2 + feedforward[1], supply)
        v3 = _clip(kp_gain * e3 + g3 + feedforward[2], supply)
        return motors.tick_motors(motor, (g1, g2, g3), (v1, v2, v3), loop[2], w1, w2, w3)
