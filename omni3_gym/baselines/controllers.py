"""Model-based baseline: computed-torque (inverse-dynamics) control on the same Rosenberg model.

A desired acceleration comes from a PD law on the pose error plus feed-forward of
the reference; ``dynamics.inverse_dynamics`` (eq. 2.15 solved for tau) maps it to
wheel torques, with friction compensated at the *reference* velocity through the
smooth ``tanh`` law of the plant's friction (the reference, not the measured
velocity, so that compensation does not flip sign as the robot stops); the
torques are then scaled down uniformly, if needed, to respect ``tau_max``.

The functions are batched over robots; ``BaselinePolicy`` acts on an environment
through the same action interface as a trained policy (``predict``), for every drive:
torques for ``ideal``; for ``dc_motor`` the voltages that give those torques through the
motor model at the measured wheel speeds; for the velocity drives the reference velocity
itself (body twist, or its wheel speeds by eq. 2.4), which the drive's own PI loops track.
In navigation the pose to reach is the next waypoint of a grid planner (``planner``) at the robot's
own heading. It uses the nominal model, not each robot's randomised parameters, unless
``model="robot"`` asks for each robot's own row.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from omni3_gym.params import (
    COLUMN_GROUP,
    Col,
    DCMotorParams,
    RobotParams,
    SpeedControllerParams,
    _validate_numbers,
    as_parameters,
    is_real_number,
)
from omni3_gym.reference.dynamics import inverse_dynamics
from omni3_gym.reference.kinematics import wheel_speeds, wheel_speeds_from_body, world_to_body


@dataclass(frozen=True)
class PoseGains:
    """PD gains of the go-to-pose law: velocity command ``(kp/kd) e`` saturated, then ``a = kd (v_cmd - v)``."""

    kp: float = 6.0  # 1/s², position
    kd: float = 4.0  # 1/s, velocity
    max_speed: float = 1.0  # m/s, saturation of the commanded speed
    kp_heading: float = 30.0  # 1/s²
    kd_heading: float = 10.0  # 1/s
    max_yaw_rate: float = 4.0  # rad/s

    def __post_init__(self) -> None:
        _validate_numbers(self, ("kd", "max_speed", "kd_heading", "max_yaw_rate"), ("kp", "kp_heading"))


@dataclass(frozen=True)
class PathGains:
    """PD gains of the path-following law around the moving reference point."""

    kp: float = 64.0  # 1/s², cross-track position
    kd: float = 16.0  # 1/s, velocity error against the reference velocity
    kp_heading: float = 64.0  # 1/s²
    kd_heading: float = 16.0  # 1/s
    curvature_window: int = 3  # segments on either side averaged for the curvature feed-forward

    def __post_init__(self) -> None:
        _validate_numbers(self, (), ("kp", "kd", "kp_heading", "kd_heading"))
        window = self.curvature_window
        if not is_real_number(window) or window != int(window) or window < 0:
            raise ValueError(f"PathGains.curvature_window must be a whole number of segments >= 0, got {window!r}")
        object.__setattr__(self, "curvature_window", int(window))


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _compensating_model(params: RobotParams) -> RobotParams:
    # the limit surface's nearest smooth law: its slide, with the yaw term of a robot that does not slide
    isotropic = params.friction.endswith("isotropic") or params.friction == "implicit_limit_surface"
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


def go_to_pose_reference(state: np.ndarray, goal: np.ndarray, gains: PoseGains = PoseGains()) -> np.ndarray:
    """World velocity (N, 3) the go-to-pose law commands robots in ``state`` (N, >= 6) to reach ``goal`` (N, 3)."""
    error = goal[:, :2] - state[:, :2]
    command = gains.kp / gains.kd * error
    speed = np.linalg.norm(command, axis=-1, keepdims=True)
    command *= np.minimum(1.0, gains.max_speed / np.maximum(speed, 1e-300))
    heading_error = _wrap(goal[:, 2] - state[:, 2])
    yaw_command = np.clip(gains.kp_heading / gains.kd_heading * heading_error, -gains.max_yaw_rate, gains.max_yaw_rate)
    return np.concatenate([command, yaw_command[:, None]], axis=-1)


def go_to_pose_torque(
    params: RobotParams, state: np.ndarray, goal: np.ndarray, gains: PoseGains = PoseGains()
) -> np.ndarray:
    """Torques (N, 3) that drive robots in ``state`` (N, 9) to ``goal`` poses (N, 3) and stop them there."""
    pose, velocity = state[:, :3], state[:, 3:6]
    reference = go_to_pose_reference(state, goal, gains)
    command, yaw_command = reference[:, :2], reference[:, 2]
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


@dataclass(frozen=True)
class PathVelocityGains:
    """Gains of the path-following velocity law (velocity drives): ``v = v_ref + k e``."""

    k: float = 4.0  # 1/s, cross-track position
    k_heading: float = 6.0  # 1/s

    def __post_init__(self) -> None:
        _validate_numbers(self, (), ("k", "k_heading"))


def path_following_reference(
    state: np.ndarray, path: np.ndarray, index: np.ndarray, speed: np.ndarray, gains: PathGains = PathGains(),
    velocity_gains: PathVelocityGains = PathVelocityGains(),
) -> np.ndarray:  # fmt: skip
    """World velocity (N, 3) that tracks closed paths (N, P, 2) at ``speed`` (N,) m/s, facing along the tangent."""
    ref = path_reference(path, index, state[:, :2], gains.curvature_window)
    velocity = speed[:, None] * ref["tangent"] + velocity_gains.k * (ref["point"] - state[:, :2])
    yaw_rate = speed * ref["curvature"] + velocity_gains.k_heading * _wrap(ref["heading"] - state[:, 2])
    return np.concatenate([velocity, yaw_rate[:, None]], axis=-1)


def motorized_model(params: RobotParams, motor: DCMotorParams) -> RobotParams:
    """The robot as its motors see it: the rotor's inertia and friction added to the wheels' (``derive_columns``)."""
    gear = motor.gear_ratio
    return params.replace(I1=params.I1 + gear**2 * motor.rotor_inertia, f1=params.f1 + gear * motor.coulomb_friction)


def voltages_for(motor: DCMotorParams, torque: np.ndarray, wheel_speed: np.ndarray) -> np.ndarray:
    """Motor voltages (N, 3) V that give wheel ``torque`` (N, 3) N·m at ``wheel_speed`` (N, 3) rad/s,
    inverting ``eta G (k_t i - b G psi_dot)`` and ``V = R i + k_e G psi_dot``; scaled down uniformly,
    if needed, to the supply voltage."""
    gear = motor.gear_ratio
    current = torque / (motor.gear_efficiency * gear) + motor.viscous_friction * gear * wheel_speed
    current = np.clip(current / motor.torque_constant, -motor.current_limit, motor.current_limit)
    voltage = motor.resistance * current + motor.back_emf_constant * gear * wheel_speed
    peak = np.max(np.abs(voltage), axis=-1, keepdims=True)
    return voltage * np.minimum(1.0, motor.supply_voltage / np.maximum(peak, 1e-300))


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
    """The model-based baseline as a policy of a (single or vector) omni3_gym environment, for any drive.

    ``predict(obs)`` returns actions in [-1, 1] for the environment's current measurement (the
    state the task observes, with its noise and delay; the true state where sensing is ideal),
    read from the environment. Same call shape as SB3's ``model.predict``.

    Args:
        env: the environment.
        pose_gains: the go-to-pose law's gains (``PoseGains``).
        path_gains: the path-following law's gains under a torque drive (``PathGains``).
        path_velocity_gains: its gains under a velocity drive (``PathVelocityGains``).
        model: ``"nominal"`` (default) controls with the nominal parameters; ``"robot"`` with each
            robot's own (randomised) row.
        planner: navigation only: ``"potential_field"`` (the default, None: on the range scan, what a policy
            sees) or ``"grid"`` (on the map: a privileged reference); see ``omni3_gym.baselines.planner``. Another task
            given a planner raises ``ValueError``.
    """

    def __init__(
        self,
        env: Any,
        pose_gains: PoseGains = PoseGains(),
        path_gains: PathGains = PathGains(),
        path_velocity_gains: PathVelocityGains = PathVelocityGains(),
        model: str = "nominal",
        planner: str | None = None,
    ) -> None:
        self.env = env.unwrapped
        self.pose_gains = as_parameters(PoseGains, pose_gains, "pose_gains")
        self.path_gains = as_parameters(PathGains, path_gains, "path_gains")
        self.path_velocity_gains = as_parameters(PathVelocityGains, path_velocity_gains, "path_velocity_gains")
        task = self.env.task.name
        if task not in ("go_to_pose", "go_to_pose_goal", "path_following", "navigation", "navigation_goal"):
            raise ValueError(f"no baseline for task {task!r}")
        from omni3_gym.baselines.planner import PLANNERS, GridPlanner, PotentialField

        if planner is not None and planner not in PLANNERS:
            raise ValueError(f"planner must be one of {PLANNERS}, got {planner!r}")
        self.planner: GridPlanner | PotentialField | None = None
        if planner is not None and not task.startswith("navigation"):
            raise ValueError(f"planner={planner!r}: planners are for the navigation tasks; {task} has none")
        if task.startswith("navigation"):
            self.planner = (
                GridPlanner(self.env.task, self.env.batch.n) if planner == "grid" else PotentialField(self.env.task)
            )
        if model not in ("nominal", "robot"):
            raise ValueError(f"model must be 'nominal' or 'robot', got {model!r}")
        self.task = task
        self.model = model

    def _models(self) -> list[tuple[np.ndarray, RobotParams, DCMotorParams, SpeedControllerParams]]:
        """(rows, robot, motor, controller) groups of robots controlled with one model."""
        batch = self.env.batch
        nominal = batch.parameters
        if self.model == "nominal":
            return [(np.arange(batch.n), nominal.robot, nominal.motor, nominal.controller)]
        groups = []
        for i in range(batch.n):
            row = batch.table[i]
            values: dict[str, dict[str, float]] = {"robot": {}, "motor": {}, "controller": {}}
            for name, group in COLUMN_GROUP.items():
                if group in values:
                    values[group][name] = float(row[Col[name]])
            groups.append(
                (
                    np.array([i]),
                    nominal.robot.replace(**values["robot"]),
                    DCMotorParams(**values["motor"]),
                    SpeedControllerParams(**values["controller"], period=nominal.controller.period),
                )
            )
        return groups

    def actions(self) -> np.ndarray:
        batch = self.env.batch
        drive = batch.drive.name
        measured = batch.measurement
        b = batch.buffers
        goals = b.get("goal")
        if self.planner is not None:  # a pose on the way, at the robot's own heading
            goals = np.concatenate([self.planner.waypoints(b, measured), measured[:, 2:3]], axis=1)
        out = np.empty((batch.n, 3))
        for rows, robot, motor, controller in self._models():
            state = measured[rows]
            if drive in ("ideal", "dc_motor"):
                model = motorized_model(robot, motor) if drive == "dc_motor" else robot
                if self.task == "path_following":
                    torque = path_following_torque(
                        model, state, b["path"][rows], b["index"][rows], b["speed_ref"][rows], self.path_gains
                    )
                else:
                    torque = go_to_pose_torque(model, state, goals[rows], self.pose_gains)
                if drive == "ideal":
                    out[rows] = torque / robot.tau_max
                else:
                    speed = wheel_speeds(robot, state[:, 2], state[:, 3:6])
                    out[rows] = voltages_for(motor, torque, speed) / motor.supply_voltage
                continue
            if self.task == "path_following":
                velocity = path_following_reference(
                    state, b["path"][rows], b["index"][rows], b["speed_ref"][rows], self.path_gains,
                    self.path_velocity_gains,
                )  # fmt: skip
            else:
                velocity = go_to_pose_reference(state, goals[rows], self.pose_gains)
            body = world_to_body(state[:, 2], velocity)
            if drive == "body_velocity":
                scale = np.array([controller.max_body_speed, controller.max_body_speed, controller.max_yaw_rate])
                out[rows] = np.clip(body / scale, -1.0, 1.0)
            else:
                speed = wheel_speeds_from_body(robot, body)
                out[rows] = np.clip(speed / controller.max_wheel_speed, -1.0, 1.0)
        return out.astype(np.float32)

    def predict(
        self, observation: Any = None, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ):
        actions = self.actions()
        single = getattr(self.env, "num_envs", None) is None
        return (actions[0] if single else actions), None
