"""The robot model of eq. 2.12-2.15: three formulations agree, and the analytic cases hold."""

import numpy as np
import pytest

from omni3_gym import FRICTION_MODELS, HOBBY_BASE, RobotParams
from omni3_gym.reference import dynamics as dyn
from omni3_gym.reference.kinematics import world_jacobian

LAWS = ["none", "coulomb", "coulomb_isotropic", "tanh", "tanh_isotropic"]


def random_states(n=1000, seed=0, tau_max=0.7):
    rng = np.random.default_rng(seed)
    pose = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi], size=(n, 3))
    velocity = rng.normal(scale=[1.0, 1.0, 5.0], size=(n, 3))
    torque = rng.uniform(-tau_max, tau_max, size=(n, 3))
    return pose, velocity, torque


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("robot", [RobotParams(), HOBBY_BASE], ids=["robotino", "hobby"])
@pytest.mark.parametrize("law", LAWS)
def test_rosenberg_closed_form_and_kkt_agree(robot, law):
    p = robot.replace(friction=law)
    pose, velocity, torque = random_states(1000, tau_max=p.tau_max)
    kkt = dyn.forward_dynamics_kkt(p, pose, velocity, torque)
    rosen = dyn.forward_dynamics_rosenberg(p, pose, velocity, torque)
    closed = dyn.forward_dynamics(p, pose, velocity, torque)
    wheel = dyn.wheel_accelerations(p, pose, velocity, closed)
    for i in range(len(pose)):  # per state, relative to that state's scale
        scale = np.abs(kkt[i]).max()
        assert np.abs(rosen[i] - kkt[i]).max() <= 1e-10 * scale
        assert np.abs(closed[i] - kkt[i, 3:]).max() <= 1e-10 * scale
        assert np.abs(wheel[i] - kkt[i, :3]).max() <= 1e-10 * scale


def test_accelerations_satisfy_the_second_order_constraint():
    p = RobotParams(friction="coulomb")
    pose, velocity, torque = random_states(200, seed=3)
    A, b = dyn.constraint(p, pose, velocity)
    qdd = dyn.forward_dynamics_rosenberg(p, pose, velocity, torque)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", A, qdd), b, atol=1e-12)  # eq. 2.14


def test_seed_b_vector_term_by_term():
    p = RobotParams()
    th, xd, yd, thd = 0.3, 0.4, -0.7, 1.9
    _, b = dyn.constraint(p, [0, 0, th], [xd, yd, thd])
    a, c = th + np.pi / 3, th - np.pi / 3
    expected = [
        -xd * thd * np.cos(a) - yd * thd * np.sin(a),
        xd * thd * np.cos(th) + yd * thd * np.sin(th),
        -xd * thd * np.cos(c) - yd * thd * np.sin(c),
    ]  # eq. 2.14 (2)
    np.testing.assert_allclose(b, expected, atol=1e-15)


@pytest.mark.parametrize("theta", [0.0, 0.8, -2.5])
def test_equal_torques_give_pure_rotation(theta):
    p = RobotParams(friction="none")
    tau = 0.3
    acc = dyn.forward_dynamics(p, [1.0, 2.0, theta], [0, 0, 0], [tau, tau, tau])
    x33 = p.reduced_inertia[2]
    np.testing.assert_allclose(acc[:2], 0.0, atol=1e-15)
    assert acc[2] == pytest.approx(-3 * p.L * tau / (p.r * x33), rel=1e-14)


def test_two_opposed_wheels_drive_along_the_third_axle():
    p = RobotParams(friction="none")
    acc = dyn.forward_dynamics(p, [0, 0, 0], [0, 0, 0], [0.2, 0.0, -0.2])
    # wheel 2's axle is the body x axis at theta = 0
    force = np.sqrt(3) * 0.2 / p.r
    np.testing.assert_allclose(acc, [force / p.reduced_inertia[0], 0.0, 0.0], atol=1e-14)


