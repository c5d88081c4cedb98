"""Newton-Euler from contact forces against the Lagrange-multiplier solve and the Rosenberg embedding."""

import numpy as np
import pytest

from omni3_gym import HOBBY_BASE, RobotParams
from omni3_gym.reference.dynamics import forward_dynamics_kkt, forward_dynamics_rosenberg
from omni3_gym.reference.kinematics import body_jacobian
from omni3_gym.reference.newton_euler import WHEEL_ANGLES, newton_euler_accelerations


@pytest.mark.parametrize("robot", [RobotParams(friction="coulomb"), HOBBY_BASE.replace(friction="tanh_isotropic")])
def test_newton_euler_equals_kkt_and_rosenberg(robot):
    rng = np.random.default_rng(0)
    n = 1000
    pose = rng.uniform(-3, 3, (n, 3))
    velocity = rng.normal(size=(n, 3)) * [1, 1, 5]
    torque = rng.uniform(-robot.tau_max, robot.tau_max, (n, 3))
    ne = newton_euler_accelerations(robot, pose, velocity, torque)
    kkt = forward_dynamics_kkt(robot, pose, velocity, torque)
    rosenberg = forward_dynamics_rosenberg(robot, pose, velocity, torque)
    scale = np.abs(kkt).max(axis=1, keepdims=True)
    assert np.max(np.abs(ne - kkt) / scale) <= 1e-10
    assert np.max(np.abs(ne - rosenberg) / scale) <= 1e-10


def test_wheel_geometry_reproduces_the_seed_jacobian():
    """The drive directions and lever arms of the geometry are the rows of J_R (eq. 2.4)."""
    L = 0.125
    d = np.stack([np.sin(WHEEL_ANGLES), -np.cos(WHEEL_ANGLES)], axis=-1)
    p = L * np.stack([np.cos(WHEEL_ANGLES), np.sin(WHEEL_ANGLES)], axis=-1)
    lever = p[:, 0] * d[:, 1] - p[:, 1] * d[:, 0]
    np.testing.assert_allclose(np.column_stack([d, lever]), body_jacobian(L), atol=1e-15)
