"""The drives against their analytic cases: the DC motor's envelope and energy, the PI loop's discrete response."""

import dataclasses
import math
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from omni3_gym import RobotParams, Simulator, make_state
from omni3_gym.actuators import motors
from omni3_gym.actuators.drives import (
    DRIVES,
    HELD_CURRENT_STABILITY_LIMIT,
    RK4_STABILITY_LIMIT,
    action_to_command,
    as_drive,
    motor_damping_rate,
)
from omni3_gym.actuators.ideal import IdealDrive
from omni3_gym.params import Col, DCMotorParams, ParameterSet, SpeedControllerParams

FRICTIONLESS = RobotParams(friction="none", f1=0.0, f2=0.0, f3=0.0)


def motor_row(**motor):
    return ParameterSet(robot=FRICTIONLESS, motor=DCMotorParams(**motor)).row(motorized=True)


def spin_up(sim, seconds, command, table=None):
    """A robot at rest under the same command on every wheel: it turns in place."""
    state = make_state(np.zeros((1, 3)))
    drive_state = np.zeros((1, motors.DRIVE_STATE_SIZE))
    speeds = []
    for _ in range(round(seconds / sim.dt)):
        sim.step_inplace(state, np.full((1, 3), command), None, table, drive_state)
        speeds.append(sim.wheel_speeds(state[0]))
    return np.array(speeds), state, drive_state


def test_free_wheels_at_full_voltage_reach_the_no_load_speed():
    motor = DCMotorParams()
    sim = Simulator(FRICTIONLESS, actuator="dc_motor", motor=motor)
    speeds, _, _ = spin_up(sim, 4.0, motor.supply_voltage)
    no_load = motor.supply_voltage / (motor.back_emf_constant * motor.gear_ratio)  # V / (k_e G)
    assert no_load == pytest.approx(motor.no_load_speed)
    np.testing.assert_allclose(speeds[-1], no_load, rtol=1e-6)
    assert speeds[0, 0] < 0.2 * no_load  # it started from rest


@pytest.mark.parametrize("current_limit", [10.0, 2.0])
def test_stall_torque_is_eta_g_kt_v_over_r_clipped_by_the_current_limit(current_limit):
    motor = DCMotorParams(current_limit=current_limit)
    row = motor_row(current_limit=current_limit)
    v = motor.supply_voltage
    torque = motors.motor_torque(row, motors.motor_current(row, v, 0.0), 0.0)
    expected = (
        motor.gear_efficiency * motor.gear_ratio * motor.torque_constant * min(v / motor.resistance, current_limit)
    )
    assert torque == pytest.approx(expected, rel=1e-15)
    assert torque == pytest.approx(motor.stall_torque, rel=1e-15)
    assert (current_limit < v / motor.resistance) == (torque < 0.99 * 0.8 * 16 * 0.0514 * v / motor.resistance)


def test_torque_speed_line_from_stall_to_no_load():
    motor = DCMotorParams(current_limit=100.0)
    row = motor_row(current_limit=100.0)
    v = motor.supply_voltage
    stall = motor.gear_efficiency * motor.gear_ratio * motor.torque_constant * v / motor.resistance
    for fraction in np.linspace(0.0, 1.2, 13):
        speed = fraction * motor.no_load_speed
        torque = motors.motor_torque(row, motors.motor_current(row, v, speed), speed)
        assert torque == pytest.approx(stall * (1.0 - fraction), abs=1e-12)


def test_steady_state_under_a_viscous_load_lies_on_the_torque_speed_line():
    # load b (motor side): eta G (k_t i - b G w) = 0 with i = (V - k_e G w) / R
    b = 2e-4
    motor = DCMotorParams(viscous_friction=b)
    sim = Simulator(FRICTIONLESS, actuator="dc_motor", motor=motor)
    v = 12.0
    speeds, _, _ = spin_up(sim, 4.0, v)
    g, kt, ke, r = motor.gear_ratio, motor.torque_constant, motor.back_emf_constant, motor.resistance
    expected = kt * v / (g * (kt * ke + r * b))
    np.testing.assert_allclose(speeds[-1], expected, rtol=1e-6)


