"""Train PPO or SAC on an omni3_gym environment from a YAML config.

    python train/train.py configs/ppo_go_to_pose.yaml [--run-dir DIR] [--seed S] [--timesteps N]
                          [--set key.path=value ...] [--no-progress]
    python train/train.py --resume DIR

Ctrl-C or SIGTERM saves a checkpoint before exiting (status 130 or 143); ``--resume`` continues
from the latest checkpoint to the configured total step count, or starts a run whose start failed.
The whole config is checked before any work (the run folder is created after): a bad key or value
exits with status 2 and a message naming the file and the key.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    # imported here, so that Ctrl-C during the imports is handled as during the rest of the start-up
    from omni3_gym.experiment import config as config_module
    from omni3_gym.experiment.evaluation import DamagedFileError
    from omni3_gym.experiment.training import new_run_dir, train

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("config", nargs="?", type=Path, help="YAML run config (see configs/)")
    parser.add_argument("--run-dir", type=Path, help="run folder (default runs/<config>-<time>); must be new or empty")
    parser.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR from its latest checkpoint")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--timesteps", type=int, help="total environment steps (overrides the config)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--verbose", type=int, default=0)
    args = parser.parse_args(argv)
    command = [sys.executable, *sys.argv] if argv is None else ["train/train.py", *argv]
    try:
        if args.resume:
            if args.config or args.set or args.seed is not None:
                parser.error("--resume takes the run's own config; do not pass a config, --set or --seed")
            overrides = [f"total_timesteps={args.timesteps}"] if args.timesteps else []
            config = config_module.load(args.resume / "config.yaml", overrides)
            run_dir = args.resume
        else:
            if args.config is None:
                parser.error("a config file is required (or --resume DIR)")
            overrides = list(args.set)
            if args.seed is not None:
                overrides.append(f"seed={args.seed}")
            if args.timesteps is not None:
                overrides.append(f"total_timesteps={args.timesteps}")
            config = config_module.load(args.config, overrides)
            config_module.check_runnable(config, str(args.config))
            run_dir = args.run_dir or new_run_dir(args.config)
        summary = train(config, run_dir, command, resume=bool(args.resume), progress_bar=not args.no_progress,
                        verbose=args.verbose)  # fmt: skip
    except (config_module.ConfigError, DamagedFileError, FileExistsError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # a write that failed (a full disk): every file of the run is whole or absent
        print(f"error: {error}; the checkpoints written before are intact: free space, then --resume", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # before training started: no checkpoint yet
        print("interrupted during start-up; a run folder left behind starts again with --resume", file=sys.stderr)
        return 128 + signal.SIGINT
    print(json.dumps({"run_dir": str(run_dir), **summary}, indent=2))
    if summary["finished"]:
        return 0
    return 128 + int(signal.Signals[summary["stopped_by"]]) if summary["stopped_by"] else 1


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # during the imports, before main's own handling
        print("interrupted during start-up; nothing was written", file=sys.stderr)
        sys.exit(128 + signal.SIGINT)
