"""The slip contact (``RobotParams.contact = "slip"``): its no-slip limit, lifted wheels, the traction law
in steady state, and its errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omni3_gym.params import MISALIGNMENTS, ROBOTINO, WHEEL_POSITIONS, Col, DCMotorParams, ParameterSet
from omni3_gym.physics.simulator import Simulator
from omni3_gym.randomization import Randomization
from omni3_gym.reference import kinematics


def _simulator(robot, h, actuator=None, iterations=200, **kwargs):
    return Simulator(
        robot=robot, dt=0.02, substeps=round(0.02 / h), integrator="semi_implicit_euler",
        friction_iterations=iterations, actuator=actuator, **kwargs,
    )  # fmt: skip


def _drive(sim, seconds, command, start=None):
    state = np.zeros((1, 9)) if start is None else np.array(start, dtype=np.float64)[None]
    drive_state = sim.rolling_drive_state(state)
    for k in range(round(seconds / sim.dt)):
        sim.step_inplace(state, command(k), drive_state=drive_state)
    return state[0], sim.wheel_speeds(state, drive_state)[0]


def _torques(k):
    return (np.array([0.5, -0.3, 0.1]) * np.cos(0.1 * k + np.arange(3)))[None]


def test_rigid_contact_is_the_limit_of_stiff_unbounded_traction():
    """Two seconds of varying torques from rest, friction on: as the slip stiffness grows (traction
    unbounded) the slip contact's pose approaches the rigid model's, to the integrators' common O(h)."""
    h = 2.5e-4
    rigid, rigid_rates = _drive(_simulator(ROBOTINO, h), 2.0, _torques)
    errors = []
    for stiffness in (1e2, 1e3, 1e4, 1e5, 1e6):
        robot = ROBOTINO.replace(contact="slip", slip_stiffness=stiffness, traction_limit=1e9)
        state, rates = _drive(_simulator(robot, h), 2.0, _torques)
        errors.append(np.abs(state[:3] - rigid[:3]).max())
        if stiffness == 1e6:
            np.testing.assert_allclose(state[3:6], rigid[3:6], atol=1e-6)
            # rad/s, of about 10: the rigid model takes them at the substep's new heading, the slip contact
            # at its start, an O(h) difference
            np.testing.assert_allclose(rates, rigid_rates, atol=2e-3)
    assert errors[0] > 1e-4 and errors[-1] < 1e-6
    assert all(later < earlier for earlier, later in zip(errors, errors[1:], strict=False))


def test_lifted_wheels_spin_freely_and_the_body_stays():
    """traction_limit = 0: the wheels are off the ground. A constant torque spins a frictionless wheel up
    at tau / I exactly; the body never moves."""
    robot = ROBOTINO.replace(contact="slip", traction_limit=0.0, friction="none")
    sim = _simulator(robot, 1e-3)
    torque = np.array([[0.1, -0.2, 0.05]])
    state, rates = _drive(sim, 1.0, lambda k: torque)
    np.testing.assert_array_equal(state[:6], 0.0)
    spin = sim.nominal_table(1)[0, Col.spin_inertia]
    np.testing.assert_allclose(rates, torque[0] * 1.0 / spin, rtol=1e-12)


def test_each_wheel_has_its_own_spin_friction():
    """Lifted wheels (``traction_limit = 0``) under eq. 2.13's spin friction, wheel k's ``f1 * f1_scale_k``:
    a torque of 1.5 f1 spins wheels 1 and 2 (scales 0.5 and 1) up at (1.5 f1 - f1 s_k) / I exactly, and
    leaves wheel 3 (scale 2, a friction above the torque) at rest."""
    robot = ROBOTINO.replace(
        contact="slip", traction_limit=0.0, friction="implicit_isotropic", f1_scale_1=0.5, f1_scale_3=2.0
    )
    sim = _simulator(robot, 1e-3)
    torque = np.full((1, 3), 1.5 * robot.f1)
    state, rates = _drive(sim, 1.0, lambda k: torque)
    np.testing.assert_array_equal(state[:6], 0.0)
    spin = sim.nominal_table(1)[0, Col.spin_inertia]
    expected = np.array([1.0, 0.5, 0.0]) * robot.f1 * 1.0 / spin
    np.testing.assert_allclose(rates, expected, rtol=1e-9, atol=1e-12)
    assert abs(rates[2]) < 1e-15  # held by its friction, to round-off


