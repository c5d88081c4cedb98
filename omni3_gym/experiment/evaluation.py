"""Deterministic evaluation of a policy or the baseline on a fixed, seeded set of scenarios.

Scenario ``k`` is the episode a single env starts with ``reset(seed=EVAL_SEED + k)``
(and the given reset options), so every policy meets the same scenarios. All
scenarios run at once in one native vector environment.
"""

from __future__ import annotations

import json
import os
import pickle
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from omni3_gym.baselines.controllers import BaselinePolicy
from omni3_gym.envs.vector import make_vector_env
from omni3_gym.experiment.checkpoints import checkpoint_files, latest_checkpoint
from omni3_gym.experiment.run_files import DamagedFileError, UntrustedFileError, load_policy, load_statistics

EVAL_SEED = 10_000
Act = Callable[[Any], np.ndarray]


def read_or_explain(path: Path, what: str, read: Callable[[], Any]) -> Any:
    """``read()``, or a ``DamagedFileError`` naming ``path`` and what it should hold."""
    try:
        return read()
    except (
        OSError,
        EOFError,
        ValueError,
        KeyError,
        AttributeError,
        RuntimeError,  # torch's reader of a truncated tensor file
        pickle.UnpicklingError,
        zipfile.BadZipFile,
    ) as error:
        if isinstance(error, DamagedFileError):
            raise
        raise DamagedFileError(
            f"{path}: the {what} cannot be read ({type(error).__name__}: {error}); the file is damaged or was "
            "not written by this run: use another checkpoint (--model), or delete it and resume from an earlier one"
        ) from error


class TrainedRun(NamedTuple):
    """A trained run's policy as saved: the SB3 model, its VecNormalize statistics in evaluation mode
    (None without normalisation), the run's config and the model file."""

    model: Any
    normalizer: Any
    config: dict[str, Any]
    path: Path


def load_run(run_dir: str | Path, which: str = "best", trust_pickles: bool = False) -> TrainedRun:
    """Load a trained run's model and statistics, running no code from the folder (``run_files``).

    ``which``: ``best`` (the best evaluation checkpoint, falling back to ``final``), ``final``, or
    ``latest`` (the latest periodic checkpoint, e.g. of an interrupted run). ``trust_pickles`` loads a run folder
    from before ``.npz`` statistics as SB3 does, unpickling its files: only for folders whose origin you trust.
    """
    from omni3_gym.experiment import config as config_module
    from omni3_gym.sb3 import make_sb3_vec_env

    run_dir = Path(run_dir)
    config = config_module.load(run_dir / "config.yaml")

    if which not in ("best", "final", "latest"):
        raise ValueError(f"which must be 'best', 'final' or 'latest', got {which!r}")
    found = latest_checkpoint(run_dir)
    candidates = {
        "best": [run_dir / "best" / "best_model.zip", run_dir / "model.zip"],
        "final": [run_dir / "model.zip"],
        "latest": [] if found is None else [found[0]],
    }[which]
    path = next((p for p in candidates if p.exists()), None)
    if path is None and which == "latest":
        raise FileNotFoundError(
            f"no checkpoint in {run_dir / 'checkpoints'} (model_<steps>_steps.zip); "
            "--model best or final evaluates the run's saved models"
        )
    if path is None:
        raise FileNotFoundError(f"no trained model in {run_dir} (looked for {', '.join(str(p) for p in candidates)})")
    env = make_sb3_vec_env(config["env"]["id"], 1, env_kwargs=config["env"]["kwargs"])  # the model's spaces
    if trust_pickles:
        algo = config_module.algorithm_class(config["algo"])
        her = config["algo_kwargs"].get("replay_buffer_class") == "her"  # HER needs an env to load
        model = read_or_explain(path, "model", lambda: algo.load(path, env=env if her else None, device="cpu"))
    else:
        model = read_or_explain(path, "model", lambda: load_policy(path, config, env))
    normalizer = None
    stats = path.parent / "vecnormalize.pkl"  # the statistics saved with that model
    if which == "latest" or not (stats.exists() or (run_dir / "vecnormalize.pkl").exists()):
        if found is not None:  # a checkpoint's own statistics, or an interrupted run's latest
            stats = checkpoint_files(run_dir / "checkpoints", found[1]).statistics
    elif not stats.exists():
        stats = run_dir / "vecnormalize.pkl"
    if config["normalize"]:
        safe = stats.with_suffix(".npz")
        if safe.exists():
            normalizer = load_statistics(safe, env.observation_space)
        elif stats.exists() and trust_pickles:
            normalizer = read_or_explain(stats, "VecNormalize statistics", lambda: pickle.loads(stats.read_bytes()))
            if not hasattr(normalizer, "normalize_obs"):
                raise DamagedFileError(f"{stats}: holds a {type(normalizer).__name__}, not VecNormalize statistics")
            normalizer.training = False
            normalizer.norm_reward = False
        elif stats.exists():
            raise UntrustedFileError(
                f"{stats}: the run's normalisation statistics are only a pickle (a run folder from before .npz "
                f"statistics), and loading a pickle runs whatever code it holds; pass --trust-pickles to load it if "
                "you trust where the folder came from"
            )
    env.close()
    return TrainedRun(model, normalizer, config, path)


