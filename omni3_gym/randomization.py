"""Domain randomisation: each robot's parameters drawn anew at each of its resets.

``randomize=`` maps parameter names (any column of ``params.COLUMN_GROUP``: robot, motor,
controller, latency, noise) to a distribution, or is the name of a preset (``PRESETS``)::

    {"m2": {"scale": (0.8, 1.5)},         # uniform factor on the nominal value
     "f2": {"log_scale": (0.5, 2.0)},     # log-uniform factor
     "supply_voltage": {"range": (22.0, 25.5)},  # absolute, uniform
     "action_delay": {"range": (1, 2)}}   # whole-step and tick columns draw integers, ends included

A robot's values come from its own generator (the env's ``np_random``; sub-env ``i`` of a vector
env seeded ``s`` is a single env seeded ``s + i``), drawn after the task's reset draws, one per
name in sorted order, so a randomised env plays the same starts and goals as an unrandomised one.

A preset names parameters of every drive; on a drive without motors or without a speed loop it
randomises only what that drive has (``Randomization(spec, drive)``), while a mapping that names a
parameter the drive does not read is an error. Likewise a preset leaves out its absolute ranges on the
parameters set beside it (``given``: ``action_delay=3`` keeps 3), while a mapping's range replaces them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from omni3_gym.actuators.drives import Drive, unread_group_message
from omni3_gym.params import COLUMN_GROUP, SIGNED_COLUMNS, Col, ParameterSet, derive_columns

INTEGER_COLUMNS = frozenset({"action_delay", "observation_delay", "encoder_ticks"})
KINDS = ("scale", "log_scale", "range")

PRESETS: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    # What changes between a Robotino on the bench and the same model in use.
    "robotino": {
        # payload: the base is 11 kg with its wheels; it carries up to about half of that again
        "m2": {"scale": (0.9, 1.5)},
        "I2": {"scale": (0.9, 1.6)},
        # floor and wheel wear: the data's three surfaces differ by about 2x in the currents they draw
        "f1": {"log_scale": (0.5, 2.0)},
        "f2": {"log_scale": (0.5, 2.0)},
        "f3": {"log_scale": (0.5, 2.0)},
        # winding temperature: copper's resistance rises 0.39 %/K, so +20 % at 50 K above ambient
        "resistance": {"scale": (0.95, 1.2)},
        # the motor constants' manufacturing tolerance
        "torque_constant": {"scale": (0.95, 1.05)},
        "back_emf_constant": {"scale": (0.95, 1.05)},
        "gear_efficiency": {"range": (0.7, 0.9)},
        # a 24 V lead-acid pack from charged (25.5 V) to nearly empty (22 V)
        "supply_voltage": {"range": (22.0, 25.5)},
        # the command path: one or two 20 ms steps (the logged sample period is 31 ms)
        "action_delay": {"range": (1, 2)},
    },
    # The Robotino as the logs calibrated it (docs/real_robot_report.md, "Fitted parameters"), around the
    # robotino_gray preset (the nominal robot of the ...Realistic-v1 ids): ranges that cover the three surfaces'
    # fits and reach beyond them. A scale is of the gray preset's value; the drawn values are independent.
    "robotino_calibrated": {
        # body friction f2: table 4.12 N, green 24.61, gray 27.03; log-uniform over 2.97-35.1 N (0.11-1.3 x
        # gray's), below the table's and 30 % above the carpets'
        "f2": {"log_scale": (0.11, 1.3)},
        # yaw friction f3, coupled to the slide by the limit surface: table 0, green 4.31, gray 5.0 N·m (at the
        # fit's bound); 0-6 N·m
        "f3": {"range": (0.0, 6.0)},
        # slip stiffness C: table 28.8, green 29.9, gray 57.3 N (slip ratios 0.08-0.47 at f2 / sqrt(3));
        # 22-70 N, a quarter beyond the softest and the stiffest
        "slip_stiffness": {"range": (22.0, 70.0)},
        # the weight's offset: x from -28.0 mm (green) to +4.0 (table), y within 0.3 mm; 35 mm back to 10 mm
        # forward, 3 mm aside
        "load_offset_x": {"range": (-0.035, 0.010)},
        "load_offset_y": {"range": (-0.003, 0.003)},
        # the wheels' misalignments: -53 to +49 mrad on gray, within 39 on green, 6 on the table; ±65 mrad each
        "misalignment_1": {"range": (-0.065, 0.065)},
        "misalignment_2": {"range": (-0.065, 0.065)},
        "misalignment_3": {"range": (-0.065, 0.065)},
        # each wheel's spin friction f1 * f1_scale_k: f1 0.080-0.099 N·m, the scales 0.5 (the fit's bound,
        # wheel 2 on both carpets) to 1.30; f1 0.06-0.12 N·m and scales 0.4-1.4
        "f1": {"range": (0.06, 0.12)},
        "f1_scale_1": {"range": (0.4, 1.4)},
        "f1_scale_2": {"range": (0.4, 1.4)},
        "f1_scale_3": {"range": (0.4, 1.4)},
        # the speed loop, fitted on all surfaces at once (kp 0.7525 V·s/rad, feed-forward 0.0496, RMS steady
        # speed error 0.58 rad/s of 25-40); the fit reports no interval, so: ±15 % on kp, ±5 % on the
        # feed-forward, which stands against the back-EMF constant 0.0514 and so sets the no-load speed
        "proportional_gain": {"scale": (0.85, 1.15)},
        "feedforward_gain": {"scale": (0.95, 1.05)},
        # the dead time between a setpoint and the motors: 120 ms in the motor step tests, searched on a 20 ms
        # grid; 100-140 ms, 5 to 7 steps of 20 ms
        "action_delay": {"range": (5, 7)},
        # payload: the logs do not weigh the robot (steady runs); as "robotino", up to half again its 11 kg
        "m2": {"scale": (0.9, 1.5)},
        "I2": {"scale": (0.9, 1.6)},
        # as "robotino": winding temperature, motor constants' tolerance, the pack from charged to nearly empty
        "resistance": {"scale": (0.95, 1.2)},
        "torque_constant": {"scale": (0.95, 1.05)},
        "back_emf_constant": {"scale": (0.95, 1.05)},
        "supply_voltage": {"range": (22.0, 25.5)},
    },
    # A held-out test of robustness: every range lies beyond "robotino"'s, so that neither a policy
    # trained with that preset nor one trained without randomisation has met these robots.
    "beyond_robotino": {
        # a payload heavier than "robotino"'s 1.5x: a second battery and a manipulator arm
        "m2": {"scale": (1.5, 2.0)},
        "I2": {"scale": (1.6, 2.4)},
        # floors stickier than the logged surfaces' 2x spread: carpet with wheels worn flat
        "f1": {"log_scale": (2.0, 3.0)},
        "f2": {"log_scale": (2.0, 3.0)},
        "f3": {"log_scale": (2.0, 3.0)},
        # hotter windings than "robotino"'s +20 %: +30-35 %, about 80 K above ambient
        "resistance": {"scale": (1.3, 1.35)},
        # a pack below "robotino"'s 22 V: 20-22 V, deep in its discharge
        "supply_voltage": {"range": (20.0, 22.0)},
        # a command path slower than 1-2 steps: 3 steps of 20 ms (a congested network)
        "action_delay": {"range": (3, 3)},
    },
    # the perturbations of the issue that found the ideal tasks too easy: each mass, inertia and
    # friction scaled by up to 2x either way
    "wide": {name: {"log_scale": (0.5, 2.0)} for name in ("m1", "I1", "m2", "I2", "f1", "f2", "f3")},
}

_LEAVE_ONE_OUT: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    # "robotino_calibrated" restricted so that a surface's calibrated values lie outside it, where they set the
    # surface apart; what is trained without a surface is then tested on it
    "gray": {
        # gray has the most body friction (27.03 N), the stiffest contact (57.3 N), the most yaw friction (5.0 N·m)
        # and the most skewed wheels (-53 and +49 mrad): f2 up to 25.1 N, C up to 45 N, f3 up to 4.5 N·m, ±45 mrad
        "f2": {"log_scale": (0.11, 0.93)},
        "slip_stiffness": {"range": (22.0, 45.0)},
        "f3": {"range": (0.0, 4.5)},
        "misalignment_1": {"range": (-0.045, 0.045)},
        "misalignment_2": {"range": (-0.045, 0.045)},
        "misalignment_3": {"range": (-0.045, 0.045)},
    },
    "green": {
        # green slips the most (0.47 at f2 / sqrt(3): a carpet's friction on a soft contact, 29.9 N) with its weight
        # furthest back (-28.0 mm): C from 40 N, offset from -20 mm
        "slip_stiffness": {"range": (40.0, 70.0)},
        "load_offset_x": {"range": (-0.020, 0.010)},
    },
    "table": {
        # the table has the least body friction (4.12 N), no yaw friction and its weight forward (+4.0 mm): f2 from
        # 8.1 N, f3 from 1 N·m, offset at most -2 mm
        "f2": {"log_scale": (0.3, 1.3)},
        "f3": {"range": (1.0, 6.0)},
        "load_offset_x": {"range": (-0.035, -0.002)},
    },
}
for _surface, _restricted in _LEAVE_ONE_OUT.items():
    PRESETS[f"robotino_calibrated_without_{_surface}"] = PRESETS["robotino_calibrated"] | _restricted


@dataclass(frozen=True)
class Distribution:
    name: str
    kind: str
    low: float
    high: float

    def draw(self, rng: np.random.Generator, nominal: float) -> float:
        if self.kind == "range" and self.name in INTEGER_COLUMNS:
            return float(rng.integers(int(self.low), int(self.high) + 1))
        if self.kind == "range":
            return float(rng.uniform(self.low, self.high))
        if self.kind == "scale":
            return nominal * float(rng.uniform(self.low, self.high))
        return nominal * math.exp(float(rng.uniform(math.log(self.low), math.log(self.high))))

    def bounds(self, nominal: float) -> tuple[float, float]:
        if self.kind == "range":
            return self.low, self.high
        return nominal * self.low, nominal * self.high


def _unread_group(name: str, drive: Drive) -> str | None:
    """The group of parameter ``name`` if ``drive`` does not read it, else None (an unknown name too: it gets its
    own error where it is parsed)."""
    group = COLUMN_GROUP.get(name)
    return group if group is not None and group not in drive.groups else None


def _check_read(names: Mapping[str, Any], drive: Drive) -> None:
    """A ValueError naming the first of ``names`` whose group ``drive`` does not read."""
    for name in names:
        group = _unread_group(name, drive)
        if group is not None:
            raise ValueError(unread_group_message(f"randomize[{name!r}]", group, drive.name) + ", or leave it out")


class Randomization:
    """Parsed ``randomize=``: one ``Distribution`` per named parameter, drawn into table rows."""

    def __init__(
        self, spec: Mapping[str, Any] | str | None, drive: Drive | None = None, given: frozenset[str] = frozenset()
    ) -> None:
        """``spec`` is ``randomize=``. With ``drive``, a parameter of a group the drive does not read (a motor's
        on the ideal drive, the speed loop's without a velocity drive) is an error where ``spec`` names it, and
        left out where a preset does: the preset then randomises what the drive has. ``given`` names the
        parameters set explicitly beside it (``motor={"supply_voltage": 12}``, ``action_delay=3``): a preset leaves
        out its absolute ``range`` on one of them, which would never read the value given (a scale of the nominal
        value reads it, and stays); a mapping says what to draw, and its range replaces the value given."""
        preset = isinstance(spec, str)
        if spec is None:
            spec = {}
        if isinstance(spec, str):
            if spec not in PRESETS:
                raise ValueError(f"unknown randomize preset {spec!r}; presets: {sorted(PRESETS)}")
            spec = PRESETS[spec]
        if preset:  # what the drive lacks, and the absolute ranges that would overwrite unseen what was set beside it
            spec = {
                name: value
                for name, value in spec.items()
                if (drive is None or _unread_group(name, drive) is None) and not ("range" in value and name in given)
            }
        elif isinstance(spec, Mapping) and drive is not None:
            _check_read(spec, drive)
        if not isinstance(spec, Mapping):
            raise TypeError(f"randomize must be a preset name or a mapping of parameter names, got {spec!r}")
        self.distributions: dict[str, Distribution] = {}
        for name in sorted(spec):
            self.distributions[name] = self._parse(name, spec[name])
        self._runs = self._plan_runs()
        # the names' columns, in name order, and how a draw of each becomes its value (``draw_rows``)
        self._columns = np.array([column for _, columns, _, _, _ in self._runs for column in columns], dtype=np.intp)
        kinds = [kind for _, _, _, _, run_kinds in self._runs for kind in run_kinds]
        integer = np.array([whole for whole, columns, _, _, _ in self._runs for _ in columns], dtype=bool)
        # a whole number is its own draw: 0 + 1 n, times 1, is n exactly
        self._lows = np.where(integer, 0.0, [low for _, _, lows, _, _ in self._runs for low in lows])
        self._spans = np.where(integer, 1.0, [span for _, _, _, spans, _ in self._runs for span in spans])
        self._exponentiated = np.flatnonzero([kind == "log_scale" for kind in kinds])
        self._on_nominal = np.array([kind != "range" for kind in kinds], dtype=bool)

    def _plan_runs(self) -> list[tuple[bool, list[int], list[float], list[float], list[str]]]:
        """The draws in name order, grouped into runs that take one generator call each: a run of uniforms
        ``(False, columns, lows, spans, kinds)`` (the log of the bounds for ``log_scale``; a span is
        ``high - low``), or one whole-number column ``(True, [column], [low], [span], ["range"])``.
        ``rng.random(k)`` consumes the generator as k
        scalar ``rng.uniform`` calls do (one double each, turned into ``low + (high - low) u``), so the values
        are ``Distribution.draw``'s, bit for bit; whole numbers stay alone, as numpy's bounded integers buffer
        32-bit halves within one call."""
        runs: list[tuple[bool, list[int], list[float], list[float], list[str]]] = []
        for name, dist in self.distributions.items():
            integer = dist.kind == "range" and name in INTEGER_COLUMNS
            if dist.kind == "log_scale":
                low, high = math.log(dist.low), math.log(dist.high)
            else:
                low, high = dist.low, dist.high
            if integer or not runs or runs[-1][0]:
                runs.append((integer, [], [], [], []))
            run = runs[-1]
            run[1].append(int(Col[name]))
            run[2].append(low)
            run[3].append(high - low)
            run[4].append(dist.kind)
        return runs

    @staticmethod
    def _parse(name: str, value: Any) -> Distribution:
        if name not in COLUMN_GROUP:
            raise ValueError(f"randomize[{name!r}]: unknown parameter; parameters: {sorted(COLUMN_GROUP)}")
        if not isinstance(value, Mapping) or len(value) != 1 or next(iter(value)) not in KINDS:
            raise ValueError(
                f"randomize[{name!r}] must be one of {{'scale': (lo, hi)}}, {{'log_scale': (lo, hi)}}, "
                f"{{'range': (lo, hi)}}; got {value!r}"
            )
        kind, bounds = next(iter(value.items()))
        try:
            low, high = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise ValueError(f"randomize[{name!r}][{kind!r}] must be two numbers (low, high), got {bounds!r}") from None
        if not (math.isfinite(low) and math.isfinite(high)) or low > high:
            raise ValueError(f"randomize[{name!r}][{kind!r}] must be finite with low <= high, got {bounds!r}")
        if kind != "range" and low <= 0.0:
            raise ValueError(f"randomize[{name!r}][{kind!r}] factors must be > 0, got {bounds!r}")
        if kind == "range" and low < 0.0 and name not in SIGNED_COLUMNS:
            raise ValueError(
                f"randomize[{name!r}]['range'] must be >= 0 (only {', '.join(SIGNED_COLUMNS)} may be negative), "
                f"got {bounds!r}"
            )
        if name in INTEGER_COLUMNS and (kind != "range" or low != int(low) or high != int(high)):
            raise ValueError(f"randomize[{name!r}] draws whole numbers: give {{'range': (lo, hi)}} with integers")
        return Distribution(name, kind, low, high)

    def __bool__(self) -> bool:
        return bool(self.distributions)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.distributions)

    def check(self, nominal: ParameterSet) -> None:
        """Each drawn value must be one the parameters' own validation accepts (positive masses...)."""
        for name, dist in self.distributions.items():
            low, high = dist.bounds(nominal.value(name))
            group = getattr(nominal, COLUMN_GROUP[name])
            for value in (low, high):
                try:
                    type(group)(**{**group.__dict__, name: value})
                except (TypeError, ValueError) as error:
                    raise ValueError(f"randomize[{name!r}] reaches {value!r}, which is invalid: {error}") from None

    def largest(self, name: str, nominal: ParameterSet) -> float:
        """The largest value of ``name`` any robot can have."""
        value = nominal.value(name)
        if name in self.distributions:
            value = max(value, self.distributions[name].bounds(value)[1])
        return value

    def extremes(
        self, nominal: ParameterSet, names: tuple[str, ...], motorized: bool
    ) -> tuple[np.ndarray, list[dict[str, float]]]:
        """The robots at the corners of the ranges of those of ``names`` that this draws, each other value nominal:
        2^k derived rows (N_COLUMNS,) for k of them (the nominal robot alone for none), among which lie the
        extremes of any quantity monotone in each of ``names``. Returns the table (2^k, N_COLUMNS) and each row's
        drawn values by name."""
        drawn = [name for name in names if name in self.distributions]
        bounds = [self.distributions[name].bounds(nominal.value(name)) for name in drawn]
        table = nominal.table(2 ** len(drawn), motorized)
        values: list[dict[str, float]] = []
        for corner in range(table.shape[0]):
            chosen = {name: bound[(corner >> k) & 1] for k, (name, bound) in enumerate(zip(drawn, bounds, strict=True))}
            for name, value in chosen.items():
                table[corner, Col[name]] = value
            values.append(chosen)
        derive_columns(table, motorized)
        return table, values

    def draw_rows(self, table: np.ndarray, rows: Any, rngs: Any, nominal_row: np.ndarray, motorized: bool) -> None:
        """Draw every named parameter of ``rows`` from their generators into ``table``; derive the rest."""
        if not self.distributions:
            return
        rows = np.asarray(rows, dtype=np.intp)
        # each generator makes its calls in the runs' order; the values then come for all rows at once, by the
        # operations of ``Distribution.draw``: low + span u, then for a factor exp() and the nominal times it
        drawn = np.empty((len(rows), len(self._columns)))
        for k, rng in enumerate(rngs):
            start = 0
            for integer, columns, lows, spans, _ in self._runs:
                if integer:
                    low = int(lows[0])
                    drawn[k, start] = rng.integers(low, low + int(spans[0]) + 1)
                else:
                    rng.random(out=drawn[k, start : start + len(columns)])
                start += len(columns)
        values = self._lows + self._spans * drawn
        if self._exponentiated.size:  # math.exp, as Distribution.draw: numpy's may differ in the last bit
            powers = values[:, self._exponentiated]
            values[:, self._exponentiated] = np.reshape([math.exp(v) for v in powers.ravel().tolist()], powers.shape)
        values *= np.where(self._on_nominal, nominal_row[self._columns], 1.0)
        block = table[rows]
        block[:, self._columns] = values
        derive_columns(block, motorized)
        table[rows] = block


def drawn_robot_name(values: Mapping[str, float]) -> str:
    """A robot of the randomisation by its drawn values (``Randomization.extremes``), for a message."""
    if not values:
        return "the robot"
    return "the robot the randomisation draws with " + ", ".join(
        f"{name}={value:.6g}" for name, value in values.items()
    )
