"""Training with Stable-Baselines3 on the batched SB3 VecEnv, with checkpoints and resumption.

A run folder holds::

    config.yaml        the resolved config          command.txt    the command line
    versions.json      Python, omni3_gym, SB3, torch, gymnasium, numpy
    tb/                TensorBoard logs             eval/          evaluations.npz (success rate)
    best/              best_model.zip (by evaluation reward) and its vecnormalize.npz (and .pkl)
    checkpoints/       model_<steps>_steps.zip, model_vecnormalize_<steps>_steps.npz (and .pkl),
                       model_replay_buffer_<...>.pkl (off-policy algorithms)
    model.zip          final model                  vecnormalize.npz   final normalisation statistics (and .pkl)
    summary.json       steps, wall-clock seconds, steps per second
    manifest.json      the SHA-256 of every file above that the package wrote (``run_files``)

The ``.npz`` statistics are what the package reads; the ``.pkl`` beside each is SB3's own, for
``VecNormalize.load`` outside the package.

Every session of a run adds to it and loses nothing, and ends with a checkpoint: ``--resume`` continues
from the latest checkpoint (a finished run only with more ``total_timesteps``), ``eval/evaluations.npz``
keeps the evaluations of all sessions, and the best model is replaced only by a better one than any earlier
session's. A run that stops before its first
checkpoint (a failed start, Ctrl-C) leaves its folder with ``config.yaml``: ``--resume`` on it starts
the run from step 0 with that config.
"""

from __future__ import annotations

import json
import platform
import signal
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from omni3_gym.experiment import config as config_module
from omni3_gym.experiment.checkpoints import checkpoint_files, latest_checkpoint
from omni3_gym.experiment.evaluation import DamagedFileError, make_folder, read_or_explain
from omni3_gym.experiment.run_files import (
    load_statistics,
    record,
    save_statistics,
    verify,
    write_atomically,
)


def versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    import omni3_gym

    return {
        "python": platform.python_version(),
        "omni3_gym": omni3_gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
    }


