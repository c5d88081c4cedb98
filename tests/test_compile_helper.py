"""Compiling on first use in two processes: the function locks of ``jit.SharedCompileCache`` and the helper
process of ``compile_helper`` (its stages cover a first step; its results change nothing)."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from numba.core.errors import TypingError

import omni3_gym
from omni3_gym import compile_helper, jit, kernels
from omni3_gym.params import ParameterSet

ROOT = Path(omni3_gym.__file__).resolve().parent.parent


def _run(code: str, cache: Path, **env: str) -> subprocess.Popen[str]:
    environment = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(cache), OMNI3_GYM_QUIET="1", **env)
    return subprocess.Popen(
        [sys.executable, "-c", code], env=environment, cwd=cache, text=True,
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip


WAITER = """
import sys, numpy as np
from omni3_gym import compile_helper, jit, kernels
from omni3_gym.params import ParameterSet
compile_helper._in_helper = sys.argv[-1] == "helper"
print(kernels.wheel_rates_batch._cache.lock_path, flush=True)
sys.stdin.readline()
out = np.zeros((1, 3))
try:
    kernels.wheel_rates_batch(ParameterSet().table(1), np.array([[0.0, 0, 0, 1.0, 0, 0, 0, 0, 0]]), out)
except jit.FunctionBusy:
    print("busy", flush=True)
else:
    print(out[0, 0], flush=True)
"""


@pytest.mark.parametrize("role", ["main", "helper", "impatient"])
def test_a_process_that_misses_the_cache_waits_for_the_function_another_compiles(tmp_path, role):
    """A lock held elsewhere: a main process waits for it, then compiles (the holder saved nothing) and
    computes this process's wheel rate; a helper passes over the function at once (FunctionBusy); a main
    process whose patience runs out says so and compiles the function without the lock."""
    cache = tmp_path / "cache"
    cache.mkdir()
    code = WAITER.replace('sys.argv[-1] == "helper"', str(role == "helper"))
    if role == "impatient":
        code = code.replace("sys.stdin.readline()", "jit.LOCK_PATIENCE = 0.5\nsys.stdin.readline()")
    process = _run(code, cache)
    assert process.stdout is not None and process.stdin is not None
    lock_path = process.stdout.readline().strip()
    with open(lock_path, "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        process.stdin.write("go\n")
        process.stdin.flush()
        if role == "helper":
            assert process.stdout.readline().strip() == "busy"
        elif role == "main":
            time.sleep(1.5)
            assert process.poll() is None
        else:
            process.wait(timeout=120)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 0, err
    if role != "helper":
        expected = np.zeros((1, 3))
        kernels.wheel_rates_batch(ParameterSet().table(1), np.array([[0.0, 0, 0, 1.0, 0, 0, 0, 0, 0]]), expected)
        assert float(out.strip()) == expected[0, 0] != 0.0
    assert ("compiling it here too" in err) == (role == "impatient")


def test_a_failed_compilation_releases_its_lock():
    """Arguments numba cannot type: the compilation fails, and the function's lock is free again."""
    with pytest.raises(TypingError):
        kernels.wheel_rates_batch(np.zeros(3, dtype=np.int64), 1, "three")
    assert jit._locks_held == 0
    lock_path = kernels.wheel_rates_batch._cache.lock_path
    with open(lock_path, "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # raises BlockingIOError if still held


def test_every_compiled_function_uses_the_shared_cache():
    assert len(jit.DISPATCHERS) > 40
    assert all(isinstance(d._cache, jit.SharedCompileCache) for d in jit.DISPATCHERS)


def test_the_switch(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})
    for setting, expected in (("0", False), ("1", True), ("", False)):
        monkeypatch.setenv(compile_helper.SWITCH, setting)
        assert compile_helper.enabled() is expected
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.delenv(compile_helper.SWITCH)
    assert compile_helper.enabled()
    monkeypatch.setenv(compile_helper.SWITCH, "yes")
    with pytest.warns(UserWarning, match="OMNI3_GYM_COMPILE_HELPER='yes' is neither 0 nor 1"):
        assert compile_helper.enabled()


