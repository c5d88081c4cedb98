"""The drives' compiled parts: the DC motors' current and torque, the PI speed loop's update and the held
commands, and the layout of a robot's drive state.
"""

from __future__ import annotations

import math

import numpy as np

from omni3_gym.codes import (
    IDEAL,
    VELOCITY,
)
from omni3_gym.jit import compiled, helper, inlined
from omni3_gym.params import Col
from omni3_gym.physics.friction import _clip
from omni3_gym.physics.geometry import row_of, wheel_rates_at

# drive state per robot, (N, DRIVE_STATE_SIZE): PI integrators (V), held motor voltages (V), currents (A),
# the wheel speeds (rad/s), which are state of their own under the slip contact only, and the body friction's
# impulse per tick that the multirate step predicts from its last substep (N·s, N·s, N·m·s; ``physics.multirate``)
INTEGRAL, VOLTAGE, CURRENT, WHEEL_RATE, BODY_FRICTION = 0, 3, 6, 9, 12
DRIVE_STATE_SIZE = 15


@helper
def _current(voltage, wheel_rate, emf_per_rate, inv_resistance, limit):  # pragma: no cover - compiled
    return _clip((voltage - emf_per_rate * wheel_rate) * inv_resistance, limit)


@helper
def _torque(current, wheel_rate, torque_per_amp, viscous_per_rate):  # pragma: no cover - compiled
    return torque_per_amp * current - viscous_per_rate * wheel_rate


@compiled
def motor_current(row, voltage, wheel_rate):  # pragma: no cover - compiled
    """Armature current (A) with the inductance neglected: ``(V - k_e G psi_dot) / R``, clipped to the limit."""
    return _current(voltage, wheel_rate, row[Col.emf_per_rate], row[Col.inv_resistance], row[Col.current_limit])


@compiled
def motor_torque(row, current, wheel_rate):  # pragma: no cover - compiled
    """Wheel torque (N·m) of a motor at ``current`` (A) and wheel speed (rad/s): ``eta G (k_t i - b G psi_dot)``."""
    return _torque(current, wheel_rate, row[Col.torque_per_amp], row[Col.viscous_per_rate])


@helper
def _motor_torques(
    emf, inv_resistance, limit, per_amp, viscous, inductive, v1, v2, v3, i1, i2, i3, r1, r2, r3
):  # pragma: no cover
    """The motors' wheel torques at wheel speeds (r1, r2, r3) rad/s under voltages (v1, v2, v3), or at
    the held currents (i1, i2, i3) where the inductance is kept."""
    if not inductive:
        i1 = _current(v1, r1, emf, inv_resistance, limit)
        i2 = _current(v2, r2, emf, inv_resistance, limit)
        i3 = _current(v3, r3, emf, inv_resistance, limit)
    return _torque(i1, r1, per_amp, viscous), _torque(i2, r2, per_amp, viscous), _torque(i3, r3, per_amp, viscous)


@inlined
def _drive_torques(row, drive, held, r1, r2, r3):  # pragma: no cover - compiled
    """Wheel torques at wheel speeds (r1, r2, r3) rad/s from what the drive holds over the substep,
    ``held`` = (e1, e2, e3, i1, i2, i3): the torques themselves (IDEAL, N·m), or the motors' torques
    under the voltages e (V), or at the currents i (A) where the inductance is kept."""
    e1, e2, e3, i1, i2, i3 = held
    if drive == IDEAL:
        return e1, e2, e3
    return _motor_torques(
        row[Col.emf_per_rate], row[Col.inv_resistance], row[Col.current_limit], row[Col.torque_per_amp],
        row[Col.viscous_per_rate], row[Col.inductance] > 0.0, e1, e2, e3, i1, i2, i3, r1, r2, r3,
    )  # fmt: skip


