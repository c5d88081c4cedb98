"""The repository's entry to ``omni3-export`` (``omni3_gym.cli.export``): export a trained run's policy as ONNX (and
TorchScript), to run on the robot without SB3."""

import sys

from omni3_gym.cli.export import run

if __name__ == "__main__":
    sys.exit(run())
