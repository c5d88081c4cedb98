"""``docs/benchmark.md``, ``docs/benchmark.json`` and the figures of ``docs/benchmark/``, from the
results a benchmark has on disk (``benchmark.collect``): whatever is finished is reported, and the
report says how many seeds each number rests on."""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from omni3_gym.experiment import benchmark
from omni3_gym.experiment.benchmark import BASELINE, PRECISION, Plan, task_family

TITLES = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "tqc": "TQC", BASELINE: "baseline"}


def _interval(point: float, ci: list[float], scale: float = 100.0, digits: int = 0) -> str:
    return f"{point * scale:.{digits}f} [{ci[0] * scale:.{digits}f}, {ci[1] * scale:.{digits}f}]"


def _machine() -> str:
    import os
    import platform

    cpu = platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30 if hasattr(os, "sysconf") else 0
    return f"{os.cpu_count()} cores ({cpu}), {memory:.0f} GiB, Python {platform.python_version()}"


def _interval_bar(ax: Any, row: int, interval: list[float], point: float, color: Any, scale: float = 1.0) -> None:
    """One row of an interval plot: the interval [low, high] as a bar, the point estimate as a tick."""
    low, high = interval
    ax.barh(row, scale * (high - low), left=scale * low, height=0.6, color=color, alpha=0.75)
    ax.plot([scale * point] * 2, [row - 0.3, row + 0.3], color="k", lw=1.5)


def _save(fig: Any, path: Path, written: list[Path]) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)


def _figures(plan: Plan, matrices: dict[str, np.ndarray], points: Any, intervals: Any, improvement: Any,
             folder: Path) -> list[Path]:  # fmt: skip
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    names = [a for a in [*plan.budgets, BASELINE] if a in matrices]
    colors = {name: plt.get_cmap("tab10")(k) for k, name in enumerate(names)}
    # interval estimates: IQM and mean of the success rate
    fig, axes = plt.subplots(1, 2, figsize=(9, 1.4 + 0.45 * len(names)), sharey=True)
    for ax, metric in zip(axes, ("iqm", "mean"), strict=True):
        for row, name in enumerate(names):
            _interval_bar(ax, row, intervals[name][metric], points[name][metric], colors[name], scale=100.0)
        ax.set_yticks(range(len(names)), [TITLES.get(n, n) for n in names])
        ax.set_xlim(-2, 102)
        ax.set_xlabel(f"success rate, {'IQM' if metric == 'iqm' else 'mean'} (%)")
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle("Success rate over all tasks and seeds, 95 % stratified-bootstrap intervals", fontsize=10)
    _save(fig, folder / "interval_estimates.png", written)
    # performance profiles
    thresholds = np.linspace(0.0, 1.0, 101)
    profiles, profile_cis = benchmark.performance_profiles(matrices, thresholds)
    fig, ax = plt.subplots(figsize=(6, 4))
    for name in names:
        ax.plot(100 * thresholds, profiles[name], color=colors[name], label=TITLES.get(name, name), lw=2)
        ax.fill_between(100 * thresholds, profile_cis[name][0], profile_cis[name][1], color=colors[name], alpha=0.15)
    ax.set_xlabel(r"success rate threshold $\tau$ (%)")
    ax.set_ylabel(r"fraction of runs with success rate $> \tau$")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title("Performance profiles (all tasks), 95 % intervals", fontsize=10)
    _save(fig, folder / "performance_profiles.png", written)
    if improvement:
        fig, ax = plt.subplots(figsize=(6, 1.4 + 0.45 * len(improvement)))
        for row, (name, value) in enumerate(improvement.items()):
            _interval_bar(ax, row, value["ci"], value["probability"], colors[name])
        ax.axvline(0.5, color="grey", ls="--", lw=1)
        ax.set_yticks(range(len(improvement)), [f"{TITLES.get(n, n)} > baseline" for n in improvement])
        ax.set_xlim(-0.02, 1.02)
        ax.set_xlabel("P(algorithm's success rate > the baseline's), averaged over tasks")
        ax.grid(axis="x", alpha=0.3)
        _save(fig, folder / "probability_of_improvement.png", written)
    return written


