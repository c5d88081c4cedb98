"""Gymnasium environments for a three-wheeled omnidirectional (kiwi drive) robot.

The physics follows chapter 2 of the source thesis: kinematics by velocity
decomposition (eq. 2.1-2.7) and dynamics by the extended Rosenberg constraint
embedding (theorem 2.1, eq. 2.8-2.15) with Coulomb friction (eq. 2.13).
"""

from omni3_gym.params import FRICTION_MODELS, HOBBY_BASE, PRESETS, ROBOTINO, RobotParams
from omni3_gym.physics.simulator import Simulator, make_state
from omni3_gym.registration import CALIBRATED_IDS, ENV_IDS, IDEAL_IDS, REALISTIC_IDS, register_envs

register_envs()

__version__ = "0.1.0"

_SUBPACKAGES = ("envs", "physics", "actuators", "sensing", "tasks", "reference", "baselines", "real", "experiment")


def __getattr__(name: str) -> object:
    """``omni3_gym.envs`` and the other subpackages as attributes, imported on first use (the import of the
    package stays light: ``help(omni3_gym.envs.GoToPoseEnv)`` works right after ``import omni3_gym``)."""
    if name in _SUBPACKAGES:
        import importlib

        return importlib.import_module(f"omni3_gym.{name}")
    raise AttributeError(f"module 'omni3_gym' has no attribute {name!r}")


__all__ = [
    "ENV_IDS",
    "IDEAL_IDS",
    "REALISTIC_IDS",
    "CALIBRATED_IDS",
    "FRICTION_MODELS",
    "HOBBY_BASE",
    "PRESETS",
    "ROBOTINO",
    "RobotParams",
    "Simulator",
    "make_state",
    "__version__",
]