def load_run_policy(
    run_dir: str | Path, which: str = "best", trust_pickles: bool = False
) -> tuple[Callable[[Any], Act], dict[str, Any], Path]:
    """A factory ``make_act(venv) -> act(obs)`` for a trained run (``load_run``), the run's config, and
    the model file used. Observations are normalised with the run's VecNormalize statistics."""
    model, normalizer, config, path = load_run(run_dir, which, trust_pickles)

    def make_act(venv: Any) -> Act:
        for what, trained, given in [
            ("observes", model.observation_space, venv.single_observation_space),
            ("acts in", model.action_space, venv.single_action_space),
        ]:
            if _layout(trained) != _layout(given):
                raise ValueError(
                    f"the run's policy ({config['env']['id']}) {what} {_describe(trained)}, but this env's space is "
                    f"{_describe(given)}: evaluate it on an id whose observations and actions have its shapes"
                )

        def act(obs: Any) -> np.ndarray:
            if normalizer is not None:
                obs = normalizer.normalize_obs(obs)
            actions, _ = model.predict(obs, deterministic=True)
            return actions

        return act

    return make_act, config, path


def _layout(space: Any) -> Any:
    """A space's shapes (by key for a dict space): what a policy's input and output must match."""
    from gymnasium import spaces

    if isinstance(space, spaces.Dict):
        return {key: _layout(sub) for key, sub in space.spaces.items()}
    return (type(space).__name__, space.shape)


def _describe(space: Any) -> str:
    layout = _layout(space)
    if isinstance(layout, dict):
        return "Dict(" + ", ".join(f"{key}: {shape}" for key, (_, shape) in layout.items()) + ")"
    return f"{layout[0]}{layout[1]}"


def probe_env(env_id: str, env_kwargs: dict[str, Any], options: dict[str, Any] | None = None) -> Any:
    """One sub-env of ``env_id`` made with ``env_kwargs`` and reset with ``options``, to check them before any
    scenario runs; an unknown argument's ``TypeError`` comes back as a ``ValueError`` with its message."""
    try:
        venv = make_vector_env(env_id, 1, **env_kwargs)
    except TypeError as error:  # the envs' own message, naming the argument (omni3_gym.envs.base)
        raise ValueError(str(error)) from None
    venv.reset(seed=EVAL_SEED, options=options)
    return venv


CALIBRATED_SETTINGS = ("robot", "motor", "controller", "integrator", "substeps", "randomize", "calibrated", "fidelity")
"""What ``on_calibrated_robot`` replaces in an env's arguments."""


def on_calibrated_robot(env_id: str, env_kwargs: dict[str, Any], robot: str, fidelity: str) -> dict[str, Any]:
    """The arguments of ``env_id`` (its registered ones, then ``env_kwargs``) with the robot replaced by the
    calibrated preset ``robot`` (a name of ``omni3_gym.real.presets`` or a preset file) at ``fidelity``, and no
    randomisation. The latency and noise stay the id's: an action delay the id draws per episode is fixed at
    the middle of its range (rounded up), as is an observation delay."""
    import gymnasium as gym

    from omni3_gym.randomization import Randomization
    from omni3_gym.real.presets import calibrated

    calibrated(robot)  # an unknown name is an error that lists the presets, a bad file one that names it
    registered = dict(gym.spec(env_id).kwargs)
    kwargs = {**registered, **env_kwargs}
    randomization = Randomization(kwargs.get("randomize"))
    for name in ("action_delay", "observation_delay"):
        if kwargs.get(name) is None and name in randomization.distributions:
            drawn = randomization.distributions[name]
            kwargs[name] = int(np.ceil((drawn.low + drawn.high) / 2.0))
    kwargs = {key: value for key, value in kwargs.items() if key not in CALIBRATED_SETTINGS}
    return kwargs | {"calibrated": robot, "fidelity": fidelity, "randomize": None}


