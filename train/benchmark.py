"""The repository's entry to ``omni3-benchmark`` (``omni3_gym.cli.benchmark``): the benchmark: algorithm x task x seed
from configs, evaluated on fixed scenarios, aggregated with bootstrap intervals."""

import sys

from omni3_gym.cli.benchmark import run

if __name__ == "__main__":
    sys.exit(run())
