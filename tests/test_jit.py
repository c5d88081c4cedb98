"""The package's compilation: numba's public API only (no private name, no fork, no collector pause), caches
that cannot be written (read-only, full) and ``NUMBA_DISABLE_JIT=1``, the intrinsics for ``max``, ``min`` and
``int`` (the builtins' values, bit for bit), and the kernels' entry points (``jit.entry_point``)."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

import omni3_gym
from omni3_gym.codes import RESET, SKIP, STEP
from omni3_gym.jit import CHECK_CALLS, as_int, entry_point, larger, smaller
from omni3_gym.sensing.latency import count_steps

PACKAGE = Path(omni3_gym.__file__).parent

PRIVATE_NUMBA = (
    "_locator_classes", "CacheImpl", "FunctionCache", "_cache", "numba.core.event", "core import caching",
    "event.register", "get_call_type", "no_cfunc_wrapper", "no_cpython_wrapper", "llvm.prefetch", "cgutils",
    "os.fork", "gc.disable", "gc.enable", "import gc", "Purpose",
)  # fmt: skip


def test_the_package_uses_no_private_numba_name_nor_forks_nor_pauses_the_collector():
    found = [
        f"{path.relative_to(PACKAGE)}: {name}"
        for path in sorted(PACKAGE.rglob("*.py"))
        for name in PRIVATE_NUMBA
        if re.search(rf"(?<![A-Za-z0-9]){re.escape(name)}(?![A-Za-z0-9_])", path.read_text())
    ]
    assert not found, found


PROBE = """
import json, warnings
import numpy as np, gymnasium as gym
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import omni3_gym
    env = gym.make("Omni3GoToPose-v0")
    env.reset(seed=0)
    rewards = [float(env.step(np.array([0.5, -0.2, 0.1], dtype=np.float32))[1]) for _ in range(5)]
print(json.dumps({"rewards": rewards, "warnings": [f"{w.category.__name__}: {w.message}" for w in caught]}))
"""


def _run_probe(env: dict, root: Path) -> dict:
    run = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=root, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.strip().splitlines()[-1])


def _reference_rewards(tmp_path: Path) -> list[float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "writable"), OMNI3_GYM_QUIET="1")
    result = _run_probe(env, tmp_path)
    assert result["warnings"] == []
    return result["rewards"]


def _mount_namespaces() -> bool:
    return shutil.which("unshare") is not None and subprocess.run(["unshare", "-m", "true"]).returncode == 0


def _probe_in_a_mount_namespace(setup: str, env: dict, cwd: Path) -> dict:
    """``PROBE``'s result, run in a private mount namespace after the shell command ``setup`` (its mounts)."""
    script = f'{setup} && exec {sys.executable} -c "$0"'
    run = subprocess.run(
        ["unshare", "-m", "sh", "-c", script, PROBE], env=env, cwd=cwd, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.strip().splitlines()[-1])


needs_mounts = pytest.mark.skipif(not _mount_namespaces(), reason="needs `unshare -m` (a private mount namespace)")


def _copy_of_the_package(tmp_path: Path) -> Path:
    tree = tmp_path / "tree"
    shutil.copytree(PACKAGE, tree / "omni3_gym", ignore=shutil.ignore_patterns("__pycache__"))
    return tree


@pytest.mark.slow
@needs_mounts
def test_a_read_only_tree_and_home_compile_in_memory_with_one_warning(tmp_path):
    """As on a robot's read-only root: numba finds no folder to cache in; the package compiles in memory."""
    tree, home = _copy_of_the_package(tmp_path), tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env |= {"HOME": str(home), "PYTHONPATH": str(tree), "OMNI3_GYM_QUIET": "1"}
    result = _probe_in_a_mount_namespace(f"mount -o bind,ro {tmp_path} {tmp_path}", env, home)
    assert result["rewards"] == _reference_rewards(tmp_path)
    assert len(result["warnings"]) == 1, result["warnings"]
    assert result["warnings"][0].startswith("CacheUnavailableWarning: omni3_gym: numba has no writable cache folder")
    assert "compiling in memory" in result["warnings"][0]


@pytest.mark.slow
@needs_mounts
def test_a_full_cache_folder_compiles_in_memory_with_one_warning(tmp_path):
    """A cache folder on a full file system (a 64 kB tmpfs, filled): the package compiles in memory."""
    cache = tmp_path / "full"
    cache.mkdir()
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), OMNI3_GYM_QUIET="1")
    fill = f"mount -t tmpfs -o size=64k tmpfs {cache} && (head -c 1000000 /dev/zero > {cache}/filler || true)"
    result = _probe_in_a_mount_namespace(fill, env, tmp_path)
    assert result["rewards"] == _reference_rewards(tmp_path)
    assert len(result["warnings"]) == 1, result["warnings"]
    assert "cannot be written (No space left on device)" in result["warnings"][0]


DISABLED_ROLLOUT = """
import json, warnings
import numpy as np, gymnasium as gym
warnings.simplefilter("ignore", RuntimeWarning)  # NumPy scalars warn where the noise's hash wraps around on purpose
import omni3_gym
out = {}
for env_id in ("Omni3GoToPose-v0", "Omni3PathFollowingRealistic-v0"):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=1)
    rows = [obs.tolist()]
    for t in range(4):
        obs, reward, *_ = env.step(np.array([0.6, -0.3, 0.2], dtype=np.float32) * (t + 1) / 4)
        rows.append(obs.tolist() + [float(reward)])
    out[env_id] = rows
print(json.dumps(out))
"""


