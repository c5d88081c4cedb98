"""Writes docs/real_robot_training.md: policies trained for the real robot, evaluated on each calibrated surface.

Usage: python bench/transfer.py [--runs DIR] [--episodes 100] [--out docs/real_robot_training.md]

Each row of the tables is one command of ``omni3-evaluate`` (printed in the page): a run (or the baseline)
on a calibrated preset at reference fidelity (``--robot NAME --fidelity reference``), with the id's latency and
noise and no randomisation. The runs are those of ``--runs`` (default ``runs/``), trained by ``TRAININGS``.

A run that is missing is left out of the page, which says so. Each evaluation's JSON is kept in
``--runs``/transfer/ and reused when it is there, so the script can be run again after a new training.
"""

from __future__ import annotations

import argparse
import datetime
import json
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

HERE = Path(__file__).resolve().parents[1]
SURFACES = ("robotino_gray", "robotino_green", "robotino_table")
TRAININGS = (
    "omni3-train ppo_go_to_pose_calibrated --seed 11 --run-dir runs/ppo_v1_s11",
    "omni3-train ppo_go_to_pose_calibrated --seed 13 --run-dir runs/ppo_v1_s13",
    "omni3-train ppo_go_to_pose_realistic --seed 11 --run-dir runs/ppo_v0_s11",
    *(
        f"omni3-train ppo_go_to_pose_calibrated_without_{s} --seed 11 --run-dir runs/ppo_v1_without_{s}_s11"
        for s in ("gray", "green", "table")
    ),
    "omni3-train ppo_path_following_calibrated --seed 11 --run-dir runs/ppo_pf_v1_s11",
    "omni3-train ppo_navigation_calibrated --seed 11 --run-dir runs/ppo_nav_v1_s11",
)
"""The trainings of the runs the page evaluates (in ``--runs``)."""


def evaluate(out: Path, args: list[str], episodes: int) -> tuple[dict[str, Any], str]:
    """The summaries of ``train/evaluate.py ARGS --episodes N --fidelity reference --out OUT`` (run unless OUT is
    there) and the command."""
    command = [*args, "--fidelity", "reference", "--episodes", str(episodes)]
    shown = shlex.join(["omni3-evaluate", *command, "--out", "FILE"])
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(
            [sys.executable, "-m", "omni3_gym.cli.evaluate", *command, "--out", str(out)],
            cwd=HERE, check=True, capture_output=True,
        )  # fmt: skip
    return json.loads(out.read_text())["results"], shown


def _policy(results: dict[str, Any]) -> dict[str, Any]:
    return next(value for key, value in results.items() if not key.startswith("baseline"))


def _baseline(results: dict[str, Any]) -> dict[str, Any]:
    return next(value for key, value in results.items() if key.startswith("baseline"))


def _success(summary: dict[str, Any]) -> str:
    return f"{100 * summary['success_rate']:.0f} %"


def _time(summary: dict[str, Any]) -> str:
    median = summary["time_to_goal"]["median"]
    return "-" if median is None else f"{median:.2f} s"


