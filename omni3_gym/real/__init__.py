"""The simulator against a real Festo Robotino: its logged runs, and the model driven as the robot was.

``load_run(path)`` reads one log in SI units (``logs``).
"""

from omni3_gym.real.logs import LogFormatError, RobotinoRun, body_to_motor, load_folder, load_run, motor_to_body

__all__ = ["LogFormatError", "RobotinoRun", "body_to_motor", "load_folder", "load_run", "motor_to_body"]
