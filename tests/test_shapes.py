"""The reference functions' arguments: a wrong shape or a batch that does not broadcast is named with its argument."""

import numpy as np
import pytest

from omni3_gym.params import RobotParams
from omni3_gym.physics.simulator import make_state
from omni3_gym.reference import dynamics, kinematics
from omni3_gym.shapes import angles_and_triples, triples

PARAMS = RobotParams()


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda: dynamics.forward_dynamics(PARAMS, np.zeros((4, 3)), np.zeros((4, 2)), np.zeros(3)),
            r"velocity must have shape \(\.\.\., 3\), got \(4, 2\)",
        ),
        (
            lambda: dynamics.inverse_dynamics(PARAMS, [0.0, 0.0], [0.0] * 3, [0.0] * 3),
            r"pose must have shape \(\.\.\., 3\), got \(2,\)",
        ),
        (
            lambda: dynamics.forward_dynamics_rosenberg(PARAMS, np.zeros((4, 3)), np.zeros((3, 3)), np.zeros(3)),
            r"pose \(4, 3\), velocity \(3, 3\), torque \(3,\) do not broadcast to one batch",
        ),
        (
            lambda: dynamics.kinetic_energy(PARAMS, "abc", [0.0] * 3),
            r"pose must hold real numbers \(\.\.\., 3\), got 'abc'",
        ),
        (
            lambda: dynamics.forward_dynamics(PARAMS, [0.0] * 3, [0.0] * 3, [True, False, True]),
            r"torque must hold real numbers \(\.\.\., 3\), got \[True, False, True\]",
        ),
        (
            lambda: kinematics.wheel_speeds(PARAMS, 1j, [0.0] * 3),
            r"theta must hold real numbers \(\.\.\.,\), got 1j",
        ),
        (
            lambda: make_state([[0.0, 0.0, 0.0], [0.0, 0.0]]),
            r"pose must hold real numbers \(\.\.\., 3\), got \[\[0.0, 0.0, 0.0\], \[0.0, 0.0\]\]",
        ),
        (
            lambda: kinematics.world_to_body(np.zeros(5), np.zeros((4, 3))),
            r"theta \(5,\), world_velocity \(4, 3\) do not broadcast to one batch: give one angle per row",
        ),
        (
            lambda: kinematics.velocity_from_wheel_speeds(PARAMS, 0.0, np.zeros((4, 2))),
            r"wheel_speed must have shape \(\.\.\., 3\), got \(4, 2\)",
        ),
        (
            lambda: kinematics.wheel_speeds_from_body(PARAMS, np.zeros(4)),
            r"body_velocity must have shape \(\.\.\., 3\), got \(4,\)",
        ),
        (
            lambda: make_state(np.zeros((2, 3)), np.zeros((3, 3))),
            r"pose \(2, 3\), velocity \(3, 3\), wheel_angle \(2, 3\) do not broadcast",
        ),
    ],
)
def test_a_wrong_argument_is_named(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_a_batch_of_headings_with_one_twist_is_each_heading_with_that_twist():
    # the heading's batch alone sets the result's: each row is the twist turned by its own heading
    headings = np.array([0.0, 0.5, -2.0, 3.0])
    twist = np.array([0.3, -0.1, 0.7])
    rows = np.stack([kinematics.world_to_body(theta, twist) for theta in headings])
    np.testing.assert_array_equal(kinematics.world_to_body(headings, twist), rows)
    np.testing.assert_allclose(kinematics.body_to_world(headings, rows), np.broadcast_to(twist, (4, 3)), atol=1e-15)
    speeds = kinematics.wheel_speeds(PARAMS, headings, twist)
    np.testing.assert_allclose(
        kinematics.velocity_from_wheel_speeds(PARAMS, headings, speeds), np.broadcast_to(twist, (4, 3)), atol=1e-14
    )


def test_the_checks_give_float_arrays_and_their_common_batch():
    pose, velocity = triples(pose=[1, 2, 3], velocity=np.zeros((5, 3), dtype=np.float32))
    assert pose.dtype == velocity.dtype == np.float64 and pose.shape == (3,) and velocity.shape == (5, 3)
    angles, (twist,) = angles_and_triples("theta", np.zeros((2, 1)), twist=np.ones((4, 3)))
    assert angles.shape == (2, 4) and twist.shape == (2, 4, 3)