COVERAGE = """
import json, sys
import gymnasium as gym, numpy as np
import omni3_gym
from omni3_gym import jit

def loaded():
    return {(f"{d.py_func.__module__}.{d.py_func.__qualname__}", str(s)) for d in jit.DISPATCHERS for s in d.signatures}

from omni3_gym.batch import RobotBatch
from omni3_gym.vector import make_vector_env

n = int(sys.argv[2])
env = gym.make(sys.argv[1]) if n == 1 else make_vector_env(sys.argv[1], n)
batch = env.unwrapped.batch
known = loaded()
helpers_batch = RobotBatch(**batch.configuration())  # what a compile helper makes
for stage in helpers_batch.first_use_stages():
    stage()
staged = loaded() - known
batch.task.reset_rows([np.random.default_rng(0)], np.array([0]), batch.buffers, {})  # the batched one of a vector env
task_reset = loaded() - known - staged
env.reset(seed=0)
for _ in range(2):
    env.step(env.action_space.sample())
rest = loaded() - known - staged - task_reset
print(json.dumps({"staged": sorted(n for n, _ in staged), "rest": sorted(n for n, _ in rest)}))
"""


STEPPERS = {
    1: "omni3_gym.kernels._make_single_stepper.<locals>.stepper",
    2: "omni3_gym.kernels._make_stepper.<locals>.stepper",
}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("env_id", "n"),
    [(env_id, 1) for env_id in omni3_gym.ENV_IDS] + [("Omni3GoToPose-v0", 3), ("Omni3NavigationGoalRealistic-v0", 5)],
)
def test_the_helper_stages_compile_all_a_first_step_needs_but_the_task_reset(env_id, n):
    """In a fresh process: after the stages of the batch a helper makes from the env's configuration, and the
    task's own reset, a first reset and two steps need no function more; the stages reached the physics
    (the paired stepper for a vector env) and the task's kernel (every stage runs without error)."""
    environment = dict(os.environ, OMNI3_GYM_QUIET="1", OMNI3_GYM_COMPILE_HELPER="0")
    out = subprocess.run(
        [sys.executable, "-c", COVERAGE, env_id, str(n)], env=environment, capture_output=True, text=True, check=True
    ).stdout
    result = json.loads(out.strip().splitlines()[-1])
    assert result["rest"] == []
    assert STEPPERS[min(n, 2)] in result["staged"]
    task_module = type(gym.make(env_id).unwrapped.task).__module__
    assert any(name.startswith(task_module + ".") for name in result["staged"]), result["staged"]


def rollout_digest() -> str:
    """A hash of a short Omni3GoToPose-v0 rollout's observations and rewards."""
    env = gym.make("Omni3GoToPose-v0")
    obs, _ = env.reset(seed=3)
    digest = hashlib.sha256(obs.tobytes())
    for k in range(5):
        obs, reward, *_ = env.step(np.array([0.5, -0.25, 0.125 * k]))
        digest.update(obs.tobytes() + np.float64(reward).tobytes())
    return digest.hexdigest()


COLD = """
import json
from omni3_gym import compile_helper
from tests.test_compile_helper import rollout_digest
print(json.dumps({"digest": rollout_digest(), "helper": compile_helper.helper_pid()}), flush=True)
"""


@pytest.mark.slow
def test_a_cold_first_use_with_a_helper_gives_the_same_bits_and_leaves_no_process(tmp_path):
    """An empty cache, the helper forced on: it starts, the rollout is this process's to the bit, and the
    helper is gone once its parent has exited."""
    process = _run(COLD, tmp_path, OMNI3_GYM_COMPILE_HELPER="1")
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    assert result["digest"] == rollout_digest()
    assert isinstance(result["helper"], int)
    with pytest.raises(ProcessLookupError):
        os.kill(result["helper"], 0)
    assert any(tmp_path.rglob("*.nbi"))


MADE = """
import json
import gymnasium as gym
import omni3_gym
from omni3_gym import compile_helper, jit
env = gym.make("Omni3GoToPose-v0")
print(json.dumps({
    "helper": compile_helper.helper_pid(), "compiled": sum(len(d.signatures) for d in jit.DISPATCHERS),
}), flush=True)
"""