@pytest.mark.parametrize("efficiency", [1.0, 0.7])
def test_electrical_power_is_mechanical_power_plus_losses(efficiency):
    b = 3e-5
    motor = DCMotorParams(viscous_friction=b, gear_efficiency=efficiency)
    env = gym.make("Omni3GoToPose-v0", actuator="dc_motor", motor=motor, robot={"friction": "none"}).unwrapped
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(200):
        _, _, terminated, _, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        current, voltage = info["motor_current"], info["motor_voltage"]
        speed, torque = info["wheel_speed"], info["wheel_torque"]
        g = motor.gear_ratio
        terminal = motor.resistance * current + motor.back_emf_constant * g * speed  # = V unless limited
        electrical = terminal * current
        mechanical = torque * speed
        copper = motor.resistance * current**2
        viscous = b * (g * speed) ** 2
        gear = (1 - efficiency) * g * (motor.torque_constant * current - b * g * speed) * speed
        np.testing.assert_allclose(electrical, mechanical + copper + viscous + gear, rtol=1e-12, atol=1e-12)
        limited = np.abs(current) >= motor.current_limit
        np.testing.assert_allclose(terminal[~limited], voltage[~limited], rtol=1e-12, atol=1e-12)
        checked += int(np.sum(~limited))
        if terminated:
            env.reset()
    assert checked > 300


def test_inductance_kept_settles_to_the_neglected_model():
    sims = [
        Simulator(FRICTIONLESS, actuator="dc_motor", motor={"inductance": inductance}, substeps=4)
        for inductance in (0.0, 8.9e-3)
    ]
    fast, _, _ = spin_up(sims[0], 3.0, 12.0)
    slow, _, drive_state = spin_up(sims[1], 3.0, 12.0)
    np.testing.assert_allclose(slow[-1], fast[-1], rtol=1e-6)
    assert 0.0 < np.max(np.abs(slow[:5] - fast[:5]))  # the electrical lag shows at the start
    assert np.all(drive_state[0, motors.CURRENT : motors.CURRENT + 3] != 0.0)


def _pi_closed_form(sim, setpoint, ticks):
    """Wheel speed after each PI tick for a robot turning in place (a first-order plant), friction off.

    psi_dot' = a psi_dot + b V with a = -K k_e G, b = K = 3 (L/r)² eta G k_t / (R X33); over a tick
    the voltage is held, so psi_{k+1} = e^{aT} psi_k + (e^{aT} - 1) / a b V_k exactly.
    """
    row = sim.nominal_table(1)[0]
    m, c = sim.motor, sim.controller
    g = m.gear_ratio
    gain = (
        3 * (row[Col.L] / row[Col.r]) ** 2 * m.gear_efficiency * g * m.torque_constant / (m.resistance * row[Col.x33])
    )
    a, b = -gain * m.back_emf_constant * g, gain
    period = c.period
    decay = math.exp(a * period)
    speed, integral, out = 0.0, 0.0, []
    for _ in range(ticks):
        error = g * (setpoint - speed)
        integral += c.integral_gain * period * error
        voltage = c.proportional_gain * error + integral
        speed = decay * speed + (decay - 1.0) / a * b * voltage
        out.append(speed)
    return np.array(out)


def test_pi_step_response_matches_the_discrete_closed_form():
    sim = Simulator(
        FRICTIONLESS, actuator="wheel_velocity", substeps=8,
        motor={"supply_voltage": 1e3, "current_limit": 1e3}, controller={"period": 0.01},
    )  # fmt: skip
    setpoint = 10.0
    speeds, _, _ = spin_up(sim, 1.0, setpoint)
    ticks_per_step = round(sim.dt / sim.controller.period)
    expected = _pi_closed_form(sim, setpoint, len(speeds) * ticks_per_step)[ticks_per_step - 1 :: ticks_per_step]
    np.testing.assert_allclose(speeds[:, 0], expected, rtol=1e-8, atol=1e-9)
    assert abs(speeds[-1, 0] - setpoint) < 1e-3 * setpoint  # the integrator removes the error
    assert np.max(speeds[:, 0]) > 0.5 * setpoint