def test_numba_disabled_runs_the_physics_as_python_with_the_compiled_results(tmp_path):
    """``NUMBA_DISABLE_JIT=1``: every kernel runs as plain Python (a debugger can step through it), and a short
    rollout of an ideal and a realistic id gives the compiled rollout's numbers."""
    results = {}
    for disabled in ("1", "0"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=disabled, OMNI3_GYM_QUIET="1", NUMBA_CACHE_DIR=str(tmp_path))
        run = subprocess.run(
            [sys.executable, "-c", DISABLED_ROLLOUT], env=env, capture_output=True, text=True, timeout=300
        )
        assert run.returncode == 0, run.stderr
        results[disabled] = json.loads(run.stdout.strip().splitlines()[-1])
    for env_id, rows in results["1"].items():
        for t, (row, compiled_row) in enumerate(zip(rows, results["0"][env_id], strict=True)):
            np.testing.assert_allclose(row, compiled_row, rtol=1e-12, atol=1e-12, err_msg=f"{env_id}, step {t}")


def test_the_package_has_no_import_circle():
    """Imports inside functions counted too: the package's modules import one another as a tree of layers."""
    from tests.support.imports import import_circles

    assert import_circles(PACKAGE) == []


def test_precompile_fills_the_cache_that_a_later_process_loads(tmp_path):
    """``python -m omni3_gym.precompile --ids ...`` compiles into numba's cache; a later process then compiles
    nothing (every kernel of its first reset and step loads)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), OMNI3_GYM_QUIET="1")
    run = subprocess.run(
        [sys.executable, "-m", "omni3_gym.precompile", "--ids", "Omni3GoToPose-v0"],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "Omni3GoToPose-v0" in run.stdout
    probe = textwrap.dedent("""
        import gymnasium as gym, omni3_gym
        from omni3_gym import jit
        env = gym.make("Omni3GoToPose-v0"); env.reset(seed=0); env.step(env.action_space.sample())
        envs = gym.make_vec("Omni3GoToPose-v0", 3, vectorization_mode="vector_entry_point")
        envs.reset(seed=0); envs.step(envs.action_space.sample())
        print(sum(sum(d.stats.cache_misses.values()) for d in jit.DISPATCHERS),
              sum(sum(d.stats.cache_hits.values()) for d in jit.DISPATCHERS))
    """)
    run = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    misses, hits = map(int, run.stdout.split())
    assert (misses, hits > 0) == (0, True)
    cleared = subprocess.run(
        [sys.executable, "-m", "omni3_gym.precompile", "--clear"], env=env, capture_output=True, text=True, timeout=300
    )
    assert cleared.returncode == 0, cleared.stderr
    assert int(cleared.stdout.split()[1]) > 0
    assert not list(tmp_path.rglob("*.nbi"))


def test_precompile_refuses_an_unknown_id_by_name():
    run = subprocess.run(
        [sys.executable, "-m", "omni3_gym.precompile", "--ids", "Omni3Nope-v0"], capture_output=True, text=True
    )
    assert run.returncode == 2
    assert "unknown id(s) ['Omni3Nope-v0']" in run.stderr


def test_the_groups_of_a_parallel_precompile_share_no_task():
    from omni3_gym.precompile import groups

    first, rest = groups(omni3_gym.ENV_IDS)
    assert first == ["Omni3GoToPose-v0", "Omni3GoToPoseRealistic-v0"]
    tasks = [{env_id.split("-")[0].removesuffix("Realistic") for env_id in group} for group in rest]
    assert all(len(t) == 1 for t in tasks) and len({next(iter(t)) for t in tasks}) == len(tasks)
    assert sorted(first + [i for group in rest for i in group]) == sorted(omni3_gym.ENV_IDS)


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
    """Unchecked (as users run it), the entry point is numba's own compiled code, and does what a call
    through the dispatcher does."""
    monkeypatch.delenv(CHECK_CALLS, raising=False)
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
    """Checked (``tests/test_checked_calls.py``), a call with an array of another dtype or layout than the bound one
    is a
    TypeError naming the argument, not a wrong reading of its memory."""
    monkeypatch.setenv(CHECK_CALLS, "1")
    entry = entry_point(count_steps, (np.zeros(4, dtype=np.int64), np.full(4, STEP, dtype=np.int8)))
    with pytest.raises(TypeError, match=re.escape(named)):
        entry(steps, mode)


UNCHECKED_STEPS = """
import numpy as np, gymnasium as gym, omni3_gym
from omni3_gym.physics import stepper
env = gym.make("Omni3GoToPoseRealistic-v0")
env.reset(seed=0)
env.step(np.zeros(3, dtype=np.float32))
envs = gym.make_vec("Omni3GoToPose-v0", 3, vectorization_mode="vector_entry_point")
envs.reset(seed=0)
envs.step(np.zeros((3, 3), dtype=np.float32))
def validations():
    return sum(len(validate.signatures) for validate in stepper._VALIDATORS.values())
print(validations())
omni3_gym.Simulator().step(np.zeros(9), np.zeros(3))  # anyone else's arrays: checked
print(validations())
"""


@pytest.mark.parametrize("checked", [False, True])
def test_a_batch_skips_the_check_of_its_own_valid_inputs_unless_the_calls_are_checked(checked):
    """A batch's commands and states are valid by construction, so its steps never call (nor compile)
    ``stepper.validate_batch``; under ``OMNI3_GYM_CHECK_CALLS=1`` they are checked as well."""
    env = {key: value for key, value in os.environ.items() if key != CHECK_CALLS} | {"OMNI3_GYM_QUIET": "1"}
    if checked:
        env[CHECK_CALLS] = "1"
    run = subprocess.run([sys.executable, "-c", UNCHECKED_STEPS], env=env, capture_output=True, text=True, check=True)
    after_batches, after_simulator = (int(count) for count in run.stdout.split())
    assert (after_batches > 0) if checked else (after_batches == 0)
    assert after_simulator > after_batches or checked
