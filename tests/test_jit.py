"""The package's numba cache (a cached kernel is not reused after a change elsewhere in the package),
its intrinsics for ``max``, ``min`` and ``int`` (the builtins' values, bit for bit), and the kernels' entry
points (``jit.entry_point``)."""

from __future__ import annotations

import gc
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import omni3_gym
from omni3_gym.jit import CHECK_CALLS, as_int, entry_point, larger, smaller
from omni3_gym.latency import count_steps
from omni3_gym.tasks.base import RESET, SKIP, STEP

PROBE = """
import numpy as np
from omni3_gym import drives
from omni3_gym.params import ParameterSet
table = ParameterSet().table(1)
command = np.zeros((1, 3))
drives.action_to_command(np.ones((1, 3)), table, drives.SCALE_VOLTAGE, np.zeros((1, 3)), command)
print(command[0, 0])
"""


def _probe(root: Path) -> str:
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(root / "cache"), OMNI3_GYM_QUIET="1")
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=root, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_a_new_parameter_column_elsewhere_recompiles_the_cached_kernels(tmp_path):
    """``action_to_command`` (drives.py) freezes the column number of ``supply_voltage`` (params.py). A
    column added to params.py, drives.py untouched: numba alone would load the cached kernel and read
    the new column (99 V); stamped with the package's sources it compiles again and reads 24 V."""
    shutil.copytree(
        Path(omni3_gym.__file__).parent, tmp_path / "omni3_gym", ignore=shutil.ignore_patterns("__pycache__")
    )
    assert _probe(tmp_path) == "24.0"
    params = tmp_path / "omni3_gym" / "params.py"
    text = params.read_text()
    marker = "    supply_voltage: float = 24.0"
    assert marker in text
    params.write_text(text.replace(marker, "    extra_column: float = 99.0  # V\n" + marker))
    assert _probe(tmp_path) == "24.0"


@numba.njit
def _both_ways(a, b):  # pragma: no cover - compiled
    return larger(a, b), max(a, b), smaller(a, b), min(a, b)


@numba.njit
def _truncated(x):  # pragma: no cover - compiled
    return as_int(x), int(x)


SPECIAL = [0.0, -0.0, 1.5, -2.5, 1e-300, math.nan, math.inf, -math.inf]


def _same_bits(x: float, y: float) -> bool:
    return np.float64(x).tobytes() == np.float64(y).tobytes()


@pytest.mark.parametrize("a", SPECIAL)
def test_larger_and_smaller_are_max_and_min_to_the_bit(a):
    """Signed zeros and NaNs included: Python's rule keeps the first argument unless the second compares past it
    (``max(nan, 1.0)`` is nan, ``max(1.0, nan)`` is 1.0, ``max(0.0, -0.0)`` is 0.0)."""
    for b in SPECIAL:
        ours_max, builtin_max, ours_min, builtin_min = _both_ways(a, b)
        assert _same_bits(ours_max, builtin_max), (a, b)
        assert _same_bits(ours_min, builtin_min), (a, b)
    assert math.isnan(_both_ways(math.nan, 1.0)[0]) and _both_ways(1.0, math.nan)[0] == 1.0


def test_larger_and_smaller_unify_mixed_types_as_the_builtins_do():
    assert _both_ways(3, 2.5) == (3.0, 3.0, 2.5, 2.5)
    assert _both_ways(-4, 7) == (7, 7, -4, -4)
    assert isinstance(_both_ways(-4, 7)[0], int)


@pytest.mark.parametrize("x", [0.0, 1.9, -1.9, 2.5, -3.0, 1e15])
def test_as_int_truncates_toward_zero_as_int_does(x):
    ours, builtin = _truncated(x)
    assert ours == builtin == int(x)


def test_as_int_leaves_an_integer_as_it_is():
    assert _truncated(7) == (7, 7)
    assert _truncated(np.uint64(2**63 + 5)) == (2**63 + 5, 2**63 + 5)


def test_an_entry_point_computes_what_the_dispatcher_computes(monkeypatch):
    """Unchecked (as outside the tests), the entry point is numba's own compiled code, and does what a call
    through the dispatcher does."""
    monkeypatch.delenv(CHECK_CALLS)
    mode = np.array([STEP, SKIP, RESET, STEP], dtype=np.int8)
    through_entry, through_dispatch = np.arange(4), np.arange(4)
    entry = entry_point(count_steps, (through_entry, mode))
    assert type(entry).__name__ == "builtin_function_or_method"  # no Python wrapper around it
    for _ in range(3):
        entry(through_entry, mode)
        count_steps(through_dispatch, mode)
    np.testing.assert_array_equal(through_entry, [3, 1, 2, 6])
    np.testing.assert_array_equal(through_entry, through_dispatch)


