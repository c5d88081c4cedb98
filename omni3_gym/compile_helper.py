"""A second process that compiles a configuration's kernels while the first one does, on a cold cache.

The first reset and step of a configuration compile some thirty functions one after the other (5-12 s on
one core of this machine: ``bench/cold_start.py``). When a process that has made a batch
(``batch.RobotBatch``) starts compiling the package's kernels, this module starts one helper process with
a copy of that batch's configuration. On a fresh cache, which holds none of the package's kernels, the batch
starts it as soon as it is made; there, where the process may fork safely (``can_fork``: Linux, no other
Python thread, nothing being compiled), the helper is a fork of it and starts compiling at once. Else it is
a new interpreter, whose own start-up (numba, the package: about 1.5 s here) runs while the main process
starts too. The helper makes a batch of one robot (two for a vector env's batch, whose physics steps robots
in pairs) and runs the parts of a first reset and step from the last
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
helper to finish its stages, seconds at most). The helper prints nothing, ends on SIGTERM and SIGINT
whatever handlers its parent set, and what it computes is thrown away (its arrays hold no episode).
"""

from __future__ import annotations

import atexit
import gc
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import threading
import time
import warnings
import weakref
from pathlib import Path
from typing import Any

SWITCH = "OMNI3_GYM_COMPILE_HELPER"
"""Environment variable: ``0`` starts no helper, ``1`` one even on one core; unset, one with two cores or more."""


class ForkedHelper:
    """A helper forked from this process, with the part of ``subprocess.Popen``'s interface the module uses."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:  # reaped already: SIGCHLD ignored, or a handler of the caller's
                self.returncode = 0
                return self.returncode
            if pid == self.pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float) -> int:
        deadline = time.monotonic() + timeout
        while self.poll() is None:
            if time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(f"compile helper {self.pid}", timeout)
            time.sleep(0.01)
        assert self.returncode is not None
        return self.returncode

    def terminate(self) -> None:
        os.kill(self.pid, signal.SIGTERM)

    def kill(self) -> None:  # pragma: no cover - a helper that ignores SIGTERM
        os.kill(self.pid, signal.SIGKILL)


_offered: weakref.ref[Any] | None = None  # the latest batch made in this process that no helper has served
_helper: subprocess.Popen[bytes] | ForkedHelper | None = None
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
        on_compile(may_fork=True)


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


def _own_helper() -> subprocess.Popen[bytes] | ForkedHelper | None:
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


def on_compile(may_fork: bool = False) -> None:
    """Called as numba starts compiling one of the package's functions: start a helper for the latest batch
    offered, unless one runs already (the batch is then kept for a later compilation). ``may_fork``: no
    compilation is under way here (``offer``), so the helper may be a fork of this process (``can_fork``)."""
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
    if may_fork and can_fork():
        _fork(payload)
    else:
        _start(payload)


def can_fork() -> bool:
    """Whether a helper may be a fork of this process: on Linux, from the main thread of a process that runs
    no other Python thread and compiles nothing under a function's lock (``jit.SharedCompileCache``: the child
    would share the lock's open file).

    A lock another thread held at the fork would stay held in the child. The child runs only the interpreter,
    numba and this package, so the threads that matter are Python's (one could be compiling, or holding a lock
    the interpreter needs); the idle worker pools that NumPy's and SciPy's BLAS (one each, started on import),
    OpenMP or torch keep in C reset themselves at a fork, and the child never calls them."""
    from omni3_gym import jit

    return (
        sys.platform == "linux"
        and hasattr(os, "fork")
        and threading.current_thread() is threading.main_thread()
        and threading.active_count() == 1
        and jit.locks_held() == 0
    )


_ENDING = {signal.SIGTERM, signal.SIGINT}


def _fork(payload: bytes) -> None:
    global _helper, _helper_owner
    # blocked across the fork: a signal that reached the child before it reset the parent's handlers would run
    # them (a training run's saves a checkpoint) and be lost; blocked, it waits for the child's default handlers
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _ENDING)
    try:
        with warnings.catch_warnings():
            # Python 3.12+ warns of a fork with any thread running; the C pools above are safe (``can_fork``)
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
    except OSError:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
        _start(payload)
        return
    if pid == 0:  # pragma: no cover - the child, which coverage does not follow
        code = 1
        try:
            _become_helper()
            _run(pickle.loads(payload))
            code = 0
        finally:
            os._exit(code)  # nothing of the parent's: no atexit handler, no flush of its buffers
    signal.pthread_sigmask(signal.SIG_SETMASK, previous)
    _helper, _helper_owner = ForkedHelper(pid), os.getpid()


def _become_helper() -> None:  # pragma: no cover - runs in the forked child
    """Make a forked child the helper a new interpreter would be: silent, with no helper of its own, and
    ended by SIGTERM and SIGINT as the default handlers end a process (not by the parent's handlers, such as
    a training run's, which save a checkpoint): they are reset, then unblocked (``_fork`` blocked them). The
    parent's helper variables need no reset: ``_own_helper`` knows the parent's by its process id, and with
    ``SWITCH`` at 0 no batch offered here starts one."""
    for number in _ENDING:
        signal.signal(number, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _ENDING)
    devnull = os.open(os.devnull, os.O_RDWR)
    for descriptor in (0, 1, 2):
        os.dup2(devnull, descriptor)
    os.close(devnull)
    # the parent's open files are not the helper's: a pipe's reader would wait for the helper's end to see the
    # end of the file, a listening socket would stay taken. Frozen first, the parent's objects are never
    # collected here, so none closes a number the helper has opened since
    gc.freeze()
    os.closerange(3, _open_files_limit())
    os.environ[SWITCH] = "0"
    os.environ["OMNI3_GYM_QUIET"] = "1"


def _open_files_limit() -> int:  # pragma: no cover - runs in the forked child
    """One past the highest file descriptor this process may hold."""
    try:
        return int(os.sysconf("SC_OPEN_MAX"))
    except (ValueError, OSError):
        return 65536


def _start(payload: bytes) -> None:
    global _helper, _helper_owner, _payload_path
    # a helper that cannot start (a full or unwritable temporary folder) leaves the compilation to this process:
    # raised here, the error would fail the compilation numba is starting, and so the user's reset or step
    try:
        descriptor, path = tempfile.mkstemp(prefix="omni3-gym-compile-", suffix=".pkl")
    except OSError:
        return
    try:
        with os.fdopen(descriptor, "wb") as file:
            file.write(payload)
    except OSError:
        os.unlink(path)
        return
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
            helper.wait(timeout=5.0)
    if os.path.exists(_payload_path):  # a helper stopped before it read its configuration
        os.unlink(_payload_path)


def main(path: str) -> None:
    """The helper started as a new interpreter: ``_run`` on the configuration pickled in ``path``."""
    try:
        with open(path, "rb") as file:
            configuration = pickle.load(file)
    finally:
        os.unlink(path)
    _run(configuration)


def _run(configuration: dict[str, Any]) -> None:
    """The helper's work: make the configuration's batch (of one or two robots) and run its first-use stages."""
    global _in_helper
    _in_helper = True
    from omni3_gym.batch import RobotBatch

    batch = RobotBatch(**configuration)
    for stage in batch.first_use_stages():
        try:
            stage()
        except Exception:  # noqa: S112 - skipped as busy elsewhere (``jit.FunctionBusy``), or a result rejected
            continue
