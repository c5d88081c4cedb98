"""Hyperparameter sweeps with Optuna: a search space in YAML beside the config, pruning on the periodic
evaluations, and one study shared by every worker that points at the same storage.

The search space of ``configs/NAME.yaml`` is ``configs/NAME.sweep.yaml``::

    metric: mean_reward          # or success_rate: of the last periodic evaluation, maximised
    timesteps: 300000            # each trial's budget (default: the config's total_timesteps)
    fixed: {eval.freq: 50000}    # config values every trial takes (key path -> value)
    pruner: {n_startup_trials: 4, n_warmup_evaluations: 2}   # Optuna's median pruner
    params:                      # config key path -> distribution
      algo_kwargs.learning_rate: {type: float, low: 1.0e-5, high: 1.0e-3, log: true}
      algo_kwargs.n_epochs: {type: int, low: 3, high: 10}
      algo_kwargs.gamma: {type: categorical, choices: [0.98, 0.99, 0.995]}

Storage: by default a journal file, ``SWEEP_DIR/journal.log``, with no server. Workers on other
machines join the same study by pointing at the same storage: that journal file on a shared
filesystem, or a database URL (``sqlite:///...``, ``postgresql://...``, ``mysql://...``). Trial ``n``
trains in ``SWEEP_DIR/trial_<n>/`` (an ordinary run folder). The study holds exactly ``trials`` trials:
a worker takes the next trial number under the journal's lock and stops once the numbers reach
``trials``; with a database (no shared lock) a worker that draws a number past the end records that
trial as failed, tagged ``surplus``, and stops. ``best.yaml`` is the config with the best trial's
values and the config's own budget and settings (the ``fixed`` values are the trials' settings, not
the result's): ``train.py`` takes it as it is.
"""

from __future__ import annotations

import copy
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from omni3_gym.experiment import config as config_module

SPACE_KEYS = {"metric", "timesteps", "fixed", "pruner", "params"}
METRICS = ("mean_reward", "success_rate")
PRUNER_KEYS = {"n_startup_trials", "n_warmup_evaluations"}
DATABASE_SCHEMES = ("sqlite:", "postgresql", "mysql")


@dataclass(frozen=True)
class SearchSpace:
    metric: str
    timesteps: int | None
    n_startup_trials: int
    n_warmup_evaluations: int
    params: dict[str, dict[str, Any]]
    fixed: dict[str, Any]
    source: str


def space_path(config_path: Path) -> Path:
    return config_path.with_name(f"{config_path.stem}.sweep.yaml")


def _error(source: str, message: str) -> config_module.ConfigError:
    return config_module.ConfigError(f"{source}: {message}")


def _check_distribution(source: str, key: str, spec: Any) -> dict[str, Any]:
    where = f"'params.{key}'"
    if not isinstance(spec, dict) or spec.get("type") not in ("float", "int", "categorical"):
        raise _error(source, f"{where} must be a mapping with type float, int or categorical, got {spec!r}")
    kind = spec["type"]
    if kind == "categorical":
        if set(spec) != {"type", "choices"} or not isinstance(spec["choices"], list) or not spec["choices"]:
            raise _error(source, f"{where}: a categorical takes a non-empty list 'choices'")
        return dict(spec)
    allowed = {"type", "low", "high", "log"} | ({"step"} if kind == "int" else set())
    if set(spec) - allowed or not {"low", "high"} <= set(spec):
        raise _error(
            source, f"{where}: a {kind} takes low, high and optionally {sorted(allowed - {'type', 'low', 'high'})}"
        )
    number = (int,) if kind == "int" else (int, float)
    low, high = spec["low"], spec["high"]
    for name, value in (("low", low), ("high", high)):
        if isinstance(value, bool) or not isinstance(value, number) or not math.isfinite(value):
            raise _error(
                source, f"{where}.{name} must be a finite {'integer' if kind == 'int' else 'number'}, got {value!r}"
            )
    if not low < high:
        raise _error(source, f"{where}: low must be below high, got {low!r} and {high!r}")
    if spec.get("log") and low <= 0:
        raise _error(source, f"{where}: a log-scale range must be positive, got low {low!r}")
    return dict(spec)


