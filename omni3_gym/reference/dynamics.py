"""The robot's dynamics (eq. 2.12-2.15), batched NumPy functions.

Coordinates: q = [psi1, psi2, psi3, x, y, theta] (eq. 2.12), q1 = wheel angles,
q2 = pose. All functions take arrays with a leading batch shape ``...``:
``pose`` (..., 3) = (x m, y m, theta rad), ``velocity`` (..., 3) world frame
(m/s, m/s, rad/s), ``torque`` (..., 3) hub-motor torques in N·m, and return
world-frame accelerations (..., 3) in m/s², m/s², rad/s².

Torques act on the wheel coordinates: ``B = [I3, 0]^T``, as eq. 2.15 adds them
to F1 (eq. 2.12's printed ``B = [0, I3]^T`` would put them on x, y, theta).

The same closed form is compiled in ``physics.rigid`` for the simulator; this module
is the readable reference and the oracle the tests hold it against.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from omni3_gym.params import RobotParams
from omni3_gym.reference import rosenberg
from omni3_gym.reference.kinematics import world_jacobian, world_jacobian_rate
from omni3_gym.shapes import triples

_ISOTROPIC = {"coulomb_isotropic", "tanh_isotropic", "implicit_isotropic"}
_TANH = {"tanh", "tanh_isotropic"}


def mass_matrix(params: RobotParams) -> np.ndarray:
    """M of eq. 2.12, shape (6, 6), diag(I1, I1, I1, m, m, Iz)."""
    m, iz = params.total_mass, params.yaw_inertia
    return np.diag([params.I1, params.I1, params.I1, m, m, iz])


def input_matrix() -> np.ndarray:
    """B, shape (6, 3): torques on the wheel coordinates (eq. 2.15; see module docstring)."""
    return np.vstack([np.eye(3), np.zeros((3, 3))])


def constraint(params: RobotParams, pose: ArrayLike, velocity: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """A (..., 3, 6) and b (..., 3) of the second-order constraint ``A q_ddot = b`` (eq. 2.14)."""
    return _constraint(params, *triples(pose=pose, velocity=velocity))


# the public functions check their arguments once (``shapes.triples``); these take them checked


def _constraint(params: RobotParams, pose: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    theta = pose[..., 2]
    jac = world_jacobian(theta, params.L)
    A = np.concatenate([np.broadcast_to(-params.r * np.eye(3), jac.shape), jac], axis=-1)  # eq. 2.14 (1)
    b = -(world_jacobian_rate(theta, velocity[..., 2], params.L) @ velocity[..., None])[..., 0]  # eq. 2.14 (2)
    return A, b


def wheel_rates(params: RobotParams, pose: ArrayLike, velocity: ArrayLike) -> np.ndarray:
    """psi_dot (..., 3) in rad/s, from ``r psi_dot = J(theta) q2_dot`` (eq. 2.7)."""
    return _wheel_rates(params, *triples(pose=pose, velocity=velocity))


def _wheel_rates(params: RobotParams, pose: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    return (world_jacobian(pose[..., 2], params.L) @ velocity[..., None])[..., 0] / params.r


def _sign_law(params: RobotParams, sliding_speed: np.ndarray) -> np.ndarray:
    if params.friction in _TANH:
        return np.tanh(sliding_speed / params.friction_velocity)
    return np.sign(sliding_speed)


def friction_forces(params: RobotParams, pose: ArrayLike, velocity: ArrayLike) -> np.ndarray:
    """Generalised friction forces Q (..., 6) of eq. 2.13 under ``params.friction``.

    Order as q: three wheel torques (N·m), then x, y forces (N) and yaw torque (N·m).
    ``coulomb`` is eq. 2.13 as written (sgn per world axis). The implicit models
    return the same sliding law; their sticking is resolved by the stepper.
    """
    return _friction_forces(params, *triples(pose=pose, velocity=velocity))


def _friction_forces(params: RobotParams, pose: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    shape = np.broadcast_shapes(pose.shape, velocity.shape)
    Q = np.zeros(shape[:-1] + (6,))
    if params.friction == "none":
        return Q
    psi_dot = _wheel_rates(params, pose, velocity)
    Q[..., :3] = -params.f1 * _sign_law(params, params.r * psi_dot)  # eq. 2.13, wheels
    if params.friction == "implicit_limit_surface":
        # the sliding wrench, normal to the limit surface along the twist
        f2_sq, f3_sq = params.f2**2, params.f3**2
        scale = np.sqrt(f2_sq * (velocity[..., 0] ** 2 + velocity[..., 1] ** 2) + f3_sq * velocity[..., 2] ** 2)
        inverse = np.where(scale > 0.0, 1.0 / np.where(scale > 0.0, scale, 1.0), 0.0)
        Q[..., 3:5] = -f2_sq * velocity[..., :2] * inverse[..., None]
        Q[..., 5] = -f3_sq * velocity[..., 2] * inverse
        return Q
    if params.friction in _ISOTROPIC:
        speed = np.hypot(velocity[..., 0], velocity[..., 1])
        scale = np.tanh(speed / params.friction_velocity) if params.friction in _TANH else (speed > 0.0) * 1.0
        unit = velocity[..., :2] / np.where(speed > 0.0, speed, 1.0)[..., None]
        Q[..., 3:5] = -params.f2 * scale[..., None] * unit
    else:
        Q[..., 3:5] = -params.f2 * _sign_law(params, velocity[..., :2])  # eq. 2.13, x and y
    Q[..., 5] = -params.f3 * _sign_law(params, params.L * velocity[..., 2])  # eq. 2.13, yaw
    return Q


def forward_dynamics(params: RobotParams, pose: ArrayLike, velocity: ArrayLike, torque: ArrayLike) -> np.ndarray:
    """World accelerations (..., 3) by the closed form of eq. 2.15.

    ``X q2dd = F2 + (3 I1 / 2 r²) theta_dot [-y_dot, x_dot, 0] + J^T (tau + F1) / r``
    with X constant diagonal (``RobotParams.reduced_inertia``). The middle term is the
    wheels' spin inertia coupling translation and yaw; it is perpendicular to the
    velocity and does no work.
    """
    pose, velocity, torque = triples(pose=pose, velocity=velocity, torque=torque)
    Q = _friction_forces(params, pose, velocity)
    jac = world_jacobian(pose[..., 2], params.L)
    wheel = (np.swapaxes(jac, -1, -2) @ (torque + Q[..., :3])[..., None])[..., 0] / params.r  # -K^T (F1 + tau)
    coupling = (
        params.coupling_inertia
        * velocity[..., 2, None]
        * np.stack([-velocity[..., 1], velocity[..., 0], np.zeros_like(velocity[..., 0])], axis=-1)
    )  # K^T M11 A1^-1 b, eq. 2.15
    return (Q[..., 3:] + coupling + wheel) / params.reduced_inertia  # eq. 2.15, q2 line


def wheel_accelerations(
    params: RobotParams, pose: ArrayLike, velocity: ArrayLike, acceleration: ArrayLike
) -> np.ndarray:
    """psi_ddot (..., 3) rad/s² from the q1 line of eq. 2.15: ``A1^-1 b - K q2dd``."""
    pose, velocity, acceleration = triples(pose=pose, velocity=velocity, acceleration=acceleration)
    theta = pose[..., 2]
    jac_dot = world_jacobian_rate(theta, velocity[..., 2], params.L)
    jac = world_jacobian(theta, params.L)
    return ((jac_dot @ velocity[..., None]) + (jac @ acceleration[..., None]))[..., 0] / params.r


def forward_dynamics_rosenberg(
    params: RobotParams, pose: ArrayLike, velocity: ArrayLike, torque: ArrayLike
) -> np.ndarray:
    """All six accelerations (..., 6) = [psi_ddot, q2_ddot] through the generic theorem 2.1."""
    pose, velocity, torque = triples(pose=pose, velocity=velocity, torque=torque)
    A, b = _constraint(params, pose, velocity)
    F = _friction_forces(params, pose, velocity) + (input_matrix() @ torque[..., None])[..., 0]  # eq. 2.12
    return rosenberg.embed(mass_matrix(params), A, b, F, l=3)  # eq. 2.15


def forward_dynamics_kkt(params: RobotParams, pose: ArrayLike, velocity: ArrayLike, torque: ArrayLike) -> np.ndarray:
    """All six accelerations (..., 6) by a Lagrange-multiplier solve of the 6-coordinate system."""
    pose, velocity, torque = triples(pose=pose, velocity=velocity, torque=torque)
    A, b = _constraint(params, pose, velocity)
    F = _friction_forces(params, pose, velocity) + (input_matrix() @ torque[..., None])[..., 0]
    return rosenberg.lagrange_multiplier_solve(mass_matrix(params), A, b, F)


def inverse_dynamics(params: RobotParams, pose: ArrayLike, velocity: ArrayLike, acceleration: ArrayLike) -> np.ndarray:
    """Wheel torques (..., 3) N·m that produce ``acceleration`` (..., 3): eq. 2.15 solved for tau.

    ``tau = r J^-T (X q2dd - F2 - coupling) - F1``, with friction by ``params.friction``
    (its sliding law at the given velocity). No torque limit is applied.
    """
    pose, velocity, acceleration = triples(pose=pose, velocity=velocity, acceleration=acceleration)
    Q = _friction_forces(params, pose, velocity)
    coupling = (
        params.coupling_inertia
        * velocity[..., 2, None]
        * np.stack([-velocity[..., 1], velocity[..., 0], np.zeros_like(velocity[..., 0])], axis=-1)
    )
    generalized = params.reduced_inertia * acceleration - Q[..., 3:] - coupling
    jac = world_jacobian(pose[..., 2], params.L)
    # J^-T = J (J^T J)^-1 = J diag(2/3, 2/3, 1/(3 L²)) since J^T J = diag(3/2, 3/2, 3 L²)
    scaled = generalized * np.array([2.0 / 3.0, 2.0 / 3.0, 1.0 / (3.0 * params.L**2)])
    return params.r * (jac @ scaled[..., None])[..., 0] - Q[..., :3]


def kinetic_energy(params: RobotParams, pose: ArrayLike, velocity: ArrayLike) -> np.ndarray:
    """T = 1/2 q_dot^T M q_dot over all six coordinates, J, shape (...)."""
    pose, velocity = triples(pose=pose, velocity=velocity)
    psi_dot = _wheel_rates(params, pose, velocity)
    return 0.5 * (
        params.total_mass * (velocity[..., 0] ** 2 + velocity[..., 1] ** 2)
        + params.yaw_inertia * velocity[..., 2] ** 2
        + params.I1 * np.sum(psi_dot**2, axis=-1)
    )
