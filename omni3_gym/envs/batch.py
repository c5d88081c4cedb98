"""A batch of robots with one task: the arrays and the two operations every environment is built from.

``RobotBatch`` holds the simulator state, each robot's parameter row, the drive's,
the sensors' and the delays' state, the task's buffers, observations and metrics of
N environments, and offers ``step`` (validate actions, delay them, step the drive and
the physics, measure, score the step) and ``reset_rows`` (sample new episodes and
robots, and observe them). The single environment is a batch of one; the Gymnasium vector
environment and the Stable-Baselines3 VecEnv are batches of N that differ only
in when they reset.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.error import ResetNeeded

from omni3_gym import codes
from omni3_gym.actuators import motors
from omni3_gym.actuators.drives import action_to_command, new_drive_state
from omni3_gym.codes import FIRST_TERM, RESET, SKIP, STEP, SUCCESS, TERMINATED
from omni3_gym.envs.action_history import record_actions, with_history_buffer
from omni3_gym.envs.configuration import EnvConfig
from omni3_gym.jit import CHECK_CALLS, compile_notice, compiled, entry_point
from omni3_gym.params import COLUMN_GROUP, Col, is_integer
from omni3_gym.physics import blocks, geometry
from omni3_gym.physics.simulator import STATE_SIZE
from omni3_gym.sensing.latency import ACTION_DELAY, OBSERVATION_DELAY, count_steps, delay_rows, new_ring
from omni3_gym.sensing.sensors import MEASUREMENT_SIZE, new_normals, new_sensor_state, sense_kernel


@compiled
def info_kernel(
    table, motorized, state, command, drive_state, own_rates, pose, velocity, wheel_speed, wheel_torque, motor_current
):  # pragma: no cover  # fmt: skip
    """The per-row info of a batch, in one pass into fresh arrays.

    ``pose``, ``velocity`` (world), ``wheel_speed`` (psi_dot, rad/s: eq. 2.7, or ``own_rates`` (N, 3)
    under the slip contact, empty otherwise) and
    ``wheel_torque`` (N·m: the command of the ideal drive, the motors' torque at the
    current wheel speeds otherwise) are (N, 3), and so is ``motor_current`` (A, the motors' armature
    currents; not written for the ideal drive, which may pass an empty (0, 3) array).
    """
    n = state.shape[0]
    for i in range(n):
        row = geometry.row_of(table, i)
        for k in range(3):
            pose[i, k] = state[i, k]
            velocity[i, k] = state[i, 3 + k]
        if own_rates.shape[0] > 0:
            w0, w1, w2 = own_rates[i, 0], own_rates[i, 1], own_rates[i, 2]
        else:
            w0, w1, w2 = geometry.wheel_rates(row, state[i, 2], state[i, 3], state[i, 4], state[i, 5])
        wheel_speed[i, 0], wheel_speed[i, 1], wheel_speed[i, 2] = w0, w1, w2
        if not motorized:
            for k in range(3):
                wheel_torque[i, k] = command[i, k]
        else:
            rates = (w0, w1, w2)
            for k in range(3):
                current = motors.motor_current_at(
                    row, drive_state[i, motors.CURRENT + k], drive_state[i, motors.VOLTAGE + k], rates[k]
                )
                motor_current[i, k] = current
                wheel_torque[i, k] = motors.motor_torque(row, current, rates[k])


@compiled
def single_info_kernel(table, motorized, state, command, drive_state, own_rates, out):  # pragma: no cover - compiled
    """``info_kernel`` of a batch of one into the first rows of ``out`` (>= 6, 3): pose, velocity, wheel speeds, wheel
    torques, then for a motor drive the currents and the held voltages (V): one call of few arguments, the
    rows' views made here rather than in Python, for a single env's step."""
    info_kernel(
        table, motorized, state, command, drive_state, own_rates, out[0:1], out[1:2], out[2:3], out[3:4], out[4:5]
    )
    if motorized:
        for k in range(3):
            out[5, k] = drive_state[0, motors.VOLTAGE + k]


_NO_RATES = np.zeros((0, 3))


class _Dispatch(dict):  # type: ignore[type-arg]
    """In place of a batch's entry points, for calls on views of a block of rows: every kernel is its own
    dispatcher, which takes arguments of any types."""

    def get(self, kernel: Any, default: Any = None) -> Any:
        return kernel


_DISPATCH = _Dispatch()


def array_bytes(value: Any, seen: set[int] | None = None) -> int:
    """Bytes of the NumPy arrays in ``value`` (an object's attributes, dicts, tuples), each array counted once."""
    seen = set() if seen is None else seen
    if isinstance(value, np.ndarray):
        base = value if value.base is None else value.base
        if not isinstance(base, np.ndarray) or id(base) in seen:
            return 0
        seen.add(id(base))
        return int(base.nbytes)
    if isinstance(value, dict):
        return sum(array_bytes(v, seen) for v in value.values())
    if isinstance(value, (list, tuple)):
        return sum(array_bytes(v, seen) for v in value)
    return 0


def available_memory() -> int | None:
    """Bytes of memory available to new allocations (Linux's MemAvailable), or None where the system does not say."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def _check_memory(config: EnvConfig, n: int) -> None:
    """A MemoryError, before anything is allocated, if ``n`` robots' arrays need more memory than is available."""
    available = available_memory()
    if available is None:
        return
    per_robot = array_bytes(vars(RobotBatch(config, 1)))
    need = per_robot * n
    if need > available:
        raise MemoryError(
            f"{n:,} environments need about {need / 2**30:.1f} GiB of arrays ({per_robot / 1e3:.1f} kB each), but "
            f"{available / 2**30:.1f} GiB of memory is available: use at most {available // per_robot:,}"
        )


class RobotBatch:
    """N robots under one task. All arrays have a leading axis of N.

    Args:
        config: the environment's configuration (``envs.configuration.configure``), validated there: the simulator
            (physics, drive), the task, the nominal parameters, the randomisation drawn at each reset and whether
            the task observes the pose integrated from encoders and gyro (``sensing``).
        n: the number of robots.

    Attributes:
        state: (N, 9) simulator state, ``simulator.STATE_SIZE`` layout.
        table: (N, N_COLUMNS) each robot's parameters (``params.Col``), redrawn at reset when randomised;
            read it, do not write it (the kernels read ``kernel_table``: ``table``, or its first row
            when no parameter is randomised).
        drive_state: (N, DRIVE_STATE_SIZE) PI integrators, held voltages, currents.
        measurement: (N, 9) what the task observes (``sensing``), or ``state`` itself with ideal sensing.
        obs: (N, obs) float32, or a dict of such arrays for the goal-conditioned task.
        metrics: (N, 3 + terms + errors) float64, columns ``[reward, terminated, is_success, ...]``.
        action: (N, 3) the clipped actions of the last step; command: (N, 3) the drive's commands applied.
    """

    def __init__(self, config: EnvConfig, n: int) -> None:
        if not is_integer(n) or n < 1:
            raise ValueError(f"the number of environments must be an integer >= 1, got {n!r}")
        if n > 1:
            _check_memory(config, int(n))
        self.config = config
        simulator = self.simulator = config.simulator
        task = self.task = config.task
        self.n = int(n)
        self.parameters = config.parameters
        self.randomization = config.randomization
        self.odometry = config.odometry
        drive = simulator.drive
        self.drive = drive
        self._action_to_command = action_to_command(drive)
        self.nominal_row = self.parameters.row(drive.motorized)
        self.table = self.parameters.table(n, drive.motorized)
        # what the kernels read: every robot's own row when they differ, else the one row they share
        self.kernel_table = self.table if self.randomization else self.table[:1]
        self.state = np.zeros((n, STATE_SIZE))
        self.drive_state = new_drive_state(n)
        self.buffers = task.new_buffers(n)
        self.action_history = config.action_history
        self.obs = with_history_buffer(task.new_observation(n), self.action_history)
        self.metrics = np.zeros((n, task.metric_size))
        self.action = np.zeros((n, 3))
        self._given_action = np.zeros((n, 3))  # the actions as given, in float64 (``as_actions``)
        self.command = np.zeros((n, 3))
        self.steps = np.zeros(n, dtype=np.int64)
        self._never_reset = np.ones(n, dtype=bool)  # rows with no episode yet: stepping them is an error
        self._all_reset = False
        self.mode = np.full(n, STEP, dtype=np.int8)
        self._reset_mode = np.full(n, SKIP, dtype=np.int8)  # its own: a reset may run beside a step
        self._stepping = np.full(n, STEP, dtype=np.int8)
        self._all_rows = np.ones(n, dtype=bool)
        # latency: ring buffers only where some robot can be delayed
        capacity = {
            name: int(self.randomization.largest(name, self.parameters)) + 1
            for name in ("action_delay", "observation_delay")
        }
        self._capacity = capacity
        self.action_ring = new_ring(n, capacity["action_delay"], 3) if capacity["action_delay"] > 1 else None
        self._delayed_action = np.zeros((n, 3))
        self._scratch = np.zeros((n, 3))
        # sensing: off (the task observes the true state) unless something makes it differ
        noisy = not self.parameters.noise.is_zero or any(
            COLUMN_GROUP[name] == "noise" for name in self.randomization.names
        )
        # a delayed observation is a delayed measurement, so a delay switches the sensing on too
        # and so does the slip contact: the wheels' speeds are then their own, not eq. 2.7's of the state
        self.slip = simulator.contact_code == codes.SLIP
        self.sensing = noisy or self.odometry or capacity["observation_delay"] > 1 or self.slip
        self._sense = sense_kernel(self.odometry, self.slip)
        self.sensor_state = new_sensor_state(n)
        self.rng_state = np.zeros(n, dtype=np.uint64)
        self.measured = np.zeros((n, MEASUREMENT_SIZE)) if self.sensing else self.state
        self.observation_ring = (
            new_ring(n, capacity["observation_delay"], MEASUREMENT_SIZE) if capacity["observation_delay"] > 1 else None
        )
        self.measurement = np.zeros((n, MEASUREMENT_SIZE)) if self.observation_ring is not None else self.measured
        names = task.term_names
        self.term_columns = {f"reward_{name}": FIRST_TERM + k for k, name in enumerate(names)}
        self.error_columns = {name: FIRST_TERM + len(names) + k for k, name in enumerate(task.error_names)}
        self._metric_keys = (*self.term_columns.items(), *self.error_columns.items())  # the info's scalars
        self._metric_names = tuple(key for key, _ in self._metric_keys)
        self._metric_columns = np.array([column for _, column in self._metric_keys], dtype=np.intp)
        # whether splitting the observation of resets (a few rows) and the info over the simulator's threads
        # pays (``in_row_blocks``); a step's observation runs in the blocks of its physics (``step``)
        self._reset_observe_timing, self._info_timing = blocks.StageTiming(), blocks.StageTiming()
        # the kernels' entry points for calls on this batch's own arrays, whose types are fixed here for good
        # (``jit.entry_point``): a single env's step is mostly the Python around its compiled calls
        self._entries: dict[Any, Callable[..., Any]] = {}
        # the physics' inputs are valid by construction (commands from clipped finite actions, states that stepped
        # or reset to finite values, arrays of this batch's shapes), so its steps skip their check, which then never
        # compiles; with the kernel calls checked (the test suite) they are checked too, so that a batch breaking
        # that would fail there
        self._validated = os.environ.get(CHECK_CALLS) != "1"
        self._first_calls = {"reset", "step"}  # which of the two may still compile (``jit.compile_notice``)

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_entries": {}}  # entry points do not pickle: a copy finds its own

    def use_randomization(self, config: EnvConfig) -> None:
        """Draw each row's robot from ``config``'s randomisation from its next reset on (a curriculum's change
        between episodes); ``config`` is this batch's with another ``randomize``. A ValueError if it draws what
        this batch was not made for: a longer delay than its buffers hold, or noise where it senses nothing."""
        for name, held in self._capacity.items():
            needed = int(config.randomization.largest(name, config.parameters)) + 1
            if needed > held:
                raise ValueError(
                    f"randomize reaches {name}={needed - 1} steps, beyond the {held - 1} this env's delay buffers "
                    f"were made for: make a new env with that randomize"
                )
        if not self.sensing and any(COLUMN_GROUP[name] == "noise" for name in config.randomization.names):
            raise ValueError("randomize draws sensor noise, and this env was made without sensing: make a new env")
        self.config, self.randomization = config, config.randomization
        # rows drawn before keep their robots until their next reset, which makes each its own again
        self.kernel_table = self.table

    @property
    def torque(self) -> np.ndarray:
        """(N, 3) N·m: the wheel torques at the end of the last step (the commands, for the ideal drive)."""
        if not self.drive.motorized:
            return self.command
        return self.info_arrays()["wheel_torque"]

    def as_actions(self, action: Any) -> np.ndarray:
        """Actions as float64 (N, 3) in the batch's own array (overwritten by the next call), or a ValueError that
        says what is wrong. A single env's action may be (3,)."""
        raw = np.asarray(action)
        if raw.dtype.kind not in "fiu":  # bool, complex, strings, objects: nothing to convert silently
            raise ValueError(f"action must hold real numbers (float), got dtype {raw.dtype}: {action!r}")
        given = self._given_action
        if raw.shape == (3,) and self.n == 1:
            given[0] = raw
        elif raw.shape == (self.n, 3):
            given[...] = raw
        else:
            expected = "(3,)" if self.n == 1 else f"({self.n}, 3)"
            raise ValueError(f"action must have shape {expected} (one entry per wheel), got {raw.shape}")
        return given

    def step(
        self, action: Any, active: np.ndarray | None = None, alongside: Callable[[], object] | None = None
    ) -> None:
        """Apply the clipped ``action`` through the drive over dt to the rows in ``active`` (default all); score.
        ``alongside()``, work on rows that are not stepped, runs while the workers step (``Simulator.step_inplace``)."""
        if "step" in self._first_calls:  # the first step compiles the drive, the physics and the info
            self._first_calls.discard("step")
            with compile_notice():
                self._step(action, active, alongside)
        else:
            self._step(action, active, alongside)

    def _step(self, action: Any, active: np.ndarray | None, alongside: Callable[[], object] | None) -> None:
        if not self._all_reset:
            self._refuse_unreset_step()
        a = self.as_actions(action)
        if active is None:
            mode, rows, observe = self._stepping, self._all_rows, self._observe_stepped
        else:
            mode, rows, observe = self.mode, active, self._observe_masked
            mode[:] = np.where(active, STEP, SKIP)
        self._apply_action(a, mode)
        # each block of rows is measured and scored on the thread that stepped it: one hand-over a step
        self.simulator.step_inplace(
            self.state, self.command, rows, self.kernel_table, self.drive_state, observe, alongside,
            own_arrays=active is None, validated=self._validated,
        )  # fmt: skip

    def _refuse_unreset_step(self) -> None:
        rows = np.flatnonzero(self._never_reset)
        if rows.size == self.n:
            raise ResetNeeded("step() before reset(): call reset() first, to start an episode")
        listed = rows[:10].tolist()
        more = f" and {rows.size - 10} more" if rows.size > 10 else ""
        raise ResetNeeded(
            f"step() before sub-env(s) {listed}{more} had an episode: the reset_mask of the resets so far left "
            "them out; reset them (or all) before stepping"
        )

    def _observe_stepped(self, lo: int, hi: int) -> None:
        """``_observe_rows`` of rows lo:hi after a step of every row."""
        self._observe_rows(slice(lo, hi), self._stepping)

    def _observe_masked(self, lo: int, hi: int) -> None:
        """``_observe_rows`` of rows lo:hi after a step of the rows ``mode`` marks."""
        self._observe_rows(slice(lo, hi), self.mode)

    def _apply_action(self, a: np.ndarray, mode: np.ndarray) -> None:
        """Clip the actions ``a`` (N, 3) into ``action``, count the step of the rows ``mode`` steps (the delay
        rings' clock, where there is a ring), and set ``command`` from the actions, or from those of the delay's
        ring. ``a`` and ``mode`` are the batch's own arrays (``as_actions``)."""
        to_command, entries = self._action_to_command, self._entries
        args: tuple[Any, ...] = (a, self.kernel_table, self.action, self.command)
        bad = (entries.get(to_command) or self._entry(to_command, args))(*args)
        if bad >= 0:
            row, wheel = divmod(bad, 3)
            where = f"action[{wheel}]" if self.n == 1 else f"action[{row}, {wheel}]"
            raise ValueError(f"{where} (wheel {wheel + 1}) is not finite: {float(a[row, wheel])!r}")
        if self.action_ring is not None or self.observation_ring is not None:
            args = (self.steps, mode)
            (entries.get(count_steps) or self._entry(count_steps, args))(*args)
        if self.action_ring is not None:
            table = self.kernel_table
            args = (self.action, self.action_ring, self.steps, table, ACTION_DELAY, mode, self._delayed_action)
            (entries.get(delay_rows) or self._entry(delay_rows, args))(*args)
            args = (self._delayed_action, table, self._scratch, self.command)
            (entries.get(to_command) or self._entry(to_command, args))(*args)

    def _entry(self, kernel: Any, args: tuple[Any, ...]) -> Callable[..., Any]:
        """``kernel``'s entry point for ``args``, arguments of fixed types (the batch's own arrays and settings),
        made on its first call: ``entries.get(kernel) or self._entry(kernel, args)`` at a call site."""
        entry = self._entries[kernel] = entry_point(kernel, args)
        return entry

    def _observe(self, mode: np.ndarray, timing: blocks.StageTiming) -> None:
        """Measure and score the rows ``mode`` names, in blocks of rows on the simulator's threads."""
        blocks.in_row_blocks(
            self.n, self.simulator.num_threads, lambda lo, hi: self._observe_rows(slice(lo, hi), mode), timing
        )

    def _observe_rows(self, rows: slice, mode: np.ndarray) -> None:
        """Measure and score the block ``rows`` of the batch: every kernel works row by row, so a block is
         the same computation on views of every array (a shared one-row table is passed whole). ``parts``
        ."""
        ring = self.observation_ring
        whole = rows.start == 0 and rows.stop == self.n
        if whole:  # the whole batch: its arrays, not views (a single env's step), and the kernels' entry points
            table, state, mode_rows, buffers, obs = self.kernel_table, self.state, mode, self.buffers, self.obs
            measured, measurement, action, metrics = self.measured, self.measurement, self.action, self.metrics
            rng_state, sensor_state, steps = self.rng_state, self.sensor_state, self.steps
        else:
            table = self.kernel_table if self.kernel_table.shape[0] == 1 else self.kernel_table[rows]
            state, mode_rows = self.state[rows], mode[rows]
            buffers = {key: value[rows] for key, value in self.buffers.items()}
            obs = self.obs[rows] if not isinstance(self.obs, dict) else {k: v[rows] for k, v in self.obs.items()}
            measured, action, metrics = self.measured[rows], self.action[rows], self.metrics[rows]
            # with ideal sensing the measurement is the state itself, and the task must see the same object
            measurement = state if self.measurement is self.state else self.measurement[rows]
            rng_state, sensor_state, steps = self.rng_state[rows], self.sensor_state[rows], self.steps[rows]
            ring = ring[rows] if ring is not None else None
        entries = self._entries if whole else _DISPATCH
        contacts = self.task.constrain_call(state, buffers, mode_rows)
        if contacts is not None:
            kernel, args = contacts
            (entries.get(kernel) or self._entry(kernel, args))(*args)
        if self.sensing:
            sense = self._sense
            args = (
                table, state, mode_rows, self.simulator.dt, rng_state, sensor_state, measured,
                self._own_wheel_rates(rows), new_normals(),
            )  # fmt: skip
            (entries.get(sense) or self._entry(sense, args))(*args)
        if ring is not None:
            args = (measured, ring, steps, table, OBSERVATION_DELAY, mode_rows, measurement)
            (entries.get(delay_rows) or self._entry(delay_rows, args))(*args)
        kernel, args = self.task.evaluate_call(state, measurement, action, table, buffers, mode_rows, obs, metrics)
        (entries.get(kernel) or self._entry(kernel, args))(*args)
        record_actions(obs, self.action_history, action, mode_rows)

    def step_and_reset(
        self, action: Any, active: np.ndarray, rows: np.ndarray, rngs: Sequence[np.random.Generator]
    ) -> None:
        """``step(action, active)``, then ``reset_rows(rows, rngs, {})`` for rows that are not ``active``: the
        same result, but on several threads the new episodes are drawn while the workers step the batch."""
        self.step(action, active, lambda: self._reset_rows(rows, rngs, {}, split=False))

    def reset_rows(
        self, rows: Sequence[int] | np.ndarray, rngs: Sequence[np.random.Generator], options: Mapping[str, Any]
    ) -> None:
        """Start new episodes in ``rows``, sampling row ``rows[k]`` from ``rngs[k]``, and observe them.

        Each generator draws the task's episode first, then the row's randomised parameters, then
        the seed of its sensor noise, so that what an option or a setting adds changes nothing before it.
        """
        if "reset" in self._first_calls:  # the first reset compiles the task's episodes, sensors and score
            self._first_calls.discard("reset")
            with compile_notice():
                self._reset_rows(rows, rngs, options)
        else:
            self._reset_rows(rows, rngs, options)

    def _reset_rows(
        self,
        rows: Sequence[int] | np.ndarray,
        rngs: Sequence[np.random.Generator],
        options: Mapping[str, Any],
        split: bool = True,
    ) -> None:
        """``reset_rows``; ``split`` False observes the new episodes on this thread (the workers are stepping)."""
        mode = self._reset_mode
        mode[:] = SKIP
        rows = np.asarray(rows, dtype=np.intp)
        starts = self.task.reset_rows(rngs, rows, self.buffers, options)
        finite = np.isfinite(starts).all(axis=1)
        if not finite.all():
            k = int(np.flatnonzero(~finite)[0])
            raise ValueError(f"reset produced a non-finite start state for environment {rows[k]}: {starts[k].tolist()}")
        self.state[rows] = starts
        mode[rows] = RESET
        if self.kernel_table is self.table:  # a row's robot is its own: nominal, then what the randomisation draws
            self.table[rows] = self.nominal_row
        self.randomization.draw_rows(self.table, rows, rngs, self.nominal_row, self.drive.motorized)
        if self.sensing:
            for i, rng in zip(rows, rngs, strict=True):
                self.rng_state[i] = np.uint64(rng.integers(0, 2**63))
        self.action[rows] = 0.0
        self.command[rows] = 0.0
        self.drive_state[rows] = 0.0
        if self.slip:  # the wheels start rolling with the robot, without slip
            self.drive_state[rows] = self.simulator.rolling_drive_state(self.state[rows])
        self.steps[rows] = 0
        if not self._all_reset:
            self._never_reset[rows] = False
            self._all_reset = not self._never_reset.any()
        if self.action_ring is not None:
            delay_rows(
                self.action, self.action_ring, self.steps, self.kernel_table, ACTION_DELAY, mode, self._delayed_action
            )
        if split:
            self._observe(mode, self._reset_observe_timing)
        else:
            self._observe_rows(slice(0, self.n), mode)

    # --- read-outs ---------------------------------------------------------------------------
    @property
    def rewards(self) -> np.ndarray:
        return self.metrics[:, 0]

    @property
    def terminated(self) -> np.ndarray:
        return self.metrics[:, TERMINATED] > 0.0

    @property
    def success(self) -> np.ndarray:
        return self.metrics[:, SUCCESS] > 0.0

    def observation_rows(self, rows: Any = slice(None)) -> Any:
        """A copy of the observations of ``rows``."""
        if isinstance(self.obs, dict):
            return {key: value[rows].copy() for key, value in self.obs.items()}
        return self.obs[rows].copy()

    def _own_wheel_rates(self, rows: Any = slice(None)) -> np.ndarray:
        """(M, 3) rad/s: the slip contact's wheel speeds of ``rows`` (a view of the drive state), or an empty
        (0, 3) array under the rigid contact, where the kernels take them from the state by eq. 2.7."""
        if self.slip:
            return self.drive_state[rows, motors.WHEEL_RATE : motors.WHEEL_RATE + 3]
        return _NO_RATES

    def drawn_parameters(self, rows: Any = slice(None)) -> dict[str, np.ndarray]:
        """The randomised parameters of ``rows`` in this episode, by name (copies; empty without ``randomize``)."""
        return {name: self.table[rows, Col[name]].copy() for name in self.randomization.names}

    def single_info(self) -> dict[str, Any]:
        """``info_arrays()`` of a batch of one, as a single env's ``info`` holds it: fresh (3,) arrays (rows of one
        new array) and Python scalars, from one call of ``single_info_kernel``."""
        if self.n != 1:
            raise ValueError(f"single_info is the info of a batch of one; this batch has {self.n} rows")
        block = np.empty((7, 3))
        args = (
            self.kernel_table, self.drive.motorized, self.state, self.command, self.drive_state,
            self._own_wheel_rates(), block,
        )  # fmt: skip
        (self._entries.get(single_info_kernel) or self._entry(single_info_kernel, args))(*args)
        info: dict[str, Any] = {
            "pose": block[0], "velocity": block[1], "wheel_speed": block[2], "wheel_torque": block[3],
        }  # fmt: skip
        if self.drive.motorized:
            info["motor_voltage"], info["motor_current"] = block[5], block[4]
        if self.sensing or self.observation_ring is not None:
            block[6] = self.measurement[0, :3]
            info["measured_pose"] = block[6]
        metrics = self.metrics[0].tolist()
        info["is_success"] = metrics[SUCCESS] > 0.0
        for key, column in self._metric_keys:
            info[key] = metrics[column]
        return info

    def info_arrays(self) -> dict[str, np.ndarray]:
        """Per-row quantities of the last step as fresh arrays: the keys of every env's ``info``."""
        # one small array per key rather than one block: arrays below the allocator's mmap threshold
        # come from recycled heap memory, a large block costs a page fault per 4 KiB on every step
        n = self.n
        pose, velocity, wheel_speed, wheel_torque = [np.empty((n, 3)) for _ in range(4)]
        motorized = self.drive.motorized
        motor_current = np.empty((n, 3)) if motorized else _NO_RATES
        own_rates = self._own_wheel_rates()
        if self.simulator.num_threads <= 1:  # the whole batch's own arrays: the kernel's entry point
            args = (
                self.kernel_table, self.drive.motorized, self.state, self.command, self.drive_state, own_rates,
                pose, velocity, wheel_speed, wheel_torque, motor_current,
            )  # fmt: skip
            (self._entries.get(info_kernel) or self._entry(info_kernel, args))(*args)
        else:

            def block(lo: int, hi: int) -> None:  # the rows lo:hi of every array, on the simulator's threads
                rows = slice(lo, hi)
                table = self.kernel_table if self.kernel_table.shape[0] == 1 else self.kernel_table[rows]
                info_kernel(
                    table, self.drive.motorized, self.state[rows], self.command[rows], self.drive_state[rows],
                    own_rates[rows], pose[rows], velocity[rows], wheel_speed[rows], wheel_torque[rows],
                    motor_current[rows],
                )  # fmt: skip

            blocks.in_row_blocks(n, self.simulator.num_threads, block, self._info_timing)
        info: dict[str, np.ndarray] = {
            "pose": pose,
            "velocity": velocity,
            "wheel_speed": wheel_speed,
            "wheel_torque": wheel_torque,
        }
        if motorized:
            info["motor_voltage"] = self.drive_state[:, motors.VOLTAGE : motors.VOLTAGE + 3].copy()
            info["motor_current"] = motor_current
        if self.sensing or self.observation_ring is not None:
            info["measured_pose"] = self.measurement[:, :3].copy()
        info["is_success"] = self.metrics[:, SUCCESS] > 0.0
        # the reward terms and the errors in one gather of their columns, a row of it each (K, N)
        info.update(zip(self._metric_names, self.metrics.T[self._metric_columns], strict=True))
        return info
