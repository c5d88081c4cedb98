import math

import numpy as np
import pytest

from omni3_gym import HOBBY_BASE, PRESETS, ROBOTINO, RobotParams
from omni3_gym.params import as_robot_params


def test_defaults_are_the_robotino_class_base():
    p = RobotParams()
    assert (p.r, p.L, p.m1, p.I1, p.m2, p.I2) == (0.04, 0.125, 0.3, 2.5e-4, 10.0, 0.15)
    assert (p.f1, p.f2, p.f3, p.tau_max) == (0.02, 2.2, 0.27, 0.7)
    assert p == ROBOTINO


def test_derived_quantities_by_hand():
    p = RobotParams()
    assert p.total_mass == pytest.approx(10.9)  # 3 * 0.3 + 10
    assert p.yaw_inertia == pytest.approx(3 * 0.3 * 0.125**2 + 0.15)  # 0.1640625
    assert p.coupling_inertia == pytest.approx(1.5 * 2.5e-4 / 0.04**2)  # 0.234375 kg
    x = p.reduced_inertia
    assert x.shape == (3,)
    assert x[0] == pytest.approx(11.134375)
    assert x[1] == x[0]
    assert x[2] == pytest.approx(0.1640625 + 3 * 2.5e-4 * 0.125**2 / 0.04**2)  # 0.171386...


def test_reduced_inertia_is_the_rosenberg_x_matrix():
    from omni3_gym.reference.kinematics import world_jacobian

    p = HOBBY_BASE
    for theta in np.linspace(-3, 3, 7):
        K = -world_jacobian(theta, p.L) / p.r  # K = A1^-1 A2
        X = K.T @ (p.I1 * np.eye(3)) @ K + np.diag([p.total_mass, p.total_mass, p.yaw_inertia])
        np.testing.assert_allclose(X, np.diag(p.reduced_inertia), atol=1e-12)


def test_traction_limit_of_the_default_torque():
    p = RobotParams()
    mu = 0.5
    assert p.tau_max == pytest.approx(mu * p.total_mass * 9.81 / 3 * p.r, rel=0.02)


@pytest.mark.parametrize("field", ["m1", "I1", "r", "m2", "I2", "L", "tau_max", "friction_velocity"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_positive_fields_are_checked(field, value):
    with pytest.raises(ValueError, match=rf"RobotParams\.{field} must be"):
        RobotParams(**{field: value})


@pytest.mark.parametrize("field", ["f1", "f2", "f3"])
def test_friction_may_be_zero_but_not_negative(field):
    assert getattr(RobotParams(**{field: 0.0}), field) == 0.0
    with pytest.raises(ValueError, match=rf"RobotParams\.{field} must be >= 0, got -0.1"):
        RobotParams(**{field: -0.1})


def test_type_and_friction_name_errors():
    with pytest.raises(TypeError, match="RobotParams.m1"):
        RobotParams(m1="heavy")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="RobotParams.friction must be one of"):
        RobotParams(friction="viscous")


def test_frozen_and_replace_validates():
    p = RobotParams()
    with pytest.raises(AttributeError):
        p.m1 = 1.0  # type: ignore[misc]
    assert p.replace(m2=5.0).m2 == 5.0
    with pytest.raises(ValueError, match="RobotParams.m2"):
        p.replace(m2=-5.0)


def test_mapping_and_presets():
    assert as_robot_params({"m2": 3.0}).m2 == 3.0
    assert as_robot_params("hobby") is HOBBY_BASE
    assert as_robot_params(None) is ROBOTINO
    with pytest.raises(TypeError, match=r"unknown RobotParams field\(s\) \['mass'\]"):
        as_robot_params({"mass": 3.0})
    with pytest.raises(ValueError, match="unknown robot preset 'tank'"):
        as_robot_params("tank")
    # a calibrated robot is a whole parameter set, not a body: the message says how to use it
    with pytest.raises(ValueError, match=r"pass \*\*omni3_gym.real.presets.simulator_kwargs\('robotino_gray'\)"):
        as_robot_params("robotino_gray")
    assert set(PRESETS) == {"robotino", "hobby"}
    assert HOBBY_BASE.tau_max == 0.2 and HOBBY_BASE.I1 == 1.3e-3


@pytest.mark.parametrize("motorized", [False, True])
def test_derived_columns_are_the_same_bits_row_by_row_and_as_columns(motorized):
    """A reset's few rows are derived one at a time in Python floats, a large table as NumPy columns: for
    robots whose every base column is perturbed, both ways give the same bits."""
    from omni3_gym.params import DERIVED_COLUMNS, ROWS_ONE_AT_A_TIME, Col, ParameterSet, derive_columns

    n = 4 * ROWS_ONE_AT_A_TIME
    table = ParameterSet().table(n, motorized)
    base = [c for c in range(table.shape[1]) if Col(c).name not in DERIVED_COLUMNS]
    table[:, base] *= np.random.default_rng(0).uniform(0.5, 2.0, size=(n, len(base)))
    table[:, Col.load_offset_x] = np.random.default_rng(1).uniform(-0.05, 0.05, n)
    table[:, Col.misalignment_2] = np.random.default_rng(2).uniform(-0.3, 0.3, n)
    columns = table.copy()
    derive_columns(columns, motorized)
    assert not np.array_equal(columns, table)  # something was derived
    for k in range(0, n, 3):
        rows = table[k : k + 3].copy()
        derive_columns(rows, motorized)
        np.testing.assert_array_equal(rows, columns[k : k + 3], strict=True)


def test_help_of_an_env_class_works_right_after_import_omni3_gym():
    import subprocess
    import sys

    code = "import omni3_gym; help(omni3_gym.envs.GoToPoseEnv)"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "class GoToPoseEnv" in run.stdout
