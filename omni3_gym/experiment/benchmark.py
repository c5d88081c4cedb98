"""The benchmark: algorithm x task x seed, trained from configs, evaluated on fixed scenarios and
aggregated over runs and tasks with stratified-bootstrap intervals (``experiment.intervals``; Agarwal et al.,
NeurIPS 2021).

A plan (``configs/benchmark.yaml``) names the seeds, the tasks, the algorithms with their budgets,
and the evaluation episodes. Run ``(algorithm, task, seed)`` trains ``configs/<algorithm>_<task>.yaml``
with the plan's overrides into the run folder ``OUT/<algorithm>/<task>/seed_<s>/run/``, then evaluates
its final model on scenarios ``EVAL_SEED + k`` (``evaluation.run_scenarios``) into ``result.json``
beside ``run/`` (with the cell's log, ``cell.log``). The baseline
controller is evaluated once per task on the same scenarios, into ``OUT/baseline/<task>/result.json``.

Every cell is resumable and claimed: a finished cell (its ``result.json``) is skipped, an interrupted
one continues from its latest checkpoint, and a cell is worked by one process at a time (a claim file
naming host and process; a claim whose process is gone on this host is taken over), so that several
runners, on one machine or on several sharing ``OUT``, split the cells between them.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from omni3_gym.experiment import config as config_module
from omni3_gym.experiment import intervals
from omni3_gym.experiment.parallel import parse_seeds

PLAN_KEYS = {"seeds", "episodes", "tasks", "algorithms"}
ALGORITHM_KEYS = {"timesteps", "set"}
BASELINE = "baseline"

# the task's precision: the key of ``evaluation.summarize``, its statistic, scale to the unit shown
PRECISION: dict[str, tuple[str, str, float, str]] = {
    "go_to_pose": ("final_position_error", "mean", 100.0, "final position error, cm"),
    "path_following": ("cross_track_rms", "mean", 100.0, "cross-track RMS, cm"),
}


@dataclass(frozen=True)
class Plan:
    seeds: tuple[int, ...]
    episodes: int
    tasks: tuple[str, ...]
    budgets: dict[str, int]  # algorithm -> environment steps per run
    overrides: dict[str, tuple[str, ...]]  # algorithm -> ``key.path=value`` for each of its runs
    configs: Path  # the folder of ``<algorithm>_<task>.yaml``
    source: str

    def config_path(self, algorithm: str, task: str) -> Path:
        return self.configs / f"{algorithm}_{task}.yaml"

    def cells(self) -> list[tuple[str, str, int]]:
        """(algorithm, task, seed), seeds outermost: a benchmark stopped part-way has every
        algorithm and task at its first seeds."""
        return [(a, t, s) for s in self.seeds for t in self.tasks for a in self.budgets]


def task_family(task: str) -> str:
    """``go_to_pose_realistic`` -> ``go_to_pose``: what the precision metric is."""
    return next(family for family in PRECISION if task.startswith(family))


def load_plan(path: str | Path) -> Plan:
    """Read and check a plan; ``ConfigError`` names the file and the key. Every config it names is
    loaded with its overrides, so that a bad one fails here, before any training."""
    path = Path(path)
    source = str(path)
    try:
        raw = config_module.parse_yaml(path.read_text())
    except FileNotFoundError as error:
        raise config_module.ConfigError(f"{source}: no such plan file") from error
    if not isinstance(raw, dict):
        raise config_module.ConfigError(f"{source}: the plan must be a mapping")
    unknown = set(raw) - PLAN_KEYS
    if unknown or PLAN_KEYS - set(raw):
        raise config_module.ConfigError(
            f"{source}: the plan's keys are {sorted(PLAN_KEYS)}; unknown {sorted(unknown)}, "
            f"missing {sorted(PLAN_KEYS - set(raw))}"
        )
    try:
        seeds = tuple(parse_seeds(str(raw["seeds"])))
    except ValueError as error:
        raise config_module.ConfigError(f"{source}: 'seeds': {error}") from None
    episodes = raw["episodes"]
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise config_module.ConfigError(f"{source}: 'episodes' must be an integer >= 1, got {episodes!r}")
    tasks = raw["tasks"]
    if not isinstance(tasks, list) or not tasks or not all(isinstance(t, str) for t in tasks):
        raise config_module.ConfigError(f"{source}: 'tasks' must be a list of task names, got {tasks!r}")
    for task in tasks:
        if not any(task.startswith(family) for family in PRECISION):
            raise config_module.ConfigError(f"{source}: 'tasks': {task!r} is not a {' or '.join(PRECISION)} task")
    algorithms = raw["algorithms"]
    if not isinstance(algorithms, dict) or not algorithms:
        raise config_module.ConfigError(f"{source}: 'algorithms' must map algorithm names to budgets")
    budgets: dict[str, int] = {}
    overrides: dict[str, tuple[str, ...]] = {}
    for name, spec in algorithms.items():
        where = f"{source}: 'algorithms.{name}'"
        if name not in config_module.ALGORITHMS:
            raise config_module.ConfigError(f"{where}: not one of {list(config_module.ALGORITHMS)}")
        if not isinstance(spec, dict) or set(spec) - ALGORITHM_KEYS or "timesteps" not in spec:
            raise config_module.ConfigError(f"{where} must be {{timesteps: N, set: [key=value, ...]}}, got {spec!r}")
        steps = spec["timesteps"]
        if isinstance(steps, float) and steps.is_integer():
            steps = int(steps)
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise config_module.ConfigError(f"{where}.timesteps must be an integer >= 1, got {steps!r}")
        items = spec.get("set", [])
        if not isinstance(items, list) or not all(isinstance(i, str) for i in items):
            raise config_module.ConfigError(f"{where}.set must be a list of key.path=value strings")
        budgets[name], overrides[name] = steps, tuple(items)
    plan = Plan(seeds, episodes, tuple(tasks), budgets, overrides, path.resolve().parent, source)
    for algorithm in plan.budgets:
        for task in plan.tasks:
            run_config(plan, algorithm, task, plan.seeds[0])
    return plan


def run_config(plan: Plan, algorithm: str, task: str, seed: int) -> dict[str, Any]:
    """The config of one run: its file, the plan's overrides, the budget and the seed."""
    path = plan.config_path(algorithm, task)
    if not path.exists():
        raise config_module.ConfigError(f"{plan.source}: {algorithm} on {task} needs the config {path}")
    overrides = [*plan.overrides[algorithm], f"total_timesteps={plan.budgets[algorithm]}", f"seed={seed}"]
    config = config_module.load(path, overrides)
    if config["algo"] != algorithm:
        raise config_module.ConfigError(f"{path}: 'algo' is {config['algo']!r}, but the file is named for {algorithm}")
    return config