@pytest.mark.parametrize(
    ("steps", "mode", "named"),
    [
        (np.zeros(4, dtype=np.int32), np.full(4, STEP, dtype=np.int8), "argument 0 is array(int32"),
        (np.zeros(8, dtype=np.int64)[::2], np.full(4, STEP, dtype=np.int8), "argument 0 is array(int64, 1d, A)"),
        (np.zeros(4, dtype=np.int64), np.full(4, STEP, dtype=np.int64), "argument 1 is array(int64"),
    ],
)
def test_a_checked_entry_point_names_an_argument_of_another_type(monkeypatch, steps, mode, named):
    """Checked (as in the tests), a call with an array of another dtype or layout than the bound one is a
    TypeError naming the argument, not a wrong reading of its memory."""
    monkeypatch.setenv(CHECK_CALLS, "1")
    entry = entry_point(count_steps, (np.zeros(4, dtype=np.int64), np.full(4, STEP, dtype=np.int8)))
    with pytest.raises(TypeError, match=re.escape(named)):
        entry(steps, mode)


def _package_pair():
    """A package function calling another, new to numba (so both compile, the second inside the first)."""

    def inner(x):  # pragma: no cover - compiled
        return x + 1.0

    inner.__module__ = "omni3_gym._collector_probe"
    inner_compiled = numba.njit(inner)

    def outer(x):  # pragma: no cover - compiled
        return inner_compiled(x) * 2.0

    outer.__module__ = "omni3_gym._collector_probe"
    return numba.njit(outer)


class _CollectorStates(numba.core.event.Listener):
    """Whether the collector was on at each start and end of a compilation (after the package's listener,
    registered first)."""

    def __init__(self) -> None:
        self.seen: list[tuple[str, str, bool]] = []

    def on_start(self, ev):
        self.seen.append(("start", ev.data["dispatcher"].py_func.__name__, gc.isenabled()))

    def on_end(self, ev):
        self.seen.append(("end", ev.data["dispatcher"].py_func.__name__, gc.isenabled()))


@pytest.mark.parametrize("enabled_before", [True, False])
def test_the_collector_is_paused_while_package_functions_compile_and_left_as_it_was(enabled_before):
    states = _CollectorStates()
    numba.core.event.register("numba:compile", states)
    was = gc.isenabled()
    try:
        (gc.enable if enabled_before else gc.disable)()
        assert _package_pair()(1.0) == 4.0
        after = gc.isenabled()
    finally:
        numba.core.event.unregister("numba:compile", states)
        (gc.enable if was else gc.disable)()
    assert states.seen == [
        ("start", "outer", False),
        ("start", "inner", False),
        ("end", "inner", False),
        ("end", "outer", enabled_before),
    ]
    assert after is enabled_before


def test_a_compilation_outside_the_package_leaves_the_collector_on():
    states = _CollectorStates()
    numba.core.event.register("numba:compile", states)
    try:
        assert numba.njit(lambda x: x - 1.0)(1.0) == 0.0
    finally:
        numba.core.event.unregister("numba:compile", states)
    assert [enabled for _, _, enabled in states.seen] == [True, True]


def test_the_typing_memo_serves_package_compilations_and_no_other():
    """The memo is filled by a package function's compilation and answers the next one's repeated calls;
    a compilation outside the package neither reads nor fills it."""
    memo = omni3_gym.jit.TYPING_MEMO
    memo.signatures.clear()  # a cache: emptied, it is filled again as numba is asked
    hits = memo.hits
    assert numba.njit(lambda x: x * 3.0 + 1.0)(2.0) == 7.0
    assert (len(memo.signatures), memo.hits) == (0, hits)
    assert _package_pair()(1.0) == 4.0  # x + 1.0, then * 2.0
    assert len(memo.signatures) >= 2
    filled, hits = len(memo.signatures), memo.hits
    assert _package_pair()(2.0) == 6.0  # the same operations on the same types: answered from the memo
    assert len(memo.signatures) == filled
    assert memo.hits >= hits + 2


def test_a_typing_call_of_another_form_goes_to_numba_as_it_was_made(monkeypatch):
    """A call with arguments the memo does not know of (a later numba's) reaches numba's own typing unchanged."""
    from numba.core.types.functions import BaseFunction

    memo = omni3_gym.jit.TYPING_MEMO
    calls = []
    monkeypatch.setattr(memo, "_numba_get_call_type", lambda *args, **named: calls.append((args, named)) or "typed")
    monkeypatch.setattr(memo.notice, "depth", 1)
    from numba.core.typing.templates import AbstractTemplate

    class Probe(AbstractTemplate):
        key = "omni3_gym.typing_probe"

    function_type = numba.types.Function(Probe)
    assert BaseFunction.get_call_type(function_type, "context", ("float64",), {}, "more", flag=True) == "typed"
    assert calls == [((function_type, "context", ("float64",), {}, "more"), {"flag": True})]
    assert not any(key[0] is function_type and key[1] == "context" for key in memo.signatures)


