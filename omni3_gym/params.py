"""Parameters of the robot (table 2.1), its drive, latency and sensing, and the per-robot table of them.

Every numeric parameter is a column of one table with a row per robot (``Col``,
named once from the fields of the dataclasses here); the compiled kernels read a
robot's own row by column name (``row[Col.L]``), so a batch may hold robots that
all differ, as domain randomisation needs.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeGuard

import numpy as np

from omni3_gym import codes

FRICTION_MODELS = codes.FRICTION_MODELS
"""Friction model names and the integer codes the compiled kernels use (``codes``).

- ``none``: no friction.
- ``coulomb``: eq. 2.13 exactly: ``-f sgn(v)`` on each wheel spin, on world x, on
  world y and on yaw. Discontinuous at zero velocity: a fixed-step integrator
  chatters there and the robot never sticks.
- ``coulomb_isotropic``: as ``coulomb`` but the translational term is
  ``-f2 v/|v|``, independent of the heading.
- ``tanh``/``tanh_isotropic``: ``sgn`` replaced by ``tanh(u / friction_velocity)``
  with ``u`` the sliding speed of each term (rim speed ``r psi_dot`` for the
  wheels, ``L theta_dot`` for yaw). Smooth and differentiable; a sub-breakaway
  torque makes the robot creep at a small speed instead of sticking.
- ``implicit``/``implicit_isotropic`` (default ``implicit``): the Coulomb law of
  eq. 2.13 resolved at the velocity level in each substep, a box-constrained
  problem solved by projected Gauss-Seidel. Identical forces to ``coulomb``
  whenever a term slides through the whole substep; holds the robot exactly at
  rest under a sub-breakaway torque and never chatters.
- ``implicit_limit_surface``: ``implicit_isotropic`` with the body's translation and yaw friction
  coupled, as a body sliding on its contact patch feels them: the friction wrench lies in the
  ellipsoid ``(|F| / f2)² + (tau / f3)² <= 1`` (the ellipsoidal limit surface of planar sliding, Howe
  and Cutkosky, IEEE Trans. Robot. Autom. 12(3), 1996) and, while the body slides, on it, normal to it
  along the twist: ``F = -f2² v / s``, ``tau = -f3² theta_dot / s``, ``s = sqrt(f2² |v|² + f3²
  theta_dot²)``. A pure slide meets ``f2``, a pure turn ``f3``; a robot that slides at speed ``|v|``
  meets a turn with only ``f3² theta_dot / (f2 |v|)``, which grows with the turn rather than holding
  the heading up to ``f3`` as the separate yaw term of the other laws does. The wheels' friction is
  eq. 2.13's.