@pytest.mark.slow
def test_the_helper_starts_with_the_batch_only_on_a_fresh_cache(tmp_path):
    """On an empty cache a batch starts its helper when made, before any compilation; on a cache its
    configuration was used in, it does not (a helper starts only if a kernel compiles)."""
    for cache, fresh in ((tmp_path / "fresh", True), (tmp_path / "used", False)):
        cache.mkdir()
        if not fresh:
            first = _run(COLD, cache, OMNI3_GYM_COMPILE_HELPER="0")
            assert first.wait(timeout=300) == 0
        process = _run(MADE, cache, OMNI3_GYM_COMPILE_HELPER="1")
        out, err = process.communicate(timeout=120)
        assert process.returncode == 0, err
        result = json.loads(out.strip().splitlines()[-1])
        assert result["compiled"] == 0
        assert isinstance(result["helper"], int) if fresh else result["helper"] is None


STOPPED = """
import json, os, signal, threading, time
import gymnasium as gym
import omni3_gym
from omni3_gym import compile_helper
# a training run's handler, which the helper must not run (it would save a checkpoint of its own)
signal.signal(signal.SIGTERM, lambda *_: open(f"handled-{os.getpid()}", "w").close())
if THREAD:
    threading.Thread(target=time.sleep, args=(60,), daemon=True).start()
env = gym.make("Omni3GoToPose-v0")
helper = compile_helper._own_helper()
running = helper.poll() is None
compile_helper.stop()
print(json.dumps({"kind": type(helper).__name__, "running": running, "code": helper.returncode}), flush=True)
"""


@pytest.mark.slow
@pytest.mark.parametrize("thread", [False, True])
def test_the_helper_is_a_fork_unless_a_python_thread_runs_and_stops_on_sigterm(tmp_path, thread):
    """On a fresh cache the helper is a fork of the process, which starts compiling at once; with another Python
    thread running it is a new interpreter. Either way the parent's SIGTERM ends it as the default handler
    does (not by the parent's own handler, which the fork inherited)."""
    process = _run(STOPPED.replace("THREAD", str(thread)), tmp_path, OMNI3_GYM_COMPILE_HELPER="1")
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    assert result == {"kind": "Popen" if thread else "ForkedHelper", "running": True, "code": -15}
    assert not list(tmp_path.glob("handled-*"))


PIPE = """
import json, os, select
import gymnasium as gym
import omni3_gym
from omni3_gym import compile_helper
read, write = os.pipe()  # a file of the parent's, open when the helper forks
env = gym.make("Omni3GoToPose-v0")
running = compile_helper.running()
os.close(write)
ended = bool(select.select([read], [], [], 1.0)[0]) and os.read(read, 1) == b""
print(json.dumps({"kind": type(compile_helper._own_helper()).__name__, "running": running, "ended": ended}), flush=True)
"""


@pytest.mark.slow
def test_a_forked_helper_holds_none_of_its_parents_files(tmp_path):
    """The reader of a pipe whose writer the parent closes sees the end of the file at once, while the forked
    helper still compiles (it closed its copy of the writer)."""
    process = _run(PIPE, tmp_path, OMNI3_GYM_COMPILE_HELPER="1")
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    assert json.loads(out.strip().splitlines()[-1]) == {"kind": "ForkedHelper", "running": True, "ended": True}


@pytest.mark.parametrize("failing", ["mkstemp", "write"])
def test_a_helper_that_cannot_write_its_configuration_leaves_the_compilation_here(monkeypatch, tmp_path, failing):
    """A full temporary folder: no helper starts, no file is left, and nothing is raised into the compilation
    numba is starting (which would fail the user's reset or step)."""
    monkeypatch.setattr(compile_helper, "_helper", None)
    monkeypatch.setattr(compile_helper.tempfile, "tempdir", str(tmp_path))

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    if failing == "mkstemp":
        monkeypatch.setattr(compile_helper.tempfile, "mkstemp", full)
    else:
        real_fdopen = os.fdopen

        class FullFile:
            def __init__(self, descriptor, mode):
                self.file = real_fdopen(descriptor, mode)

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                self.file.close()

            def write(self, data):
                full()

        monkeypatch.setattr(compile_helper.os, "fdopen", FullFile)
    compile_helper._start(b"configuration")
    assert compile_helper._helper is None
    assert list(tmp_path.iterdir()) == []