TYPING_PROBE = """
import hashlib, json, sys
import gymnasium as gym
import numpy as np
import omni3_gym
from omni3_gym import jit, obstacles
if sys.argv[1] == "numba":  # numba's own typing at every call site
    from numba.core.types.functions import BaseFunction
    BaseFunction.get_call_type = jit.TYPING_MEMO._numba_get_call_type
env = gym.make("Omni3GoToPoseRealistic-v0")
env.reset(seed=0)
env.step(env.action_space.sample())
grid, field, queue = obstacles.reachability_scratch(2.0, 0.1)
unset = np.full(3, np.nan)
status = obstacles.sample_scenario(
    np.random.default_rng(0).random(400), np.zeros((8, obstacles.OBSTACLE_SIZE)), -1, 2.0, np.array([1.0, 4.0]),
    0.5, np.array([0.1, 0.3]), np.array([0.1, 0.3]), 0.2, 0.05, 0.5, 0.1, unset, unset[:2], np.zeros(3),
    np.zeros(2), grid, field, queue,
)
code = {
    f"{d.py_func.__module__}.{d.py_func.__qualname__}{sig}": hashlib.sha256(d.inspect_llvm(sig).encode()).hexdigest()
    for d in jit.DISPATCHERS for sig in d.signatures
}
print(json.dumps({"code": code, "hits": jit.TYPING_MEMO.hits, "status": list(status)}))
"""


@pytest.mark.slow
def test_the_typing_memo_leaves_the_compiled_code_as_numba_types_it(tmp_path):
    """A realistic env's kernels (stepper, drive, delay rings, sensors, task) and the scenario sampler compiled
    on an empty cache with the memo and with numba's own typing at every call site: the same LLVM IR,
    function by function (numba's IR is the same from one process to the next)."""
    runs = {}
    for typing in ("memo", "numba"):
        env = dict(
            os.environ, NUMBA_CACHE_DIR=str(tmp_path / typing), OMNI3_GYM_QUIET="1", OMNI3_GYM_COMPILE_HELPER="0"
        )
        out = subprocess.run(
            [sys.executable, "-c", TYPING_PROBE, typing], env=env, capture_output=True, text=True, check=True
        )
        runs[typing] = json.loads(out.stdout)
    assert runs["memo"]["hits"] > 1000  # the memo answered most calls: the comparison is not vacuous
    assert runs["numba"]["hits"] == 0
    assert runs["memo"]["status"] == runs["numba"]["status"]
    assert len(runs["memo"]["code"]) > 20
    assert runs["memo"]["code"] == runs["numba"]["code"]


@pytest.mark.parametrize("env_id", ["Omni3GoToPose-v0", "Omni3NavigationGoalRealistic-v0"])
def test_a_single_env_steps_its_kernels_at_their_entry_points(env_id):
    """A single env's step calls its kernels on the batch's own arrays at their entry points: the drive's
    commands, the stepper, the task's score and the info, and, in a realistic env, the delay rings and the
    sensors (here checked against the bound types on every call, as in every test of the suite)."""
    import gymnasium as gym

    env = gym.make(env_id)
    env.reset(seed=0)
    for _ in range(5):
        env.step(env.action_space.sample())
    batch = env.unwrapped.batch
    names = {kernel.py_func.__name__ for kernel in batch._entries}
    expected = {"action_to_command", "single_info_kernel", batch.task.evaluate_call(
        batch.state, batch.measurement, batch.action, batch.kernel_table, batch.buffers, batch.mode, batch.obs,
        batch.metrics,
    )[0].py_func.__name__}  # fmt: skip
    if "Realistic" in env_id:
        expected |= {"count_steps", "delay_rows", "sense", "resolve_contacts"}
    assert names == expected
    assert set(batch.simulator._entries) == {("stepper", False)}  # the one-robot stepper


UNCHECKED_STEPS = """
import numpy as np, gymnasium as gym, omni3_gym
from omni3_gym import kernels
env = gym.make("Omni3GoToPoseRealistic-v0")
env.reset(seed=0)
env.step(np.zeros(3, dtype=np.float32))
envs = gym.make_vec("Omni3GoToPose-v0", 3, vectorization_mode="vector_entry_point")
envs.reset(seed=0)
envs.step(np.zeros((3, 3), dtype=np.float32))
print(len(kernels.validate_batch.signatures))
omni3_gym.Simulator().step(np.zeros(9), np.zeros(3))  # anyone else's arrays: checked
print(len(kernels.validate_batch.signatures))
"""


@pytest.mark.parametrize("checked", [False, True])
def test_a_batch_skips_the_check_of_its_own_valid_inputs_unless_the_calls_are_checked(checked):
    """A batch's commands and states are valid by construction, so its steps never call (nor compile)
    ``kernels.validate_batch``; under ``OMNI3_GYM_CHECK_CALLS=1`` (this suite) they are checked as well."""
    env = {key: value for key, value in os.environ.items() if key != CHECK_CALLS} | {"OMNI3_GYM_QUIET": "1"}
    if checked:
        env[CHECK_CALLS] = "1"
    run = subprocess.run([sys.executable, "-c", UNCHECKED_STEPS], env=env, capture_output=True, text=True, check=True)
    after_batches, after_simulator = (int(count) for count in run.stdout.split())
    assert (after_batches > 0) if checked else (after_batches == 0)
    assert after_simulator > after_batches or checked
