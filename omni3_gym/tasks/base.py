"""What a task is: target sampling, observation, reward terms, success and termination.

A task works on batches: its buffers hold one row per environment, and its
``evaluate`` is one compiled call over all rows. The single environment is the
batch of one; the vector environment is the batch of N. Neither computes any of
this itself.

``evaluate`` observes the measurement (``sensing``) and scores the true state; it
fills ``obs`` (N, observation_size) float32 and ``metrics``
(N, 3 + len(term_names) + len(error_names)) float64 whose columns are
``[reward, terminated, is_success, *terms, *errors]``. ``mode`` (N,) int8 says
per row: ``STEP`` scores the step just taken; ``RESET`` observes a fresh start
(reward, flags and terms zero, the task's running quantities such as the previous
potential or the progress start there); ``SKIP`` leaves the row as it is.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from omni3_gym.codes import FIRST_TERM
from omni3_gym.jit import inlined
from omni3_gym.params import RobotParams, is_real_number
from omni3_gym.physics.geometry import rim_speeds
from omni3_gym.physics.simulator import STATE_SIZE
from omni3_gym.shapes import batch_shape

# observation scales: body speeds in m/s are order one, a yaw rate of 5 rad/s maps to 1
YAW_RATE_SCALE = 0.2
# bound of the observation entries that have no natural one (errors, speeds): far beyond what the
# robot reaches within the registered time limits (full torque from rest for 60 s gives 144 m/s)
OBSERVATION_LIMIT = 1.0e3


@inlined
def wrap_angle(a: float) -> float:  # pragma: no cover - compiled
    """Angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@inlined
def write_motion(obs, i, k, c, s, measured, exact, L):  # pragma: no cover - compiled
    """Entries k..k+5 of row i: body velocity (2, m/s), yaw rate × 0.2, wheel rim speeds r psi_dot (3, m/s).

    ``c``, ``s`` are cos and sin of the measured heading; ``measured`` is the row's measurement
    (``sensing`` layout), or its true state when ``exact``, whose rim speeds are eq. 2.7 times r.
    """
    xd, yd, thd = measured[3], measured[4], measured[5]
    obs[i, k] = c * xd + s * yd  # eq. 2.5
    obs[i, k + 1] = -s * xd + c * yd
    obs[i, k + 2] = YAW_RATE_SCALE * thd
    if exact:
        u1, u2, u3 = rim_speeds(s, c, L, xd, yd, thd)  # eq. 2.7
    else:
        u1, u2, u3 = measured[6], measured[7], measured[8]
    obs[i, k + 3] = u1
    obs[i, k + 4] = u2
    obs[i, k + 5] = u3


def check_weights(kind: str, given: Mapping[str, float] | None, defaults: Mapping[str, float]) -> dict[str, float]:
    """Merge user weights into defaults; an unknown name or a non-finite value raises naming it."""
    out = dict(defaults)
    for name, value in (given or {}).items():
        if name not in defaults:
            raise ValueError(f"unknown {kind} {name!r}; known: {sorted(defaults)}")
        if not is_real_number(value) or not math.isfinite(value):
            raise ValueError(f"{kind} {name!r} must be a finite number, got {value!r}")
        out[name] = float(value)
    return out


def check_positive(name: str, value: Any) -> float:
    if not is_real_number(value) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


START_SPEED_LIMIT = 10.0
"""Bound of a start velocity given as a reset option, m/s per axis: ten times the Robotino's top speed."""
START_YAW_RATE_LIMIT = 50.0
"""Bound of a start yaw rate given as a reset option, rad/s."""
POSE_LIMIT = 100.0
"""Bound of a start position given as a reset option where the task has no arena, m per axis, and of any
heading, rad."""


