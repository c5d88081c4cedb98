import numpy as np
import pytest

from omni3_gym import RobotParams
from omni3_gym.reference import kinematics as kin

P = RobotParams()


def test_world_jacobian_is_body_jacobian_times_rotation_transpose():
    theta = np.random.default_rng(0).uniform(-10, 10, size=50)
    expected = kin.body_jacobian(P.L) @ np.swapaxes(kin.rotation(theta), -1, -2)
    np.testing.assert_allclose(kin.world_jacobian(theta, P.L), expected, atol=1e-14)


def test_jacobian_gram_matrix_is_constant():
    theta = np.linspace(-4, 4, 33)
    J = kin.world_jacobian(theta, P.L)
    gram = np.swapaxes(J, -1, -2) @ J
    np.testing.assert_allclose(gram, np.broadcast_to(np.diag([1.5, 1.5, 3 * P.L**2]), gram.shape), atol=1e-14)


def test_seed_scalar_equations_2_1_to_2_3():
    vx, vy, w = 0.3, -0.2, 1.1
    psi = kin.wheel_speeds_from_body(P, [vx, vy, w])
    s3 = np.sqrt(3) / 2
    assert -psi[0] * P.r == pytest.approx(-s3 * vx + 0.5 * vy + w * P.L)  # eq. 2.1
    assert -psi[1] * P.r == pytest.approx(-vy + w * P.L)  # eq. 2.2
    assert -psi[2] * P.r == pytest.approx(s3 * vx + 0.5 * vy + w * P.L)  # eq. 2.3


def test_inverse_maps_are_exact_and_batched():
    rng = np.random.default_rng(1)
    theta = rng.uniform(-5, 5, size=(4, 6))
    v = rng.normal(size=(4, 6, 3))
    psi = kin.wheel_speeds(P, theta, v)
    assert psi.shape == (4, 6, 3)
    np.testing.assert_allclose(kin.velocity_from_wheel_speeds(P, theta, psi), v, atol=1e-13)
    body = kin.world_to_body(theta, v)
    np.testing.assert_allclose(kin.body_to_world(theta, body), v, atol=1e-14)
    np.testing.assert_allclose(kin.body_velocity_from_wheel_speeds(P, psi), body, atol=1e-13)


def test_jacobian_rate_matches_finite_difference():
    theta, theta_dot, eps = 0.7, -2.3, 1e-6
    fd = (kin.world_jacobian(theta + eps * theta_dot, P.L) - kin.world_jacobian(theta - eps * theta_dot, P.L)) / (
        2 * eps
    )
    np.testing.assert_allclose(kin.world_jacobian_rate(theta, theta_dot, P.L), fd, atol=1e-8)


def test_pure_rotation_turns_all_wheels_equally():
    psi = kin.wheel_speeds(P, 0.4, [0.0, 0.0, 2.0])
    np.testing.assert_allclose(psi, -P.L * 2.0 / P.r * np.ones(3))
