"""Batched time stepping of the robot: pose, velocity and wheel angles under held torques.

State layout, shape (..., 9), float64::

    [x, y, theta, x_dot, y_dot, theta_dot, psi1, psi2, psi3]
     m  m  rad    m/s    m/s    rad/s      rad   rad   rad

Wheel speeds are not state: they follow from the pose velocity by eq. 2.7, so
the constraint ``r psi_dot = J q2_dot`` holds exactly at every step; the wheel
angles are integrated alongside by the same integrator.

One call of ``Simulator.step`` advances by the control period ``dt``, split into
``substeps`` equal substeps, with the torques held (zero-order hold).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from omni3_gym import kernels
from omni3_gym.dynamics import forward_dynamics
from omni3_gym.kinematics import world_jacobian
from omni3_gym.params import RobotParams, as_robot_params

STATE_SIZE = 9
POSE = slice(0, 3)
VELOCITY = slice(3, 6)
WHEEL_ANGLE = slice(6, 9)

DEFAULT_DT = 0.02
DEFAULT_SUBSTEPS = 2
DEFAULT_INTEGRATOR = "rk4"
DEFAULT_FRICTION_ITERATIONS = 16

_STATE_NAMES = ("x", "y", "theta", "x_dot", "y_dot", "theta_dot", "psi1", "psi2", "psi3")


def make_state(pose: ArrayLike, velocity: ArrayLike | None = None, wheel_angle: ArrayLike | None = None) -> np.ndarray:
    """Pack pose (..., 3), velocity (..., 3) and wheel angles (..., 3) into a state (..., 9)."""
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape[-1:] != (3,):
        raise ValueError(f"pose must have shape (..., 3), got {pose.shape}")
    velocity = np.zeros_like(pose) if velocity is None else np.asarray(velocity, dtype=np.float64)
    wheel_angle = np.zeros_like(pose) if wheel_angle is None else np.asarray(wheel_angle, dtype=np.float64)
    shape = np.broadcast_shapes(pose.shape, velocity.shape, wheel_angle.shape)
    out = np.empty(shape[:-1] + (STATE_SIZE,))
    out[..., POSE] = pose
    out[..., VELOCITY] = velocity
    out[..., WHEEL_ANGLE] = wheel_angle
    return out


@dataclass(frozen=True)
class Simulator:
    """Steps batches of robots; holds no state of its own.

    Args:
        robot: ``RobotParams``, a mapping of its fields, or a preset name.
        dt: control period in s (torque held over it).
        substeps: integration substeps per control period.
        integrator: ``"rk4"`` (4th order) or ``"semi_implicit_euler"`` (1st order, symplectic).
        friction_iterations: projected Gauss-Seidel sweeps of the implicit friction models.
    """

    robot: Any = None
    dt: float = DEFAULT_DT
    substeps: int = DEFAULT_SUBSTEPS
    integrator: str = DEFAULT_INTEGRATOR
    friction_iterations: int = DEFAULT_FRICTION_ITERATIONS
    params: RobotParams = field(init=False, repr=False)
    _kp: np.ndarray = field(init=False, repr=False, compare=False)
    _kernel_args: tuple = field(init=False, repr=False, compare=False)
    _active_cache: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", as_robot_params(self.robot))
        object.__setattr__(self, "robot", self.params)
        if (
            isinstance(self.dt, bool)
            or not isinstance(self.dt, (int, float))
            or not np.isfinite(self.dt)
            or self.dt <= 0
        ):
            raise ValueError(f"dt must be a finite number > 0 (seconds), got {self.dt!r}")
        object.__setattr__(self, "dt", float(self.dt))
        for name in ("substeps", "friction_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.integrator not in kernels.INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(kernels.INTEGRATORS)}, got {self.integrator!r}")
        object.__setattr__(self, "_kp", self.params.kernel_array())
        kernel_args = (
            self._kp,
            self.params.friction_code,
            kernels.INTEGRATORS[self.integrator],
            self.dt / self.substeps,
            self.substeps,
            self.friction_iterations,
        )
        object.__setattr__(self, "_kernel_args", kernel_args)

    def _all_active(self, n: int) -> np.ndarray:
        cache = self._active_cache
        if n not in cache:
            cache[n] = np.ones(n, dtype=bool)
        return cache[n]

    @property
    def substep(self) -> float:
        """Integration step h = dt / substeps, s."""
        return self.dt / self.substeps

    def step_inplace(self, state: np.ndarray, torque: np.ndarray, active: np.ndarray | None = None) -> None:
        """Advance ``state`` (N, 9) float64 C-contiguous in place by dt under ``torque`` (N, 3) N·m.

        ``active`` (N,) bool, if given, selects the rows to step; the others are left as they are.

        Raises ``ValueError`` naming the robot and entry for a non-finite torque,
        a torque beyond ``tau_max``, a non-finite state, or a step whose result
        would not be finite (state then partly advanced: use ``step`` to keep it).
        """
        if active is None:
            active = self._all_active(state.shape[0])
        status, index = kernels.step_batch(*self._kernel_args, state, torque, active)  # type: ignore[call-arg]
        if status != kernels.OK:
            self._raise(status, index, state, torque)

    def step(self, state: ArrayLike, torque: ArrayLike) -> np.ndarray:
        """Pure step: new state (..., 9) after dt from ``state`` (..., 9) under ``torque`` (..., 3) N·m."""
        state = np.asarray(state, dtype=np.float64)
        torque = np.asarray(torque, dtype=np.float64)
        if state.shape[-1:] != (STATE_SIZE,):
            raise ValueError(f"state must have shape (..., {STATE_SIZE}), got {state.shape}")
        if torque.shape[-1:] != (3,):
            raise ValueError(f"torque must have shape (..., 3), got {torque.shape}")
        shape = np.broadcast_shapes(state.shape[:-1], torque.shape[:-1])
        new = np.ascontiguousarray(np.broadcast_to(state, shape + (STATE_SIZE,)).reshape(-1, STATE_SIZE)).copy()
        flat_torque = np.ascontiguousarray(np.broadcast_to(torque, shape + (3,)).reshape(-1, 3))
        self.step_inplace(new, flat_torque)
        return new.reshape(shape + (STATE_SIZE,))

    def rollout(self, state: ArrayLike, torques: ArrayLike) -> np.ndarray:
        """States (T + 1, ..., 9) from ``state`` (..., 9) under ``torques`` (T, ..., 3), one per dt."""
        torques = np.asarray(torques, dtype=np.float64)
        out = [np.asarray(state, dtype=np.float64)]
        for torque in torques:
            out.append(self.step(out[-1], torque))
        return np.stack(out)

    def wheel_speeds(self, state: ArrayLike) -> np.ndarray:
        """psi_dot (..., 3) rad/s of states (..., 9), eq. 2.7."""
        state = np.asarray(state, dtype=np.float64)
        jac = world_jacobian(state[..., 2], self.params.L)
        return (jac @ state[..., VELOCITY, None])[..., 0] / self.params.r

    def _raise(self, status: int, index: int, state: np.ndarray, torque: np.ndarray) -> None:
        if status in (kernels.BAD_TORQUE, kernels.TORQUE_LIMIT):
            robot, wheel = divmod(index, 3)
            value = float(torque[robot, wheel])
            if status == kernels.BAD_TORQUE:
                raise ValueError(
                    f"torque[{robot}, {wheel}] (wheel {wheel + 1} of robot {robot}) is not finite: {value!r}"
                )
            raise ValueError(
                f"torque[{robot}, {wheel}] = {value!r} N·m exceeds tau_max = {self.params.tau_max} N·m "
                f"(wheel {wheel + 1} of robot {robot}); clip it before stepping"
            )
        robot, entry = divmod(index, STATE_SIZE)
        if status == kernels.BAD_STATE:
            raise ValueError(
                f"state[{robot}, {entry}] ({_STATE_NAMES[entry]} of robot {robot}) is not finite: "
                f"{float(state[robot, entry])!r}"
            )
        raise ValueError(
            f"the step of robot {robot} produced a non-finite {_STATE_NAMES[entry]}; "
            f"the state or torque is outside what the integrator can follow at dt={self.dt}, substeps={self.substeps}"
        )

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Simulator:
        return cls(**dict(values))


# --- plain NumPy implementation of the same step (reference and benchmark baseline) ---


def implicit_friction_numpy(
    params: RobotParams, theta: np.ndarray, velocity: np.ndarray, h: float, iterations: int
) -> np.ndarray:
    """NumPy twin of ``kernels.implicit_friction``: velocity (N, 3) after one substep's friction impulses."""
    jac = world_jacobian(theta, params.L) / params.r  # (N, 3, 3) wheel rows
    x = params.reduced_inertia
    inv_x = 1.0 / x
    n = velocity.shape[0]
    rows = np.concatenate([jac, np.broadcast_to(np.eye(3), (n, 3, 3))], axis=1)  # (N, 6, 3)
    bounds = h * np.array([params.f1] * 3 + [params.f2] * 2 + [params.f3])
    diag = np.einsum("nkj,j,nkj->nk", rows, inv_x, rows)
    isotropic = params.friction == "implicit_isotropic"
    lam = np.zeros((n, 6))
    v = velocity.copy()
    for _ in range(iterations):
        for k in range(6):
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


def step_numpy(sim: Simulator, state: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """The step of ``Simulator.step`` in plain NumPy over a batch (N, 9); no validation."""
    params = sim.params
    smooth = params if params.friction not in ("implicit", "implicit_isotropic") else params.replace(friction="none")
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