def option_vector(
    options: Mapping[str, Any], key: str, size: int, bounds: tuple[float, ...] | None = None, name: str | None = None
) -> np.ndarray | None:
    """A float vector (size,) from ``reset(options=...)``, or None when absent.

    Each entry must be a real number (not a bool, complex or string), finite, and within ``bounds``
    (one absolute bound per entry) where given; the error names the key (as ``name``, by default
    ``options['key']``) and the entry.
    """
    if key not in options or options[key] is None:
        return None
    given = options[key]
    name = f"options[{key!r}]" if name is None else name
    entries = list(given) if isinstance(given, (list, tuple, np.ndarray)) else None
    if entries is None or np.ndim(given) != 1 or len(entries) != size:
        raise ValueError(f"{name} must be a sequence of {size} numbers, got {given!r}")
    for k, entry in enumerate(entries):
        if not is_real_number(entry) or not math.isfinite(entry):
            raise ValueError(f"{name}[{k}] must be a finite real number, got {entry!r}")
        if bounds is not None and abs(entry) > bounds[k]:
            raise ValueError(f"{name}[{k}] = {entry!r} is beyond its bound of ±{bounds[k]:g}")
    return np.asarray(entries, dtype=np.float64)


def start_velocity(options: Mapping[str, Any]) -> np.ndarray | None:
    """The ``velocity`` reset option (world xd, yd m/s and yaw rate rad/s), bounded by
    ``START_SPEED_LIMIT`` and ``START_YAW_RATE_LIMIT``."""
    return option_vector(options, "velocity", 3, (START_SPEED_LIMIT, START_SPEED_LIMIT, START_YAW_RATE_LIMIT))


def start_state(pose: Any, velocity: np.ndarray | None) -> np.ndarray:
    """Simulator states (..., 9) at poses (..., 3) (x, y, theta), with world ``velocity`` (3,) or at rest,
    wheel angles 0."""
    pose = np.asarray(pose)
    state = np.zeros(pose.shape[:-1] + (STATE_SIZE,))
    state[..., :3] = pose
    if velocity is not None:
        state[..., 3:6] = velocity
    return state


def goal_pairs(achieved_goal: Any, desired_goal: Any, size: int) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """Goals (..., size) broadcast together and flattened: float32 (M, size) arrays of achieved and desired
    goals and the leading shape to give the M results back; goals of another size raise a ValueError."""
    a = np.asarray(achieved_goal)
    g = np.asarray(desired_goal)
    if a.shape[-1:] != (size,) or g.shape[-1:] != (size,):
        raise ValueError(f"goals must have shape (..., {size}), got {a.shape} and {g.shape}")
    shape = batch_shape("give one desired goal per achieved one, or one for all", achieved_goal=a, desired_goal=g)
    a2 = np.ascontiguousarray(np.broadcast_to(a, shape + (size,)).reshape(-1, size), dtype=np.float32)
    g2 = np.ascontiguousarray(np.broadcast_to(g, shape + (size,)).reshape(-1, size), dtype=np.float32)
    return a2, g2, shape


