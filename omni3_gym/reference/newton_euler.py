"""The robot's dynamics derived again, from Newton-Euler on the body and each wheel.

An independent formulation used to check the Rosenberg embedding (theorem 2.1):
it uses neither M, A, b nor J(theta), only the geometry of the wheels and the
contact forces.

Geometry: wheel i sits at angle alpha_i (60°, 180°, 300°) at distance L from the
centre, p_i = L (cos alpha_i, sin alpha_i), and rolls along d_i = (sin alpha_i,
-cos alpha_i), perpendicular to p_i (the rollers leave the axle direction free).
In the world frame u_i = R(theta) d_i and w_i = R(theta) p_i.

Unknowns: the body's world accelerations (x_ddot, y_ddot, theta_ddot) and the
traction force f_i (N) the ground exerts on wheel i along u_i.

- Body with wheels carried along (mass m = 3 m1 + m2, yaw inertia Iz = 3 m1 L² + I2):
  ``m a = sum f_i u_i + F_xy`` and ``Iz theta_ddot = sum f_i (w_i × u_i) + F_theta``.
- Wheel spin: ``I1 psi_ddot_i = tau_i + F1_i - r f_i`` (motor, spin friction, traction).
- Rolling without slip along u_i: ``r psi_dot_i = u_i . (v + omega w_i⊥)``, differentiated:
  ``r psi_ddot_i = u_i . (a + theta_ddot w_i⊥ - omega² w_i) + omega u_i⊥ . (v + omega w_i⊥)``.

Eliminating psi_ddot leaves six linear equations in (a, theta_ddot, f), solved per state.
Friction terms are those of eq. 2.13 under ``params.friction`` (``dynamics.friction_forces``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from omni3_gym.params import RobotParams
from omni3_gym.reference.dynamics import friction_forces

WHEEL_ANGLES = np.radians([60.0, 180.0, 300.0])


def _perp(v: np.ndarray) -> np.ndarray:
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def newton_euler_accelerations(
    params: RobotParams, pose: ArrayLike, velocity: ArrayLike, torque: ArrayLike
) -> np.ndarray:
    """All six accelerations (..., 6) = [psi_ddot (3), x_ddot, y_ddot, theta_ddot], and nothing else."""
    pose = np.asarray(pose, dtype=np.float64)
    velocity = np.asarray(velocity, dtype=np.float64)
    torque = np.asarray(torque, dtype=np.float64)
    shape = np.broadcast_shapes(pose.shape, velocity.shape, torque.shape)[:-1]
    pose, velocity, torque = (np.broadcast_to(a, shape + (3,)) for a in (pose, velocity, torque))
    r, L, I1 = params.r, params.L, params.I1
    m, iz = params.total_mass, params.yaw_inertia
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    p = L * np.stack([np.cos(WHEEL_ANGLES), np.sin(WHEEL_ANGLES)], axis=-1)  # (3, 2) body frame
    d = np.stack([np.sin(WHEEL_ANGLES), -np.cos(WHEEL_ANGLES)], axis=-1)

    def rotate(v: np.ndarray) -> np.ndarray:  # (3, 2) body -> (..., 3, 2) world
        return np.stack(
            [c[..., None] * v[:, 0] - s[..., None] * v[:, 1], s[..., None] * v[:, 0] + c[..., None] * v[:, 1]], axis=-1
        )

    u, w = rotate(d), rotate(p)
    w_perp = _perp(w)
    omega = velocity[..., 2, None]
    v = velocity[..., None, :2]
    Q = friction_forces(params, pose, velocity)
    F1, F2 = Q[..., :3], Q[..., 3:]
    lever = w[..., 0] * u[..., 1] - w[..., 1] * u[..., 0]  # w_i × u_i

    system = np.zeros(shape + (6, 6))
    rhs = np.zeros(shape + (6,))
    # body: m a - sum f_i u_i = F_xy ; Iz theta_ddot - sum f_i (w_i × u_i) = F_theta
    system[..., 0, 0] = m
    system[..., 1, 1] = m
    system[..., 2, 2] = iz
    system[..., 0, 3:] = -u[..., 0]
    system[..., 1, 3:] = -u[..., 1]
    system[..., 2, 3:] = -lever
    rhs[..., :3] = F2
    # wheels: u . a + (u . w_perp) theta_ddot + (r² / I1) f
    #           = r (tau + F1) / I1 + omega² u . w - omega u_perp . (v + omega w_perp)
    system[..., 3:, 0] = u[..., 0]
    system[..., 3:, 1] = u[..., 1]
    system[..., 3:, 2] = np.sum(u * w_perp, axis=-1)
    system[..., 3:, 3:] = np.eye(3) * (r * r / I1)
    centripetal = omega**2 * np.sum(u * w, axis=-1)
    transport = omega * np.sum(_perp(u) * (v + omega[..., None] * w_perp), axis=-1)
    rhs[..., 3:] = r * (torque + F1) / I1 + centripetal - transport
    solution = np.linalg.solve(system, rhs[..., None])[..., 0]
    traction = solution[..., 3:]
    psi_ddot = (torque + F1 - r * traction) / I1  # wheel spin
    return np.concatenate([psi_ddot, solution[..., :3]], axis=-1)
