"""The DC motors' compiled parts, which the motor drives share: current and torque, the held voltages and
currents, the inductance's current, the multirate step's tick, and the layout of a robot's drive state.
"""

from __future__ import annotations

import math

from omni3_gym.jit import compiled, helper, inlined
from omni3_gym.params import Col
from omni3_gym.physics.friction import _clip
from omni3_gym.physics.geometry import row_of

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
def held_voltages_and_currents(drive_state):  # pragma: no cover - compiled
    """What a motor drive holds over a substep: the voltages (V) and the currents (A) of its state, read once so
    that the stages take numbers only."""
    return (
        drive_state[VOLTAGE], drive_state[VOLTAGE + 1], drive_state[VOLTAGE + 2],
        drive_state[CURRENT], drive_state[CURRENT + 1], drive_state[CURRENT + 2],
    )  # fmt: skip


@inlined
def held_torques(row, held, r1, r2, r3):  # pragma: no cover - compiled
    """The motors' wheel torques at wheel speeds (r1, r2, r3) rad/s under the held voltages, or at the held
    currents where the inductance is kept (``held_voltages_and_currents``)."""
    e1, e2, e3, i1, i2, i3 = held
    return _motor_torques(
        row[Col.emf_per_rate], row[Col.inv_resistance], row[Col.current_limit], row[Col.torque_per_amp],
        row[Col.viscous_per_rate], row[Col.inductance] > 0.0, e1, e2, e3, i1, i2, i3, r1, r2, r3,
    )  # fmt: skip


@inlined
def update_currents(row, h, rates, drive_state):  # pragma: no cover - compiled
    """The currents over a substep of ``h`` s where the inductance is kept, exactly for the wheel speeds
    ``rates`` (rad/s) held over it."""
    if row[Col.inductance] > 0.0:
        # L di/dt = V - R i - k_e G psi_dot: first order with the wheel speed held, integrated exactly
        decay = math.exp(-h * row[Col.resistance] / row[Col.inductance])
        for k in range(3):
            steady = motor_current(row, drive_state[VOLTAGE + k], rates[k])
            current = steady + (drive_state[CURRENT + k] - steady) * decay
            drive_state[CURRENT + k] = _clip(current, row[Col.current_limit])


@inlined
def tick_constants(row, tick):  # pragma: no cover - compiled
    """What ``tick_motors`` reads from ``row`` at ticks of ``tick`` s."""
    inductive = row[Col.inductance] > 0.0
    decay = math.exp(-tick * row[Col.resistance] / row[Col.inductance]) if inductive else 0.0
    emf, inv_res, limit = row[Col.emf_per_rate], row[Col.inv_resistance], row[Col.current_limit]
    return emf, inv_res, limit, row[Col.torque_per_amp], row[Col.viscous_per_rate], inductive, decay


@inlined
def tick_motors(constants, integrals, voltages, currents, w1, w2, w3):  # pragma: no cover - compiled
    """One tick of the motors under ``voltages`` (3 numbers, V) at wheel speeds ``w1, w2, w3`` (rad/s): the drive's
    new (integrals, voltages, currents) and the wheel torques (N·m)."""
    emf, inv_res, limit, per_amp, viscous, inductive, decay = constants
    v1, v2, v3 = voltages
    i1, i2, i3 = currents
    a1 = _clip((v1 - emf * w1) * inv_res, limit)
    a2 = _clip((v2 - emf * w2) * inv_res, limit)
    a3 = _clip((v3 - emf * w3) * inv_res, limit)
    if inductive:  # L di/dt = V - R i - k_e G psi_dot, exactly for the wheel speed held over the tick
        a1 = _clip(a1 + (i1 - a1) * decay, limit)
        a2 = _clip(a2 + (i2 - a2) * decay, limit)
        a3 = _clip(a3 + (i3 - a3) * decay, limit)
    torques = per_amp * a1 - viscous * w1, per_amp * a2 - viscous * w2, per_amp * a3 - viscous * w3
    return (integrals, (v1, v2, v3), (a1, a2, a3)), torques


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
