"""The step of ``Simulator`` in plain NumPy over a batch (ideal drive): the reference the compiled
kernels are tested against, and the benchmark's baseline."""

from __future__ import annotations

import numpy as np

from omni3_gym.params import IMPLICIT_FRICTION, RobotParams
from omni3_gym.physics.simulator import POSE, VELOCITY, WHEEL_ANGLE, Simulator
from omni3_gym.reference.dynamics import forward_dynamics
from omni3_gym.reference.kinematics import world_jacobian


def implicit_friction_numpy(
    params: RobotParams, theta: np.ndarray, velocity: np.ndarray, h: float, iterations: int
) -> np.ndarray:
    """NumPy twin of ``friction.implicit_friction``: velocity (N, 3) after one substep's friction impulses."""
    jac = world_jacobian(theta, params.L) / params.r  # (N, 3, 3) wheel rows
    x = params.reduced_inertia
    inv_x = 1.0 / x
    n = velocity.shape[0]
    rows = np.concatenate([jac, np.broadcast_to(np.eye(3), (n, 3, 3))], axis=1)  # (N, 6, 3)
    bounds = h * np.array([params.f1] * 3 + [params.f2] * 2 + [params.f3])
    diag = np.einsum("nkj,j,nkj->nk", rows, inv_x, rows)
    isotropic = params.friction == "implicit_isotropic"
    limit_surface = params.friction == "implicit_limit_surface"
    lam = np.zeros((n, 6))
    v = velocity.copy()
    for _ in range(iterations):
        for k in range(6):
            if limit_surface and k >= 3:
                if k == 3:
                    free = v - inv_x * lam[:, 3:]
                    lam[:, 3:] = limit_surface_impulse_numpy(free, x[0], x[2], bounds[3], bounds[5])
                    v = free + inv_x * lam[:, 3:]
                continue
            if isotropic and k == 4:
                continue
            if isotropic and k == 3:
                p = lam[:, 3:5] - v[:, :2] * x[0]
                norm = np.linalg.norm(p, axis=1, keepdims=True)
                p = np.where(norm > bounds[3], p * bounds[3] / np.where(norm > 0, norm, 1.0), p)
                v[:, :2] += inv_x[0] * (p - lam[:, 3:5])
                lam[:, 3:5] = p
                continue
            vk = np.einsum("nj,nj->n", rows[:, k], v)
            new = np.clip(lam[:, k] - vk / diag[:, k], -bounds[k], bounds[k])
            v += inv_x * rows[:, k] * (new - lam[:, k])[:, None]
            lam[:, k] = new
    return v


def limit_surface_impulse_numpy(
    free: np.ndarray, mass: float, inertia: float, move_bound: float, yaw_bound: float
) -> np.ndarray:
    """NumPy twin of ``friction.limit_surface_impulse`` for a batch of velocities ``free`` (N, 3), found
    by bisection on its ``kappa`` rather than Newton's method: impulses (N, 3)."""
    metric = np.array([mass, mass, inertia])
    bound_sq = np.array([move_bound, move_bound, yaw_bound]) ** 2
    stop = -metric * free
    with np.errstate(divide="ignore", invalid="ignore"):
        inside = np.nansum(np.where(bound_sq > 0, stop**2 / bound_sq, np.where(stop != 0, np.inf, 0.0)), axis=1) <= 1.0
    reach = bound_sq / metric

    def excess(kappa: np.ndarray) -> np.ndarray:
        return np.sum(bound_sq * free**2 / (kappa[:, None] + reach) ** 2, axis=1) - 1.0

    low = np.zeros(len(free))
    high = np.sqrt(np.sum(bound_sq * free**2, axis=1)) + 1.0
    for _ in range(200):
        middle = 0.5 * (low + high)
        above = excess(middle) > 0.0
        low, high = np.where(above, middle, low), np.where(above, high, middle)
    kappa = 0.5 * (low + high)
    with np.errstate(divide="ignore", invalid="ignore"):
        sliding = np.where(bound_sq > 0, -bound_sq * free / (kappa[:, None] + reach), 0.0)
    return np.where(inside[:, None], stop, sliding)


def step_numpy(sim: Simulator, state: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """The step of ``Simulator.step`` in plain NumPy over a batch (N, 9); no validation."""
    params = sim.params
    smooth = params if params.friction not in IMPLICIT_FRICTION else params.replace(friction="none")
    h = sim.substep
    s = state.copy()

    def derivative(q: np.ndarray) -> np.ndarray:
        out = np.empty_like(q)
        out[:, POSE] = q[:, VELOCITY]
        out[:, VELOCITY] = forward_dynamics(smooth, q[:, POSE], q[:, VELOCITY], torque)
        out[:, WHEEL_ANGLE] = sim.wheel_speeds(q)
        return out

    for _ in range(sim.substeps):
        if sim.integrator == "rk4":
            k1 = derivative(s)
            k2 = derivative(s + 0.5 * h * k1)
            k3 = derivative(s + 0.5 * h * k2)
            k4 = derivative(s + h * k3)
            s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            if smooth is not params:
                v_new = implicit_friction_numpy(params, s[:, 2], s[:, VELOCITY], h, sim.friction_iterations)
                dv = v_new - s[:, VELOCITY]
                s[:, POSE] += 0.5 * h * dv
                s[:, WHEEL_ANGLE] += 0.5 * h * (world_jacobian(s[:, 2], params.L) @ dv[:, :, None])[:, :, 0] / params.r
                s[:, VELOCITY] = v_new
        else:
            s[:, VELOCITY] += h * forward_dynamics(smooth, s[:, POSE], s[:, VELOCITY], torque)
            if smooth is not params:
                s[:, VELOCITY] = implicit_friction_numpy(params, s[:, 2], s[:, VELOCITY], h, sim.friction_iterations)
            s[:, POSE] += h * s[:, VELOCITY]
            s[:, WHEEL_ANGLE] += h * sim.wheel_speeds(s)
    return s
