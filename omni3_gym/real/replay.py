"""The simulator driven as a logged Robotino was: its motor setpoints, on its time base.

``replay(run, robot=...)`` steps the model (``Simulator`` with the ``wheel_velocity`` drive: the run's
motor setpoints through the gear are the PI loops' wheel-speed setpoints) and returns its prediction of
what the run logged. ``replay_batch`` does the same for many runs and parameter rows at once, one robot
of the batch per pair, which is how the identification evaluates the model.

Time: the model steps on a grid of about 10 ms (``replay_simulator``).
A logged setpoint holds from its time stamp (plus ``dead_time``) until the next one, as the logger sent
it; the predicted signals are sampled at the run's time stamps by linear interpolation between grid
points. The robot starts at rest at the origin of the run's start frame, the frame of ``run.pose``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike

import numpy as np

from omni3_gym import codes
from omni3_gym.actuators import motors
from omni3_gym.actuators.drives import new_drive_state
from omni3_gym.params import PRESETS, ParameterSet, as_robot_params
from omni3_gym.physics import rigid
from omni3_gym.physics.simulator import STATE_SIZE, Simulator
from omni3_gym.real.logs import GEAR_RATIO, MOTOR_SIGN, RobotinoRun
from omni3_gym.reference import kinematics

REPLAY_STEP = 0.01
"""s, about the step of the replay's grid (the signals are recorded on it)."""

REPLAY_SUBSTEP = 0.0025
"""s, the longest substep: 4 per period of the default 100 Hz loop."""


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """The model's prediction of a run, at the run's T time stamps, in the units of ``RobotinoRun``.

    Attributes:
        t: (T,) s, the run's time stamps.
        motor_speed: (T, 3) rad/s, motor side, with the log's signs.
        motor_current: (T, 3) A, magnitudes, as the log records them.
        pose: (T, 3) [m, m, rad] in the run's start frame.
        body_velocity: (T, 3) [m/s, m/s, rad/s], the body's own velocity in the robot frame (under the
            slip contact it is not what the wheel speeds imply).
        motor_speed_set: (T, 3) rad/s, the setpoints the model was given (the run's, delayed).
    """

    t: np.ndarray
    motor_speed: np.ndarray
    motor_current: np.ndarray
    pose: np.ndarray
    body_velocity: np.ndarray
    motor_speed_set: np.ndarray


def _held_setpoints(run: RobotinoRun, grid: np.ndarray, dead_time: float) -> np.ndarray:
    """The run's motor setpoints (S, 3) at the grid's times: the last one sent ``dead_time`` earlier, zero
    before the first."""
    index = np.searchsorted(run.t, grid - dead_time, side="right") - 1
    held = run.motor_speed_set[np.clip(index, 0, None)]
    held[index < 0] = 0.0
    return held