def test_lifted_dc_motor_reaches_its_no_load_speed():
    """A lifted wheel at full voltage, friction off: V / (k_e G) (relative error <= 1e-6)."""
    motor = DCMotorParams()
    robot = ROBOTINO.replace(contact="slip", traction_limit=0.0, friction="none")
    sim = _simulator(robot, 1e-3, actuator="dc_motor", motor=motor)
    voltage = np.full((1, 3), motor.supply_voltage)
    _, rates = _drive(sim, 3.0, lambda k: voltage)
    np.testing.assert_allclose(rates, motor.no_load_speed, rtol=1e-6)


def test_steady_slip_ratio_follows_the_traction_law():
    """Driving along +x at a held wheel speed against isotropic body friction f2 (wheel friction off):
    wheels 1 and 3 each push f2 / sqrt(3), so the slip ratio is kappa = f2 / (sqrt(3) C), taken over the
    contact's speed v, the body's: r psi_dot - (sqrt(3) / 2) v = kappa v, so the body moves at
    v = r psi_dot / (sqrt(3) / 2 + kappa), short of the no-slip (2 / sqrt(3)) r psi_dot."""
    f2, stiffness = 20.0, 150.0
    robot = ROBOTINO.replace(
        contact="slip", slip_stiffness=stiffness, traction_limit=1e3, friction="implicit_isotropic", f1=0.0, f2=f2
    )
    sim = _simulator(robot, 2.5e-3, actuator="wheel_velocity", motor={"coulomb_friction": 0.0})
    wheel_set = 0.2 * math.sqrt(3.0) / 2.0 / robot.r  # rad/s: 0.2 m/s along x without slip
    command = np.array([[wheel_set, 0.0, -wheel_set]])
    state, rates = _drive(sim, 4.0, lambda k: command)
    np.testing.assert_allclose(rates, command[0], atol=1e-6)
    slip_ratio = f2 / (math.sqrt(3.0) * stiffness)
    expected = robot.r * wheel_set / (math.sqrt(3.0) / 2.0 + slip_ratio)
    assert state[3] == pytest.approx(expected, rel=1e-6)
    assert abs(state[4]) < 1e-9 and abs(state[5]) < 1e-9


def _misaligned_body_jacobian(robot):
    """(3, 3): eq. 2.4's rows in the robot frame with each wheel's drive direction turned by its
    misalignment, written out from the wheel geometry (``params.WHEEL_POSITIONS``)."""
    rows = []
    for (px, py), name in zip(WHEEL_POSITIONS, MISALIGNMENTS, strict=True):
        # eq. 2.7's direction of wheel k is its position turned by -90 degrees: (py, -px)
        angle = math.atan2(-px, py) + getattr(robot, name)
        rows.append([math.cos(angle), math.sin(angle), -robot.L * math.cos(getattr(robot, name))])
    return np.array(rows)


