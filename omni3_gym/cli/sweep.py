"""Sweep a config's hyperparameters with Optuna: pruning on the periodic evaluations, one shared study.

    omni3-sweep configs/ppo_go_to_pose.yaml --trials 20 [--workers K] [--dir DIR]
                          [--space FILE] [--storage PATH_OR_URL] [--study NAME] [--seed S]

The search space is the YAML beside the config (configs/NAME.sweep.yaml, see
omni3_gym.experiment.sweep). The study lives in DIR/journal.log (default DIR: runs/sweep-NAME), a
journal file with no server; ``--workers K`` runs K worker processes on it. To use more machines,
start the same command on each with ``--storage`` naming one journal file on a shared filesystem
(and ``--dir`` a shared folder), or a database URL: the workers share one study of ``--trials``
trials, each trial run once. When this command's workers end, DIR/best.yaml is the config with the
best trial's values, which ``train.py`` takes as it is.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from omni3_gym.cli import console


def main(argv: list[str] | None = None) -> int:
    from omni3_gym.experiment import config as config_module
    from omni3_gym.experiment import sweep
    from omni3_gym.experiment.evaluation import OutputPathError, make_folder
    from omni3_gym.experiment.imports import import_learners
    from omni3_gym.experiment.parallel import Job, python_command, report_failures, run_jobs

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("config", type=Path)
    parser.add_argument("--trials", type=int, required=True, help="trials in the whole study (all workers)")
    parser.add_argument("--space", type=Path, help="search space (default: CONFIG's NAME.sweep.yaml)")
    parser.add_argument("--dir", type=Path, help="sweep folder (default runs/sweep-NAME)")
    parser.add_argument("--storage", help="journal file or database URL shared by the workers")
    parser.add_argument("--study", help="study name (default: the config's name)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes on this machine")
    parser.add_argument("--seed", type=int, help="the sampler's seed")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)  # one of --workers' processes
    args = parser.parse_args(argv)
    import_learners()  # torch's import with Ctrl-C held back (omni3_gym.experiment.imports)
    if args.trials < 1:
        parser.error(f"--trials must be >= 1, got {args.trials}")
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.seed is not None and not 0 <= args.seed <= config_module.MAX_SEED - (args.workers - 1):
        parser.error(f"--seed must be in [0, 2**32 - {args.workers}] (worker k's sampler: seed + k), got {args.seed}")
    try:  # a path, or a bundled config's name
        args.config = config_module.resolve(args.config)
    except config_module.ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    sweep_dir = (args.dir or Path("runs") / f"sweep-{args.config.stem}").resolve()
    space_file = args.space or sweep.space_path(args.config)
    try:
        space = sweep.load_space(space_file)
        base = config_module.load(args.config)
        if not args.worker:  # checked once, before any worker starts
            sweep.check_space(base, space, str(args.config))
            if args.storage:  # a storage that cannot be opened, before the sweep folder is made
                sweep.storage(sweep_dir, args.storage)
            make_folder(sweep_dir, "--dir")
        if args.worker or args.workers == 1:
            sweep.work(args.config, space, sweep_dir, args.trials, args.storage, args.study, args.seed)
        else:
            sweep_dir.mkdir(parents=True, exist_ok=True)
            sweep.create_study(args.study or args.config.stem, sweep_dir, space, args.storage, args.seed)
            shared = ["--trials", str(args.trials), "--space", str(Path(space_file).resolve()), "--dir", str(sweep_dir)]
            for flag, value in (("--storage", args.storage), ("--study", args.study)):
                if value:
                    shared += [flag, value]
            jobs = [
                Job(
                    python_command(
                        "omni3_gym.cli.sweep",
                        str(args.config.resolve()),
                        *shared,
                        "--worker",
                        *(["--seed", str(args.seed + k)] if args.seed is not None else []),
                    ),
                    sweep_dir / f"worker_{k}.log",
                    Path.cwd(),
                    f"worker {k}",
                )
                for k in range(args.workers)
            ]
            if report_failures(run_jobs(jobs, args.workers)):
                return 1
        if args.worker:
            return 0
        study = sweep.create_study(args.study or args.config.stem, sweep_dir, space, args.storage)
        best = sweep.export_best(args.config, study, sweep_dir / "best.yaml")
    except (config_module.ConfigError, OutputPathError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    states: dict[str, int] = {}
    for trial in study.get_trials(deepcopy=False):
        states[trial.state.name] = states.get(trial.state.name, 0) + 1
    print(json.dumps({"sweep_dir": str(sweep_dir), "trials": states, "best": best}, indent=2))
    if best is not None:
        print(f"best config: {sweep_dir / 'best.yaml'} (python train/train.py {sweep_dir / 'best.yaml'})")
    return 0


def run() -> int:
    """The console script ``omni3-sweep``."""
    return console(main, "the study keeps its finished trials; run the command again to go on")


if __name__ == "__main__":
    sys.exit(run())
