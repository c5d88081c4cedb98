"""The repository's entry to ``omni3-sweep`` (``omni3_gym.cli.sweep``): sweep a config's hyperparameters with Optuna:
pruning on the periodic evaluations, one shared study."""

import sys

from omni3_gym.cli.sweep import run

if __name__ == "__main__":
    sys.exit(run())