def test_energy_rate_is_motor_power_without_friction():
    p = RobotParams(friction="none")
    pose, velocity, torque = random_states(1000, seed=4)
    qdd = dyn.forward_dynamics_rosenberg(p, pose, velocity, torque)
    psi_dot = dyn.wheel_rates(p, pose, velocity)
    qdot = np.concatenate([psi_dot, velocity], axis=-1)
    power_kinetic = np.einsum("ni,ij,nj->n", qdot, dyn.mass_matrix(p), qdd)  # dT/dt, M constant
    power_motor = np.einsum("ni,ni->n", torque, psi_dot)
    np.testing.assert_allclose(power_kinetic, power_motor, rtol=1e-10, atol=1e-10)


def test_wheel_inertia_coupling_does_no_work():
    p = RobotParams(friction="none")
    pose, velocity, _ = random_states(200, seed=5)
    acc = dyn.forward_dynamics(p, pose, velocity, np.zeros_like(pose))
    power = np.einsum("ni,i,ni->n", velocity, p.reduced_inertia, acc)
    np.testing.assert_allclose(power, 0.0, atol=1e-12)
    assert np.abs(acc).max() > 1e-3  # the term is there


@pytest.mark.parametrize("law", [m for m in FRICTION_MODELS if m != "none"])
def test_friction_dissipates_power(law):
    p = RobotParams(friction=law)
    pose, velocity, _ = random_states(1000, seed=6)
    Q = dyn.friction_forces(p, pose, velocity)
    qdot = np.concatenate([dyn.wheel_rates(p, pose, velocity), velocity], axis=-1)
    power = np.einsum("ni,ni->n", Q, qdot)
    assert np.all(power < 0.0)


def test_seed_friction_is_per_world_axis_and_isotropic_is_not():
    speed = 0.5
    for heading in [0.0, np.pi / 4]:
        v = speed * np.array([np.cos(heading), np.sin(heading), 0.0])
        seed_force = dyn.friction_forces(RobotParams(friction="coulomb"), [0, 0, 0], v)[3:5]
        iso_force = dyn.friction_forces(RobotParams(friction="coulomb_isotropic"), [0, 0, 0], v)[3:5]
        assert np.linalg.norm(iso_force) == pytest.approx(2.2)
        expected = 2.2 if heading == 0.0 else 2.2 * np.sqrt(2)
        assert np.linalg.norm(seed_force) == pytest.approx(expected)


def test_inverse_dynamics_inverts_forward_dynamics():
    for law in LAWS:
        p = RobotParams(friction=law)
        pose, velocity, torque = random_states(300, seed=7)
        acc = dyn.forward_dynamics(p, pose, velocity, torque)
        np.testing.assert_allclose(dyn.inverse_dynamics(p, pose, velocity, acc), torque, atol=1e-12)


def test_kinetic_energy_counts_all_six_coordinates():
    p = RobotParams()
    pose, velocity, _ = random_states(50, seed=8)
    qdot = np.concatenate([dyn.wheel_rates(p, pose, velocity), velocity], axis=-1)
    expected = 0.5 * np.einsum("ni,ij,nj->n", qdot, dyn.mass_matrix(p), qdot)
    np.testing.assert_allclose(dyn.kinetic_energy(p, pose, velocity), expected, rtol=1e-14)
    # and it equals 1/2 v^T X v: the wheels' spin energy is the X - M22 part
    np.testing.assert_allclose(
        expected, 0.5 * np.einsum("ni,i,ni->n", velocity, p.reduced_inertia, velocity), rtol=1e-12
    )


def test_forward_dynamics_broadcasts_leading_axes():
    p = RobotParams()
    pose = np.zeros((2, 4, 3))
    acc = dyn.forward_dynamics(p, pose, np.ones(3) * 0.1, np.array([0.1, 0.2, 0.3]))
    assert acc.shape == (2, 4, 3)
    np.testing.assert_allclose(acc[0, 0], dyn.forward_dynamics(p, pose[0, 0], np.ones(3) * 0.1, [0.1, 0.2, 0.3]))
    J = world_jacobian(0.0, p.L)
    assert J.shape == (3, 3)