def _cross_track(summary: dict[str, Any]) -> str:
    return f"{100 * summary['cross_track_rms']['mean']:.1f} cm"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=Path, default=HERE / "runs")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", type=Path, default=HERE / "docs" / "real_robot_training.md")
    args = parser.parse_args()
    store = args.runs / "transfer"
    sections: list[str] = []
    commands: list[str] = []
    missing: list[str] = []

    def have(name: str) -> bool:
        if (args.runs / name / "summary.json").exists():  # a finished run
            return True
        missing.append(name)
        return False

    def run_rows(run: str, robots: tuple[str, ...], compare: bool) -> dict[str, dict[str, Any]]:
        rows = {}
        for robot in robots:
            extra = ["--compare"] if compare else []
            results, shown = evaluate(
                store / f"{run}_{robot}.json",
                ["--run-dir", str(args.runs / run), "--robot", robot, *extra],
                args.episodes,
            )
            commands.append(shown)
            rows[robot] = results
        return rows

    if have("ppo_v1_s11"):
        rows = run_rows("ppo_v1_s11", SURFACES, compare=True)
        table = [
            [robot, _success(_policy(r)), _time(_policy(r)), _success(_baseline(r)), _time(_baseline(r))]
            for robot, r in rows.items()
        ]
        sections.append(
            "## Go-to-pose: PPO trained on `Omni3GoToPoseRealistic-v1`\n\n"
            + common.table(["robot", "PPO success", "PPO time to goal", "baseline success", "baseline time"], table)
        )
    if have("ppo_v1_s13"):
        rows = run_rows("ppo_v1_s13", SURFACES, compare=False)
        table = [[robot, _success(_policy(r)), _time(_policy(r))] for robot, r in rows.items()]
        sections.append(
            "### The same config, a second seed (13)\n\n"
            + common.table(["robot", "PPO success", "PPO time to goal"], table)
        )
    loo = []
    for robot in SURFACES:
        surface = robot.removeprefix("robotino_")
        run = f"ppo_v1_without_{surface}_s11"
        if have(run):
            r = run_rows(run, (robot,), compare=False)[robot]
            loo.append([robot, f"`robotino_calibrated_without_{surface}`", _success(_policy(r)), _time(_policy(r))])
    if loo:
        sections.append(
            "## Leave one surface out\n\nEach run trains with `randomize=robotino_calibrated_without_<surface>`: the "
            "v1 ranges restricted so that the surface's calibrated values lie outside them where they set it apart "
            "(`omni3_gym.randomization`, a restriction, not a refit), and is evaluated on that surface.\n\n"
            + common.table(["left out and evaluated on", "randomisation", "PPO success", "PPO time to goal"], loo)
        )
    if have("ppo_v0_s11"):
        rows = run_rows("ppo_v0_s11", SURFACES, compare=True)
        table = [[robot, _success(_policy(r)), _success(_baseline(r))] for robot, r in rows.items()]
        sections.append(
            "## The v0-trained policy on the same robots\n\nPPO trained on `Omni3GoToPoseRealistic-v0` "
            "(`configs/ppo_go_to_pose_realistic.yaml`), evaluated with v0's latency and noise:\n\n"
            + common.table(["robot", "PPO (v0) success", "baseline success"], table)
        )
    if have("ppo_pf_v1_s11"):
        rows = run_rows("ppo_pf_v1_s11", SURFACES, compare=True)
        table = [
            [robot, _success(_policy(r)), _cross_track(_policy(r)), _success(_baseline(r)), _cross_track(_baseline(r))]
            for robot, r in rows.items()
        ]
        sections.append(
            "## Path following: PPO trained on `Omni3PathFollowingRealistic-v1`\n\n"
            + common.table(["robot", "PPO success", "PPO cross-track RMS", "baseline success", "baseline RMS"], table)
        )
    if have("ppo_nav_v1_s11"):
        rows = run_rows("ppo_nav_v1_s11", SURFACES, compare=True)
        table = [[robot, _success(_policy(r)), _success(_baseline(r))] for robot, r in rows.items()]
        sections.append(
            "## Navigation: PPO trained on `Omni3NavigationRealistic-v1`\n\n"
            + common.table(["robot", "PPO success", "planner baseline success"], table)
        )
    header = (
        "# Training for the real robot\n\n"
        f"Written by `python bench/transfer.py` on {datetime.date.today()} ({common.machine()}). Each policy is "
        f"evaluated on {args.episodes} fixed scenarios on each calibrated Robotino (`omni3_gym.real.presets`) at "
        "reference fidelity, with its id's latency and noise and no randomisation; the baseline is the "
        "model-based controller on the same scenarios and robots.\n"
    )
    notes = [f"Not trained yet, so left out: {', '.join(missing)}."] if missing else []
    shown = "\n".join([*TRAININGS, "", *commands]).replace(str(args.runs), "runs")
    text = "\n\n".join([header, *sections, *notes, "## Commands\n\n```bash\n" + shown + "\n```"])
    args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
