"""Evaluate a trained run or the baseline controller on a fixed, seeded set of scenarios.

    omni3-evaluate --run-dir DIR [--model best|final|latest] [--episodes 100] [--out FILE] [--compare]
    omni3-evaluate --policy baseline --env Omni3GoToPose-v0 [--out FILE]
    omni3-evaluate --run-dir DIR --env Omni3GoToPoseRealistic-v0 --set actuator=ideal --out FILE
    omni3-evaluate --run-dir DIR --robot robotino_green --fidelity reference --compare --out FILE
    options: --path FAMILY --speed V   fix the path family and reference speed (path following)
             --env ID                  evaluate a run's policy on another id (same observation and action spaces)
             --set KEY=VALUE           override an env keyword argument (the value is read as YAML)
             --randomize PRESET        randomised robots (omni3_gym.randomization.PRESETS, or 'none'): each
                                       scenario's robot is drawn from its seed, so every policy meets the same ones
             --robot NAME|FILE         a calibrated robot (omni3_gym.real.presets: robotino_gray, robotino_green,
                                       robotino_table, or a preset file of your own calibration, .json) with
                                       the id's latency and noise and no randomisation,
             [--fidelity reference]    stepped fast (default) or by the reference model
             --planner NAME            navigation: the baseline's planner, potential_field (default: on the
                                       range scan, as a policy sees) or grid (on the map); repeat for both

Prints a table and writes eval.json into the run folder evaluated, or to --out (the baseline alone:
only to --out). Each result is labelled with the model file it came from.
"""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path
from typing import Any

from omni3_gym.baselines.planner import PLANNERS
from omni3_gym.cli import console
from omni3_gym.experiment.config import parse_yaml
from omni3_gym.experiment.evaluation import (
    baseline_act,
    load_run_policy,
    model_label,
    on_calibrated_robot,
    probe_env,
    run_scenarios,
    summarize,
    table,
    writable_output,
    write_json,
)
from omni3_gym.experiment.imports import import_learners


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
    parser.add_argument("--env", help="environment id (with --policy baseline)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", type=Path)
    parser.add_argument("--compare", action="store_true", help="also run the baseline on the same scenarios")
    parser.add_argument("--path", help="path family for every scenario (path following)")
    parser.add_argument("--speed", type=float, help="reference speed in m/s for every scenario (path following)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="env keyword argument")
    parser.add_argument("--randomize", metavar="PRESET", help="evaluate on robots randomised by PRESET (or 'none')")
    parser.add_argument(
        "--robot", metavar="NAME|FILE", help="evaluate on a calibrated robot: a preset's name or a preset file (.json)"
    )
    parser.add_argument(
        "--fidelity", choices=["fast", "reference"], default=None, help="with --robot: how its slip contact is stepped"
    )
    parser.add_argument(
        "--planner",
        action="append",
        choices=list(PLANNERS),
        help="navigation: the baseline's planner (default potential_field, on the scan); repeat for several",
    )
    args = parser.parse_args(argv)
    import_learners()  # torch's import with Ctrl-C held back (omni3_gym.experiment.imports)
    overrides: dict[str, Any] = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"--set takes KEY=VALUE, got {item!r}")
        overrides[key] = parse_yaml(value)  # YAML 1.2 numbers, as in the configs (1e-3 is a float)
    if args.randomize is not None:
        from omni3_gym.randomization import PRESETS

        if args.randomize != "none" and args.randomize not in PRESETS:
            parser.error(f"--randomize must be one of {sorted(PRESETS)} or 'none', got {args.randomize!r}")
        overrides["randomize"] = None if args.randomize == "none" else args.randomize
    if args.fidelity is not None and args.robot is None:
        parser.error("--fidelity chooses how a calibrated robot is stepped: give it with --robot NAME")
    if args.robot is not None and args.randomize is not None:
        parser.error("--robot evaluates one calibrated robot, without randomisation: leave out --randomize")
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    options: dict[str, Any] = {}
    if args.path:
        options["path"] = args.path
    if args.speed is not None:
        options["speed"] = args.speed
    if args.planner and not (args.policy == "baseline" or args.compare):
        parser.error("--planner chooses the baseline's planner: give it with --policy baseline or --compare")
    summaries: dict[str, dict[str, Any]] = {}
    out = args.out or (args.run_dir / "eval.json" if args.run_dir else None)
    try:
        if args.out is not None:  # checked before minutes of scenarios (a run folder's own is checked as it loads)
            writable_output(args.out)
        if args.policy == "baseline":
            if not args.env:
                parser.error("--policy baseline needs --env ID")
            env_id, env_kwargs = args.env, dict(overrides)
            if args.run_dir:
                parser.error("--policy baseline takes --env, not --run-dir")
        else:
            if not args.run_dir:
                parser.error("give --run-dir DIR, or --policy baseline --env ID")
            make_act, config, model_path = load_run_policy(args.run_dir, args.model, args.trust_pickles)
            env_id, env_kwargs = config["env"]["id"], {**config["env"]["kwargs"], **overrides}
            if args.env and args.env != env_id:
                env_id, env_kwargs = args.env, dict(overrides)
        if args.robot is not None:
            env_kwargs = on_calibrated_robot(env_id, env_kwargs, args.robot, args.fidelity or "fast")
        # the arguments, the options, the policy's spaces and the planners, before any scenario runs
        probe = probe_env(env_id, env_kwargs, options or None)
        if args.policy == "run":
            make_act(probe)
        for planner in args.planner or []:
            baseline_act(probe, planner=planner)
        probe.close()
        if args.policy == "run":
            episodes = run_scenarios(env_id, make_act, args.episodes, env_kwargs, options or None)
            summaries[model_label(args.run_dir, model_path, config["algo"])] = summarize(episodes)
        if args.policy == "baseline" or args.compare:
            planners = args.planner or [None]
            for planner in planners:
                make = functools.partial(baseline_act, planner=planner)
                episodes_b = run_scenarios(env_id, make, args.episodes, env_kwargs, options or None)
                summaries["baseline" if planner is None else f"baseline ({planner})"] = summarize(episodes_b)
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    robot = f", robot {args.robot} ({args.fidelity or 'fast'})" if args.robot else ""
    print(f"{env_id}, {args.episodes} scenarios" + (f", options {options}" if options else "") + robot)
    print(table(summaries))
    # written only where asked (--out) or into the run folder evaluated; a baseline-only run writes nothing
    if out is not None:
        write_json(out, {"env_id": env_id, "env_kwargs": env_kwargs, "options": options, "results": summaries})
        print(f"wrote {out}")
    return 0


def run() -> int:
    """The console script ``omni3-evaluate``."""
    return console(main, "the evaluation was not finished; nothing more was written")


if __name__ == "__main__":
    sys.exit(run())