def load_space(path: str | Path) -> SearchSpace:
    """Read and check a search space; ``ConfigError`` names the file and the key."""
    path = Path(path)
    source = str(path)
    try:
        raw = config_module.parse_yaml(path.read_text())
    except FileNotFoundError as error:
        raise _error(source, "no such search-space file (the sweep of NAME.yaml is NAME.sweep.yaml)") from error
    if not isinstance(raw, dict):
        raise _error(source, "the search space must be a mapping")
    unknown = set(raw) - SPACE_KEYS
    if unknown:
        raise _error(source, f"unknown key(s) {sorted(unknown)}; known: {sorted(SPACE_KEYS)}")
    metric = raw.get("metric", "mean_reward")
    if metric not in METRICS:
        raise _error(source, f"'metric' must be one of {list(METRICS)}, got {metric!r}")
    timesteps = raw.get("timesteps")
    if isinstance(timesteps, float) and timesteps.is_integer():
        timesteps = int(timesteps)
    if timesteps is not None and (isinstance(timesteps, bool) or not isinstance(timesteps, int) or timesteps < 1):
        raise _error(source, f"'timesteps' must be an integer >= 1, got {timesteps!r}")
    pruner = raw.get("pruner", {})
    if not isinstance(pruner, dict) or set(pruner) - PRUNER_KEYS:
        raise _error(source, f"'pruner' takes {sorted(PRUNER_KEYS)}, got {pruner!r}")
    for key, value in pruner.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise _error(source, f"'pruner.{key}' must be an integer >= 0, got {value!r}")
    params = raw.get("params")
    if not isinstance(params, dict) or not params:
        raise _error(source, "'params' must map config key paths to distributions")
    checked = {str(key): _check_distribution(source, str(key), spec) for key, spec in params.items()}
    fixed = raw.get("fixed", {})
    if not isinstance(fixed, dict):
        raise _error(source, f"'fixed' must map config key paths to values, got {fixed!r}")
    both = sorted(set(fixed) & set(checked))
    if both:
        raise _error(source, f"{both} are both fixed and searched")
    return SearchSpace(
        metric, timesteps, pruner.get("n_startup_trials", 4), pruner.get("n_warmup_evaluations", 1), checked,
        {str(k): v for k, v in fixed.items()}, source,
    )  # fmt: skip


def trial_config(base: dict[str, Any], space: SearchSpace, values: dict[str, Any], source: str) -> dict[str, Any]:
    """The base config with the space's fixed values and the trial's ``values`` at their key paths and
    the trial budget, validated as a config is."""
    raw = copy.deepcopy(base)
    for key, value in {**space.fixed, **values}.items():
        config_module.set_path(raw, key, value, source)
    if space.timesteps is not None:
        raw["total_timesteps"] = space.timesteps
    config = config_module.validate(raw, source)
    if config["eval"]["freq"] > config["total_timesteps"]:
        raise config_module.ConfigError(
            f"{source}: eval.freq ({config['eval']['freq']}) is above the trial's {config['total_timesteps']} "
            "steps, so no trial would be evaluated: lower it in 'fixed'"
        )
    return config


def check_space(base: dict[str, Any], space: SearchSpace, config_source: str) -> None:
    """Every key of the space is a key of the config schema and every corner of it a runnable config."""
    corners: list[dict[str, Any]] = [{}, {}]
    for key, spec in space.params.items():
        low, high = (
            (spec["choices"][0], spec["choices"][-1]) if spec["type"] == "categorical" else (spec["low"], spec["high"])
        )
        corners[0][key], corners[1][key] = low, high
    for values in corners:
        config = trial_config(base, space, values, f"{space.source} with {config_source}")
        config_module.check_runnable(config, f"{space.source} with {config_source}")


def storage(sweep_dir: Path, url: str | None) -> Any:
    """The study's storage: a journal file (the default ``sweep_dir/journal.log``, or the path ``url``),
    or a database URL."""
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalFileOpenLock

    path = _journal_path(sweep_dir, url)
    if path is None:  # a database URL: _journal_path says so
        try:
            return optuna.storages.RDBStorage(str(url))
        except Exception as error:  # SQLAlchemy's errors (no such driver, file or server): the URL is the cause
            reason = str(error).splitlines()[0]
            raise config_module.ConfigError(f"--storage {url}: cannot open the database ({reason})") from None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return optuna.storages.JournalStorage(JournalFileBackend(str(path), JournalFileOpenLock(str(path))))
    except OSError as error:
        flag = "--storage" if url else "--dir"
        raise config_module.ConfigError(f"{flag}: cannot write the study's journal {path} ({error.strerror})") from None


def _journal_path(sweep_dir: Path, url: str | None) -> Path | None:
    """The journal file of the study (the default ``sweep_dir/journal.log``, or the path ``url``); None
    when ``url`` names a database."""
    if url and url.startswith(DATABASE_SCHEMES):
        return None
    if url and "://" in url:  # a URL of no database SQLAlchemy serves here, not a file named "x://y"
        raise config_module.ConfigError(
            f"--storage {url}: a database URL must start with one of {list(DATABASE_SCHEMES)}; a journal file is a path"
        )
    return Path(url) if url else sweep_dir / "journal.log"


def _ask_lock(sweep_dir: Path, url: str | None) -> Any:
    """A lock around "count, then ask" for journal storage (a file beside the journal); None for a database."""
    from optuna.storages.journal import JournalFileOpenLock

    path = _journal_path(sweep_dir, url)
    return None if path is None else JournalFileOpenLock(f"{path}.ask")


