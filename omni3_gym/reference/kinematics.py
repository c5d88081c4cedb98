"""Kinematics by velocity decomposition (eq. 2.1-2.7), batched over leading axes.

Conventions: a world velocity is ``(..., 3)`` = (x_dot, y_dot, theta_dot) in
m/s, m/s, rad/s; a body velocity is the same twist in the robot frame X_R Y_R;
wheel speeds are ``(..., 3)`` psi_dot in rad/s. ``r * psi_dot = J(theta) @ q2_dot``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from omni3_gym.params import RobotParams
from omni3_gym.shapes import angles_and_triples, triples

SQRT3_2 = np.sqrt(3.0) / 2.0


def body_jacobian(L: float) -> np.ndarray:
    """J_R of eq. 2.4, shape (3, 3): ``r psi_dot = J_R @ body_velocity``."""
    return np.array(
        [
            [SQRT3_2, -0.5, -L],  # eq. 2.1
            [0.0, 1.0, -L],  # eq. 2.2
            [-SQRT3_2, -0.5, -L],  # eq. 2.3
        ]
    )


def rotation(theta: ArrayLike) -> np.ndarray:
    """R(theta) of eq. 2.6, shape (..., 3, 3): body twist -> world twist."""
    theta = np.asarray(theta, dtype=np.float64)
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros(theta.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out


def world_jacobian(theta: ArrayLike, L: float) -> np.ndarray:
    """J(theta) of eq. 2.7, shape (..., 3, 3): ``r psi_dot = J(theta) @ world_velocity``."""
    theta = np.asarray(theta, dtype=np.float64)
    a, b = theta + np.pi / 3.0, theta - np.pi / 3.0
    out = np.empty(theta.shape + (3, 3))
    out[..., 0, 0] = np.sin(a)  # eq. 2.7
    out[..., 0, 1] = -np.cos(a)
    out[..., 1, 0] = -np.sin(theta)
    out[..., 1, 1] = np.cos(theta)
    out[..., 2, 0] = np.sin(b)
    out[..., 2, 1] = -np.cos(b)
    out[..., :, 2] = -L
    return out


def world_jacobian_rate(theta: ArrayLike, theta_dot: ArrayLike, L: float) -> np.ndarray:
    """dJ/dt along a motion, shape (..., 3, 3), 1/s (the L column is constant)."""
    theta = np.asarray(theta, dtype=np.float64)
    theta_dot = np.asarray(theta_dot, dtype=np.float64)
    a, b = theta + np.pi / 3.0, theta - np.pi / 3.0
    out = np.zeros(np.broadcast_shapes(theta.shape, theta_dot.shape) + (3, 3))
    out[..., 0, 0] = np.cos(a) * theta_dot
    out[..., 0, 1] = np.sin(a) * theta_dot
    out[..., 1, 0] = -np.cos(theta) * theta_dot
    out[..., 1, 1] = -np.sin(theta) * theta_dot
    out[..., 2, 0] = np.cos(b) * theta_dot
    out[..., 2, 1] = np.sin(b) * theta_dot
    return out


def world_to_body(theta: ArrayLike, world_velocity: ArrayLike) -> np.ndarray:
    """Body twist from world twist, eq. 2.5: ``R(theta)^-1 @ v``. Shapes (...,) and (..., 3)."""
    theta, (v,) = angles_and_triples("theta", theta, world_velocity=world_velocity)
    return _world_to_body(theta, v)


def body_to_world(theta: ArrayLike, body_velocity: ArrayLike) -> np.ndarray:
    """World twist from body twist: ``R(theta) @ v_body``. Shapes (...,) and (..., 3)."""
    theta, (v,) = angles_and_triples("theta", theta, body_velocity=body_velocity)
    return _body_to_world(theta, v)


def wheel_speeds_from_body(params: RobotParams, body_velocity: ArrayLike) -> np.ndarray:
    """psi_dot (..., 3) rad/s from a body twist (..., 3), eq. 2.4."""
    (v,) = triples(body_velocity=body_velocity)
    return _wheel_speeds_from_body(params, v)


def wheel_speeds(params: RobotParams, theta: ArrayLike, world_velocity: ArrayLike) -> np.ndarray:
    """psi_dot (..., 3) rad/s from heading (...,) rad and world twist (..., 3), eq. 2.7."""
    theta, (v,) = angles_and_triples("theta", theta, world_velocity=world_velocity)
    return _wheel_speeds_from_body(params, _world_to_body(theta, v))


def body_velocity_from_wheel_speeds(params: RobotParams, wheel_speed: ArrayLike) -> np.ndarray:
    """Exact inverse of eq. 2.4: body twist (..., 3) from psi_dot (..., 3).

    ``J_R^T J_R = diag(3/2, 3/2, 3 L²)``, so ``J_R^-1 = diag(2/3, 2/3, 1/(3 L²)) J_R^T``.
    """
    (w,) = triples(wheel_speed=wheel_speed)
    return _body_velocity_from_wheel_speeds(params, w)


def velocity_from_wheel_speeds(params: RobotParams, theta: ArrayLike, wheel_speed: ArrayLike) -> np.ndarray:
    """Exact inverse of eq. 2.7: world twist (..., 3) from heading (...,) and psi_dot (..., 3)."""
    theta, (w,) = angles_and_triples("theta", theta, wheel_speed=wheel_speed)
    return _body_to_world(theta, _body_velocity_from_wheel_speeds(params, w))


# the public functions check their arguments once (``shapes``); these take them checked, of one batch shape


def _world_to_body(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1)


def _body_to_world(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1)


def _wheel_speeds_from_body(params: RobotParams, v: np.ndarray) -> np.ndarray:
    return v @ body_jacobian(params.L).T / params.r


def _body_velocity_from_wheel_speeds(params: RobotParams, wheel_speed: np.ndarray) -> np.ndarray:
    w = wheel_speed * params.r
    inverse = np.diag([2.0 / 3.0, 2.0 / 3.0, 1.0 / (3.0 * params.L**2)]) @ body_jacobian(params.L).T
    return w @ inverse.T
