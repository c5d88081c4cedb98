"""The simulator against a real Festo Robotino: its logged runs, and the model driven as the robot was.

``load_run(path)`` reads one log in SI units (``logs``); ``replay(run, robot)`` predicts it with the model
(``replay``), for example with a preset calibrated on the logs (``presets``: ``robotino_gray``,
``robotino_green``, ``robotino_table``). ``identify`` and ``calibrate`` fit the model to the logs,
``validate`` scores a replay.
"""

from omni3_gym.real.logs import LogFormatError, RobotinoRun, body_to_motor, load_folder, load_run, motor_to_body
from omni3_gym.real.replay import ReplayResult, replay, replay_batch

__all__ = [
    "LogFormatError",
    "ReplayResult",
    "RobotinoRun",
    "body_to_motor",
    "load_folder",
    "load_run",
    "motor_to_body",
    "replay",
    "replay_batch",
]