@inlined
def _held(drive, drive_state, t1, t2, t3):  # pragma: no cover - compiled
    """What the drive holds over a substep (``_drive_torques``): the commands as torques, or the
    motors' voltages and currents, read once so that the stages take scalars only."""
    if drive == IDEAL:
        return t1, t2, t3, 0.0, 0.0, 0.0
    return (
        drive_state[VOLTAGE], drive_state[VOLTAGE + 1], drive_state[VOLTAGE + 2],
        drive_state[CURRENT], drive_state[CURRENT + 1], drive_state[CURRENT + 2],
    )  # fmt: skip


@inlined
def _drive_update(row, drive, h, period, substep, q, s, c, command, drive_state):  # pragma: no cover - compiled
    """``_drive_update_at`` at the wheel speeds of the rigid contact, eq. 2.7 from ``q``, whose heading has
    sine ``s`` and cosine ``c``."""
    if drive == IDEAL:
        return
    x, y, th, xd, yd, thd, p1, p2, p3 = q
    _drive_update_at(row, drive, h, period, substep, wheel_rates_at(row, s, c, xd, yd, thd), command, drive_state)


@inlined
def _drive_update_at(row, drive, h, period, substep, rates, command, drive_state):  # pragma: no cover - compiled
    """The drive's work at the start of a substep, at wheel speeds ``rates`` (rad/s): the PI loop on its
    ticks, the current where the inductance is kept (exactly, for the wheel speed held over the substep)."""
    if drive == IDEAL:
        return
    supply = row[Col.supply_voltage]
    if drive == VELOCITY and substep == 0:
        gear = row[Col.gear_ratio]
        kp, ki, kff = row[Col.proportional_gain], row[Col.integral_gain], row[Col.feedforward_gain]
        step = row[Col.setpoint_step]
        for k in range(3):
            if step > 0.0:
                # the controller's setpoint in whole steps, truncated toward zero (motor side, rad/s); the
                # factor keeps a setpoint of whole steps whole against the division's round-off
                setpoint = np.trunc(gear * command[k] / step * (1.0 + 1e-12)) * step
                error = setpoint - gear * rates[k]
                feedforward = kff * setpoint
            else:
                error = gear * (command[k] - rates[k])  # motor side, rad/s
                feedforward = kff * gear * command[k]
            integral = _clip(drive_state[INTEGRAL + k] + ki * period * error, supply)
            drive_state[INTEGRAL + k] = integral
            drive_state[VOLTAGE + k] = _clip(kp * error + integral + feedforward, supply)
    if row[Col.inductance] > 0.0:
        # L di/dt = V - R i - k_e G psi_dot: first order with the wheel speed held, integrated exactly
        decay = math.exp(-h * row[Col.resistance] / row[Col.inductance])
        for k in range(3):
            steady = motor_current(row, drive_state[VOLTAGE + k], rates[k])
            current = steady + (drive_state[CURRENT + k] - steady) * decay
            drive_state[CURRENT + k] = _clip(current, row[Col.current_limit])


@helper
def motor_current_at(row, held_current, voltage, wheel_rate):  # pragma: no cover - compiled
    """One wheel's armature current (A): the held current where the inductance is kept, otherwise that of
    the held voltage (V) at this wheel speed (rad/s).

    Scalars from the drive state rather than its row: a row view passed into this branching function cost
    a reference count increment and decrement per call, most of the info's time."""
    if row[Col.inductance] > 0.0:
        return held_current
    return motor_current(row, voltage, wheel_rate)


@compiled
def motor_currents_at_rates(table, rates, drive_state, out):  # pragma: no cover - compiled
    """Armature currents (N, 3) A of a batch at given wheel speeds ``rates`` (N, 3) rad/s (the slip
    contact's own), into ``out``."""
    for i in range(rates.shape[0]):
        row = row_of(table, i)
        for k in range(3):
            out[i, k] = motor_current_at(row, drive_state[i, CURRENT + k], drive_state[i, VOLTAGE + k], rates[i, k])