def _at(times: np.ndarray, grid: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` (S, k) on ``grid`` (S,), linearly interpolated at ``times`` (T,): (T, k)."""
    return np.stack([np.interp(times, grid, values[:, j]) for j in range(values.shape[1])], axis=1)


def _check_run(run: object) -> None:
    """A clear error for anything but a loaded run (a path is the usual mistake)."""
    if not isinstance(run, RobotinoRun):
        hint = " (a path: load it first, replay(load_run(path)))" if isinstance(run, (str, PathLike)) else ""
        raise TypeError(f"run must be a RobotinoRun from omni3_gym.real.load_run, got {type(run).__name__}{hint}")


def replay_batch(
    runs: Sequence[RobotinoRun],
    table: np.ndarray,
    simulator: Simulator,
    dead_time: float | np.ndarray = 0.0,
) -> list[ReplayResult]:
    """The model's prediction of each of N runs, robot ``i`` of the batch replaying ``runs[i]`` with the
    parameter row ``table[i]`` (``table`` (N, N_COLUMNS), or (1, N_COLUMNS) for all), and a dead time
    (s, scalar or (N,)) between a setpoint's time stamp and its arrival at the motor controllers.

    ``simulator`` must have the ``wheel_velocity`` drive; its ``dt`` is the grid step.
    """
    if simulator.drive.name != "wheel_velocity":
        raise ValueError(f"replay needs the wheel_velocity drive, got {simulator.drive.name!r}")
    n = len(runs)
    for run in runs:
        _check_run(run)
    if table.ndim != 2 or table.shape[0] not in (1, n):
        raise ValueError(f"table must have 1 or {n} rows (one per run), got shape {table.shape}")
    try:
        delays = np.broadcast_to(np.asarray(dead_time, dtype=np.float64), (n,))
    except (TypeError, ValueError):
        raise ValueError(f"dead_time must be a number of seconds (or one per run), got {dead_time!r}") from None
    if not np.all(np.isfinite(delays)) or np.any(delays < 0.0):
        raise ValueError(f"dead_time must be finite and >= 0 s, got {dead_time!r}")
    duration = max(float(run.t[-1]) for run in runs)
    steps = int(np.ceil(duration / simulator.dt)) + 1
    grid = np.arange(steps + 1) * simulator.dt
    # command at step k: held over [grid[k], grid[k + 1]); sampled at the step's start
    setpoints = np.stack([_held_setpoints(run, grid[:-1], float(d)) for run, d in zip(runs, delays, strict=True)], 1)
    wheel_setpoints = np.ascontiguousarray(setpoints / (MOTOR_SIGN * GEAR_RATIO))
    state = np.zeros((n, STATE_SIZE))
    drive_state = new_drive_state(n)
    table = np.ascontiguousarray(table, dtype=np.float64)
    slip = simulator.contact_code == codes.SLIP
    states = np.empty((steps + 1, n, STATE_SIZE))
    rates = np.zeros((steps + 1, n, 3))
    currents = np.zeros((steps + 1, n, 3))
    states[0] = state
    for k in range(steps):
        simulator.step_inplace(state, wheel_setpoints[k], table=table, drive_state=drive_state)
        states[k + 1] = state
        if slip:
            rates[k + 1] = drive_state[:, motors.WHEEL_RATE : motors.WHEEL_RATE + 3]
        else:
            rigid.wheel_rates_batch(table, state, rates[k + 1])
        motors.motor_currents_at_rates(table, rates[k + 1], drive_state, currents[k + 1])
    results = []
    for i, run in enumerate(runs):
        motor = _at(run.t, grid, rates[:, i] * (MOTOR_SIGN * GEAR_RATIO))
        pose = _at(run.t, grid, states[:, i, :3])
        velocity = kinematics.world_to_body(states[:, i, 2], states[:, i, 3:6])
        results.append(
            ReplayResult(
                t=run.t,
                motor_speed=motor,
                motor_current=np.abs(_at(run.t, grid, currents[:, i])),
                pose=pose,
                body_velocity=_at(run.t, grid, velocity),
                motor_speed_set=_at(run.t, grid[:-1], setpoints[:, i]),
            )
        )
    return results


def replay(
    run: RobotinoRun,
    robot: ParameterSet | str | None = None,
    dead_time: float = 0.0,
    friction_iterations: int = 16,
    fidelity: str = "fast",
) -> ReplayResult:
    """The model's prediction of ``run`` for one robot: a ``ParameterSet`` (robot, motor, controller), a
    calibrated preset's name (``omni3_gym.real.presets``: ``robotino_gray``...), or a robot preset's name
    with the default motor and controller (``None``: the ``robotino`` preset). ``fidelity``
    (``presets.FIDELITIES``) chooses how the slip contact is stepped."""
    from omni3_gym.real.presets import CALIBRATED

    _check_run(run)
    if isinstance(robot, ParameterSet):
        parameters = robot
    elif isinstance(robot, str) and robot in CALIBRATED:
        parameters = CALIBRATED[robot]
    elif isinstance(robot, str) and robot not in PRESETS:
        raise ValueError(
            f"unknown robot {robot!r}; calibrated presets: {sorted(CALIBRATED)}, robot presets: {sorted(PRESETS)}"
        )
    else:
        parameters = ParameterSet(robot=as_robot_params(robot))
    simulator = replay_simulator(parameters, friction_iterations, fidelity)
    return replay_batch([run], parameters.table(1, motorized=True), simulator, dead_time)[0]


def replay_simulator(parameters: ParameterSet, friction_iterations: int = 16, fidelity: str = "fast") -> Simulator:
    """The simulator a replay steps: the ``wheel_velocity`` drive on a grid of about ``REPLAY_STEP``
    (a whole number of controller periods). The rigid contact takes RK4 with substeps of at most
    ``REPLAY_SUBSTEP``, a whole number per period; the slip contact is stepped at ``fidelity``
    (``presets.slip_integration``: fast, or semi-implicit Euler at every tick of the loop)."""
    from omni3_gym.real.presets import slip_integration

    period = parameters.controller.period
    periods = max(1, round(REPLAY_STEP / period))
    if parameters.robot.contact == "slip":
        integration = slip_integration(periods * period, period, fidelity)
        if fidelity == "reference":  # substeps of at most REPLAY_SUBSTEP, as the rigid contact's
            integration["substeps"] = periods * max(1, math.ceil(period / REPLAY_SUBSTEP - 1e-9))
    else:
        integration = {"integrator": "rk4", "substeps": periods * max(1, math.ceil(period / REPLAY_SUBSTEP - 1e-9))}
    return Simulator(
        robot=parameters.robot,
        dt=periods * period,
        actuator="wheel_velocity",
        motor=parameters.motor,
        controller=parameters.controller,
        friction_iterations=friction_iterations,
        **integration,
    )
