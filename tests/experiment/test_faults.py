"""Fault injection: interrupted, damaged and disk-starved runs lose nothing that was written.

Runs train in this process (``omni3_gym.experiment.training.train``) on tiny budgets; signals are sent
by a timer thread at random points of the training loop, and a no-op handler stands in for pytest's
outside it, so that a late signal cannot end the test run.
"""

import errno
import json
import os
import signal
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from omni3_gym.experiment import checkpoints, training
from omni3_gym.experiment import config as config_module
from omni3_gym.experiment.evaluation import DamagedFileError, load_run_policy, run_scenarios

ROOT = Path(__file__).resolve().parents[2]
SMALL = {
    "n_envs": 4,
    "eval": {"freq": 256, "episodes": 2},
    "checkpoint": {"freq": 256},
    "env": {"id": "Omni3GoToPose-v0", "kwargs": {"max_episode_steps": 60}},
}


def small_config(name: str, total: int, **algo_kwargs) -> dict:
    raw = config_module.parse_yaml((ROOT / "configs" / name).read_text())
    raw.update(SMALL, total_timesteps=total)
    raw["algo_kwargs"] = {**raw.get("algo_kwargs", {}), **algo_kwargs}
    return config_module.validate(raw, name)


def ppo_config(total: int) -> dict:
    return small_config("ppo_go_to_pose.yaml", total, n_steps=64, batch_size=64, n_epochs=1)


def checkpoint_steps(run: Path) -> list[int]:
    found = checkpoints.latest_checkpoint(run)
    names = sorted((run / "checkpoints").glob("model_*_steps.zip")) if found else []
    return sorted(int(p.name.split("_")[1]) for p in names)


@pytest.fixture
def ignore_stray_signals():
    previous = {sig: signal.signal(sig, lambda *_: None) for sig in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def _signal_during_training(sig: int, delay: float) -> threading.Thread:
    """Send ``sig`` to this process ``delay`` s after the run's own handler is in place."""

    def send() -> None:
        deadline = time.time() + 60
        while time.time() < deadline and not isinstance(
            getattr(signal.getsignal(sig), "__self__", None), training._StopOnSignal
        ):
            time.sleep(0.005)
        time.sleep(delay)
        os.kill(os.getpid(), sig)

    thread = threading.Thread(target=send, daemon=True)
    thread.start()
    return thread


@pytest.mark.slow
def test_signals_at_random_points_then_resume_lose_no_checkpoint(tmp_path, ignore_stray_signals):
    rng = np.random.default_rng(0)
    for trial in range(20):
        run = tmp_path / f"run{trial}"
        sig = (signal.SIGINT, signal.SIGTERM)[trial % 2]
        # a budget no session reaches: the signal lands inside the training loop, at a random step
        thread = _signal_during_training(sig, float(rng.uniform(0.0, 1.0)))
        first = training.train(ppo_config(10**7), run, ["test"], progress_bar=False)
        thread.join()
        before = checkpoint_steps(run)
        assert not first["finished"] and first["stopped_by"] == signal.Signals(sig).name
        assert before and before[-1] == first["timesteps"]  # the interruption's own checkpoint
        total = first["timesteps"] + 512
        resumed = training.train(ppo_config(total), run, ["test"], resume=True, progress_bar=False)
        after = checkpoint_steps(run)
        assert set(before) <= set(after), f"trial {trial} lost {set(before) - set(after)}"
        assert resumed["finished"] and resumed["timesteps"] >= total
        with np.load(run / "eval" / "evaluations.npz") as data:
            assert np.all(np.diff(data["timesteps"]) > 0)
        make_act, _, _ = load_run_policy(run, "final")
        episodes = run_scenarios("Omni3GoToPose-v0", make_act, 2, {"max_episode_steps": 60})
        assert len(episodes) == 2 and all(isinstance(e["success"], bool) for e in episodes)


def _latest_files(run: Path) -> dict[str, Path]:
    files = checkpoints.checkpoint_files(run / "checkpoints", checkpoints.latest_checkpoint(run)[1])
    statistics = files.statistics.with_suffix(".npz")  # what the package reads; the .pkl is SB3's
    return {"model": files.model, "statistics": statistics, "replay buffer": files.replay_buffer}


@pytest.mark.parametrize(
    ("algo", "damaged", "message"),
    [
        ("ppo", "model", "the model cannot be read"),
        ("ppo", "statistics", "not normalisation statistics this package wrote"),
        ("sac", "replay buffer", "the replay buffer cannot be read"),
    ],
)
def test_a_damaged_checkpoint_is_a_named_error(tmp_path, algo, damaged, message):
    """A pickle the manifest vouched for is refused first for no longer matching it, and, trusted, is a read
    error naming it; the statistics, read as arrays, need no manifest."""
    if algo == "ppo":
        config = ppo_config(512)
    else:
        config = small_config("sac_go_to_pose.yaml", 512, learning_starts=100, batch_size=32, buffer_size=2000)
    run = tmp_path / "run"
    training.train(config, run, ["test"], progress_bar=False)
    path = _latest_files(run)[damaged]
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 3])  # truncated, as by a crash mid-write
    bigger = dict(config, total_timesteps=1024)
    if damaged != "statistics":
        with pytest.raises(DamagedFileError, match=f"{path.name}: differs from what this package wrote"):
            training.train(bigger, run, ["test"], resume=True, progress_bar=False)
    with pytest.raises(DamagedFileError, match=f"{path.name}: {message}"):
        training.train(bigger, run, ["test"], resume=True, progress_bar=False, trust_pickles=True)


def test_a_full_disk_fails_the_run_and_leaves_the_earlier_checkpoints_whole(tmp_path, monkeypatch):
    run = tmp_path / "run"
    writes = {"n": 0}
    real = training.write_atomically

    def fill_the_disk_at_the_fifth_write(path, write):
        writes["n"] += 1
        if writes["n"] == 5:

            def partial(temporary):
                temporary.write_bytes(b"half a file")
                raise OSError(errno.ENOSPC, "No space left on device", str(temporary))

            return real(path, partial)
        return real(path, write)

    monkeypatch.setattr(training, "write_atomically", fill_the_disk_at_the_fifth_write)
    with pytest.raises(OSError, match="No space left on device"):
        training.train(ppo_config(4096), run, ["test"], progress_bar=False)
    assert not list((run / "checkpoints").glob(".tmp-*"))  # no half-written file stays
    steps = checkpoint_steps(run)
    assert steps  # the checkpoints written before the disk filled
    for k in steps:  # each whole: the model's archive is intact and its statistics are beside it
        files = checkpoints.checkpoint_files(run / "checkpoints", k)
        with zipfile.ZipFile(files.model) as archive:
            assert archive.testzip() is None
        assert files.statistics.exists()
    monkeypatch.setattr(training, "write_atomically", real)
    resumed = training.train(ppo_config(1024), run, ["test"], resume=True, progress_bar=False)
    assert resumed["finished"] and json.loads((run / "summary.json").read_text())["finished"]
