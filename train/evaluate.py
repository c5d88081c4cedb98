"""The repository's entry to ``omni3-evaluate`` (``omni3_gym.cli.evaluate``): evaluate a trained run or the baseline
controller on a fixed, seeded set of scenarios."""

import sys

from omni3_gym.cli.evaluate import run

if __name__ == "__main__":
    sys.exit(run())
