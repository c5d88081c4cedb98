"""Model-based baseline: computed-torque (inverse-dynamics) control on the same Rosenberg model.

A desired acceleration comes from a PD law on the pose error plus feed-forward of
the reference; ``dynamics.inverse_dynamics`` (eq. 2.15 solved for tau) maps it to
wheel torques, with friction compensated at the *reference* velocity through the
smooth ``tanh`` law of the plant's friction (the reference, not the measured
velocity, so that compensation does not flip sign as the robot stops); the
torques are then scaled down uniformly, if needed, to respect ``tau_max``.

The functions are batched over robots; ``BaselinePolicy`` acts on an environment
through the same action interface as a trained policy (``predict``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from omni3_gym.dynamics import inverse_dynamics
from omni3_gym.params import RobotParams


@dataclass(frozen=True)
class PoseGains:
    """PD gains of the go-to-pose law: velocity command ``(kp/kd) e`` saturated, then ``a = kd (v_cmd - v)``."""

    kp: float = 6.0  # 1/s², position
    kd: float = 4.0  # 1/s, velocity
    max_speed: float = 1.0  # m/s, saturation of the commanded speed
    kp_heading: float = 30.0  # 1/s²
    kd_heading: float = 10.0  # 1/s
    max_yaw_rate: float = 4.0  # rad/s


@dataclass(frozen=True)
class PathGains:
    """PD gains of the path-following law around the moving reference point."""

    kp: float = 64.0  # 1/s², cross-track position
    kd: float = 16.0  # 1/s, velocity error against the reference velocity
    kp_heading: float = 64.0  # 1/s²
    kd_heading: float = 16.0  # 1/s
    curvature_window: int = 3  # segments on either side averaged for the curvature feed-forward


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _compensating_model(params: RobotParams) -> RobotParams:
    isotropic = params.friction.endswith("isotropic")
    if params.friction == "none":
        return params
    return params.replace(friction="tanh_isotropic" if isotropic else "tanh")


def torques_for(
    params: RobotParams,
    pose: np.ndarray,
    velocity: np.ndarray,
    acceleration: np.ndarray,
    reference_velocity: np.ndarray,
) -> np.ndarray:
    """Wheel torques (N, 3) N·m for desired accelerations (N, 3), scaled to respect ``tau_max``.

    Inertial and coupling terms use the measured velocity; friction is compensated at the reference velocity.
    """
    model = _compensating_model(params)
    # eq. 2.15 at the measured state, without friction, plus friction at the reference
    frictionless = params.replace(friction="none")
    torque = inverse_dynamics(frictionless, pose, velocity, acceleration)
    if params.friction != "none":
        friction_torque = inverse_dynamics(model, pose, reference_velocity, np.zeros_like(acceleration))
        friction_torque -= inverse_dynamics(frictionless, pose, reference_velocity, np.zeros_like(acceleration))
        torque = torque + friction_torque
    peak = np.max(np.abs(torque), axis=-1, keepdims=True)
    return torque * np.minimum(1.0, params.tau_max / np.maximum(peak, 1e-300))


def go_to_pose_torque(
    params: RobotParams, state: np.ndarray, goal: np.ndarray, gains: PoseGains = PoseGains()
) -> np.ndarray:
    """Torques (N, 3) that drive robots in ``state`` (N, 9) to ``goal`` poses (N, 3) and stop them there."""
    pose, velocity = state[:, :3], state[:, 3:6]
    error = goal[:, :2] - pose[:, :2]
    command = gains.kp / gains.kd * error
    speed = np.linalg.norm(command, axis=-1, keepdims=True)
    command *= np.minimum(1.0, gains.max_speed / np.maximum(speed, 1e-300))
    heading_error = _wrap(goal[:, 2] - pose[:, 2])
    yaw_command = np.clip(gains.kp_heading / gains.kd_heading * heading_error, -gains.max_yaw_rate, gains.max_yaw_rate)
    reference = np.concatenate([command, yaw_command[:, None]], axis=-1)
    acceleration = np.empty_like(reference)
    acceleration[:, :2] = gains.kd * (command - velocity[:, :2])
    acceleration[:, 2] = gains.kd_heading * (yaw_command - velocity[:, 2])
    return torques_for(params, pose, velocity, acceleration, reference)


def path_reference(path: np.ndarray, index: np.ndarray, position: np.ndarray, window: int) -> dict[str, np.ndarray]:
    """Closest point, unit tangent and signed curvature of closed polylines ``path`` (N, P, 2) near ``index`` (N,)."""
    n, p = path.shape[:2]
    rows = np.arange(n)
    best = np.full(n, np.inf)
    point = np.zeros((n, 2))
    segment = index.copy()
    for offset in (-1, 0, 1):
        j = (index + offset) % p
        a, b = path[rows, j], path[rows, (j + 1) % p]
        d = b - a
        t = np.clip(np.einsum("ni,ni->n", position - a, d) / np.einsum("ni,ni->n", d, d), 0.0, 1.0)
        q = a + t[:, None] * d
        dist = np.linalg.norm(position - q, axis=-1)
        better = dist < best
        best = np.where(better, dist, best)
        point = np.where(better[:, None], q, point)
        segment = np.where(better, j, segment)
    angles = []
    for offset in range(-window, window + 2):
        j = (segment + offset) % p
        d = path[rows, (j + 1) % p] - path[rows, j]
        angles.append(np.arctan2(d[:, 1], d[:, 0]))
    heading = np.unwrap(np.stack(angles, axis=1), axis=1)
    spacing = np.linalg.norm(path[rows, (segment + 1) % p] - path[rows, segment], axis=-1)
    curvature = (heading[:, -1] - heading[:, 0]) / ((2 * window + 1) * spacing)
    tangent_angle = heading[:, window]
    tangent = np.stack([np.cos(tangent_angle), np.sin(tangent_angle)], axis=-1)
    return {"point": point, "tangent": tangent, "curvature": curvature, "heading": tangent_angle}


def path_following_torque(
    params: RobotParams,
    state: np.ndarray,
    path: np.ndarray,
    index: np.ndarray,
    speed: np.ndarray,
    gains: PathGains = PathGains(),
) -> np.ndarray:
    """Torques (N, 3) that track closed paths (N, P, 2) at ``speed`` (N,) m/s, facing along the tangent."""
    pose, velocity = state[:, :3], state[:, 3:6]
    ref = path_reference(path, index, pose[:, :2], gains.curvature_window)
    tangent, kappa = ref["tangent"], ref["curvature"]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=-1)
    v_ref = speed[:, None] * tangent
    yaw_rate_ref = speed * kappa
    reference = np.concatenate([v_ref, yaw_rate_ref[:, None]], axis=-1)
    acceleration = np.empty_like(reference)
    acceleration[:, :2] = (
        (speed**2 * kappa)[:, None] * normal  # centripetal feed-forward of the reference motion
        + gains.kp * (ref["point"] - pose[:, :2])
        + gains.kd * (v_ref - velocity[:, :2])
    )
    acceleration[:, 2] = gains.kp_heading * _wrap(ref["heading"] - pose[:, 2]) + gains.kd_heading * (
        yaw_rate_ref - velocity[:, 2]
    )
    return torques_for(params, pose, velocity, acceleration, reference)


class BaselinePolicy:
    """The computed-torque controller as a policy of a (single or vector) omni3_gym environment.

    ``predict(obs)`` returns actions ``torque / tau_max`` in [-1, 1] for the environment's
    current state, read from the environment (the controller is model-based: it uses the
    true state, as a state-feedback controller on a real robot would use its estimator).
    Same call shape as SB3's ``model.predict``.
    """

    def __init__(self, env: Any, pose_gains: PoseGains = PoseGains(), path_gains: PathGains = PathGains()) -> None:
        self.env = env.unwrapped
        self.pose_gains = pose_gains
        self.path_gains = path_gains
        task = self.env.task.name
        if task not in ("go_to_pose", "go_to_pose_goal", "path_following"):
            raise ValueError(f"no baseline for task {task!r}")
        self.task = task

    def actions(self) -> np.ndarray:
        batch = self.env.batch
        params = self.env.params
        if self.task == "path_following":
            b = batch.buffers
            torque = path_following_torque(params, batch.state, b["path"], b["index"], b["speed_ref"], self.path_gains)
        else:
            torque = go_to_pose_torque(params, batch.state, batch.buffers["goal"], self.pose_gains)
        return (torque / params.tau_max).astype(np.float32)

    def predict(
        self, observation: Any = None, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ):
        actions = self.actions()
        single = getattr(self.env, "num_envs", None) is None
        return (actions[0] if single else actions), None