def model_label(run_dir: Path, model_path: Path, algo: str) -> str:
    """``ppo (best/best_model.zip)``: the algorithm and the model file, relative to the run folder."""
    try:
        shown = model_path.relative_to(run_dir)
    except ValueError:
        shown = model_path
    return f"{algo} ({shown})"


def baseline_act(venv: Any, planner: str | None = None) -> Act:
    """The baseline controller's actions on ``venv``; ``planner`` names a navigation planner (default: the
    potential field, ``controllers.BaselinePolicy``)."""
    policy = BaselinePolicy(venv, planner=planner)
    return lambda _obs: policy.actions()


def run_scenarios(
    env_id: str,
    make_act: Callable[[Any], Act],
    episodes: int = 100,
    env_kwargs: dict[str, Any] | None = None,
    options: dict[str, Any] | None = None,
    seed: int = EVAL_SEED,
) -> list[dict[str, Any]]:
    """Run scenarios ``seed + k`` for k < ``episodes`` to their first end; per-episode metrics."""
    venv = make_vector_env(env_id, episodes, **(env_kwargs or {}))
    native = venv
    params, dt = native.params, native.dt
    act = make_act(native)
    obs, info = venv.reset(seed=seed, options=options)
    n = episodes
    finished = np.zeros(n, dtype=bool)
    steps = np.zeros(n, dtype=np.int64)
    effort = np.zeros(n)
    work = np.zeros(n)
    abs_work = np.zeros(n)
    saturated = np.zeros(n)
    cross_sq = np.zeros(n)
    cross_max = np.zeros(n)
    heading_sq = np.zeros(n)
    first_success = np.full(n, -1, dtype=np.int64)  # the goal-conditioned env goes on after success
    path_length = np.zeros(n)
    collisions = np.zeros(n, dtype=np.int64)
    results: list[dict[str, Any] | None] = [None] * n
    path_task = "cross_track_error" in info
    obstacle_task = "collision" in info
    position = info["pose"][:, :2].copy()
    while not finished.all():
        obs, _, terminated, truncated, info = venv.step(act(obs))
        live = ~finished
        moved = np.hypot(*(info["pose"][:, :2] - position).T)
        path_length[live] += moved[live]
        position = info["pose"][:, :2].copy()
        if obstacle_task:
            collisions[live] += (info["collision"] > 0.0)[live]
        torque, speed = info["wheel_torque"], info["wheel_speed"]
        steps[live] += 1
        reached = live & info["is_success"] & (first_success < 0)
        first_success[reached] = steps[reached]
        effort[live] += (np.sum(torque**2, axis=1) * dt)[live]
        power = np.sum(torque * speed, axis=1)
        work[live] += (power * dt)[live]
        abs_work[live] += (np.sum(np.abs(torque * speed), axis=1) * dt)[live]
        saturated[live] += (np.max(np.abs(torque), axis=1) >= params.tau_max * (1 - 1e-9))[live]
        if path_task:
            cross = info["cross_track_error"]
            cross_sq[live] += (cross**2)[live]
            cross_max[live] = np.maximum(cross_max[live], np.abs(cross)[live])
            heading_sq[live] += (info["heading_error"] ** 2)[live]
        for i in np.flatnonzero(live & (terminated | truncated)):
            k = int(steps[i])
            row: dict[str, Any] = {
                "scenario": int(seed + i),
                "success": bool(info["is_success"][i]),
                "terminated": bool(terminated[i]),
                "steps": k,
                "time": k * dt,
                "time_to_goal": float(first_success[i] * dt) if first_success[i] >= 0 else None,
                "path_length": float(path_length[i]),
                "control_effort": float(effort[i]),
                "mechanical_work": float(work[i]),
                "absolute_work": float(abs_work[i]),
                "saturation_fraction": float(saturated[i] / k),
            }
            if path_task:
                row |= {
                    "cross_track_rms": float(np.sqrt(cross_sq[i] / k)),
                    "cross_track_max": float(cross_max[i]),
                    "heading_rms": float(np.sqrt(heading_sq[i] / k)),
                    "progress": float(info["progress"][i]),
                }
            else:
                row["position_error"] = float(info["position_error"][i])
            if "heading_error" in info:
                row["heading_error"] = float(info["heading_error"][i])
            if obstacle_task:
                row["collided"] = bool(collisions[i] > 0)
                row["collision_steps"] = int(collisions[i])
            results[i] = row
        finished |= terminated | truncated
    venv.close()
    return [r for r in results if r is not None]