def write_report(
    plan: Plan, out: Path, doc: Path, command: str = "python train/benchmark.py report", note: str = ""
) -> list[Path]:
    """Write the report of the results under ``out``, with ``note`` (how the runs shared the machine)
    after the machine's description; returns the files written."""
    results = benchmark.collect(plan, out)
    matrices = benchmark.score_matrices(plan, results)
    successes = benchmark.per_task_intervals(plan, results, "success_rate")
    precision = benchmark.per_task_intervals(plan, results, "precision")
    points, intervals = benchmark.interval_estimates(matrices) if matrices else ({}, {})
    improvement = benchmark.improvement_over_baseline(matrices)
    doc.parent.mkdir(parents=True, exist_ok=True)
    figures_dir = doc.parent / doc.stem
    figures = _figures(plan, matrices, points, intervals, improvement, figures_dir) if matrices else []
    algorithms = list(plan.budgets)
    seeds_done = {
        a: {t: sorted(r["seed"] for r in results.get(a, {}).get(t, [])) for t in plan.tasks} for a in algorithms
    }
    train_seconds = [r["train_seconds"] for a in algorithms for rows in results.get(a, {}).values() for r in rows]
    per_algorithm_seconds = {
        a: [r["train_seconds"] for rows in results.get(a, {}).values() for r in rows] for a in algorithms
    }
    payload = {
        "generated": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "plan": {
            "source": plan.source,
            "seeds": list(plan.seeds),
            "episodes": plan.episodes,
            "tasks": list(plan.tasks),
            "budgets": plan.budgets,
            "overrides": {a: list(v) for a, v in plan.overrides.items()},
        },  # fmt: skip
        "machine": _machine(),
        "seeds_done": seeds_done,
        "aggregate_success": {
            "points": points,
            "intervals": intervals,
            "runs_per_task": {a: int(m.shape[0]) for a, m in matrices.items()},
        },  # fmt: skip
        "probability_of_improvement_over_baseline": improvement,
        "success_per_task": successes,
        "precision_per_task": precision,
        "results": results,
    }
    json_path = doc.with_suffix(".json")
    json_path.write_text(json.dumps(payload, indent=2))

    total_cells = len(plan.cells())
    done_cells = sum(len(v) for a in algorithms for v in seeds_done[a].values())
    lines = [
        "# Benchmark",
        "",
        f"*Generated by `{command}` on {payload['generated']} from the results in `{out.name}/`; the numbers",
        "and figures here are those files' and nothing else.*",
        "",
        f"**What was run.** Each of {', '.join(TITLES[a] for a in algorithms)} on each task "
        f"({', '.join(f'`{t}`' for t in plan.tasks)}), seeds {', '.join(map(str, plan.seeds))}: "
        f"{done_cells} of {total_cells} runs have finished"
        + (" (all of them)." if done_cells == total_cells else "; the others are still to run (see below)."),
        f"Each run trains `configs/<algorithm>_<task>.yaml` with the plan's budget (`{Path(plan.source).name}`) "
        f"and its final model is evaluated on {plan.episodes} fixed scenarios (those of `train/evaluate.py`, "
        "the same for every run); the baseline controller (`omni3_gym.baselines.controllers.BaselinePolicy`) is "
        "evaluated on the same scenarios, once per task (it is deterministic).",
        "",
        f"**Machine.** {payload['machine']}." + (f" {note}" if note else ""),
        "",
        "| algorithm | budget per run (env steps) | settings beyond the config | runs done | training time per "
        "run, median (s) |",
        "|---|---:|---|---:|---:|",
    ]
    for a in algorithms:
        seconds = per_algorithm_seconds[a]
        median = f"{statistics.median(seconds):.0f}" if seconds else "–"
        settings = ", ".join(f"`{s}`" for s in plan.overrides[a]) or "–"
        lines.append(f"| {TITLES[a]} | {plan.budgets[a]:,} | {settings} | {len(seconds)} | {median} |")
    if train_seconds:
        lines += ["", f"Training time of all finished runs: {sum(train_seconds) / 3600:.1f} h."]
    lines += [
        "",
        "Commands: `python train/benchmark.py run` (resumable; start it again to go on, on as many machines as "
        "share the output folder), then `python train/benchmark.py report`.",
        "",
        "## Success rate over all tasks",
        "",
        "IQM (interquartile mean), mean and optimality gap (how far the runs fall short of 100 % on average) over "
        "every run of every task, with 95 % stratified-bootstrap confidence intervals (`scipy.stats.bootstrap`, "
        "20,000 resamples, percentile intervals; runs resampled within each task). Only seeds finished on every "
        "task count here.",
        "",
    ]
    if matrices:
        lines += ["| algorithm | runs per task | IQM (%) [95 % CI] | mean (%) [95 % CI] | optimality gap (%) [95 % CI] "
                  "| P(> baseline) [95 % CI] |", "|---|---:|---:|---:|---:|---:|"]  # fmt: skip
        for a in [*algorithms, BASELINE]:
            if a not in matrices:
                continue
            p = improvement.get(a)
            better = f"{p['probability']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]" if p else "–"
            lines.append(
                f"| {TITLES[a]} | {matrices[a].shape[0]} | {_interval(points[a]['iqm'], intervals[a]['iqm'])} | "
                f"{_interval(points[a]['mean'], intervals[a]['mean'])} | "
                f"{_interval(points[a]['optimality_gap'], intervals[a]['optimality_gap'])} | {better} |"
            )
        lines += [
            "",
            "P(> baseline) is the probability that a run of the algorithm beats the baseline on a task "
            "(Mann–Whitney, ties counting one half), averaged over tasks; 0.5 means no better and no worse.",
            "",
            "![interval estimates](benchmark/interval_estimates.png)",
            "",
            "![performance profiles](benchmark/performance_profiles.png)",
            "",
        ]
        if improvement:
            lines += ["![probability of improvement](benchmark/probability_of_improvement.png)", ""]
    else:
        lines += ["No algorithm has results on every task yet.", ""]
    lines += [
        "## Per task",
        "",
        "Mean over the finished seeds, with a 95 % bootstrap interval over them (percentile, 20,000 resamples); "
        "the baseline's figure is its one evaluation.",
        "",
    ]
    header = "| task | " + " | ".join(TITLES[a] for a in [*algorithms, BASELINE]) + " |"
    rule = "|---|" + "---:|" * (len(algorithms) + 1)

    def task_rows(entries: dict[str, dict[str, Any]], scale: Any, digits: int) -> list[str]:
        rows = []
        for task in plan.tasks:
            factor = scale(task)
            cells = []
            for a in [*algorithms, BASELINE]:
                entry = entries.get(a, {}).get(task)
                if entry is None:
                    cells.append("–")
                elif a == BASELINE:  # one deterministic evaluation: no interval
                    cells.append(f"{entry['mean'] * factor:.{digits}f}")
                else:
                    cells.append(f"{_interval(entry['mean'], entry['ci'], factor, digits)} (n={entry['runs']})")
            rows.append(f"| `{task}` | " + " | ".join(cells) + " |")
        return rows

    lines += ["**Success rate (%)**", "", header, rule, *task_rows(successes, lambda _task: 100.0, 0)]
    lines += ["", "**Precision**: " + "; ".join(f"{f.replace('_', '-')}: {PRECISION[f][3]}" for f in PRECISION)
              + ", mean over the scenarios (all of them, reached or not).", "", header, rule]  # fmt: skip
    lines += task_rows(precision, lambda task: PRECISION[task_family(task)][2], 2)
    missing = [
        f"{TITLES[a]} on `{t}`: seeds {', '.join(str(s) for s in plan.seeds if s not in seeds_done[a][t])}"
        for a in algorithms
        for t in plan.tasks
        if len(seeds_done[a][t]) < len(plan.seeds)
    ]
    if missing:
        lines += ["", "## Still to run", "", *[f"- {m}" for m in missing]]
    lines.append("")
    doc.write_text("\n".join(lines))
    return [doc, json_path, *figures]
