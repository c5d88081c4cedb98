"""How far the fast model of a calibrated preset is from its reference (``presets.FIDELITIES``).

Two checks, which ``bench/fidelity.py`` runs on the whole data set and the tests on the shipped runs:

* ``command_gaps``: the two models driven by the same random sequences of body-velocity commands, and the
  distance between their final positions over the distance travelled;
* ``held_out_gaps``: the report's held-out figures of a preset (``calibrate.held_out_figures``) at either
  fidelity, and their differences.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from omni3_gym.actuators.drives import new_drive_state
from omni3_gym.actuators.motors import WHEEL_RATE
from omni3_gym.params import ParameterSet
from omni3_gym.physics.simulator import Simulator
from omni3_gym.real import calibrate, presets
from omni3_gym.real.logs import RobotinoRun
from omni3_gym.reference.kinematics import wheel_speeds_from_body

COMMAND_HOLD = 1.0
"""s: how long each command of ``random_body_commands`` is held."""

COMMAND_SCALE = (0.5, 0.5, 2.0)
"""The largest body-velocity command of each axis (m/s, m/s, rad/s): within the envs' 0.8 m/s and 3 rad/s."""


def random_body_commands(rng: np.random.Generator, sequences: int, seconds: float, dt: float) -> np.ndarray:
    """(steps, sequences, 3) body-velocity commands (m/s, m/s, rad/s in the robot frame) at control period
    ``dt`` (s): per sequence, a new uniform command in ``±COMMAND_SCALE`` every ``COMMAND_HOLD`` s."""
    steps = round(seconds / dt)
    per_command = max(1, round(COMMAND_HOLD / dt))
    held = rng.uniform(-1.0, 1.0, size=(-(-steps // per_command), sequences, 3)) * np.array(COMMAND_SCALE)
    return np.repeat(held, per_command, axis=0)[:steps]


def drive_commands(simulator: Simulator, body_commands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step robots of ``simulator`` (a calibrated preset's, on the wheel-velocity drive) from rest at the origin
    under ``body_commands`` (steps, N, 3), each turned into the wheel speeds that would roll the robot so
    (eq. 2.4). Returns the final states (N, 9) and the distance each travelled (N,) m."""
    steps, n, _ = body_commands.shape
    state = np.zeros((n, 9))
    drive_state = new_drive_state(n)
    travelled = np.zeros(n)
    for k in range(steps):
        wheel = np.ascontiguousarray(wheel_speeds_from_body(simulator.params, body_commands[k]))
        before = state[:, :2].copy()
        simulator.step_inplace(state, wheel, drive_state=drive_state)
        travelled += np.hypot(*(state[:, :2] - before).T)
    assert np.all(np.isfinite(drive_state[:, WHEEL_RATE : WHEEL_RATE + 3]))
    return state, travelled


def command_gaps(name: str, sequences: int = 100, seconds: float = 10.0, seed: int = 0) -> np.ndarray:
    """(sequences,): for preset ``name``, the distance between the fast and the reference model's final
    positions over the distance the reference travelled, under the same ``random_body_commands``."""
    commands = random_body_commands(np.random.default_rng(seed), sequences, seconds, presets.DEFAULT_DT)
    final = {}
    for fidelity in presets.FIDELITIES:
        final[fidelity] = drive_commands(Simulator(**presets.simulator_kwargs(name, fidelity=fidelity)), commands)
    (fast, _), (reference, travelled) = final["fast"], final["reference"]
    return np.hypot(*(fast[:, :2] - reference[:, :2]).T) / travelled


HELD_OUT_FIGURES = ("current_error", "motor_speed_error", "body_speed_error", "final_position_error")
"""The held-out figures compared (each a median fraction over the runs)."""


def held_out_gaps(
    runs: Sequence[RobotinoRun], parameters: ParameterSet, speed_bias: float, dead_time: float
) -> dict[str, tuple[float, float]]:
    """Each of ``HELD_OUT_FIGURES`` of ``parameters`` on ``runs``, as (fast, reference)."""
    figures = {
        fidelity: calibrate.held_out_figures(runs, parameters, speed_bias, dead_time, fidelity)
        for fidelity in presets.FIDELITIES
    }
    return {name: (figures["fast"][name], figures["reference"][name]) for name in HELD_OUT_FIGURES}
