"""The multirate step of the slip contact (``physics.multirate``) against its reference, the slip contact
stepped at every tick (``physics.slip``): steady states, random command sequences, the logged runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from omni3_gym.actuators.drives import new_drive_state
from omni3_gym.actuators.motors import WHEEL_RATE
from omni3_gym.physics.simulator import Simulator
from omni3_gym.real import fidelity, load_run, presets
from omni3_gym.reference.kinematics import body_velocity_from_wheel_speeds

DATA = Path(__file__).parents[1] / "fixtures" / "robotino"


def _steady(name: str, integrator: str, wheel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body velocity (3,) and drive state after 5 s of constant wheel-speed setpoints, 1 ms a step."""
    preset = presets.calibrated(name)
    simulator = Simulator(
        robot=preset.robot, motor=preset.motor, controller=preset.controller, actuator="wheel_velocity",
        dt=0.001, substeps=1, integrator=integrator,
    )  # fmt: skip
    state, drive_state = np.zeros((1, 9)), new_drive_state(1)
    for _ in range(5000):
        simulator.step_inplace(state, wheel[None], drive_state=drive_state)
    return state[0, 3:6], drive_state[0]


@pytest.mark.parametrize("name", sorted(presets.CALIBRATED))
def test_steady_slide_is_the_references_fixed_point(name):
    """Under held setpoints both models settle where every traction row's slip is ``eps lam`` and the friction
    balances the traction: the same body velocity to 1e-4 of it, although it is 20-60 % below what the wheels'
    speeds would roll (the slip) and the setpoints are truncated."""
    wheel = np.array([1.61, 0.86, -2.46])  # rad/s, a logged run's (table/exp..., 0.3 m/s at 70°)
    reference, reference_drive = _steady(name, "semi_implicit_euler", wheel)
    fast, fast_drive = _steady(name, "multirate", wheel)
    assert np.linalg.norm(fast - reference) < 1e-4 * np.linalg.norm(reference)
    wheels = slice(WHEEL_RATE, WHEEL_RATE + 3)
    np.testing.assert_allclose(fast_drive[wheels], reference_drive[wheels], rtol=5e-5)
    rolled = body_velocity_from_wheel_speeds(presets.calibrated(name).robot, reference_drive[wheels])
    assert 0.4 < np.linalg.norm(reference[:2]) / np.linalg.norm(rolled[:2]) < 0.95


@pytest.mark.parametrize("name", sorted(presets.CALIBRATED))
def test_random_command_sequences_end_within_a_fraction_of_a_percent(name):
    """100 sequences of 10 s of random body-velocity commands (held 1 s each): the fast model's final position
    is within 0.3 % of the distance travelled of the reference's at the median, 1 % at the 95th percentile
    (the issue's bounds are 1 % and 3 %; ``bench/fidelity.py`` measures 0.05-0.09 % and 0.12-0.28 %)."""
    gaps = fidelity.command_gaps(name, sequences=100, seconds=10.0)
    assert np.median(gaps) < 0.003
    assert np.percentile(gaps, 95) < 0.01


def test_held_out_figures_of_the_shipped_runs_agree_within_a_tenth_of_a_point():
    """The report's figures of the gray preset on the shipped gray runs, fast against reference."""
    runs = [load_run(DATA / "gray" / name) for name in ("exp00.csv", "exp18.csv", "exp100.csv")]
    gaps = fidelity.held_out_gaps(runs, presets.ROBOTINO_GRAY, speed_bias=0.0232, dead_time=0.0)
    assert set(gaps) == set(fidelity.HELD_OUT_FIGURES)
    for figure, (fast, reference) in gaps.items():
        assert abs(fast - reference) < 1e-3, figure
        assert 0.0 < reference < 0.3, figure


def test_a_robot_at_rest_without_commands_stays_exactly_at_rest():
    simulator = Simulator(**presets.simulator_kwargs("robotino_green"))
    state, drive_state = np.zeros((4, 9)), new_drive_state(4)
    for _ in range(50):
        simulator.step_inplace(state, np.zeros((4, 3)), drive_state=drive_state)
    assert np.all(state == 0.0)


def test_the_fast_fidelity_is_the_default_and_steps_the_body_at_10_ms():
    kwargs = presets.simulator_kwargs("robotino_gray")
    assert (kwargs["integrator"], kwargs["substeps"]) == ("multirate", 2)
    assert Simulator(**kwargs).update_every == 10  # ticks of 1 ms per body substep
    reference = presets.simulator_kwargs("robotino_gray", fidelity="reference")
    assert (reference["integrator"], reference["substeps"]) == ("semi_implicit_euler", 20)
    assert presets.slip_integration(0.03, 0.001)["substeps"] == 3
    assert presets.slip_integration(0.011, 0.001)["substeps"] == 11  # 11 ticks: no whole split of at most 10


def test_bad_settings_name_what_is_wrong():
    kwargs = presets.simulator_kwargs("robotino_gray")
    with pytest.raises(ValueError, match=r"fidelity must be one of \['fast', 'reference'\]"):
        presets.simulator_kwargs("robotino_gray", fidelity="exact")
    with pytest.raises(ValueError, match="must be a whole number of controller.period"):
        Simulator(**(kwargs | {"substeps": 3}))
    rigid = kwargs | {"robot": "robotino"}
    with pytest.raises(ValueError, match="rigid contact has no wheels of their own"):
        Simulator(**rigid)
    with pytest.raises(ValueError, match="integrator='semi_implicit_euler' or 'multirate'"):
        Simulator(**(kwargs | {"integrator": "rk4", "substeps": 20}))
