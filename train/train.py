"""The repository's entry to ``omni3-train`` (``omni3_gym.cli.train``): train PPO or SAC on an omni3_gym environment
from a YAML config."""

import sys

from omni3_gym.cli.train import run

if __name__ == "__main__":
    sys.exit(run())
