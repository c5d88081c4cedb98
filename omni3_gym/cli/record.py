"""Record a trained run or the baseline on chosen scenarios: video, trajectory CSV and a figure.

    omni3-record --run-dir DIR [--model best|final|latest] [--scenarios 0 1] [--out-dir DIR]
                            [--format mp4|gif]
    omni3-record --policy baseline --env Omni3PathFollowing-v0 --path circle --speed 0.3
    omni3-record --run-dir DIR --env Omni3GoToPoseRealistic-v0   (the run's policy on another id)
    add --compare to draw the baseline beside the run in the figure

Scenario k is the evaluation scenario k (seed 10000 + k), as in evaluate.py.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from omni3_gym.cli import console
from omni3_gym.experiment.evaluation import baseline_act, load_run_policy, make_folder, model_label, probe_env
from omni3_gym.experiment.imports import import_learners
from omni3_gym.experiment.recording import rollout, write_csv, write_figure, write_video


def main(argv: list[str] | None = None) -> int:
    from omni3_gym.experiment.run_files import TRUST_PICKLES_HELP

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run-dir", type=Path)
    parser.add_argument("--model", choices=["best", "final", "latest"], default="best")
    parser.add_argument(
        "--trust-pickles",
        action="store_true",
        help=TRUST_PICKLES_HELP,
    )
    parser.add_argument("--policy", choices=["run", "baseline"], default="run")
    parser.add_argument("--env")
    parser.add_argument("--scenarios", type=int, nargs="+", default=[0])
    parser.add_argument("--out-dir", type=Path)
    parser.add_argument("--format", choices=["mp4", "gif"], default="mp4")
    parser.add_argument("--no-video", action="store_true")
    parser.add_argument("--compare", action="store_true")
    parser.add_argument("--path")
    parser.add_argument("--speed", type=float)
    args = parser.parse_args(argv)
    if min(args.scenarios) < 0:
        parser.error(f"--scenarios are evaluation scenario numbers, 0 or more; got {min(args.scenarios)}")
    repeated = sorted({k for k in args.scenarios if args.scenarios.count(k) > 1})
    if repeated:
        parser.error(f"--scenarios lists {repeated} more than once (each would overwrite its own files)")
    import_learners()  # torch's import with Ctrl-C held back (omni3_gym.experiment.imports)
    options: dict[str, Any] = {}
    if args.path:
        options["path"] = args.path
    if args.speed is not None:
        options["speed"] = args.speed
    try:
        policies = []
        if args.policy == "baseline":
            if not args.env:
                parser.error("--policy baseline needs --env ID")
            env_id, env_kwargs = args.env, {}
        else:
            if not args.run_dir:
                parser.error("give --run-dir DIR, or --policy baseline --env ID")
            make_act, config, model_path = load_run_policy(args.run_dir, args.model, args.trust_pickles)
            env_id, env_kwargs = config["env"]["id"], config["env"]["kwargs"]
            if args.env and args.env != env_id:  # the run's policy on another id (of the same spaces)
                env_id, env_kwargs = args.env, {}
            policies.append((config["algo"], model_label(args.run_dir, model_path, config["algo"]), make_act))
        if args.policy == "baseline" or args.compare:
            policies.append(("baseline", "baseline", baseline_act))
        # the id, its arguments, the reset options and the policy's spaces, before any folder is made
        probe = probe_env(env_id, env_kwargs, options or None)
        for _, _, make in policies:
            make(probe)
        probe.close()
        out_dir = args.out_dir or ((args.run_dir / "recordings") if args.run_dir else Path(f"recordings-{env_id}"))
        make_folder(out_dir, "--out-dir")
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for scenario in args.scenarios:
        episodes, labels = [], []
        for name, label, make_act in policies:
            episode = rollout(env_id, make_act, scenario, env_kwargs, options or None, frames=not args.no_video)
            stem = out_dir / f"{name}_scenario{scenario}"
            write_csv(stem.with_suffix(".csv"), episode["records"])
            if not args.no_video:
                write_video(stem.with_suffix(f".{args.format}"), episode["frames"], 1.0 / episode["dt"])
            episodes.append(episode)
            labels.append(label)
            outcome = "success" if episode["success"] else "no success"
            print(f"{label}, scenario {scenario}: {len(episode['records']) - 1} steps, {outcome} -> {stem}.*")
        figure = out_dir / f"scenario{scenario}.png"
        write_figure(figure, episodes, labels, f"{env_id}, scenario {scenario}")
        print(f"wrote {figure}")
    return 0


def run() -> int:
    """The console script ``omni3-record``."""
    return console(main, "the recording was not finished; nothing more was written")


if __name__ == "__main__":
    sys.exit(run())