def cell_dir(out: Path, algorithm: str, task: str, seed: int | None) -> Path:
    return out / algorithm / task if seed is None else out / algorithm / task / f"seed_{seed}"


def result_path(out: Path, algorithm: str, task: str, seed: int | None) -> Path:
    """Where a cell's result is: its presence marks the cell done."""
    return cell_dir(out, algorithm, task, seed) / "result.json"


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextmanager
def claim(folder: Path) -> Iterator[bool]:
    """Whether this process may work ``folder``: True once it holds ``folder/.claim`` (created
    exclusively, naming host and process), False while another live process holds it. A claim of a
    process that is gone from this host is taken over; one from another host is respected."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / ".claim"
    me = {"host": socket.gethostname(), "pid": os.getpid(), "since": time.time()}
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                holder = json.loads(path.read_text())
            except (OSError, ValueError):
                holder = {}
            if holder.get("host") == me["host"] and not _process_alive(int(holder.get("pid", -1))):
                path.unlink(missing_ok=True)  # its process died (killed, machine stopped): take it over
                continue
            yield False
            return
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        try:
            yield True
        finally:
            path.unlink(missing_ok=True)
        return
    yield False


def _precision(task: str, summary: dict[str, Any]) -> float | None:
    key, stat, _, _ = PRECISION[task_family(task)]
    value = summary.get(key)
    return value.get(stat) if isinstance(value, dict) else None


def run_cell(plan: Plan, out: Path, algorithm: str, task: str, seed: int | None) -> dict[str, Any] | None:
    """Train (or continue) and evaluate one run, or (``algorithm == BASELINE``, ``seed`` None) the
    baseline on one task. Returns its result, or None when another process holds the cell."""
    from omni3_gym.experiment.evaluation import baseline_act, load_run_policy, run_scenarios, summarize
    from omni3_gym.experiment.training import run_finished, train, write_atomically

    folder = cell_dir(out, algorithm, task, seed)
    result_file = result_path(out, algorithm, task, seed)
    if result_file.exists():
        return json.loads(result_file.read_text())
    with claim(folder) as mine:
        if not mine:
            return None
        started = time.perf_counter()
        make_act: Any
        if algorithm == BASELINE:
            any_algorithm = next(iter(plan.budgets))
            env_config = run_config(plan, any_algorithm, task, plan.seeds[0])["env"]
            make_act, training = baseline_act, {}
        else:
            assert seed is not None
            config = run_config(plan, algorithm, task, seed)
            env_config = config["env"]
            run_dir = folder / "run"
            if not run_finished(run_dir):
                config_module.check_runnable(config, str(plan.config_path(algorithm, task)))
                resume = (run_dir / "config.yaml").exists()
                command = ["train/benchmark.py", "cell", algorithm, task, str(seed)]
                train(config, run_dir, command, resume=resume, progress_bar=False)
            if not run_finished(run_dir):
                return None  # stopped by a signal: its checkpoint continues the cell next time
            training = json.loads((run_dir / "summary.json").read_text())
            make_act = load_run_policy(run_dir, "final")[0]
        eval_start = time.perf_counter()
        episodes = run_scenarios(env_config["id"], make_act, plan.episodes, env_config["kwargs"])
        summary = summarize(episodes)
        result = {
            "algorithm": algorithm,
            "task": task,
            "seed": seed,
            "env_id": env_config["id"],
            "timesteps": plan.budgets.get(algorithm, 0),
            "train_seconds": training.get("wall_clock_seconds", 0.0),
            "eval_seconds": time.perf_counter() - eval_start,
            "cell_seconds_this_session": time.perf_counter() - started,
            "success_rate": summary["success_rate"],
            "precision": _precision(task, summary),
            "summary": summary,
        }
        write_atomically(result_file, lambda p: p.write_text(json.dumps(result, indent=2)))
        return result


def collect(plan: Plan, out: Path) -> dict[str, Any]:
    """The results on disk: ``{algorithm: {task: [result per finished seed]}}``, the baseline's as
    one result per task."""
    found: dict[str, Any] = {}
    for algorithm in [*plan.budgets, BASELINE]:
        for task in plan.tasks:
            seeds: list[int | None] = [None] if algorithm == BASELINE else list(plan.seeds)
            for seed in seeds:
                path = result_path(out, algorithm, task, seed)
                if path.exists():
                    found.setdefault(algorithm, {}).setdefault(task, []).append(json.loads(path.read_text()))
    return found


def score_matrices(plan: Plan, results: dict[str, Any], key: str = "success_rate") -> dict[str, np.ndarray]:
    """``{algorithm: (runs, tasks)}`` of ``key`` for the algorithms with results on every task, over the
    seeds finished on all of them (``experiment.intervals``' layout). The baseline is one run."""
    matrices: dict[str, np.ndarray] = {}
    for algorithm in [*plan.budgets, BASELINE]:
        per_task = results.get(algorithm, {})
        if not all(task in per_task for task in plan.tasks):
            continue
        common = set.intersection(*(set(r["seed"] for r in per_task[task]) for task in plan.tasks))
        seeds = [s for s in ([None] if algorithm == BASELINE else plan.seeds) if s in common]
        if not seeds:
            continue
        rows = [[next(r[key] for r in per_task[task] if r["seed"] == s) for task in plan.tasks] for s in seeds]
        matrices[algorithm] = np.array(rows, dtype=float)
    return matrices


def interval_estimates(
    matrices: dict[str, np.ndarray], reps: int = intervals.REPS, seed: int = 0
) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, list[float]]]]:
    """IQM, mean and optimality gap over runs and tasks with 95 % stratified-bootstrap confidence intervals
    (``intervals.interval_estimates``): ``({algorithm: {"iqm": x, "mean": x, "optimality_gap": x}}, {algorithm:
    {name: [low, high]}})``."""
    return intervals.interval_estimates(matrices, reps, seed)