def summarize(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate metrics over episodes (the keys of ``eval.json``)."""

    def column(key: str) -> np.ndarray:
        return np.array([e[key] for e in episodes if key in e], dtype=float)

    def stats(values: np.ndarray) -> dict[str, float | None]:
        if values.size == 0:
            return {"mean": None, "median": None, "p95": None, "max": None}
        return {
            "mean": float(values.mean()),
            "median": float(np.median(values)),
            "p95": float(np.percentile(values, 95)),
            "max": float(values.max()),
        }

    out: dict[str, Any] = {
        "episodes": len(episodes),
        "success_rate": float(np.mean([e["success"] for e in episodes])),
        "time_to_goal": stats(np.array([e["time_to_goal"] for e in episodes if e["time_to_goal"] is not None])),
        # the path to the goal: of the episodes that reached it
        "path_length": stats(np.array([e["path_length"] for e in episodes if e["time_to_goal"] is not None])),
        "final_heading_error": stats(column("heading_error")),
        "control_effort": stats(column("control_effort")),
        "mechanical_work": stats(column("mechanical_work")),
        "absolute_work": stats(column("absolute_work")),
        "saturation_fraction": stats(column("saturation_fraction")),
    }
    if episodes and "position_error" in episodes[0]:
        out["final_position_error"] = stats(column("position_error"))
    if episodes and "collided" in episodes[0]:
        out["collision_rate"] = float(np.mean([e["collided"] for e in episodes]))
    if episodes and "cross_track_rms" in episodes[0]:
        out["cross_track_rms"] = stats(column("cross_track_rms"))
        out["cross_track_max"] = stats(column("cross_track_max"))
        out["heading_rms"] = stats(column("heading_rms"))
    return out


ROWS = [
    ("success rate", "success_rate", None, 100.0, "%"),
    ("collision rate", "collision_rate", None, 100.0, "%"),
    ("time to first success, median", "time_to_goal", "median", 1.0, "s"),
    ("path length to the goal, median", "path_length", "median", 1.0, "m"),
    ("final position error, mean", "final_position_error", "mean", 100.0, "cm"),
    ("final position error, p95", "final_position_error", "p95", 100.0, "cm"),
    ("final heading error, mean", "final_heading_error", "mean", 180.0 / np.pi, "°"),
    ("final heading error, p95", "final_heading_error", "p95", 180.0 / np.pi, "°"),
    ("cross-track RMS, mean", "cross_track_rms", "mean", 100.0, "cm"),
    ("cross-track max, max", "cross_track_max", "max", 100.0, "cm"),
    ("heading RMS, mean", "heading_rms", "mean", 180.0 / np.pi, "°"),
    ("control effort ∫Στ²dt, mean", "control_effort", "mean", 1.0, "N²m²s"),
    ("mechanical work ∫τ·ψ̇dt, mean", "mechanical_work", "mean", 1.0, "J"),
    ("steps at torque limit", "saturation_fraction", "mean", 100.0, "%"),
]


def table(summaries: dict[str, dict[str, Any]]) -> str:
    """A Markdown table with one column per summary."""
    names = list(summaries)
    lines = ["| metric | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    for label, key, stat, scale, unit in ROWS:
        cells = []
        for name in names:
            value = summaries[name].get(key)
            if isinstance(value, dict):
                value = value.get(stat)
            cells.append("-" if value is None else f"{value * scale:.2f}")
        if all(c == "-" for c in cells):
            continue
        lines.append(f"| {label} ({unit}) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


class OutputPathError(ValueError):
    """A file or folder named on a command line (``--out``, ``--out-dir``, ``--run-dir``) cannot be written."""


def make_folder(path: Path, flag: str) -> None:
    """Make the folder ``path`` (and its parents) given by ``flag``, or raise ``OutputPathError`` naming both."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputPathError(f"{flag} {path} is a file, not a folder") from None
    except OSError as error:
        raise OutputPathError(f"{flag} {path}: cannot create the folder ({error.strerror})") from None


def writable_output(path: Path, flag: str = "--out") -> None:
    """Check, before any work, that the file ``path`` can be written (its folder made if missing), or raise
    ``OutputPathError`` naming ``flag``: an evaluation of minutes then does not end in a traceback."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputPathError(f"{flag} {path}: its folder {path.parent} is a file") from None
    except OSError as error:
        raise OutputPathError(f"{flag} {path}: cannot create its folder {path.parent} ({error.strerror})") from None
    if path.is_dir():
        raise OutputPathError(f"{flag} {path} is a folder; give a file name")
    if not os.access(path.parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise OutputPathError(f"{flag} {path}: not writable")


def write_json(path: Path, payload: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2))