@pytest.mark.parametrize("setpoint", [1.05, -1.05, 0.1, 5.0 * 2.8274 / 16.0])
def test_a_setpoint_step_truncates_the_setpoint_toward_zero(setpoint):
    """``setpoint_step`` = 2.8274 rad/s (motor side, the logged Robotino's): the integrator drives the wheels
    to the setpoint truncated toward zero to whole steps, G·1.05 = 16.8 rad/s to 5 steps (14.137 rad/s), a
    setpoint below one step to rest, and one of whole steps to itself; the same robot without a step
    reaches the setpoint itself."""
    step = 2.8274
    stepped, plain = (
        Simulator(
            FRICTIONLESS, actuator="wheel_velocity", substeps=8,
            motor={"supply_voltage": 1e3, "current_limit": 1e3}, controller={"period": 0.01, "setpoint_step": s},
        )
        for s in (step, 0.0)
    )  # fmt: skip
    gear = stepped.motor.gear_ratio
    expected = math.trunc(round(gear * setpoint / step, 9)) * step / gear
    speeds, _, _ = spin_up(stepped, 2.0, setpoint)
    np.testing.assert_allclose(speeds[-1], expected, rtol=1e-6, atol=1e-9)
    speeds, _, _ = spin_up(plain, 2.0, setpoint)
    np.testing.assert_allclose(speeds[-1], setpoint, rtol=1e-6)
    with pytest.raises(ValueError, match="setpoint_step must be >= 0"):
        Simulator(FRICTIONLESS, actuator="wheel_velocity", controller={"setpoint_step": -1.0})


@pytest.mark.parametrize("twist", [(0.4, 0.0, 0.0), (0.2, -0.3, 1.0), (0.0, 0.0, -2.0)])
def test_body_velocity_commands_are_tracked(twist):
    env = gym.make("Omni3GoToPose-v0", actuator="body_velocity", arena_size=100.0).unwrapped
    env.reset(seed=0, options={"pose": [0.0, 0.0, 0.3]})
    scale = np.array([env.simulator.controller.max_body_speed] * 2 + [env.simulator.controller.max_yaw_rate])
    action = (np.array(twist) / scale).astype(np.float32)
    for _ in range(100):  # 2 s
        _, _, _, _, info = env.step(action)
    theta = info["pose"][2]
    c, s = math.cos(theta), math.sin(theta)
    vx, vy = info["velocity"][:2]
    body = np.array([c * vx + s * vy, -s * vx + c * vy, info["velocity"][2]])
    np.testing.assert_allclose(body, twist, atol=0.01 * max(np.abs(twist)))


def test_velocity_drives_scale_actions_and_every_drive_is_named():
    assert sorted(DRIVES) == ["body_velocity", "dc_motor", "ideal", "wheel_velocity"]
    with pytest.raises(ValueError, match=r"unknown actuator 'servo'; actuators: \['body_velocity'"):
        as_drive("servo")
    with pytest.raises(ValueError, match="controller.period = 0.003 s must be a whole number of substeps"):
        Simulator(actuator="wheel_velocity", controller={"period": 0.003})
    with pytest.raises(ValueError, match="DCMotorParams.gear_efficiency must be in"):
        DCMotorParams(gear_efficiency=1.5)
    with pytest.raises(TypeError, match=r"unknown motor field\(s\) \['kv'\]"):
        Simulator(actuator="dc_motor", motor={"kv": 1.0})
    sim = Simulator(actuator="dc_motor")
    with pytest.raises(ValueError, match=r"voltage command\[0, 2\] = 30.0 V exceeds supply_voltage = 24.0 V"):
        sim.step(np.zeros(9), np.array([0.0, 0.0, 30.0]))


def test_settings_of_a_part_the_drive_does_not_have_are_errors_that_name_the_drives_with_it():
    with pytest.raises(
        ValueError,
        match=r"^motor= sets the DC motors, which actuator='ideal' does not have, so it would change nothing: choose "
        r"a drive that has them \('dc_motor', 'wheel_velocity', 'body_velocity'\), or leave motor= out$",
    ):
        gym.make("Omni3GoToPose-v0", motor={"supply_voltage": 12.0})
    with pytest.raises(
        ValueError,
        match=r"^controller= sets the speed loop and setpoint scales of the velocity drives, which "
        r"actuator='dc_motor' does not have, .*\('wheel_velocity', 'body_velocity'\), or leave controller= out$",
    ):
        Simulator(actuator="dc_motor", controller={"proportional_gain": 0.3})
    # the defaults change nothing on any drive, given or not, and a copy carries them over
    Simulator(motor={}, controller=SpeedControllerParams())
    assert Simulator().replace(dt=0.01).dt == 0.01
    wheel = Simulator(actuator="wheel_velocity", motor={"supply_voltage": 12.0}, controller={"proportional_gain": 0.3})
    assert wheel.motor.supply_voltage == 12.0 and wheel.controller.proportional_gain == 0.3