def test_stiff_misaligned_wheels_roll_along_their_turned_directions():
    """No friction anywhere and a stiff traction: held wheel speeds that would drive the aligned robot
    straight along +y turn the misaligned one, whose steady twist solves the turned rows of eq. 2.4
    (to the stiffness's slip) and differs from eq. 2.4's own solution by its yaw rate."""
    robot = ROBOTINO.replace(
        contact="slip", friction="none", slip_stiffness=1e6, traction_limit=1e6,
        misalignment_1=0.05, misalignment_2=-0.02, misalignment_3=-0.03,
    )  # fmt: skip
    sim = _simulator(robot, 2.5e-3, actuator="wheel_velocity", motor={"coulomb_friction": 0.0})
    command = kinematics.wheel_speeds_from_body(ROBOTINO, np.array([0.0, 0.3, 0.0]))[None]
    state, rates = _drive(sim, 2.0, lambda k: command)
    np.testing.assert_allclose(rates, command[0], atol=1e-6)
    twist = kinematics.world_to_body(state[2], state[3:6])
    expected = np.linalg.solve(_misaligned_body_jacobian(robot), robot.r * rates)
    # m/s: a substep takes its rows at its start's heading, which turns by h omega, so O(h omega v) = 4e-5
    np.testing.assert_allclose(twist, expected, atol=1e-4)
    assert abs(twist[2]) > 0.05  # rad/s: it turns, where the aligned robot would not
    aligned = ROBOTINO.replace(contact="slip", friction="none", slip_stiffness=1e6, traction_limit=1e6)
    state, _ = _drive(_simulator(aligned, 2.5e-3, actuator="wheel_velocity", motor={"coulomb_friction": 0.0}),
                      2.0, lambda k: command)  # fmt: skip
    np.testing.assert_allclose(kinematics.world_to_body(state[2], state[3:6]), [0.0, 0.3, 0.0], atol=1e-5)


def test_limit_surface_lets_a_sliding_robot_turn_that_a_separate_yaw_friction_holds():
    """Misaligned wheels that would turn the robot (as in the test above, but against body friction):
    with the yaw friction a term of its own (``implicit_isotropic``) a yaw torque below ``f3`` holds
    the heading; with the limit surface the sliding body meets the turn with a torque that grows with
    it (``f3² w / (f2 |v|)``), so it turns, the more slowly the larger ``f3``."""
    common = dict(
        contact="slip", slip_stiffness=300.0, traction_limit=1e3, f1=0.0, f2=20.0,
        misalignment_1=0.05, misalignment_2=-0.02, misalignment_3=-0.03,
    )  # fmt: skip
    command = kinematics.wheel_speeds_from_body(ROBOTINO, np.array([0.0, 0.3, 0.0]))[None]

    def steady_yaw_rate(law, f3):
        robot = ROBOTINO.replace(friction=law, f3=f3, **common)
        sim = _simulator(robot, 2.5e-3, actuator="wheel_velocity", motor={"coulomb_friction": 0.0})
        state, _ = _drive(sim, 3.0, lambda k: command)
        assert np.all(np.isfinite(state))
        return state[5]

    free = steady_yaw_rate("none", 0.0)
    assert abs(steady_yaw_rate("implicit_isotropic", 3.0)) < 1e-9
    turns = [steady_yaw_rate("implicit_limit_surface", f3) for f3 in (0.0, 3.0, 10.0)]
    assert all(np.sign(w) == np.sign(free) for w in turns)
    assert abs(free) > abs(turns[0]) > abs(turns[1]) > abs(turns[2]) > 0.1 * abs(free)


def test_misalignment_errors_name_the_fix():
    with pytest.raises(ValueError, match="misalignment_2 = 0.01 rad needs contact='slip'"):
        ROBOTINO.replace(misalignment_2=0.01)
    with pytest.raises(ValueError, match="misalignment_1 = 0.6 rad turns the wheel more than 0.5 rad"):
        ROBOTINO.replace(contact="slip", misalignment_1=0.6)
    with pytest.raises(ValueError, match=r"misalignment_3 must be a finite number \(rad\)"):
        ROBOTINO.replace(contact="slip", misalignment_3=float("nan"))


def test_spin_friction_scale_errors_name_the_fix():
    with pytest.raises(ValueError, match="f1_scale_2 = 0.8 needs contact='slip'"):
        ROBOTINO.replace(f1_scale_2=0.8)
    with pytest.raises(ValueError, match="f1_scale_1 must be >= 0"):
        ROBOTINO.replace(contact="slip", f1_scale_1=-0.1)
    with pytest.raises(ValueError, match="f1_scale_3 must be finite"):
        ROBOTINO.replace(contact="slip", f1_scale_3=float("inf"))
    with pytest.raises(ValueError, match=r"randomize\['f1_scale_2'\] reaches 0.9.*needs contact='slip'"):
        Randomization({"f1_scale_2": {"scale": (0.9, 1.1)}}).check(ParameterSet())
    Randomization({"f1_scale_2": {"scale": (0.9, 1.1)}}).check(ParameterSet(robot=ROBOTINO.replace(contact="slip")))


