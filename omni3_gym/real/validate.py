"""How far a replay is from the run it predicts: the figures of the real-robot report.

Each takes a run and the model's ``ReplayResult`` of it (``replay``/``replay_batch``).
"""

from __future__ import annotations

import numpy as np

from omni3_gym.real.logs import RobotinoRun
from omni3_gym.real.replay import ReplayResult


def logged_speed(result: ReplayResult, speed_bias: float) -> np.ndarray:
    """(T, 3) rad/s: the model's motor speeds as the robot's sensor logs them, ``speed_bias`` rad/s
    nearer zero (``identify.ControllerFit.speed_bias``)."""
    return result.motor_speed - speed_bias * np.sign(result.motor_speed)


def speed_error_fraction(
    run: RobotinoRun, result: ReplayResult, speed_bias: float = 0.0, duration: float | None = None
) -> float:
    """RMS over the run's samples from the first turn of a wheel (and, with ``duration``, for that many
    seconds after it) of (logged - predicted) motor speed, over the RMS of the setpoints there."""
    moving = _moving(run, duration)
    error = run.motor_speed[moving] - logged_speed(result, speed_bias)[moving]
    return float(np.sqrt(np.mean(error**2)) / _setpoint_rms(run, duration))


def speed_spread_fraction(run: RobotinoRun) -> float:
    """The logged motor speeds' own RMS about their mean over the run's second half, over the RMS of the
    setpoints from the first turn of a wheel: the part of ``speed_error_fraction`` that no model of the
    mean can remove (the speed sensor's quantisation and ripple)."""
    steady = run.motor_speed[len(run) // 2 :]
    spread = np.sqrt(np.mean((steady - steady.mean(axis=0)) ** 2))
    return float(spread / _setpoint_rms(run))


def _moving(run: RobotinoRun, duration: float | None = None) -> slice:
    """The run's samples from the first turn of a wheel, for ``duration`` s after it if given."""
    if duration is None:
        return slice(run.start_index, None)
    end = int(np.searchsorted(run.t, run.t[run.start_index] + duration, side="left"))
    return slice(run.start_index, end)


def _setpoint_rms(run: RobotinoRun, duration: float | None = None) -> float:
    """rad/s: the RMS of the run's motor setpoints from the first turn of a wheel (for ``duration`` s if
    given): the scale of the speed figures."""
    return float(np.sqrt(np.mean(run.motor_speed_set[_moving(run, duration)] ** 2)))


def distance_travelled(run: RobotinoRun, window: int = 10) -> float:
    """m: the length of the camera's track, summed over steps of ``window`` samples (which averages out
    the camera's noise)."""
    if run.pose is None:
        raise ValueError(f"{run.path}: no camera pose")
    points = run.pose[::window, :2]
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def final_position_error(run: RobotinoRun, result: ReplayResult) -> float:
    """The distance (m) between the camera's final position and the model's, over the distance travelled."""
    if run.pose is None:
        raise ValueError(f"{run.path}: no camera pose")
    return float(np.hypot(*(result.pose[-1, :2] - run.pose[-1, :2])) / distance_travelled(run))
