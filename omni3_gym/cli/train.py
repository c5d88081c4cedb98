"""Train PPO or SAC on an omni3_gym environment from a YAML config.

    omni3-train configs/ppo_go_to_pose.yaml [--run-dir DIR] [--seed S] [--timesteps N]
                          [--set key.path=value ...] [--no-progress]
    omni3-train --resume DIR
    omni3-train CONFIG --seeds 0-9 [--workers K | --ray [ADDRESS]] [--run-dir DIR]

``--seeds`` trains one run per seed, in DIR/seed_<s>, as parallel worker processes (``--workers``, by
default one per core of this machine) or as Ray tasks (``--ray``: Ray started on this machine, or
``--ray ADDRESS`` to join a cluster whose nodes share DIR's filesystem); each writes its log to
DIR/seed_<s>.log. ``--resume DIR`` on such a folder continues every seed that has not finished.

Ctrl-C or SIGTERM saves a checkpoint before exiting (status 130 or 143); ``--resume`` continues
from the latest checkpoint to the configured total step count, or starts a run whose start failed. A finished
run is left as it is (status 0); ``--resume DIR --timesteps N``, N above the steps it trained, trains it further.
Resuming unpickles the checkpoint's model state and replay buffer (SB3 stores them so): only files that the
run's manifest.json lists with their SHA-256, as this package wrote them; ``--trust-pickles`` loads a folder
without a manifest (from before manifests) if you trust where it came from. Evaluating, recording and exporting
a run unpickle nothing.
The whole config is checked before any work (the run folder is created after): a bad key or value
exits with status 2 and a message naming the file and the key.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path
from typing import Any

from omni3_gym.cli import console


def main(argv: list[str] | None = None) -> int:
    # imported here, so that Ctrl-C during the imports is handled as during the rest of the start-up
    from omni3_gym.experiment import config as config_module
    from omni3_gym.experiment.evaluation import DamagedFileError, OutputPathError
    from omni3_gym.experiment.imports import import_learners
    from omni3_gym.experiment.run_files import TRUST_PICKLES_HELP
    from omni3_gym.experiment.training import new_run_dir, train

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "config", nargs="?", type=Path, help="YAML run config: a path, or a bundled config's name (ppo_go_to_pose)"
    )
    parser.add_argument("--run-dir", type=Path, help="run folder (default runs/<config>-<time>); must be new or empty")
    parser.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR from its latest checkpoint")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--timesteps", type=int, help="total environment steps (overrides the config)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--seeds", metavar="LIST", help="train one run per seed in parallel: 0-9, or 0,3,7")
    parser.add_argument("--workers", type=int, metavar="K", help="with --seeds: processes at once (default: cores)")
    parser.add_argument(
        "--ray", nargs="?", const="", metavar="ADDRESS", help="with --seeds: Ray tasks, locally or on a cluster"
    )
    parser.add_argument("--trust-pickles", action="store_true", help=TRUST_PICKLES_HELP)
    parser.add_argument("--verbose", type=int, default=0)
    args = parser.parse_args(argv)
    import_learners()  # torch's import with Ctrl-C held back (omni3_gym.experiment.imports)
    command = [sys.executable, *sys.argv] if argv is None else ["train/train.py", *argv]
    if (args.workers is not None or args.ray is not None) and not (args.seeds or args.resume):
        parser.error("--workers and --ray go with --seeds")
    if args.seeds is not None and args.seed is not None:
        parser.error("give --seed S (one run) or --seeds LIST (one run per seed), not both")
    if args.workers is not None and args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.config is not None:
        try:  # a path, or a bundled config's name
            args.config = config_module.resolve(args.config)
        except config_module.ConfigError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
    try:
        if args.seeds is not None or (args.resume and (args.resume / SEEDS_FILE).exists()):
            return _train_seeds(args, parser, config_module)
        if args.resume:
            if args.config or args.set or args.seed is not None:
                parser.error("--resume takes the run's own config; do not pass a config, --set or --seed")
            overrides = [f"total_timesteps={args.timesteps}"] if args.timesteps else []
            config = config_module.load(args.resume / "config.yaml", overrides)
            config_module.check_runnable(config, str(args.resume / "config.yaml"))  # it may have been edited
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
                        verbose=args.verbose, trust_pickles=args.trust_pickles)  # fmt: skip
    except (config_module.ConfigError, DamagedFileError, OutputPathError, FileExistsError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except OSError as error:  # a write that failed (a full disk): every file of the run is whole or absent
        print(f"error: {error}; the checkpoints written before are intact: free space, then --resume", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # before training started: no checkpoint yet
        print("interrupted during start-up; a run folder left behind starts again with --resume", file=sys.stderr)
        return 128 + signal.SIGINT
    if summary.get("already_finished"):
        print(
            f"{run_dir}: the run finished at {summary['timesteps']} steps; nothing was changed (to train it further, "
            f"--resume {run_dir} --timesteps N with N above {summary['timesteps']})",
            file=sys.stderr,
        )
        return 0
    print(json.dumps({"run_dir": str(run_dir), **summary}, indent=2))
    if summary["finished"]:
        return 0
    return 128 + int(signal.Signals[summary["stopped_by"]]) if summary["stopped_by"] else 1


SEEDS_FILE = "seeds.json"


def _train_seeds(args: argparse.Namespace, parser: argparse.ArgumentParser, config_module: Any) -> int:
    """One run per seed in RUN_DIR/seed_<s>, each a ``train.py`` process (or Ray task); ``seeds.json``
    keeps the jobs so that ``--resume RUN_DIR`` continues the unfinished ones."""
    from omni3_gym.experiment.evaluation import make_folder
    from omni3_gym.experiment.parallel import (
        Job,
        available_cores,
        parse_seeds,
        python_command,
        report_failures,
        run_jobs,
    )
    from omni3_gym.experiment.training import new_run_dir, run_finished

    if args.resume:
        if args.config or args.set or args.seeds:
            parser.error("--resume of a multi-seed folder takes its own config and seeds")
        run_dir = args.resume
        plan = json.loads((run_dir / SEEDS_FILE).read_text())
        seeds, fresh_args = plan["seeds"], plan["args"]
    else:
        if args.config is None:
            parser.error("--seeds needs a config file")
        try:
            seeds = parse_seeds(args.seeds)
        except ValueError as error:
            raise config_module.ConfigError(str(error)) from None
        overrides = list(args.set) + ([f"total_timesteps={args.timesteps}"] if args.timesteps is not None else [])
        config = config_module.load(args.config, overrides)  # every seed's config checked once, before any work
        config_module.check_runnable(config, str(args.config))
        run_dir = args.run_dir or new_run_dir(args.config)
        if run_dir.exists() and any(run_dir.iterdir()):
            raise FileExistsError(f"{run_dir} exists and is not empty; continue it with --resume {run_dir}")
        make_folder(run_dir, "--run-dir")
        fresh_args = [str(args.config.resolve()), *(a for item in args.set for a in ("--set", item))]
        if args.timesteps is not None:
            fresh_args += ["--timesteps", str(args.timesteps)]
        (run_dir / SEEDS_FILE).write_text(json.dumps({"seeds": seeds, "args": fresh_args}, indent=2))
    jobs = []
    for seed in seeds:
        seed_dir = (run_dir / f"seed_{seed}").resolve()
        if run_finished(seed_dir):
            continue
        if (seed_dir / "config.yaml").exists():
            job_args = ["--resume", str(seed_dir), *(["--trust-pickles"] if args.trust_pickles else [])]
        else:
            job_args = [*fresh_args, "--seed", str(seed), "--run-dir", str(seed_dir)]
        log = run_dir.resolve() / f"seed_{seed}.log"
        jobs.append(
            Job(python_command("omni3_gym.cli.train", *job_args, "--no-progress"), log, Path.cwd(), f"seed_{seed}")
        )
    workers = args.workers or min(len(jobs), available_cores()) or 1
    where = f"Ray ({args.ray or 'this machine'})" if args.ray is not None else f"{workers} worker process(es)"
    print(f"{len(jobs)} of {len(seeds)} seeds to train in {run_dir}, on {where}", file=sys.stderr)
    outcomes = run_jobs(jobs, workers, ray_address=args.ray or None, use_ray=args.ray is not None)
    failed = report_failures(outcomes)
    print(json.dumps({"run_dir": str(run_dir), "seeds": seeds, "failed": [o.job.name for o in failed]}, indent=2))
    return 1 if failed else 0


def run() -> int:
    """The console script ``omni3-train``."""
    return console(main, "during start-up; nothing was written")


if __name__ == "__main__":
    sys.exit(run())