def _suggest(trial: Any, key: str, spec: dict[str, Any]) -> Any:
    if spec["type"] == "categorical":
        return trial.suggest_categorical(key, spec["choices"])
    if spec["type"] == "int":
        return trial.suggest_int(key, spec["low"], spec["high"], step=spec.get("step", 1), log=spec.get("log", False))
    return trial.suggest_float(key, float(spec["low"]), float(spec["high"]), log=spec.get("log", False))


def create_study(name: str, sweep_dir: Path, space: SearchSpace, url: str | None, seed: int | None = None) -> Any:
    import optuna

    pruner = optuna.pruners.MedianPruner(
        n_startup_trials=space.n_startup_trials, n_warmup_steps=space.n_warmup_evaluations
    )
    sampler = optuna.samplers.TPESampler(seed=seed)
    return optuna.create_study(
        study_name=name, storage=storage(sweep_dir, url), direction="maximize", sampler=sampler, pruner=pruner,
        load_if_exists=True,
    )  # fmt: skip


def work(
    config_path: Path,
    space: SearchSpace,
    sweep_dir: Path,
    trials: int,
    url: str | None = None,
    study_name: str | None = None,
    seed: int | None = None,
) -> list[int]:
    """One worker: take trials of the shared study until it holds ``trials``; returns the numbers this
    worker ran."""
    import optuna

    base = config_module.parse_yaml(config_path.read_text())
    name = study_name or config_path.stem
    study = create_study(name, sweep_dir, space, url, seed)
    lock = _ask_lock(sweep_dir, url)
    ran: list[int] = []
    while True:
        if lock is not None:
            lock.acquire()
        try:
            if len(study.get_trials(deepcopy=False)) >= trials:
                break
            trial = study.ask()
        finally:
            if lock is not None:
                lock.release()
        if trial.number >= trials:  # a database's race: this number is past the study's end
            trial.set_user_attr("surplus", True)
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            break
        ran.append(trial.number)
        if not _run_trial(study, trial, space, base, sweep_dir, config_path):
            break  # stopped by a signal
    return ran


def _run_trial(
    study: Any, trial: Any, space: SearchSpace, base: dict[str, Any], sweep_dir: Path, config_path: Path
) -> bool:
    """Train trial ``trial`` in ``sweep_dir/trial_<n>``, reporting each evaluation for pruning, and tell
    the study its outcome; False when a signal stopped it (the trial is recorded as failed)."""
    import optuna

    from omni3_gym.experiment.training import train

    values = {key: _suggest(trial, key, spec) for key, spec in space.params.items()}
    config = trial_config(base, space, values, f"{space.source} trial {trial.number}")
    reported: list[float] = []

    def after_eval(steps: int, mean_reward: float, success_rate: float | None) -> bool:
        value = mean_reward if space.metric == "mean_reward" else success_rate
        if value is None:
            raise config_module.ConfigError(f"{space.source}: metric success_rate, but the env reports none")
        trial.report(float(value), len(reported))
        reported.append(float(value))
        return not trial.should_prune()

    run_dir = sweep_dir / f"trial_{trial.number}"
    trial.set_user_attr("run_dir", str(run_dir))
    trial.set_user_attr("worker", f"{os.uname().nodename}:{os.getpid()}")
    try:
        summary = train(config, run_dir, ["train/sweep.py", str(config_path)], progress_bar=False,
                        after_eval=after_eval)  # fmt: skip
    except Exception:
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        raise
    if summary["stopped_by"] == "after_eval":
        study.tell(trial, state=optuna.trial.TrialState.PRUNED)
    elif summary["stopped_by"] is not None:
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        return False
    elif not reported:
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        raise config_module.ConfigError(
            f"{config_path}: trial {trial.number} ran no periodic evaluation; make eval.freq at most the "
            "trial's timesteps"
        )
    else:
        study.tell(trial, reported[-1])
    return True


def export_best(config_path: Path, study: Any, out: Path) -> dict[str, Any] | None:
    """Write the config with the best complete trial's values (and the config's own budget) to ``out``;
    returns ``{"number", "value", "params"}`` or None when no trial has completed."""
    import optuna

    complete = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    if not complete:
        return None
    best = max(complete, key=lambda t: t.value)
    raw = config_module.parse_yaml(config_path.read_text())
    for key, value in best.params.items():  # the searched values; the fixed ones were the trials' settings
        config_module.set_path(raw, key, value, str(config_path))
    config = config_module.validate(raw, str(config_path))
    header = (
        f"# {config_path.name} with the best trial ({best.number}, {best.value:.6g}) of the sweep in {out.parent}\n"
    )
    out.write_text(header + yaml.safe_dump(config, sort_keys=False))
    info = {"number": best.number, "value": best.value, "params": best.params}
    (out.parent / "best.json").write_text(json.dumps(info, indent=2))
    return info