class Task(ABC):
    """A task on a batch of robots. Subclasses live one per file."""

    name: str
    term_names: tuple[str, ...]
    error_names: tuple[str, ...]
    option_keys: frozenset[str] = frozenset({"pose", "velocity"})

    def __init__(self, params: RobotParams, dt: float) -> None:
        self.params = params
        self.dt = dt

    @property
    def metric_size(self) -> int:
        return FIRST_TERM + len(self.term_names) + len(self.error_names)

    @property
    @abstractmethod
    def observation_size(self) -> int: ...

    unit_entries: tuple[int, ...] = ()
    """Observation entries that are sines, cosines or tanh, bounded by [-1, 1]."""

    def observation_space(self) -> spaces.Space:
        high = np.full(self.observation_size, OBSERVATION_LIMIT, dtype=np.float32)
        high[list(self.unit_entries)] = 1.0
        return spaces.Box(-high, high, dtype=np.float32)

    def new_observation(self, n: int) -> Any:
        """Observation buffer for ``n`` environments (an array, or a dict of arrays)."""
        return np.zeros((n, self.observation_size), dtype=np.float32)

    @abstractmethod
    def new_buffers(self, n: int) -> dict[str, np.ndarray]:
        """Per-environment task state for ``n`` environments."""

    @abstractmethod
    def reset_row(
        self, rng: np.random.Generator, buffers: dict[str, np.ndarray], i: int, options: Mapping[str, Any]
    ) -> np.ndarray:
        """Sample row ``i``'s target into ``buffers`` and return its start state (9,)."""

    def reset_rows(
        self,
        rngs: Sequence[np.random.Generator],
        rows: np.ndarray,
        buffers: dict[str, np.ndarray],
        options: Mapping[str, Any],
    ) -> np.ndarray:
        """``reset_row`` for each row ``rows[k]`` (R,) with ``rngs[k]``: the start states (R, 9). A task overrides
        it to make each row's draws in a few generator calls and to compute the rest for all rows at once, with
        each generator drawing what ``reset_row`` draws from it, so that the result is ``reset_row``'s to the bit
        (go-to-pose, path following, navigation: ``tests/tasks/test_tasks.py`` and
        ``tests/tasks/test_navigation.py`` hold them to it)."""
        states = np.empty((len(rows), STATE_SIZE))
        for k, (i, rng) in enumerate(zip(rows, rngs, strict=True)):
            states[k] = self.reset_row(rng, buffers, int(i), options)
        return states

    @abstractmethod
    def evaluate_call(
        self,
        state: np.ndarray,
        measured: np.ndarray,
        action: np.ndarray,
        table: np.ndarray,
        buffers: dict[str, np.ndarray],
        mode: np.ndarray,
        obs: Any,
        metrics: np.ndarray,
    ) -> tuple[Any, tuple[Any, ...]]:
        """``evaluate``'s compiled kernel and its arguments, for a caller that calls it at its entry point
        (``RobotBatch``, on its own arrays: ``jit.entry_point``)."""

    def evaluate(
        self,
        state: np.ndarray,
        measured: np.ndarray,
        action: np.ndarray,
        table: np.ndarray,
        buffers: dict[str, np.ndarray],
        mode: np.ndarray,
        obs: Any,
        metrics: np.ndarray,
    ) -> None:
        """Observe ``measured`` (N, 9) and score the true ``state`` (N, 9) of every row (see the module
        docstring); ``measured is state`` when the sensing is ideal. ``table`` holds each robot's parameters."""
        kernel, args = self.evaluate_call(state, measured, action, table, buffers, mode, obs, metrics)
        kernel(*args)

    def constrain_call(
        self, state: np.ndarray, buffers: dict[str, np.ndarray], mode: np.ndarray
    ) -> tuple[Any, tuple[Any, ...]] | None:
        """``constrain``'s compiled kernel and its arguments, or None for a task without contacts (the default)."""
        return None

    def constrain(self, state: np.ndarray, buffers: dict[str, np.ndarray], mode: np.ndarray) -> None:
        """Enforce the task's contacts on the true ``state`` (N, 9) of the rows ``mode`` steps, after the
        physics and before anything measures it (obstacles the robot cannot pass); by default there are none."""
        call = self.constrain_call(state, buffers, mode)
        if call is not None:
            call[0](*call[1])

    def check_options(self, options: Mapping[str, Any] | None) -> Mapping[str, Any]:
        if options is None:
            return {}
        if not isinstance(options, Mapping):
            raise ValueError(
                f"reset options must be a mapping of option names to values, e.g. {{'pose': [0, 0, 0]}}, "
                f"got {type(options).__name__} {options!r}"
            )
        unknown = sorted(set(options) - self.option_keys)
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown} for {self.name}; accepted: {sorted(self.option_keys)}")
        return options

    def render_targets(self, buffers: dict[str, np.ndarray], i: int) -> dict[str, np.ndarray]:
        """What the renderer draws for row ``i``: ``goal`` (3,) and/or ``path`` (P, 2)."""
        return {}

    def view_bounds(self, buffers: dict[str, np.ndarray], i: int) -> float:
        """Half-width in m of the square the renderer shows, centred on the origin."""
        return 2.0