def improvement_over_baseline(
    matrices: dict[str, np.ndarray], reps: int = intervals.REPS, seed: int = 0
) -> dict[str, dict[str, Any]]:
    """P(algorithm > baseline), averaged over tasks, with its 95 % stratified-bootstrap interval."""
    if BASELINE not in matrices:
        return {}
    pairs = {a: (m, matrices[BASELINE]) for a, m in matrices.items() if a != BASELINE}
    return intervals.improvement_intervals(pairs, reps, seed) if pairs else {}


def per_task_intervals(
    plan: Plan, results: dict[str, Any], key: str, reps: int = 20_000, seed: int = 0
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{algorithm: {task: {"mean": x, "ci": [low, high], "runs": n}}}``: the mean of ``key`` over the
    seeds of one task, with a 95 % bootstrap interval (percentile) over those seeds."""
    rng = np.random.default_rng(seed)
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for algorithm, per_task in results.items():
        for task, rows in per_task.items():
            values = np.array([r[key] for r in rows if r[key] is not None], dtype=float)
            if values.size == 0:
                continue
            means = values[rng.integers(0, values.size, size=(reps, values.size))].mean(axis=1)
            out.setdefault(algorithm, {})[task] = {
                "mean": float(values.mean()),
                "ci": [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))],
                "runs": int(values.size),
            }
    return out


def performance_profiles(
    matrices: dict[str, np.ndarray], thresholds: np.ndarray, reps: int = 2_000, seed: int = 0
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The fraction of runs whose success rate exceeds each threshold, with 95 % intervals
    (``intervals.performance_profiles``)."""
    return intervals.performance_profiles(matrices, thresholds, reps, seed)
