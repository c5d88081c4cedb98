"""Robustness: policies trained with domain randomisation against policies trained without, on robots
that neither met in training.

Usage: python bench/robustness.py [--randomized runs/benchmark/ppo/go_to_pose_realistic]
                                  [--nominal runs/robustness/nominal] [--episodes 100] [--out docs/robustness.md]

The randomised policies are the benchmark's PPO runs on ``Omni3GoToPoseRealistic-v0`` (the
"robotino" preset in training), the nominal ones ``configs/ppo_go_to_pose_realistic_nominal.yaml``
trained with ``train.py --seeds 0-4`` (the same env with one robot): same algorithm, settings and
budget. Each final model is evaluated with ``train/evaluate.py``'s scenarios (seeded, so every policy
meets the same robots) on the nominal robot, on the training preset, and on the held-out preset
``beyond_robotino``; every evaluation is kept in ``runs/robustness/evaluations/`` (``--cache``) and
skipped when found, so the job resumes where it stopped.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

from omni3_gym.experiment.evaluation import baseline_act, load_run_policy, run_scenarios, summarize  # noqa: E402

ENV_ID = "Omni3GoToPoseRealistic-v0"
CONDITIONS = {"nominal robot": None, "training preset (robotino)": "robotino", "held out (beyond_robotino)":
              "beyond_robotino"}  # fmt: skip


def run_dirs(root: Path) -> list[Path]:
    """The finished runs under ``root``: a seed folder's ``run/`` (benchmark) or ``seed_<s>/`` (--seeds)."""
    found = []
    for seed_dir in sorted(root.glob("seed_*")):
        run = seed_dir / "run" if (seed_dir / "run").exists() else seed_dir
        if (run / "model.zip").exists():
            found.append(run)
    return found


def mean_ci(values: list[float], reps: int = 20_000, seed: int = 0) -> tuple[float, float, float]:
    array = np.asarray(values, dtype=float)
    means = array[np.random.default_rng(seed).integers(0, array.size, (reps, array.size))].mean(axis=1)
    return float(array.mean()), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--randomized", type=Path, default=Path("runs/benchmark/ppo/go_to_pose_realistic"))
    parser.add_argument("--nominal", type=Path, default=Path("runs/robustness/nominal"))
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "robustness.md")
    parser.add_argument("--cache", type=Path, default=Path("runs/robustness/evaluations"))
    args = parser.parse_args()
    cache = args.cache
    cache.mkdir(parents=True, exist_ok=True)
    # label -> (the cache files' prefix, the runs)
    groups = {"trained with randomisation (robotino)": ("randomized", run_dirs(args.randomized)),
              "trained without (one nominal robot)": ("nominal", run_dirs(args.nominal))}  # fmt: skip
    baseline_group = "baseline controller (nominal model)"
    results: dict[str, dict[str, list[dict]]] = {}

    @functools.cache
    def policy(run: Path) -> tuple[Any, dict]:
        """A run's policy and config, loaded once, and only for an evaluation not yet cached."""
        make_act, config, _ = load_run_policy(run, "final")
        return make_act, config

    def evaluate_policy(run: Path, preset: str | None) -> dict:
        make_act, config = policy(run)
        kwargs = {**config["env"]["kwargs"], "randomize": preset}
        return summarize(run_scenarios(config["env"]["id"], make_act, args.episodes, kwargs))

    def evaluate_baseline(preset: str | None) -> dict:  # on the policies' env, with the condition's robots
        return summarize(run_scenarios(ENV_ID, baseline_act, args.episodes, {"randomize": preset}))

    def cached(label: str, condition: str, path: Path, evaluate: Callable[..., dict], *evaluate_args: Any) -> None:
        """The evaluation's summary from ``path``, or ``evaluate(*evaluate_args)`` written there first."""
        if not path.exists():
            summary = evaluate(*evaluate_args)
            path.write_text(json.dumps({"preset": CONDITIONS[condition], "summary": summary}, indent=2))
        results.setdefault(label, {}).setdefault(condition, []).append(json.loads(path.read_text())["summary"])

    for label, (prefix, runs) in groups.items():
        for run in runs:
            seed_name = run.parent.name if run.name == "run" else run.name
            for condition, preset in CONDITIONS.items():
                path = cache / f"{prefix}-{seed_name}-{preset or 'none'}.json"
                cached(label, condition, path, evaluate_policy, run, preset)
    for condition, preset in CONDITIONS.items():
        cached(baseline_group, condition, cache / f"baseline-{preset or 'none'}.json", evaluate_baseline, preset)
    lines = [
        "# Robustness: trained with randomisation, or without",
        "",
        f"*Generated by `python bench/robustness.py` on {common.machine()}.*",
        "",
        "PPO on `Omni3GoToPoseRealistic-v0` (body-velocity setpoints on the Robotino's motors, 40–60 ms of latency,",
        "sensor noise), 1 M steps per run, final models; each evaluated on the same 100 seeded scenarios "
        "(`train/evaluate.py`), whose robots are drawn from the scenario's seed. The held-out preset "
        "`beyond_robotino` lies beyond the training preset in every parameter (heavier payload, stickier floor, "
        "hotter windings, a flatter battery, 60 ms of command delay): neither group met those robots. "
        "Mean over the seeds with a 95 % bootstrap interval over them (20,000 resamples); the baseline "
        "controller, deterministic, is one evaluation.",
        "",
        "| evaluated on | policies | seeds | success (%) | final position error (cm) | time to goal, median (s) |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for condition in CONDITIONS:
        for group in [*groups, baseline_group]:
            rows = results.get(group, {}).get(condition, [])
            if not rows:
                continue
            success = mean_ci([100 * r["success_rate"] for r in rows])
            error = mean_ci([100 * r["final_position_error"]["mean"] for r in rows])
            times = [r["time_to_goal"]["median"] for r in rows if r["time_to_goal"]["median"] is not None]
            time_text = f"{np.mean(times):.2f}" if times else "–"
            lines.append(
                f"| {condition} | {group} | {len(rows)} | {success[0]:.1f} [{success[1]:.1f}, {success[2]:.1f}] | "
                f"{error[0]:.2f} [{error[1]:.2f}, {error[2]:.2f}] | {time_text} |"
            )
    lines.append("")
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
