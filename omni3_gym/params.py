"""Physical parameters of the three-wheeled omnidirectional robot (table 2.1)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

FRICTION_MODELS: dict[str, int] = {
    "none": 0,
    "coulomb": 1,
    "coulomb_isotropic": 2,
    "tanh": 3,
    "tanh_isotropic": 4,
    "implicit": 5,
    "implicit_isotropic": 6,
}
"""Friction model names and the integer codes the compiled kernels use.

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
"""

_POSITIVE_FIELDS = ("m1", "I1", "r", "m2", "I2", "L", "tau_max", "friction_velocity")
_NONNEGATIVE_FIELDS = ("f1", "f2", "f3")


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

    def __post_init__(self) -> None:
        for name in _POSITIVE_FIELDS + _NONNEGATIVE_FIELDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise TypeError(f"RobotParams.{name} must be a real number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"RobotParams.{name} must be finite, got {value!r}")
            if name in _POSITIVE_FIELDS and value <= 0.0:
                raise ValueError(f"RobotParams.{name} must be > 0, got {value!r}")
            if name in _NONNEGATIVE_FIELDS and value < 0.0:
                raise ValueError(f"RobotParams.{name} must be >= 0, got {value!r}")
            object.__setattr__(self, name, value)
        if self.friction not in FRICTION_MODELS:
            raise ValueError(f"RobotParams.friction must be one of {sorted(FRICTION_MODELS)}, got {self.friction!r}")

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

    def kernel_array(self) -> np.ndarray:
        """Packed float64 array for the compiled kernels (see ``kernels.py``)."""
        x = self.reduced_inertia
        return np.array(
            [
                self.r,
                self.L,
                x[0],
                x[2],
                self.coupling_inertia,
                self.f1,
                self.f2,
                self.f3,
                self.friction_velocity,
                self.tau_max,
                self.I1,
                self.total_mass,
                self.yaw_inertia,
                1.0 / self.r,
                1.0 / x[0],
                1.0 / x[2],
            ],
            dtype=np.float64,
        )


ROBOTINO = RobotParams()
"""The default Robotino-class base."""

HOBBY_BASE = RobotParams(r=0.05, L=0.125, m1=0.1, I1=1.3e-3, m2=2.0, I2=0.02, f1=0.05, f2=0.34, f3=0.04, tau_max=0.2)
"""A small hobby base: light body, heavy wheels relative to it."""

PRESETS: dict[str, RobotParams] = {"robotino": ROBOTINO, "hobby": HOBBY_BASE}


def as_robot_params(robot: RobotParams | Mapping[str, Any] | str | None) -> RobotParams:
    """Accept a ``RobotParams``, a mapping of its fields, a preset name or ``None`` (default)."""
    if robot is None:
        return ROBOTINO
    if isinstance(robot, RobotParams):
        return robot
    if isinstance(robot, str):
        if robot not in PRESETS:
            raise ValueError(f"unknown robot preset {robot!r}; presets: {sorted(PRESETS)}")
        return PRESETS[robot]
    if isinstance(robot, Mapping):
        return RobotParams.from_mapping(robot)
    raise TypeError(
        f"robot must be a RobotParams, a mapping of its fields or a preset name, got {type(robot).__name__}"
    )