def new_run_dir(config_path: Path, root: Path = Path("runs")) -> Path:
    """``runs/<config name>-<UTC time>``, with a suffix if that exists: no run overwrites another."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    base = root / f"{config_path.stem}-{stamp}"
    candidate, k = base, 1
    while candidate.exists():
        candidate = Path(f"{base}-{k}")
        k += 1
    return candidate


class _StopOnSignal:
    """Turns SIGINT and SIGTERM into a clean stop at the next environment step; ``signum`` records which."""

    def __init__(self) -> None:
        self.requested = False
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _StopOnSignal:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: Any) -> None:
        self.requested = True
        self.signum = signum

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def run_finished(run_dir: Path) -> bool:
    """Whether the run in ``run_dir`` trained to its end (its ``summary.json`` says so)."""
    return finished_steps(run_dir) is not None


def finished_steps(run_dir: Path) -> int | None:
    """The steps a finished run in ``run_dir`` trained (its ``summary.json``), or None if it has not finished."""
    summary = Path(run_dir) / "summary.json"
    if not summary.exists():
        return None
    try:
        values = json.loads(summary.read_text())
    except (ValueError, UnicodeDecodeError) as error:
        raise DamagedFileError(f"{summary}: not a run summary ({error}); delete it to resume the run") from None
    if not isinstance(values, dict) or not values.get("finished"):
        return None
    return int(values.get("timesteps", 0))


def save_statistics_beside(normalizer: Any, pickle_path: Path) -> list[Path]:
    """VecNormalize statistics as SB3 saves them (``pickle_path``, for SB3's ``VecNormalize.load``) and as the
    ``.npz`` beside it that this package reads; the paths written."""
    write_atomically(pickle_path, lambda p: normalizer.save(str(p)))
    save_statistics(normalizer, pickle_path.with_suffix(".npz"))
    return [pickle_path, pickle_path.with_suffix(".npz")]


def save_checkpoint(model: Any, checkpoints: Path, steps: int, replay_buffer: bool) -> Path:
    """Save the checkpoint of ``steps`` into ``checkpoints``: the replay buffer (off-policy) and the VecNormalize
    statistics first, the model last, each written whole (``write_atomically``), so that a model file
    marks a complete checkpoint. Returns the model's path."""
    checkpoints.mkdir(parents=True, exist_ok=True)
    files = checkpoint_files(checkpoints, steps)
    written = []
    if replay_buffer and getattr(model, "replay_buffer", None) is not None:
        write_atomically(files.replay_buffer, lambda p: model.save_replay_buffer(str(p)))
        written.append(files.replay_buffer)
    normalizer = model.get_vec_normalize_env()
    if normalizer is not None:
        written += save_statistics_beside(normalizer, files.statistics)
    # SB3 adds ".zip" to a name without it: the temporary name keeps the suffix
    write_atomically(files.model, lambda p: model.save(str(p)))
    record(checkpoints.parent, [*written, files.model])
    return files.model


def _checkpoint_callback(base_callback: Any, every: int, checkpoints: Path, replay_buffer: bool) -> Any:
    """A checkpoint (``save_checkpoint``) every ``every`` calls, as SB3's CheckpointCallback but whole."""

    class WholeCheckpoints(base_callback):  # type: ignore[misc, valid-type]
        def _on_step(self) -> bool:
            if self.n_calls % every == 0:
                save_checkpoint(self.model, checkpoints, self.num_timesteps, replay_buffer)
            return True

    return WholeCheckpoints()


def _resumable_eval_callback(eval_callback_class: Any) -> Any:
    """SB3's EvalCallback that starts from the run's earlier evaluations, so that a resumed run keeps
    their history in ``evaluations.npz`` and replaces the best model only with a better one."""

    class ResumableEvalCallback(eval_callback_class):  # type: ignore[misc, valid-type]
        def __init__(self, *args: Any, resumed_at: int = 0, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.resumed_at = resumed_at

        def _init_callback(self) -> None:
            super()._init_callback()
            history = Path(self.log_path + ".npz") if self.log_path is not None else None
            if history is None or not history.exists():
                return
            with np.load(history) as data:
                timesteps = [int(t) for t in data["timesteps"]]
                results = [list(map(float, r)) for r in data["results"]]
                lengths = [list(map(int, n)) for n in data["ep_lengths"]]
                successes = [list(map(bool, k)) for k in data["successes"]] if "successes" in data else []
            if results:
                # the best model on disk came from one of these, even one after the checkpoint resumed from
                self.best_mean_reward = max(float(np.mean(r)) for r in results)
            # evaluations after the checkpoint belong to steps this session runs again
            keep = [k for k, t in enumerate(timesteps) if t <= self.resumed_at]
            self.evaluations_timesteps = [timesteps[k] for k in keep]
            self.evaluations_results = [results[k] for k in keep]
            self.evaluations_length = [lengths[k] for k in keep]
            self.evaluations_successes = [successes[k] for k in keep if k < len(successes)]

    return ResumableEvalCallback


def checkpoint_interval(config: dict[str, Any]) -> int:
    """Steps between checkpoints: ``checkpoint.freq``, or half the run where the run is shorter, so that a run
    has a checkpoint before its end (and, as every session does, one at its end)."""
    return max(1, min(int(config["checkpoint"]["freq"]), int(config["total_timesteps"]) // 2))


def expected_steps(config: dict[str, Any], remaining: int) -> int:
    """The environment steps ``learn(remaining)`` will run: SB3 stops at the end of the collection
    that reaches ``remaining``, a PPO rollout of ``n_steps`` per env or ``train_freq`` steps per env."""
    kwargs = config["algo_kwargs"]
    if config["algo"] == "ppo":
        per_env = int(kwargs.get("n_steps", 2048))
    else:
        frequency = kwargs.get("train_freq", 1)
        per_env = int(frequency[0] if isinstance(frequency, (list, tuple)) else frequency)
        if isinstance(frequency, (list, tuple)) and frequency[1] != "step":
            return remaining  # collections counted in episodes: their length is not known beforehand
    chunk = per_env * config["n_envs"]
    return -(-remaining // chunk) * chunk if remaining > 0 else 0


PROGRESS_EVERY = 5.0
"""s at least between two progress lines when stderr is not a terminal (a log file), each 5 % of the run apart."""


def _progress_callback(base_callback: Any, total: int) -> Any:
    """Progress on stderr over the steps this session runs (``expected_steps``): a bar on a terminal; elsewhere (a
    log file, a pipe) a plain line at each 5 % of the run, at most one every ``PROGRESS_EVERY`` s, and the last."""

    class ProgressOnStderr(base_callback):  # type: ignore[misc, valid-type]
        def _on_training_start(self) -> None:
            self.start = self.num_timesteps
            self.terminal = sys.stderr.isatty()
            if self.terminal:
                from tqdm import tqdm

                self.bar = tqdm(total=total, file=sys.stderr, unit="step", unit_scale=True, dynamic_ncols=True)
            self.began = self.last_line = time.monotonic()
            self.next_share = 0.05

        def _on_step(self) -> bool:
            done = min(self.num_timesteps - self.start, total)
            if self.terminal:
                self.bar.n = done
                self.bar.refresh()
            elif done >= self.next_share * total and time.monotonic() - self.last_line >= PROGRESS_EVERY:
                self._line(done)
            return True

        def _line(self, done: int) -> None:
            now = time.monotonic()
            rate = done / (now - self.began) if now > self.began else 0.0
            print(f"progress: {done:,} of {total:,} steps ({100 * done / total:.0f} %), {rate:,.0f} steps/s",
                  file=sys.stderr, flush=True)  # fmt: skip
            self.last_line = now
            self.next_share = (int(20 * done / total) + 1) / 20

        def _on_training_end(self) -> None:
            if self.terminal:
                self.bar.close()
            else:
                self._line(min(self.num_timesteps - self.start, total))

    return ProgressOnStderr()


def _make_envs(config: dict[str, Any], seed: int, n_envs: int, training: bool):
    from stable_baselines3.common.vec_env import VecNormalize

    from omni3_gym.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(config["env"]["id"], n_envs, seed=seed, env_kwargs=config["env"]["kwargs"])
    norm = config["normalize"]
    if norm:
        venv = VecNormalize(
            venv,
            training=training,
            norm_obs=norm["obs"],
            norm_reward=norm["reward"] and training,
            clip_obs=norm["clip_obs"],
            gamma=config["algo_kwargs"].get("gamma", 0.99),
        )
    return venv


def train(
    config: dict[str, Any],
    run_dir: Path,
    command: list[str] | None = None,
    resume: bool = False,
    progress_bar: bool = True,
    verbose: int = 0,
    after_eval: Any = None,
    trust_pickles: bool = False,
) -> dict[str, Any]:
    """Train (or, with ``resume``, continue) the run in ``run_dir``; returns the summary.

    A finished run resumed with no more steps than it trained is left as it is: the summary returned is its own,
    with ``"already_finished": True``. Resuming loads the checkpoint's pickles (the model's whole state, an
    off-policy replay buffer) only where the run's manifest vouches for them, or with ``trust_pickles``
    (``run_files.verify``).

    ``after_eval(steps, mean_reward, success_rate)`` is called after each periodic evaluation (the
    success rate None when the env reports none); when it returns False, training stops there with a
    checkpoint, and the summary says ``stopped_by: "after_eval"`` (a sweep's pruned trial)."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    run_dir = Path(run_dir)
    algo_class = config_module.algorithm_class(config["algo"])
    off_policy = config["algo"] in config_module.OFF_POLICY
    n_envs = config["n_envs"]
    seed = config["seed"]
    found = latest_checkpoint(run_dir) if resume else None
    if resume:
        if not (run_dir / "config.yaml").exists():
            raise FileNotFoundError(f"{run_dir}: not a run folder (no config.yaml); start a run with a config file")
        done = finished_steps(run_dir)
        if done is not None and config["total_timesteps"] <= done:
            return {**json.loads((run_dir / "summary.json").read_text()), "already_finished": True}
        if done is not None and (found is None or found[1] < done):
            raise DamagedFileError(
                f"{run_dir}: the run finished at {done} steps but has no checkpoint of them to train on from"
            )
        if found is not None:  # before anything is written or built: the pickles this session would load
            pickled = checkpoint_files(run_dir / "checkpoints", found[1]).replay_buffer
            verify(run_dir, [found[0], *([pickled] if off_policy and pickled.exists() else [])], trust_pickles)
    else:
        if run_dir.exists() and any(run_dir.iterdir()):
            raise FileExistsError(
                f"{run_dir} exists and is not empty; a run never overwrites another: continue it with "
                f"--resume {run_dir}, or give another --run-dir"
            )
        make_folder(run_dir, "--run-dir")
        config_module.dump(config, run_dir / "config.yaml")
        (run_dir / "versions.json").write_text(json.dumps(versions(), indent=2))
        record(run_dir, [run_dir / "config.yaml", run_dir / "versions.json"])
    with open(run_dir / "command.txt", "a") as f:
        f.write(" ".join(command or sys.argv) + "\n")

    venv = _make_envs(config, seed, n_envs, training=True)
    eval_env = _make_envs(config, seed + 1_000_000, min(config["eval"]["episodes"], 16), training=False)
    if found is not None:
        path, steps_done = found
        files = checkpoint_files(run_dir / "checkpoints", steps_done)
        stats, buffer = files.statistics, files.replay_buffer
        loaded_buffer = off_policy and buffer.exists()
        if isinstance(venv, VecNormalize):
            safe = stats.with_suffix(".npz")
            if safe.exists():
                load_statistics(safe, venv.observation_space).apply_to(venv)
            elif stats.exists():
                verify(run_dir, [stats], trust_pickles)
                venv = read_or_explain(
                    stats, "VecNormalize statistics", lambda: VecNormalize.load(str(stats), venv.venv)
                )
            else:
                raise DamagedFileError(
                    f"{path}: its VecNormalize statistics {safe.name} are missing; delete the checkpoint to "
                    "resume from the one before"
                )
        model = read_or_explain(
            path, "model", lambda: algo_class.load(path, env=venv, device="cpu", tensorboard_log=str(run_dir / "tb"))
        )
        if loaded_buffer:
            read_or_explain(buffer, "replay buffer", lambda: model.load_replay_buffer(buffer))
    else:
        kwargs = config_module.sb3_kwargs(config, n_actions=int(venv.action_space.shape[0]))
        try:
            model = algo_class(
                config["policy"],
                venv,
                seed=seed,
                device="cpu",
                verbose=verbose,
                tensorboard_log=str(run_dir / "tb"),
                **kwargs,
            )
        except (AssertionError, ValueError) as error:  # a combination the checks before the run could not see
            raise config_module.ConfigError(
                f"{run_dir / 'config.yaml'}: 'algo_kwargs' (with n_envs = {n_envs}) are not accepted by "
                f"{config['algo']}: {error}; correct the config, then --resume {run_dir}"
            ) from None
        steps_done = 0

    stopper = _StopOnSignal()

    class StopWhenAsked(BaseCallback):
        def _on_step(self) -> bool:
            return not stopper.requested

    class SaveNormalizationWithBest(BaseCallback):
        """Keeps the VecNormalize statistics of the best model beside it, as the evaluation needs both."""

        def _on_step(self) -> bool:
            written = [run_dir / "best" / "best_model.zip"]  # saved by the EvalCallback just before
            if isinstance(venv, VecNormalize):
                written += save_statistics_beside(venv, run_dir / "best" / "vecnormalize.pkl")
            record(run_dir, [p for p in written if p.exists()])
            return True

    class AfterEvaluation(BaseCallback):
        """Hands each evaluation to ``after_eval``; its parent is the EvalCallback."""

        stopped = False

        def _on_step(self) -> bool:
            parent: Any = self.parent
            successes = parent.evaluations_successes
            rate = float(np.mean(successes[-1])) if successes else None
            self.stopped = not after_eval(self.num_timesteps, float(parent.last_mean_reward), rate)
            return not self.stopped

    after_evaluation = AfterEvaluation() if after_eval is not None else None
    per_call = max(1, n_envs)
    callbacks = CallbackList([
        StopWhenAsked(),
        _resumable_eval_callback(EvalCallback)(
            eval_env,
            resumed_at=steps_done,
            callback_on_new_best=SaveNormalizationWithBest(),
            callback_after_eval=after_evaluation,
            n_eval_episodes=config["eval"]["episodes"],
            eval_freq=max(1, config["eval"]["freq"] // per_call),
            best_model_save_path=str(run_dir / "best"),
            log_path=str(run_dir / "eval"),
            deterministic=True,
            verbose=verbose,
        ),
        _checkpoint_callback(
            BaseCallback,
            max(1, checkpoint_interval(config) // per_call),
            run_dir / "checkpoints",
            off_policy,
        ),
    ])  # fmt: skip
    remaining = config["total_timesteps"] - steps_done
    if progress_bar and remaining > 0:
        callbacks.callbacks.append(_progress_callback(BaseCallback, expected_steps(config, remaining)))
    start = time.perf_counter()
    with stopper:
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=callbacks,
                reset_num_timesteps=found is None,
                tb_log_name=config["algo"],
            )
    elapsed = time.perf_counter() - start
    stopped_after_eval = after_evaluation is not None and after_evaluation.stopped
    interrupted = stopper.requested or stopped_after_eval
    steps = int(model.num_timesteps)
    # every session ends with a checkpoint: an interrupted run resumes from it, a finished one trains on from it
    save_checkpoint(model, run_dir / "checkpoints", steps, off_policy)
    if not interrupted:
        written = save_statistics_beside(venv, run_dir / "vecnormalize.pkl") if isinstance(venv, VecNormalize) else []
        write_atomically(run_dir / "model.zip", lambda p: model.save(str(p)))
        record(run_dir, [*written, run_dir / "model.zip"])
    previous = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").exists() else {}
    summary = {
        "algo": config["algo"],
        "env_id": config["env"]["id"],
        "timesteps": steps,
        "finished": not interrupted,
        "stopped_by": (
            signal.Signals(stopper.signum).name
            if stopper.signum is not None
            else ("after_eval" if stopped_after_eval else None)
        ),
        "wall_clock_seconds": previous.get("wall_clock_seconds", 0.0) + elapsed,
        "steps_per_second_this_session": (steps - steps_done) / elapsed if elapsed > 0 else None,
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    venv.close()
    eval_env.close()
    return summary
