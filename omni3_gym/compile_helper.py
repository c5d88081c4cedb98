"""A second process that compiles a configuration's kernels while the first one does, on a cold cache.

The first reset and step of a configuration compile some thirty functions one after the other (5-12 s on
one core of this machine: ``bench/cold_start.py``). When a process that has made a batch
(``batch.RobotBatch``) starts compiling the package's kernels, this module starts one helper process with
a copy of that batch's configuration; on a fresh cache, which holds none of the package's kernels, the batch
starts it as soon as it is made, so that the helper's own start-up (an interpreter, numba, the package: about
1.5 s here) runs while the main process starts too. The helper makes a batch of one robot (two for a vector
env's batch, whose physics steps robots in pairs) and runs the parts of a first reset and step from the last
(``RobotBatch.first_use_stages``: the physics, the drive's commands, the info, the task's score, the
sensors; the sensors first where the task's reset compiles kernels of its own), while the main process
compiles from the first (the task's reset, the sensors, the score...).
Each saves what it compiles in numba's cache, where the other finds it; the main process waits for a
function the helper is compiling, and the helper passes over a stage whose function the main process is
compiling (``jit.SharedCompileCache``). A compiled function is the same
whichever process compiled it, so results do not depend on the helper.

A helper starts when the process may run on two cores or more (its CPU affinity), or always with
``OMNI3_GYM_COMPILE_HELPER=1``, never with ``0``; never from a helper. A process runs one at a time and
stops it at its exit (a process that ends by ``os._exit``, as multiprocessing's workers do, leaves its
helper to finish its stages, seconds at most). The helper prints nothing, and what it computes is thrown
away (its arrays hold no episode).
"""

from __future__ import annotations

import atexit
import os
import pickle
import subprocess
import sys
import tempfile
import warnings
import weakref
from pathlib import Path
from typing import Any

SWITCH = "OMNI3_GYM_COMPILE_HELPER"
"""Environment variable: ``0`` starts no helper, ``1`` one even on one core; unset, one with two cores or more."""

_offered: weakref.ref[Any] | None = None  # the latest batch made in this process that no helper has served
_helper: subprocess.Popen[bytes] | None = None
_payload_path = ""  # the file that hands the helper its configuration (it deletes it once read)
_helper_owner = 0  # the process that started ``_helper`` (a forked child inherits the variable, not the helper)
_in_helper = False


def in_helper() -> bool:
    """Whether this process is a compile helper."""
    return _in_helper


def offer(batch: Any, start: bool = False) -> None:
    """Name ``batch`` (a ``RobotBatch``) as the configuration a helper would compile, should its kernels compile;
    ``start`` starts the helper now, as the caller knows they will (the cache holds none of the package's kernels):
    the helper's own start-up (its interpreter, numba, the package) then overlaps the main process's."""
    global _offered
    _offered = weakref.ref(batch)
    if start:
        on_compile()


def cores_available() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - platforms without affinity
        return os.cpu_count() or 1


def enabled() -> bool:
    """Whether this process may start a helper (``SWITCH``)."""
    setting = os.environ.get(SWITCH, "")
    if setting not in ("", "0", "1"):
        warnings.warn(f"{SWITCH}={setting!r} is neither 0 nor 1: a helper starts if there are two cores", stacklevel=2)
    return setting == "1" or (setting != "0" and cores_available() >= 2)


def _own_helper() -> subprocess.Popen[bytes] | None:
    """The last helper this process started (not one a parent started before forking it), or None."""
    return _helper if _helper_owner == os.getpid() else None


def helper_pid() -> int | None:
    """The process id of the last helper this process started, or None."""
    helper = _own_helper()
    return helper.pid if helper is not None else None


def running() -> bool:
    """Whether a helper this process started is still running."""
    helper = _own_helper()
    return helper is not None and helper.poll() is None


def on_compile() -> None:
    """Called as numba starts compiling one of the package's functions: start a helper for the latest batch
    offered, unless one runs already (the batch is then kept for a later compilation)."""
    global _offered
    if _offered is None or running():
        return
    batch, _offered = _offered(), None
    if batch is None or not enabled():
        return
    try:
        payload = pickle.dumps(batch.configuration(), protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # a configuration that does not pickle compiles in this process only
        return
    _start(payload)


def _start(payload: bytes) -> None:
    global _helper, _helper_owner, _payload_path
    descriptor, path = tempfile.mkstemp(prefix="omni3-gym-compile-", suffix=".pkl")
    with os.fdopen(descriptor, "wb") as file:
        file.write(payload)
    root = str(Path(__file__).resolve().parent.parent)
    # ``-c`` puts the working folder first on sys.path: the package this process runs goes before it
    code = f"import sys; sys.path.insert(0, {root!r}); from omni3_gym.compile_helper import main; main({path!r})"
    environment = dict(os.environ, **{SWITCH: "0", "OMNI3_GYM_QUIET": "1"})
    try:
        _helper = subprocess.Popen(
            [sys.executable, "-c", code],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=environment,
        )
    except OSError:
        os.unlink(path)
        return
    _helper_owner, _payload_path = os.getpid(), path


@atexit.register
def stop() -> None:
    """Stop the helper this process started, if it still runs (what it has saved stays in the cache)."""
    helper = _own_helper()
    if helper is None:
        return
    if helper.poll() is None:
        helper.terminate()
        try:
            helper.wait(timeout=5.0)
        except subprocess.TimeoutExpired:  # pragma: no cover - a helper that ignores SIGTERM
            helper.kill()
    if os.path.exists(_payload_path):  # a helper stopped before it read its configuration
        os.unlink(_payload_path)


def main(path: str) -> None:
    """The helper: make the pickled configuration's batch (of one or two robots) and run its first-use stages."""
    global _in_helper
    _in_helper = True
    try:
        with open(path, "rb") as file:
            configuration = pickle.load(file)
    finally:
        os.unlink(path)
    from omni3_gym.batch import RobotBatch

    batch = RobotBatch(**configuration)
    for stage in batch.first_use_stages():
        try:
            stage()
        except Exception:  # noqa: S112 - skipped as busy elsewhere (``jit.FunctionBusy``), or a result rejected
            continue