def test_drive_state_is_reset_with_the_episode():
    env = gym.make("Omni3GoToPoseRealistic-v0").unwrapped
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.ones(3, dtype=np.float32))
    assert np.any(env.batch.drive_state != 0.0)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.batch.drive_state, 0.0)


def test_vector_info_currents_follow_the_motor_law_of_each_robot():
    """The vector env's ``motor_current`` and ``wheel_torque`` come from one pass of the info kernel: they
    must be each robot's own motor law (randomised constants) at the info's wheel speeds and voltages."""
    n = 8
    envs = gym.make_vec("Omni3GoToPoseRealistic-v0", num_envs=n, vectorization_mode="vector_entry_point")
    envs.reset(seed=3)
    table = envs.batch.kernel_table
    emf, inv_resistance = table[:, Col.emf_per_rate, None], table[:, Col.inv_resistance, None]
    limit, per_amp = table[:, Col.current_limit, None], table[:, Col.torque_per_amp, None]
    viscous = table[:, Col.viscous_per_rate, None]
    assert np.ptp(inv_resistance) > 0.0  # the robots' motors differ
    rng = np.random.default_rng(1)
    for _ in range(30):
        _, _, terminated, truncated, info = envs.step(rng.uniform(-1, 1, (n, 3)).astype(np.float32))
        assert not (terminated | truncated).any()
        speed, voltage = info["wheel_speed"], info["motor_voltage"]
        current = np.clip((voltage - emf * speed) * inv_resistance, -limit, limit)
        np.testing.assert_allclose(info["motor_current"], current, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(info["wheel_torque"], per_amp * current - viscous * speed, rtol=1e-12, atol=1e-12)
    assert np.abs(info["motor_current"]).max() > 0.1


def coast(sim, velocity, steps):
    """The velocities (steps + 1, 3) of a robot coasting from ``velocity`` with its motors' terminals shorted
    (zero volts): the back-EMF alone brakes it."""
    state = make_state(np.zeros((1, 3)), np.asarray(velocity, dtype=np.float64)[None])
    drive_state = np.zeros((1, motors.DRIVE_STATE_SIZE))
    velocities = [state[0, 3:6].copy()]
    for _ in range(steps):
        sim.step_inplace(state, np.zeros((1, 3)), None, None, drive_state)
        velocities.append(state[0, 3:6].copy())
    return np.array(velocities)


def test_motor_damping_rate_is_the_decay_rate_of_a_coasting_robot():
    """``motor_damping_rate`` (the larger of eq. 2.15's two rates under the back-EMF) against the simulator:
    friction off and zero volts, a spin in place and a slide decay as exp(-rate t), each at its own rate."""
    sim = Simulator(FRICTIONLESS, actuator="dc_motor", dt=0.01, substeps=10)
    row = sim.nominal_table(1)
    rate = motor_damping_rate(row)[0]
    c = (
        row[0, Col.torque_per_amp] * row[0, Col.emf_per_rate] * row[0, Col.inv_resistance]
        + row[0, Col.viscous_per_rate]
    )
    r, L = row[0, Col.r], row[0, Col.L]
    spin_rate, slide_rate = 3 * c * L * L / (r * r * row[0, Col.x33]), 1.5 * c / (r * r * row[0, Col.x11])
    assert rate == pytest.approx(10.667, abs=1e-3)  # the Robotino's motors: the spin decays faster than a slide
    assert rate == pytest.approx(spin_rate, rel=1e-14)
    assert slide_rate < 0.6 * spin_rate
    t = 0.01 * np.arange(101)
    spin = coast(sim, [0.0, 0.0, 2.0], 100)[:, 2]
    np.testing.assert_allclose(spin, 2.0 * np.exp(-spin_rate * t), rtol=1e-8)  # RK4: 1e-9 after 1 s
    slide = coast(sim, [0.3, -0.2, 0.0], 100)[:, :2]
    np.testing.assert_allclose(slide, np.array([0.3, -0.2]) * np.exp(-slide_rate * t)[:, None], rtol=1e-8, atol=1e-15)


@pytest.mark.parametrize(
    "integrator,inductance,limit",
    [
        ("rk4", 0.0, RK4_STABILITY_LIMIT),
        ("rk4", 1e-3, HELD_CURRENT_STABILITY_LIMIT),
        ("semi_implicit_euler", 0.0, HELD_CURRENT_STABILITY_LIMIT),
    ],
)
def test_a_substep_the_motor_damping_is_unstable_at_is_an_error_and_the_bound_is_tight(
    integrator, inductance, limit, monkeypatch
):
    """Below the bound of ``motor_stability_limit`` a coasting spin decays; just above it grows (the check
    bypassed), and the simulator refuses that substep, naming the substeps that fit."""
    motor = {"inductance": inductance}
    rate = motor_damping_rate(Simulator(FRICTIONLESS, actuator="dc_motor", motor=motor).nominal_table(1))[0]

    def spin_after(h, steps=400):
        sim = Simulator(FRICTIONLESS, actuator="dc_motor", motor=motor, dt=h, substeps=1, integrator=integrator)
        return abs(coast(sim, [0.0, 0.0, 1.0], steps)[-1, 2])

    assert spin_after(0.98 * limit / rate) < 0.5
    h_long = 1.02 * limit / rate
    refused = (
        r"too long a substep for the robot: its motors damp its velocity at 10.67 1/s .*"
        rf"{integrator} steps such a decay stably only while substep × rate < {limit:.4g} "
        rf"\(here {1.02 * limit:.4g}\); take substeps=2 or more"
    )
    with pytest.raises(ValueError, match=refused):
        spin_after(h_long)
    monkeypatch.setattr(Simulator, "check_motor_stability", lambda self, table, robots=(): None)
    assert spin_after(h_long) > 1.0  # the oscillation grows: no result would be a model of the robot


def test_the_randomisations_extreme_robots_must_be_stable_too():
    """A substep the nominal robot takes can be too long for a robot the randomisation draws: its corner of
    the ranges with the fastest damping (here the lowest resistance and payload) is named."""
    kwargs = {"dt": 0.2, "substeps": 1, "controller": {"period": 0.2}}
    gym.make("Omni3GoToPoseRealistic-v0", **kwargs, randomize=None)  # nominal: 0.2 s x 10.67 1/s < 2.785
    wide = {"m2": {"scale": (0.5, 2.0)}, "resistance": {"scale": (0.5, 1.0)}}
    refused = (
        r"for the robot the randomisation draws with m2=5, resistance=2.975: its motors damp its velocity at "
        r"21.33 1/s .* take substeps=2 or more"
    )
    with pytest.raises(ValueError, match=refused):
        gym.make("Omni3GoToPoseRealistic-v0", **kwargs, randomize=wide)
    env = gym.make("Omni3GoToPoseRealistic-v0", **{**kwargs, "substeps": 2}, randomize=wide)
    env.reset(seed=0)
    env.step(env.action_space.sample())


def test_a_control_period_the_speed_loop_does_not_fit_names_the_substeps_that_do():
    with pytest.raises(
        ValueError, match=r"controller.period = 0.01 s must be a whole number of substeps .* \(substeps=4 fits\)"
    ):
        Simulator(actuator="body_velocity", dt=0.04)
    with pytest.raises(ValueError, match=r"change substeps or the period$"):  # 0.025 s: no whole number of 0.01 s ticks
        Simulator(actuator="body_velocity", dt=0.025)
    assert Simulator(actuator="body_velocity", dt=0.04, substeps=4).update_every == 1


def test_a_slipping_wheels_own_damping_bounds_the_slip_contacts_substep(monkeypatch):
    """On the slip contact a wheel that slips is a body of its own, which its motor damps at c / spin_inertia
    (53.7 1/s for the robotino_gray preset, 4.3 times its gripping rate). With the traction all but gone, its
    spin decays below semi-implicit Euler's bound of 2 and grows (to the current limit) above it; the simulator
    refuses such a substep, and the preset's own 1 ms substep passes."""
    from omni3_gym.real import presets

    kwargs = presets.simulator_kwargs("robotino_gray", fidelity="reference")
    table = Simulator(**kwargs).nominal_table(1)
    rate = motor_damping_rate(table, slip=True)[0]
    assert rate == pytest.approx(53.687, abs=1e-3) and motor_damping_rate(table)[0] == pytest.approx(12.468, abs=1e-3)
    free = {**kwargs, "robot": dataclasses.replace(kwargs["robot"], friction="none", traction_limit=1e-3)}
    free.update(actuator="dc_motor", substeps=1)
    free.pop("controller")

    def wheel_after(h, steps=200):
        env = gym.make("Omni3GoToPose-v0", **{**free, "dt": h}, time_limit=math.inf)
        env.reset(seed=0, options={"pose": [0, 0, 0], "velocity": [0.5, 0, 0], "goal": [1.5, 1.5, 0]})
        for _ in range(steps):
            *_, info = env.step(np.zeros(3, dtype=np.float32))
        return abs(info["wheel_speed"][0])  # from 12.5 rad/s

    assert wheel_after(0.98 * HELD_CURRENT_STABILITY_LIMIT / rate) < 0.5
    h_long = 1.02 * HELD_CURRENT_STABILITY_LIMIT / rate
    with pytest.raises(ValueError, match=r"its motors damp its velocity at 53.69 1/s .* take substeps=2 or more"):
        wheel_after(h_long)
    monkeypatch.setattr(Simulator, "check_motor_stability", lambda self, table, robots=(): None)
    assert wheel_after(h_long) > 20.0  # a limit cycle at the current limit: no model of the robot


class HalvedTorqueDrive(IdealDrive):
    """A drive defined outside the package: the ideal drive behind a 2:1 torque divider, whose actions scale to
    twice the torque bound."""

    name = "halved_torque"

    def scale(self, row, a1, a2, a3):  # pragma: no cover - compiled
        tau = 2.0 * row[Col.tau_max]
        return tau * a1, tau * a2, tau * a3

    def command_limit(self, row):  # pragma: no cover - compiled
        return 2.0 * row[Col.tau_max] * (1.0 + 1e-12)

    def torques(self, row, held, r1, r2, r3):  # pragma: no cover - compiled
        return 0.5 * held[0], 0.5 * held[1], 0.5 * held[2]


@pytest.mark.parametrize("n", [1, 5])
def test_a_drive_defined_outside_the_package_steps_through_its_own_compiled_parts(n):
    # halving a command is exact, so twice the commands through the divider are the ideal drive's, bit for bit,
    # on the one-robot (n = 1) and the paired stepper alike
    rng = np.random.default_rng(n)
    state = make_state(rng.normal(size=(n, 3)), rng.normal(scale=0.5, size=(n, 3)))
    command = rng.uniform(-0.7, 0.7, size=(n, 3))
    ideal, halved = Simulator(), Simulator(actuator=HalvedTorqueDrive())
    assert halved.actuator == "halved_torque" and not halved.drive.motorized
    expected, stepped = state.copy(), state.copy()
    for _ in range(20):
        ideal.step_inplace(expected, command)
        halved.step_inplace(stepped, 2.0 * command)
    np.testing.assert_array_equal(stepped, expected)
    with pytest.raises(ValueError, match=r"torque\[0, 0\] = 2.0 N·m exceeds tau_max"):
        halved.step(np.zeros(9), np.array([2.0, 0.0, 0.0]))
    actions = rng.uniform(-1.5, 1.5, size=(n, 3))
    clipped, commands = np.empty((n, 3)), np.empty((n, 3))
    table = ideal.nominal_table(1)
    assert action_to_command(HalvedTorqueDrive())(actions, table, clipped, commands) == -1
    np.testing.assert_array_equal(commands, 2.0 * table[0, Col.tau_max] * np.clip(actions, -1.0, 1.0))


COMPILE_A_VELOCITY_DRIVE = """
import warnings
import numpy as np
warnings.simplefilter("error")
from omni3_gym import Simulator
for integrator in ("rk4", "semi_implicit_euler"):
    sim = Simulator(actuator="wheel_velocity", integrator=integrator)
    state = np.zeros((2, 9))
    sim.step_inplace(state, np.full((2, 3), 1.0), None, None, sim.rolling_drive_state(state))
print("compiled")
"""


def test_the_drives_compile_without_a_warning_from_numba(tmp_path):
    # numba warns while it inlines, so the steppers are compiled afresh, into an empty cache
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), OMNI3_GYM_QUIET="1")
    run = subprocess.run(
        [sys.executable, "-c", COMPILE_A_VELOCITY_DRIVE], env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0 and run.stdout.strip() == "compiled", run.stderr