"""

IMPLICIT_FRICTION = ("implicit", "implicit_isotropic", "implicit_limit_surface")
"""The friction models resolved at the velocity level (no smooth force of their own in the dynamics)."""


def is_real_number(value: Any) -> bool:
    """A Python or NumPy integer or float, not a bool (which Python counts as an integer)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def is_integer(value: Any) -> TypeGuard[int | np.integer]:
    """A Python or NumPy integer, not a bool (NumPy's bool is no integer type)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _validate_numbers(spec: Any, positive: tuple[str, ...], nonnegative: tuple[str, ...]) -> None:
    """Check and convert numeric fields in place; an error names the class and the field."""
    kind = type(spec).__name__
    for name in positive + nonnegative:
        value = getattr(spec, name)
        if not is_real_number(value):
            raise TypeError(f"{kind}.{name} must be a real number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{kind}.{name} must be finite, got {value!r}")
        if name in positive and value <= 0.0:
            raise ValueError(f"{kind}.{name} must be > 0, got {value!r}")
        if value < 0.0:
            raise ValueError(f"{kind}.{name} must be >= 0, got {value!r}")
        object.__setattr__(spec, name, value)


_POSITIVE_FIELDS = (
    "m1",
    "I1",
    "r",
    "m2",
    "I2",
    "L",
    "tau_max",
    "friction_velocity",
    "slip_stiffness",
    "slip_speed_floor",
)
F1_SCALES = ("f1_scale_1", "f1_scale_2", "f1_scale_3")
"""The slip contact's per-wheel spin friction: wheel k's Coulomb friction on its spin is ``f1 * f1_scale_k``
(with the motor's, through the gear, when motorized), as a robot's wheels and gearboxes are not alike."""

_NONNEGATIVE_FIELDS = ("f1", "f2", "f3", "traction_limit", *F1_SCALES)

CONTACT_MODELS = codes.CONTACT_MODELS

MISALIGNMENTS = ("misalignment_1", "misalignment_2", "misalignment_3")
"""The slip contact's wheel misalignments, rad: each wheel's drive direction turned (anticlockwise seen
from above) from eq. 2.7's."""

SIGNED_COLUMNS = ("load_offset_x", "load_offset_y", *MISALIGNMENTS)
"""The parameters that may be negative (offsets and angles); every other one is >= 0."""

MISALIGNMENT_LIMIT = 0.5
"""rad: the largest misalignment ``RobotParams`` accepts (about 29°)."""

WHEEL_POSITIONS = ((0.5, math.sqrt(3.0) / 2.0), (-1.0, 0.0), (0.5, -math.sqrt(3.0) / 2.0))
"""Each wheel's position in the robot frame, in units of L: the wheel k whose row of eq. 2.7 it is."""


def wheel_load_shares(offset_x: Any, offset_y: Any, L: Any) -> tuple[Any, Any, Any]:
    """Each wheel's share of the weight, ``3 N_k / (m g) = 1 + 2 c . p_k / L²``, for the weight acting at
    ``c`` = (offset_x, offset_y) m (scalars or arrays); the three sum to 3."""
    return tuple(1.0 + 2.0 * (offset_x * px + offset_y * py) / L for px, py in WHEEL_POSITIONS)  # type: ignore[return-value]


"""How a wheel meets the ground, and the codes the compiled kernels use.

- ``rigid``: the seed's model, no slip: ``r psi_dot = J q2_dot`` holds exactly (eq. 2.7), the wheel
  speeds follow from the body's velocity.
- ``slip``: each wheel spins on its own, and the ground pushes it along its drive direction with a
  traction force ``F = C kappa`` of the slip ratio ``kappa = (r psi_dot - u) / max(|r psi_dot|, |v_c|, v0)``
  (``u`` the ground speed of eq. 2.7's row, ``v_c`` the wheel's contact's velocity over the ground, the
  same for the three wheels of a translating robot, ``C`` = ``slip_stiffness``, ``v0`` = ``slip_speed_floor``),
  limited to ``traction_limit`` (``mu N``). Both are per wheel of an evenly loaded robot: each wheel's
  are scaled by its share of the weight, ``3 N_k / (m g) = 1 + 2 c . p_k / L²`` for a weight acting at
  ``c = (load_offset_x, load_offset_y)`` (statics of a tripod; ``p_k`` the wheel's position). ``rigid``
  is its limit as ``C`` and the limit grow without bound; ``traction_limit = 0`` lifts the wheels off
  the ground. A wheel may also be misaligned (``misalignment_k``, rad): its drive direction, along which
  it rolls and pushes, is eq. 2.7's turned by that angle about the vertical, so that its row of eq. 2.7
  becomes ``(-sin(theta + a_k + d_k), cos(theta + a_k + d_k), -L cos d_k)``. Unequal misalignments turn
  a robot whose wheels drive a straight line, as a real robot's slightly skewed or worn wheels do. And
  each wheel's Coulomb spin friction may be its own, ``f1 * f1_scale_k``.
"""


@dataclass(frozen=True)
class RobotParams:
    """Robot parameters, named with the seed's symbols (table 2.1), SI units.

    The defaults are a Robotino-class base: ``r`` and ``L`` from published
    Robotino figures, the rest consistent estimates. ``tau_max = 0.7`` N·m is
    about the traction limit ``mu (m g / 3) r`` at ``mu = 0.5``.
    """

    m1: float = 0.3  # kg, mass of one wheel
    I1: float = 2.5e-4  # kg·m², spin inertia of one wheel about its axle
    r: float = 0.04  # m, wheel radius
    m2: float = 10.0  # kg, body mass (wheels and load excluded)
    I2: float = 0.15  # kg·m², body yaw inertia (wheels and load excluded)
    L: float = 0.125  # m, centre-to-wheel distance
    f1: float = 0.02  # N·m, Coulomb friction on one wheel's spin
    f2: float = 2.2  # N, Coulomb friction on body translation
    f3: float = 0.27  # N·m, Coulomb friction on body yaw
    tau_max: float = 0.7  # N·m, torque limit of one wheel motor
    friction: str = "implicit"  # a key of FRICTION_MODELS
    friction_velocity: float = 0.01  # m/s, regularisation speed of the tanh models
    contact: str = "rigid"  # a key of CONTACT_MODELS
    traction_limit: float = 60.0  # N, the largest traction force of one wheel (mu N) under the slip contact
    slip_stiffness: float = 1000.0  # N per unit slip ratio, the slip contact's traction at small slip
    slip_speed_floor: float = 0.01  # m/s, the speed below which the slip ratio is taken over this speed
    load_offset_x: float = 0.0  # m, robot frame: where the weight acts, which shares it among the wheels
    load_offset_y: float = 0.0  # m, robot frame
    misalignment_1: float = 0.0  # rad, wheel 1's drive direction turned about the vertical (slip contact)
    misalignment_2: float = 0.0  # rad, wheel 2's
    misalignment_3: float = 0.0  # rad, wheel 3's
    f1_scale_1: float = 1.0  # wheel 1's Coulomb spin friction over f1 (slip contact)
    f1_scale_2: float = 1.0  # wheel 2's
    f1_scale_3: float = 1.0  # wheel 3's

    def __post_init__(self) -> None:
        _validate_numbers(self, _POSITIVE_FIELDS, _NONNEGATIVE_FIELDS)
        if self.friction not in FRICTION_MODELS:
            raise ValueError(f"RobotParams.friction must be one of {sorted(FRICTION_MODELS)}, got {self.friction!r}")
        if self.contact not in CONTACT_MODELS:
            raise ValueError(f"RobotParams.contact must be one of {sorted(CONTACT_MODELS)}, got {self.contact!r}")
        for name in ("load_offset_x", "load_offset_y") + MISALIGNMENTS:
            value = getattr(self, name)
            unit = "rad" if name in MISALIGNMENTS else "m"
            if not is_real_number(value) or not math.isfinite(value):
                raise ValueError(f"RobotParams.{name} must be a finite number ({unit}), got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in MISALIGNMENTS:
            value = getattr(self, name)
            if abs(value) > MISALIGNMENT_LIMIT:
                raise ValueError(
                    f"RobotParams.{name} = {value} rad turns the wheel more than {MISALIGNMENT_LIMIT} rad from "
                    "its drive direction; a misalignment is a small angle"
                )
            if value != 0.0 and self.contact != "slip":
                raise ValueError(
                    f"RobotParams.{name} = {value} rad needs contact='slip': the rigid contact keeps eq. 2.7's "
                    "wheel directions exactly"
                )
        for name in F1_SCALES:
            value = getattr(self, name)
            if value != 1.0 and self.contact != "slip":
                raise ValueError(
                    f"RobotParams.{name} = {value} needs contact='slip': the rigid contact's wheels share "
                    "one spin friction f1"
                )
        shares = wheel_load_shares(self.load_offset_x, self.load_offset_y, self.L)
        if min(shares) <= 0.0:
            raise ValueError(
                f"RobotParams.load_offset ({self.load_offset_x}, {self.load_offset_y}) m puts the weight outside "
                f"the wheels' triangle (wheel load shares {[round(x, 3) for x in shares]}); keep it within "
                f"L / 2 = {self.L / 2} m"
            )

    # Derived quantities -----------------------------------------------------
    @property
    def total_mass(self) -> float:
        """m = 3 m1 + m2, kg (M22 of eq. 2.15)."""
        return 3.0 * self.m1 + self.m2

    @property
    def yaw_inertia(self) -> float:
        """Iz = 3 m1 L² + I2, kg·m² (M22 of eq. 2.15; the seed's l² is L²)."""
        return 3.0 * self.m1 * self.L**2 + self.I2

    @property
    def coupling_inertia(self) -> float:
        """3 I1 / (2 r²), kg: the wheels' spin inertia seen by a translation."""
        return 1.5 * self.I1 / self.r**2

    @property
    def reduced_inertia(self) -> np.ndarray:
        """Diagonal of X = K^T M11 K + M22 (eq. 2.15), shape (3,), [kg, kg, kg·m²].

        Constant because ``J^T J = diag(3/2, 3/2, 3 L²)`` for every heading.
        """
        return np.array(
            [
                self.total_mass + self.coupling_inertia,
                self.total_mass + self.coupling_inertia,
                self.yaw_inertia + 3.0 * self.I1 * self.L**2 / self.r**2,
            ]
        )

    @property
    def friction_code(self) -> int:
        return FRICTION_MODELS[self.friction]

    def replace(self, **changes: Any) -> RobotParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> RobotParams:
        """Build from a mapping of field names; an unknown key raises ``TypeError`` naming it."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise TypeError(f"unknown RobotParams field(s) {unknown}; known fields: {sorted(known)}")
        return cls(**dict(values))


ROBOTINO = RobotParams()
"""The default Robotino-class base."""

HOBBY_BASE = RobotParams(r=0.05, L=0.125, m1=0.1, I1=1.3e-3, m2=2.0, I2=0.02, f1=0.05, f2=0.34, f3=0.04, tau_max=0.2)
"""A small hobby base: light body, heavy wheels relative to it."""

PRESETS: dict[str, RobotParams] = {"robotino": ROBOTINO, "hobby": HOBBY_BASE}

CALIBRATED_NAMES = ("robotino_gray", "robotino_green", "robotino_table")
"""The names of ``omni3_gym.real.presets.CALIBRATED`` (which builds on this module), for the error of a calibrated
robot passed as ``robot=``."""


def as_robot_params(robot: RobotParams | Mapping[str, Any] | str | None) -> RobotParams:
    """Accept a ``RobotParams``, a mapping of its fields, a preset name or ``None`` (default)."""
    if robot is None:
        return ROBOTINO
    if isinstance(robot, RobotParams):
        return robot
    if isinstance(robot, str):
        if robot not in PRESETS:
            if robot in CALIBRATED_NAMES:  # a whole robot (drive, controller, slip contact), not only its body
                raise ValueError(
                    f"{robot!r} is a calibrated robot, which sets the drive and controller too: pass "
                    f"**omni3_gym.real.presets.simulator_kwargs({robot!r}) to gym.make instead of robot="
                )
            raise ValueError(f"unknown robot preset {robot!r}; presets: {sorted(PRESETS)}")
        return PRESETS[robot]
    if isinstance(robot, Mapping):
        return RobotParams.from_mapping(robot)
    raise TypeError(
        f"robot must be a RobotParams, a mapping of its fields or a preset name, got {type(robot).__name__}"
    )


def given_fields(cls: Any, values: Any) -> frozenset[str]:
    """The fields of the dataclass ``cls`` that an argument ``values`` sets, as ``as_parameters`` and
    ``as_robot_params`` take it: a mapping's keys, an instance's fields that differ from ``cls``'s defaults;
    none for None or a preset's name."""
    if isinstance(values, Mapping):
        return frozenset(values)
    if isinstance(values, cls):
        default = cls()
        return frozenset(f.name for f in dataclasses.fields(cls) if getattr(values, f.name) != getattr(default, f.name))
    return frozenset()


def as_parameters(cls: Any, values: Mapping[str, Any] | Any | None, argument: str) -> Any:
    """``cls`` from an instance, a mapping of its fields or None (defaults); errors name the argument."""
    if values is None:
        return cls()
    if isinstance(values, cls):
        return values
    if not isinstance(values, Mapping):
        raise TypeError(f"{argument} must be a {cls.__name__} or a mapping of its fields, got {type(values).__name__}")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise TypeError(f"unknown {argument} field(s) {unknown}; known fields: {sorted(known)}")
    return cls(**dict(values))


@dataclass(frozen=True)
class DCMotorParams:
    """A DC motor and gearbox per wheel; defaults are the Robotino's Dunkermotoren GR 42x25 and 16:1 gear.

    ``V = R i + L_a di/dt + k_e G psi_dot``; wheel torque ``eta G (k_t i - b G psi_dot)``. The motor's
    Coulomb friction acts on the wheel spin through the gear (it adds ``G f_c`` to ``RobotParams.f1``
    in the implicit friction solve) and the rotor inertia adds ``G² J_rotor`` to the wheel spin inertia.
    Energy is conserved (electrical power = mechanical + copper + gear + viscous losses) when
    ``k_t == k_e``, as it is in SI units.
    """

    supply_voltage: float = 24.0  # V; assumption: the Robotino's 24 V battery pack (not stated in the data)
    resistance: float = 5.95  # Ω, armature resistance (data sheet; a fit gave 5.336)
    inductance: float = 0.0  # H; 0 neglects it (data sheet 8.9e-3: an electrical time constant of 1.5 ms)
    torque_constant: float = 0.0514  # N·m/A, motor side
    back_emf_constant: float = 0.0514  # V·s/rad, motor side
    gear_ratio: float = 16.0  # motor : wheel
    gear_efficiency: float = 0.8  # -, in (0, 1]; assumption for a planetary gearbox of this size
    current_limit: float = 4.0  # A, the drive electronics' limit (stall current at 24 V is 4.03 A)
    rotor_inertia: float = 1.045e-5  # kg·m², rotor and gear, motor side (the predecessor repository's fit)
    viscous_friction: float = 0.0  # N·m·s/rad, motor side
    coulomb_friction: float = 0.0  # N·m, motor side

    def __post_init__(self) -> None:
        _validate_numbers(
            self,
            (
                "supply_voltage",
                "resistance",
                "torque_constant",
                "back_emf_constant",
                "gear_ratio",
                "gear_efficiency",
                "current_limit",
            ),
            ("inductance", "rotor_inertia", "viscous_friction", "coulomb_friction"),
        )
        if self.gear_efficiency > 1.0:
            raise ValueError(f"DCMotorParams.gear_efficiency must be in (0, 1], got {self.gear_efficiency!r}")

    @property
    def no_load_speed(self) -> float:
        """Wheel speed at full voltage with no load and no friction, V / (k_e G), rad/s."""
        return self.supply_voltage / (self.back_emf_constant * self.gear_ratio)

    @property
    def stall_torque(self) -> float:
        """Wheel torque at rest and full voltage, eta G k_t min(V / R, i_max), N·m."""
        current = min(self.supply_voltage / self.resistance, self.current_limit)
        return self.gear_efficiency * self.gear_ratio * self.torque_constant * current


@dataclass(frozen=True)
class SpeedControllerParams:
    """The discrete PI wheel-speed controller of the velocity drives, and their action scales.

    Per wheel, every ``period`` s: ``e = G (psi_dot_set - psi_dot)`` (motor side, rad/s),
    ``I += k_i period e``, ``V = clip(k_p e + I + k_ff G psi_dot_set, ±V_supply)``, held until the next
    update; the integrator is clamped to ``±V_supply`` (anti-windup). ``k_ff`` feeds the setpoint
    forward (``k_e`` cancels the back-EMF at the setpoint); 0 leaves it out. With ``setpoint_step`` > 0
    the controller takes its motor-side setpoint in whole steps of it, truncated toward zero, as the
    logged Robotino's does (its speed setpoints and readings come in steps of 2.8274 rad/s); 0 takes it
    as it is.
    """

    proportional_gain: float = 0.15  # V·s/rad, motor side
    integral_gain: float = 1.5  # V/rad, motor side (zero at 10 rad/s, near the motor's mechanical pole)
    feedforward_gain: float = 0.0  # V·s/rad, motor side, on the setpoint
    setpoint_step: float = 0.0  # rad/s, motor side: the setpoint's resolution (truncated toward zero); 0 = none
    period: float = field(default=0.01, metadata={"column": False})  # s, 100 Hz; a whole number of substeps
    max_wheel_speed: float = 25.0  # rad/s, wheel side: the wheel_velocity action scale (0.86 of no-load speed)
    max_body_speed: float = 0.8  # m/s: the body_velocity action scale of vx and vy
    max_yaw_rate: float = 3.0  # rad/s: the body_velocity action scale of the yaw rate

    def __post_init__(self) -> None:
        _validate_numbers(
            self,
            ("period", "max_wheel_speed", "max_body_speed", "max_yaw_rate"),
            ("proportional_gain", "integral_gain", "feedforward_gain", "setpoint_step"),
        )


@dataclass(frozen=True)
class LatencyParams:
    """Exact delays in control periods: the action applied is the one sent ``action_delay`` steps earlier
    (zero before the episode has that many), the observation returned is the one measured
    ``observation_delay`` steps earlier (the reset observation before that)."""

    action_delay: float = 0.0  # steps (an integer)
    observation_delay: float = 0.0  # steps (an integer)

    def __post_init__(self) -> None:
        for name in ("action_delay", "observation_delay"):
            value = getattr(self, name)
            if isinstance(value, (tuple, list)):  # a range: what randomize= draws per episode
                raise TypeError(
                    f"LatencyParams.{name} is a whole number of steps, got {value!r}; to draw it per episode pass "
                    f"randomize={{{name!r}: {{'range': (lo, hi)}}}}"
                )
        _validate_numbers(self, (), ("action_delay", "observation_delay"))
        for name in ("action_delay", "observation_delay"):
            if getattr(self, name) != int(getattr(self, name)):
                raise ValueError(f"LatencyParams.{name} must be a whole number of steps, got {getattr(self, name)!r}")


NOISE_LIMIT = 100.0
"""The largest noise std or bias (m, rad, m/s, rad/s): a measurement's noise and bias together then reach the
±1,000 bound of the observation spaces (``tasks.base.OBSERVATION_LIMIT``) only beyond seven standard deviations.
(The odometry pose, which integrates the noise, drifts without bound over an unlimited episode.)"""

ENCODER_TICKS_LIMIT = 2**31
"""The finest encoder ``NoiseParams.encoder_ticks`` takes (ticks per revolution), some thousand times a real one's:
a wheel angle of a million radians is still a whole count of ticks well within a float's exact integers."""


@dataclass(frozen=True)
class NoiseParams:
    """Sensor noise: white Gaussian per step (``*_std``) plus a bias per episode (``*_bias``, its std).

    Groups: the pose (x, y, heading), the body velocity (vx, vy), the yaw rate and the wheel
    speeds. ``encoder_ticks`` > 0 quantises the wheel angles and measures wheel speeds from tick
    counts over the control period. The gyro terms apply to odometry (``SensorSpec.odometry``).
    """

    position_std: float = 0.0  # m, per axis
    heading_std: float = 0.0  # rad
    velocity_std: float = 0.0  # m/s, per body axis
    yaw_rate_std: float = 0.0  # rad/s
    wheel_speed_std: float = 0.0  # rad/s, per wheel
    position_bias: float = 0.0  # m
    heading_bias: float = 0.0  # rad
    velocity_bias: float = 0.0  # m/s
    yaw_rate_bias: float = 0.0  # rad/s
    wheel_speed_bias: float = 0.0  # rad/s
    gyro_std: float = 0.0  # rad/s, white noise of the gyro's mean rate over a control period
    gyro_bias: float = 0.0  # rad/s
    encoder_ticks: float = 0.0  # ticks per wheel revolution; 0 = no quantisation

    def __post_init__(self) -> None:
        _validate_numbers(self, (), tuple(f.name for f in dataclasses.fields(self)))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name.endswith(("_std", "_bias")) and value > NOISE_LIMIT:
                raise ValueError(
                    f"NoiseParams.{f.name} = {value!r} is beyond {NOISE_LIMIT:g} (in its unit): the noisy observations "
                    f"would leave the observation space's ±{10 * NOISE_LIMIT:g} bound"
                )
        if self.encoder_ticks != int(self.encoder_ticks) or self.encoder_ticks > ENCODER_TICKS_LIMIT:
            raise ValueError(
                f"NoiseParams.encoder_ticks must be a whole number of ticks per revolution, 0 (no quantisation) to "
                f"{ENCODER_TICKS_LIMIT:,}, got {self.encoder_ticks!r}"
            )

    @property
    def is_zero(self) -> bool:
        return all(getattr(self, f.name) == 0.0 for f in dataclasses.fields(self))


def _columns(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls) if f.metadata.get("column", True) and f.type != "str")


DERIVED_COLUMNS: tuple[str, ...] = (
    # read on every substep, so first: they share a cache line or two
    "L",
    "inv_r",
    "x11",
    "x33",
    "coupling",
    "wheel_friction",
    "f2",
    "f3",
    "inv_x11",
    "inv_x33",
    "friction_velocity",
    "spin_inertia",
    "mass",
    "yaw_inertia",
    # the motor's constants as the kernel uses them, at the wheel
    "emf_per_rate",
    "inv_resistance",
    "torque_per_amp",
    "viscous_per_rate",
    # the slip contact's share of the weight on each wheel
    "load_share_1",
    "load_share_2",
    "load_share_3",
    # the slip contact's wheel drive directions: cos and sin of each misalignment, each three in wheel
    # order (slip._turned_row reads wheel k's at misalignment_cos_1 + k)
    "misalignment_cos_1",
    "misalignment_cos_2",
    "misalignment_cos_3",
    "misalignment_sin_1",
    "misalignment_sin_2",
    "misalignment_sin_3",
)
"""Columns computed from the others by ``derive_columns``, never drawn or set (``L``, ``f2``,
``f3`` and ``friction_velocity`` are base parameters kept here only for their place in memory)."""

PARAMETER_GROUPS: dict[str, type] = {
    "robot": RobotParams,
    "motor": DCMotorParams,
    "controller": SpeedControllerParams,
    "latency": LatencyParams,
    "noise": NoiseParams,
}
"""Each dataclass whose numeric fields are table columns, by the env argument that sets it."""

COLUMN_GROUP: dict[str, str] = {name: group for group, cls in PARAMETER_GROUPS.items() for name in _columns(cls)}
"""The group of every base parameter column: the names ``randomize=`` accepts."""


def _column_enum(names: tuple[str, ...]) -> Any:
    return enum.IntEnum("Col", list(dict.fromkeys(names)), start=0)


Col = _column_enum(DERIVED_COLUMNS + tuple(COLUMN_GROUP))
"""Column index of every per-robot parameter, by name: ``table[i, Col.L]``."""

N_COLUMNS = len(Col)


@dataclass(frozen=True)
class ParameterSet:
    """The nominal parameters of one robot in every group; ``row()`` is its table row."""

    robot: RobotParams = ROBOTINO
    motor: DCMotorParams = DCMotorParams()
    controller: SpeedControllerParams = SpeedControllerParams()
    latency: LatencyParams = LatencyParams()
    noise: NoiseParams = NoiseParams()

    def value(self, name: str) -> float:
        return float(getattr(getattr(self, COLUMN_GROUP[name]), name))

    def row(self, motorized: bool = False) -> np.ndarray:
        """The table row (N_COLUMNS,) float64; ``motorized`` adds the motor's inertia and friction."""
        table = np.zeros((1, N_COLUMNS))
        for name in COLUMN_GROUP:
            table[0, Col[name]] = self.value(name)
        derive_columns(table, motorized)
        return table[0]

    def table(self, n: int, motorized: bool = False) -> np.ndarray:
        """A writable table (n, N_COLUMNS) of n copies of ``row()``, C-contiguous."""
        return np.repeat(self.row(motorized)[None, :], n, axis=0)


_COLUMN_NUMBER = {column.name: int(column) for column in Col}
"""Each column's number as a plain int, by name: cheaper to look up than an ``IntEnum`` member."""
_MISALIGNMENT_COLUMNS = tuple(
    (name, f"misalignment_cos_{k}", f"misalignment_sin_{k}") for k, name in enumerate(MISALIGNMENTS, start=1)
)


def derive_columns(table: np.ndarray, motorized: bool) -> None:
    """Recompute the derived columns of ``table`` (N, N_COLUMNS) in place from its base columns.

    ``X = diag(m + c, m + c, Iz + 3 I1 L² / r²)`` (eq. 2.15) with ``m = 3 m1 + m2``,
    ``Iz = 3 m1 L² + I2`` and ``c = 3 I1 / (2 r²)``; with a motor, ``I1`` is the wheel's spin
    inertia plus the rotor's through the gear, and the wheel's friction adds the motor's. The motor's
    constants are also kept as the kernel uses them: ``k_e G``, ``1 / R``, ``eta G k_t`` and ``eta G² b``.

    Up to ``ROWS_ONE_AT_A_TIME`` rows (a reset's few) are derived one at a time in Python floats, more as
    whole columns in NumPy: the same IEEE operations on the same numbers (``np.cos`` and ``np.sin`` in both),
    so the same bits; a row in Python floats is cheaper than the some 80 NumPy calls of the columns' way.
    """
    if table.shape[0] == 0:
        return
    if table.shape[0] <= ROWS_ONE_AT_A_TIME:
        rows = []
        try:
            for k in range(table.shape[0]):
                values: list[float] = table[k].tolist()
                for name, value in _derived(functools.partial(_entry, values), motorized):
                    values[_COLUMN_NUMBER[name]] = value
                rows.append(values)
        except ZeroDivisionError:  # a zero where NumPy divides to inf, as the columns' way does
            pass
        else:
            table[:] = rows
            return
    for name, value in _derived(lambda name: table[:, _COLUMN_NUMBER[name]], motorized):
        table[:, _COLUMN_NUMBER[name]] = value


ROWS_ONE_AT_A_TIME = 4
"""Tables of at most this many rows are derived row by row (``derive_columns``), where that is cheaper than the
columns' NumPy calls."""


def _entry(values: list[float], name: str) -> float:
    return values[_COLUMN_NUMBER[name]]


def _derived(base: Callable[[str], Any], motorized: bool) -> list[tuple[str, Any]]:
    """The derived columns' values, by name, from ``base(name)``, a number or an (N,) array: ``derive_columns``."""
    m1, r, L = base("m1"), base("r"), base("L")
    spin = base("I1")
    friction = base("f1")
    gear = base("gear_ratio")
    if motorized:
        spin = spin + gear * gear * base("rotor_inertia")
        friction = friction + gear * base("coulomb_friction")
    mass = 3.0 * m1 + base("m2")
    yaw = 3.0 * m1 * (L * L) + base("I2")
    coupling = 1.5 * spin / (r * r)
    x11 = mass + coupling
    x33 = yaw + 3.0 * spin * (L * L) / (r * r)
    efficiency = base("gear_efficiency")
    derived = [
        ("spin_inertia", spin),
        ("wheel_friction", friction),
        ("mass", mass),
        ("yaw_inertia", yaw),
        ("coupling", coupling),
        ("x11", x11),
        ("x33", x33),
        ("inv_r", 1.0 / r),
        ("inv_x11", 1.0 / x11),
        ("inv_x33", 1.0 / x33),
        ("emf_per_rate", base("back_emf_constant") * gear),  # V per wheel rad/s
        ("inv_resistance", 1.0 / base("resistance")),
        ("torque_per_amp", efficiency * gear * base("torque_constant")),  # eta G k_t
        ("viscous_per_rate", efficiency * (gear * gear) * base("viscous_friction")),  # eta G² b
    ]
    shares = wheel_load_shares(base("load_offset_x"), base("load_offset_y"), L)
    derived += zip(("load_share_1", "load_share_2", "load_share_3"), shares, strict=True)
    for angle, cos_column, sin_column in _MISALIGNMENT_COLUMNS:
        derived += [(cos_column, np.cos(base(angle))), (sin_column, np.sin(base(angle)))]
    return derived


def kernel_row(params: RobotParams) -> np.ndarray:
    """The table row (N_COLUMNS,) of a robot with the ideal drive and nominal everything else."""
    return ParameterSet(robot=params).row()
