"""The repository's entry to ``omni3-record`` (``omni3_gym.cli.record``): record a trained run or the baseline on
chosen scenarios: video, trajectory CSV and a figure."""

import sys

from omni3_gym.cli.record import run

if __name__ == "__main__":
    sys.exit(run())