def test_slip_contact_errors_name_the_fix():
    robot = ROBOTINO.replace(contact="slip")
    with pytest.raises(ValueError, match="integrator='semi_implicit_euler'"):
        Simulator(robot=robot)
    with pytest.raises(ValueError, match="friction models"):
        Simulator(robot=robot.replace(friction="coulomb"), integrator="semi_implicit_euler")
    sim = Simulator(robot=robot, integrator="semi_implicit_euler")
    with pytest.raises(ValueError, match="drive_state"):
        sim.step_inplace(np.zeros((1, 9)), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="drive_state"):
        sim.wheel_speeds(np.zeros((1, 9)))
    with pytest.raises(ValueError, match="RobotParams.contact must be one of"):
        ROBOTINO.replace(contact="sticky")
    with pytest.raises(ValueError, match="traction_limit must be >= 0"):
        ROBOTINO.replace(traction_limit=-1.0)


SLIP_ENV = {
    "robot": ROBOTINO.replace(contact="slip", slip_stiffness=60.0, load_offset_x=-0.02),
    "integrator": "semi_implicit_euler",
}


@pytest.mark.parametrize("env_id", ["Omni3GoToPose-v0", "Omni3PathFollowingRealistic-v0"])
def test_envs_take_the_slip_contact(env_id):
    """An env with the slip contact: Gymnasium's checker passes, the native vector env equals
    SyncVectorEnv step for step across resets, and the info's wheel speeds are the wheels' own (not
    eq. 2.7's of the body's velocity: they differ by the slip)."""
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from tests.support.trees import assert_identical

    check_env(gym.make(env_id, **SLIP_ENV).unwrapped, skip_render_check=True)
    kwargs = {"max_episode_steps": 40, **SLIP_ENV}
    native = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.make_vec(env_id, num_envs=3, vectorization_mode="sync", **kwargs)
    assert_identical(native.reset(seed=3)[0], sync.reset(seed=3)[0])
    rng = np.random.default_rng(0)
    slipping = 0.0
    for _ in range(100):
        actions = rng.uniform(-1, 1, size=(3, 3)).astype(np.float32)
        out_n, out_s = native.step(actions), sync.step(actions)
        for x, y in zip(out_n[:4], out_s[:4], strict=True):
            assert_identical(x, y)
        for key in ("pose", "velocity", "wheel_speed", "wheel_torque"):
            assert_identical(out_n[4][key], out_s[4][key])
        info = out_n[4]
        rolling = np.stack(
            [kinematics.wheel_speeds(ROBOTINO, p[2], v) for p, v in zip(info["pose"], info["velocity"], strict=True)]
        )
        slipping = max(slipping, float(np.abs(info["wheel_speed"] - rolling).max()))
        assert np.all(np.isfinite(out_n[0] if not isinstance(out_n[0], dict) else out_n[0]["observation"]))
    assert slipping > 0.1  # rad/s: the wheels spin faster than the body rolls


def test_slip_env_starts_its_wheels_rolling():
    """A reset with a start velocity sets the wheels' own speeds to eq. 2.7's: the robot starts without slip."""
    import gymnasium as gym

    env = gym.make("Omni3GoToPose-v0", **SLIP_ENV).unwrapped
    env.reset(seed=0, options={"velocity": [0.3, -0.2, 1.0]})
    batch = env._batch
    rolling = kinematics.wheel_speeds(ROBOTINO, batch.state[0, 2], batch.state[0, 3:6])
    np.testing.assert_allclose(batch.single_info()["wheel_speed"], rolling, rtol=1e-12)
