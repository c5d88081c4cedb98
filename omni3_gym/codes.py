"""Every integer code of the package: the names compiled code compares against, in one place.

The kernels read these as compile-time constants, so a configuration compiles only the branches it takes.
Layouts of arrays (the parameter table's columns, the drive's and the sensors' state) stay beside their arrays.
"""

from __future__ import annotations

FRICTION_MODELS: dict[str, int] = {
    "none": 0,
    "coulomb": 1,
    "coulomb_isotropic": 2,
    "tanh": 3,
    "tanh_isotropic": 4,
    "implicit": 5,
    "implicit_isotropic": 6,
    "implicit_limit_surface": 7,
}
"""Friction model names and their codes (the laws are described at ``params.FRICTION_MODELS``)."""
NONE, COULOMB, COULOMB_ISO, TANH, TANH_ISO, IMPLICIT, IMPLICIT_ISO, IMPLICIT_LIMIT = FRICTION_MODELS.values()

CONTACT_MODELS: dict[str, int] = {"rigid": 0, "slip": 1}
"""Contact model names and their codes: wheels that roll without slipping, or the slip contact."""
RIGID, SLIP = CONTACT_MODELS.values()

INTEGRATORS: dict[str, int] = {"semi_implicit_euler": 0, "rk4": 1, "multirate": 2}
"""Integrator names and their codes (``multirate``: the slip contact's wheels at the speed loop's ticks, the body
at the substeps, ``physics.multirate``)."""
SEMI_IMPLICIT_EULER, RK4, MULTIRATE = INTEGRATORS.values()

# step status codes
OK, BAD_TORQUE, TORQUE_LIMIT, BAD_STATE, NONFINITE_RESULT, BAD_COMMAND, BAD_SHAPE = 0, 1, 2, 3, 4, 5, 6
# which array has the wrong shape, the index of a BAD_SHAPE status (compiled code reads past no array's end)
SHAPE_OF_STATE, SHAPE_OF_COMMAND, SHAPE_OF_ACTIVE, SHAPE_OF_TABLE, SHAPE_OF_DRIVE_STATE = 0, 1, 2, 3, 4

# what a task's kernel does with a row: leave it, score the step just taken, or observe a fresh reset
SKIP, STEP, RESET = 0, 1, 2
# a task's metric columns: reward, terminated, success, then its reward terms and its errors
REWARD, TERMINATED, SUCCESS = 0, 1, 2
FIRST_TERM = 3

# obstacle kinds, the first entry of an obstacle's row (a float, as the row is)
CIRCLE, BOX = 1.0, 2.0
# statuses of the scenario sampler (>= 0: success, the number of uniforms used)
OUT_OF_UNIFORMS, START_BLOCKED, GOAL_BLOCKED, NO_SCENARIO = -1, -2, -3, -4
