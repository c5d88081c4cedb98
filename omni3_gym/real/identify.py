"""Identification of the model's parameters from logged Robotino runs, by least squares on the simulator.

Every evaluation of the model is a ``replay_batch`` of the runs: the fit never uses a linearised or
hand-derived copy of the model. The Jacobian is taken by forward differences, all of its columns in the
same batch (one robot per run and per perturbed parameter), and ``scipy.optimize.least_squares`` does the
rest. Parameters are fitted in log space, so each stays positive.

**Steady-state currents** (``fit_steady_currents``): the measured current of each motor averaged over the
second half of a run against the model's, averaged over ``STEADY_WINDOW`` once it has settled (the model
reaches its steady state within a second of the start; simulating only ``SETTLE_TIME`` keeps a fit to
seconds). The friction laws compared (``FRICTION_LAWS``) each leave free the parameters that matter to
those currents. The yaw friction ``f3`` is one of them for the laws with a friction on the body: under
the rigid contact the robot keeps its heading, and the yaw friction then takes a share of the torque
the wheels would otherwise carry. What these runs cannot fix is held: the gear efficiency (a current
fixes only friction / efficiency) and the mass and inertias (a steady state does not depend on them).

Held-out runs: the direction runs are split by direction (``held_out``): directions 20°, 50°, 80°...
(every third of the 10° steps the logs hold) are never fitted; the rest are.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from omni3_gym.params import (
    COLUMN_GROUP,
    F1_SCALES,
    MISALIGNMENTS,
    WHEEL_POSITIONS,
    Col,
    ParameterSet,
    derive_columns,
)
from omni3_gym.real.logs import RobotinoRun
from omni3_gym.real.replay import replay_batch, replay_simulator

SETTLE_TIME = 3.0
"""s of each run the steady-state fit simulates."""

STEADY_WINDOW = 1.0
"""s at the end of ``SETTLE_TIME`` over which the model's currents are averaged."""


@dataclass(frozen=True)
class FrictionLaw:
    """One friction law of the comparison: the ``RobotParams.friction`` model, the parameters fitted
    (table column names) and the ones held at zero."""

    name: str
    model: str
    free: tuple[str, ...]
    zero: tuple[str, ...] = ()
    meaning: str = ""


FRICTION_LAWS: dict[str, FrictionLaw] = {
    law.name: law
    for law in (
        FrictionLaw(
            "seed_eq_2_13",
            "implicit",
            ("f1", "f2", "f3"),
            meaning="eq. 2.13: Coulomb on each wheel spin, on world x, on world y and on yaw (heading-dependent)",
        ),
        FrictionLaw(
            "isotropic",
            "implicit_isotropic",
            ("f1", "f2", "f3"),
            meaning="eq. 2.13 with one Coulomb disk on the body's translation, the same in every direction",
        ),
        FrictionLaw(
            "wheel_coulomb",
            "implicit",
            ("f1",),
            ("f2", "f3"),
            meaning="Coulomb on the wheel spins only",
        ),
        FrictionLaw(
            "wheel_coulomb_viscous",
            "implicit",
            ("f1", "viscous_friction"),
            ("f2", "f3"),
            meaning="Coulomb and viscous friction on the wheel spins only",
        ),
    )
}


def held_out(run: RobotinoRun) -> bool:
    """Whether a direction run is held out of fitting: its direction is 20°, 50°, 80°, ... (k·10° with
    k mod 3 == 2)."""
    step = round(np.degrees(run.direction) / 10.0) % 36
    return step % 3 == 2


def split(runs: Sequence[RobotinoRun]) -> tuple[list[RobotinoRun], list[RobotinoRun]]:
    """(fitting runs, held-out runs), by ``held_out``."""
    return [r for r in runs if not held_out(r)], [r for r in runs if held_out(r)]


def measured_steady_currents(runs: Sequence[RobotinoRun]) -> np.ndarray:
    """(N, 3) A: each run's motor currents averaged over its second half."""
    return np.stack([run.motor_current[len(run) // 2 :].mean(axis=0) for run in runs])


def _truncated(run: RobotinoRun, duration: float) -> RobotinoRun:
    """The run's samples up to ``duration`` s (every per-sample array cut alike)."""
    keep = run.t <= duration
    cut: dict[str, Any] = {
        f.name: getattr(run, f.name)[keep]
        for f in dataclasses.fields(run)
        if isinstance(getattr(run, f.name), np.ndarray)
    }
    return dataclasses.replace(run, **cut)


def _table(parameters: ParameterSet, values: Mapping[str, np.ndarray], n: int) -> tuple[np.ndarray, int]:
    """The parameter table of K rows of ``values`` (column name -> (K,) values replacing ``parameters``'),
    each repeated for n runs, and K: row j * n + i is parameter row j replaying run i."""
    columns = {name: np.atleast_1d(np.asarray(v, dtype=np.float64)) for name, v in values.items()}
    k = max((v.shape[0] for v in columns.values()), default=1)
    table = parameters.table(k * n, motorized=True)
    for name, column in columns.items():
        table[:, Col[name]] = np.repeat(np.broadcast_to(column, (k,)), n)
    derive_columns(table, motorized=True)
    return table, k


@dataclass(frozen=True)
class SteadyOutputs:
    """The model's steady state for K parameter rows and N runs: each motor's current (K, N, 3) A and
    speed magnitude (K, N, 3) rad/s, and the body's speed (K, N) m/s and yaw rate (K, N) rad/s."""

    motor_current: np.ndarray
    motor_speed: np.ndarray
    body_speed: np.ndarray
    yaw_rate: np.ndarray


def model_steady(
    runs: Sequence[RobotinoRun],
    parameters: ParameterSet,
    values: Mapping[str, np.ndarray] | None = None,
    dead_time: float = 0.0,
    fidelity: str = "reference",
) -> SteadyOutputs:
    """The model's steady state for each of the N runs under each of K parameter rows: replays of the
    runs' first ``SETTLE_TIME`` s, averaged over the last ``STEADY_WINDOW``, at ``fidelity`` (the fits' is the
    reference).

    ``values`` maps column names to (K,) values that replace ``parameters``' (K = 1 without it).
    """
    n = len(runs)
    short = [_truncated(run, SETTLE_TIME) for run in runs]
    table, k = _table(parameters, values or {}, n)
    results = replay_batch(short * k, table, replay_simulator(parameters, fidelity=fidelity), dead_time)
    current, speed, body, yaw = np.empty((k, n, 3)), np.empty((k, n, 3)), np.empty((k, n)), np.empty((k, n))
    for index, result in enumerate(results):
        window = result.t >= SETTLE_TIME - STEADY_WINDOW
        j, i = divmod(index, n)
        current[j, i] = result.motor_current[window].mean(axis=0)
        speed[j, i] = np.abs(result.motor_speed[window]).mean(axis=0)
        body[j, i] = np.hypot(result.body_velocity[window, 0], result.body_velocity[window, 1]).mean()
        yaw[j, i] = result.body_velocity[window, 2].mean()
    return SteadyOutputs(current, speed, body, yaw)


def model_steady_currents(
    runs: Sequence[RobotinoRun],
    parameters: ParameterSet,
    values: Mapping[str, np.ndarray] | None = None,
    dead_time: float = 0.0,
) -> np.ndarray:
    """(K, N, 3) A: the model's steady currents (``model_steady``)."""
    return model_steady(runs, parameters, values, dead_time).motor_current


def relative_current_error(predicted: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """(N,) per run: |i_pred - i_meas| / |i_meas| over the three motors (vector norms)."""
    return np.linalg.norm(predicted - measured, axis=-1) / np.linalg.norm(measured, axis=-1)


@dataclass(frozen=True)
class FrictionFit:
    """The result of ``fit_steady_currents``: the law, its fitted values (column name -> value), the
    parameter set with them, and the median relative current error on the fitting runs."""

    law: FrictionLaw
    values: dict[str, float]
    parameters: ParameterSet
    fit_error: float
    evaluations: int


def with_values(parameters: ParameterSet, values: Mapping[str, float]) -> ParameterSet:
    """``parameters`` with some columns replaced, each in its group (``robot``, ``motor``, ...)."""
    groups: dict[str, dict[str, float]] = {}
    for name, value in values.items():
        groups.setdefault(COLUMN_GROUP[name], {})[name] = float(value)
    return dataclasses.replace(
        parameters,
        **{group: dataclasses.replace(getattr(parameters, group), **changes) for group, changes in groups.items()},
    )


def least_squares_on_model(
    residuals: Callable[[dict[str, np.ndarray]], np.ndarray],
    start: Mapping[str, float],
    relative_step: float = 1e-3,
    span: float = 100.0,
    linear: Mapping[str, tuple[float, float]] | None = None,
) -> tuple[dict[str, float], int]:
    """Minimise the sum of squares of ``residuals`` over the parameters named in ``start`` (their initial
    values); returns the values found and the number of model evaluations.

    A parameter is fitted in log space within a factor ``span`` of its start (it must start > 0), or, if
    ``linear`` gives it bounds (lo, hi), as it is within them (a quantity that may be negative; its
    difference step is ``relative_step`` of the bounds' width). Trust-region reflective.
    ``residuals(values)`` maps each name to (K,) values and returns (K, M) residuals: one batch of the
    model evaluates the point and its forward-difference neighbours together (K = parameters + 1).
    """
    try:
        from scipy.optimize import least_squares
    except ImportError:  # pragma: no cover - scipy is in the real and dev extras
        raise ImportError(
            "fitting the model needs scipy: pip install 'omni3_gym[real]' (or pip install scipy)"
        ) from None

    linear = dict(linear or {})
    names = list(start)
    p = len(names)
    is_log = np.array([name not in linear for name in names])
    steps = np.array(
        [
            relative_step if log else relative_step * (linear[n][1] - linear[n][0])
            for n, log in zip(names, is_log, strict=True)
        ]
    )
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
    count = [0]

    def values_of(points: np.ndarray) -> dict[str, np.ndarray]:
        return {name: np.exp(points[:, j]) if is_log[j] else points[:, j] for j, name in enumerate(names)}

    def evaluate(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = x.tobytes()
        if key not in cache:
            points = np.repeat(x[None, :], p + 1, axis=0)
            points[1:] += np.diag(steps)
            out = residuals(values_of(points))
            cache.clear()
            cache[key] = (out[0], ((out[1:] - out[0]) / steps[:, None]).T)
            count[0] += 1
        return cache[key]

    x0 = np.array([math.log(float(start[n])) if log else float(start[n]) for n, log in zip(names, is_log, strict=True)])
    # log parameters within a factor ``span`` of the start: a model far outside it may not be integrable
    lower = np.array([x0[j] - math.log(span) if is_log[j] else linear[n][0] for j, n in enumerate(names)])
    upper = np.array([x0[j] + math.log(span) if is_log[j] else linear[n][1] for j, n in enumerate(names)])
    solution = least_squares(
        lambda x: evaluate(x)[0], x0, jac=lambda x: evaluate(x)[1], bounds=(lower, upper), method="trf", xtol=1e-10
    )
    found = values_of(solution.x[None, :])
    return {name: float(found[name][0]) for name in names}, count[0]


def fit_steady_currents(
    runs: Sequence[RobotinoRun],
    law: FrictionLaw | str,
    parameters: ParameterSet | None = None,
    initial: Mapping[str, float] | None = None,
    measured: np.ndarray | None = None,
    relative_step: float = 1e-3,
) -> FrictionFit:
    """Fit ``law``'s free parameters to the runs' steady currents (``measured`` (N, 3) A, by default
    ``measured_steady_currents(runs)``) by least squares on the simulator, in log space.

    ``initial`` gives starting values (default: ``parameters``' own, or 0.1 where that is zero). The yaw
    friction ``f3``, which the currents may want at zero, is fitted as it is within [0, ``YAW_FRICTION_BOUND``].
    """
    law = FRICTION_LAWS[law] if isinstance(law, str) else law
    base = parameters or ParameterSet()
    base = dataclasses.replace(base, robot=dataclasses.replace(base.robot, friction=law.model))
    base = with_values(base, {name: 0.0 for name in law.zero})
    target = measured_steady_currents(runs) if measured is None else np.asarray(measured, dtype=np.float64)
    start = {name: (initial or {}).get(name, base.value(name) or 0.1) for name in law.free}

    def residuals(values: dict[str, np.ndarray]) -> np.ndarray:
        currents = model_steady_currents(runs, base, values)
        return (currents - target[None]).reshape(currents.shape[0], -1)

    linear = {"f3": (0.0, YAW_FRICTION_BOUND)} if "f3" in law.free else None
    values, evaluations = least_squares_on_model(residuals, start, relative_step, linear=linear)
    values.update({name: 0.0 for name in law.zero})
    fitted = with_values(base, values)
    predicted = model_steady_currents(runs, fitted)[0]
    return FrictionFit(
        law=law,
        values=values,
        parameters=fitted,
        fit_error=float(np.median(relative_current_error(predicted, target))),
        evaluations=evaluations,
    )


def measured_steady_speeds(runs: Sequence[RobotinoRun]) -> np.ndarray:
    """(N, 3) rad/s: each run's motor speed magnitudes averaged over its second half."""
    return np.stack([np.abs(run.motor_speed[len(run) // 2 :]).mean(axis=0) for run in runs])


CAMERA_WINDOW = 10
"""Samples over which the camera's displacement gives one speed (about 0.3 s)."""


def measured_body_speeds(runs: Sequence[RobotinoRun]) -> np.ndarray:
    """(N,) m/s: each run's speed over the ground from the camera, averaged over its second half (the
    displacement over ``CAMERA_WINDOW`` samples, over the time it took)."""
    speeds = []
    for run in runs:
        if run.pose is None:
            raise ValueError(f"{run.path}: no camera pose (a motor test?)")
        half = len(run) // 2
        step = np.hypot(*(run.pose[half + CAMERA_WINDOW :, :2] - run.pose[half:-CAMERA_WINDOW, :2]).T)
        speeds.append(float(np.mean(step / (run.t[half + CAMERA_WINDOW :] - run.t[half:-CAMERA_WINDOW]))))
    return np.array(speeds)


def measured_yaw_rates(runs: Sequence[RobotinoRun]) -> np.ndarray:
    """(N,) rad/s: each run's yaw rate from the camera, over its second half (a line fitted to the heading)."""
    rates = []
    for run in runs:
        if run.pose is None:
            raise ValueError(f"{run.path}: no camera pose (a motor test?)")
        half = len(run) // 2
        rates.append(float(np.polyfit(run.t[half:], run.pose[half:, 2], 1)[0]))
    return np.array(rates)


SPEED_BIAS = "speed_bias"
"""The name of the fitted offset by which the logged motor speeds read low (rad/s): a sensor's, not the
model's, so it is not a table column."""


@dataclass(frozen=True)
class ControllerFit:
    """The result of ``fit_controller``: the gains (column name -> value), the speed sensor's offset
    (rad/s, the logged speed being the true one minus it), and the RMS speed error on the fitting runs."""

    values: dict[str, float]
    speed_bias: float
    rms: float
    evaluations: int


def fit_controller(
    groups: Sequence[tuple[Sequence[RobotinoRun], ParameterSet]],
    free: Sequence[str] = ("proportional_gain", "feedforward_gain"),
    initial: Mapping[str, float] | None = None,
) -> ControllerFit:
    """Fit the speed controller's gains, shared by every group of runs (a surface's runs with its own
    parameters), and the sensor's speed offset, to the steady motor speeds of the runs."""
    measured = [measured_steady_speeds(runs) for runs, _ in groups]
    start = {name: (initial or {}).get(name, groups[0][1].value(name) or 0.1) for name in free}
    start[SPEED_BIAS] = (initial or {}).get(SPEED_BIAS, 1.0)

    def residuals(values: dict[str, np.ndarray]) -> np.ndarray:
        columns = {name: value for name, value in values.items() if name != SPEED_BIAS}
        bias = values[SPEED_BIAS][:, None, None]
        parts = [
            (model_steady(runs, parameters, columns).motor_speed - bias - target[None]).reshape(bias.shape[0], -1)
            for (runs, parameters), target in zip(groups, measured, strict=True)
        ]
        return np.concatenate(parts, axis=1)

    values, evaluations = least_squares_on_model(residuals, start)
    final = residuals({name: np.array([value]) for name, value in values.items()})[0]
    bias = values.pop(SPEED_BIAS)
    return ControllerFit(values, bias, float(np.sqrt(np.mean(final**2))), evaluations)


def with_slip(parameters: ParameterSet, **values: float) -> ParameterSet:
    """``parameters`` with the slip contact (and any of its parameters given)."""
    return dataclasses.replace(parameters, robot=parameters.robot.replace(contact="slip", **values))


SKEW = ("misalignment_skew_x", "misalignment_skew_y")
"""The two misalignments a fit can see, rad: wheel k's is ``skew . p_k`` (``params.WHEEL_POSITIONS``,
in units of L). A turn of all three wheels alike only turns the robot's frame, which the logs' setpoints
fix, so ``fit_slip`` fits the misalignments that sum to zero; they turn a robot whose wheels drive it
straight at a rate proportional to ``skew . v``, as the logged robots' headings drift."""

F1_SKEW = ("f1_skew_x", "f1_skew_y")
"""How the wheels' spin frictions differ, as a fit sees it: wheel k's is ``f1 (1 + skew . p_k)``
(``params.F1_SCALES``; ``p_k`` of ``params.WHEEL_POSITIONS``), so that ``f1`` stays their mean and the
two skews take the rest. A spin friction in proportion to each wheel's load is one such skew."""

SLIP_FREE = ("slip_stiffness", "load_offset_x", "load_offset_y", *SKEW, "f3")
"""What ``fit_slip`` fits: the stiffness of an evenly loaded wheel, where the weight acts, the wheels'
misalignment (``SKEW``) and the yaw friction ``f3``."""

SLIP_START = {
    "slip_stiffness": 100.0,
    "load_offset_x": 0.0,
    "load_offset_y": 0.0,
    **dict.fromkeys(SKEW, 0.0),
    **dict.fromkeys(F1_SKEW, 0.0),
    "f3": 0.01,
}
"""Where ``fit_slip`` starts. ``f3`` starts small: a Coulomb yaw friction above the
yaw torques holds the robot's heading exactly, so that the yaw rates' gradient vanishes."""

LIMIT_SURFACE_F3_START = 1.0
"""N·m: where ``fit_slip`` starts ``f3`` under ``implicit_limit_surface`` instead: there a sliding
robot's yaw torque goes as ``f3²``, whose gradient vanishes at zero."""

LOAD_OFFSET_BOUND = 0.05
"""m: the load offsets are fitted within this of the centre (the wheels' triangle reaches L / 2)."""

MISALIGNMENT_BOUND = 0.2
"""rad: the skews are fitted within this (11°)."""

YAW_FRICTION_BOUND = 5.0
"""N·m: ``f3`` is fitted within [0, this], as it is (zero, no yaw friction, is a value the logs may want)."""

F1_SKEW_BOUND = 0.5
"""The f1 skews are fitted within ±this, which keeps every wheel's spin friction within 0.32-1.68 times
their mean (the lifted-wheel tests find the motors' alike to within about 10 %; the ground adds its own)."""

CONTACT_FREE = ("f1", *F1_SKEW, "f2", *SLIP_FREE)
"""What ``fit_slip(..., currents=True)`` fits: the slip contact (``SLIP_FREE``) with the body's friction
``f2`` and the wheels' spin frictions (``f1`` and ``F1_SKEW``), so that the model's currents follow the
logs as well as its motion."""

GROUND_SPEED_SCALE = 0.01
"""m/s: a ground speed residual's weight."""

YAW_RATE_SCALE = 0.02
"""rad/s: a yaw rate residual's weight."""


def _across_wheels(names: tuple[str, ...], mean: Any, skew_x: Any, skew_y: Any) -> dict[str, Any]:
    """Wheel k's ``names[k]`` -> ``mean + skew . p_k`` (``p_k`` of ``params.WHEEL_POSITIONS``, which sum to
    zero, so the three average ``mean``)."""
    return {name: mean + skew_x * px + skew_y * py for name, (px, py) in zip(names, WHEEL_POSITIONS, strict=True)}


def misalignments_of_skew(skew_x: Any, skew_y: Any) -> dict[str, Any]:
    """The three wheels' misalignments (rad, column name -> value) of a skew (``SKEW``); they sum to 0."""
    return _across_wheels(MISALIGNMENTS, 0.0, skew_x, skew_y)


def f1_scales_of_skew(skew_x: Any, skew_y: Any) -> dict[str, Any]:
    """The three wheels' spin friction scales (``params.F1_SCALES`` name -> value) of an f1 skew
    (``F1_SKEW``); their mean is 1."""
    return _across_wheels(F1_SCALES, 1.0, skew_x, skew_y)


def skew_of_misalignments(values: Mapping[str, float]) -> dict[str, float]:
    """The skew (``SKEW`` name -> rad) whose misalignments (``misalignments_of_skew``) are those of
    ``values`` (the three misalignment columns) less their mean, which no skew holds."""
    matrix = np.array(WHEEL_POSITIONS)
    skew = np.linalg.lstsq(matrix, np.array([values[name] for name in MISALIGNMENTS]), rcond=None)[0]
    return {name: float(value) for name, value in zip(SKEW, skew, strict=True)}


def _with_misalignments(values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` with its skews (``SKEW``, ``F1_SKEW``) replaced by the table's columns they set (the
    misalignments, the spin friction scales)."""
    out = {name: value for name, value in values.items() if name not in SKEW + F1_SKEW}
    if any(name in values for name in SKEW):
        out.update(misalignments_of_skew(values.get(SKEW[0], 0.0), values.get(SKEW[1], 0.0)))
    if any(name in values for name in F1_SKEW):
        out.update(f1_scales_of_skew(values.get(F1_SKEW[0], 0.0), values.get(F1_SKEW[1], 0.0)))
    return out


@dataclass(frozen=True)
class SlipFit:
    """The result of ``fit_slip``: the values (column name -> value; skews as the misalignment columns)
    and, on the fitting runs, the median relative ground speed error, the RMS yaw rate error (rad/s) and
    the median relative steady current error (``relative_current_error``) if the fit used the currents."""

    values: dict[str, float]
    speed_error: float
    yaw_rate_rms: float
    current_error: float | None = None


def fit_slip(
    runs: Sequence[RobotinoRun],
    parameters: ParameterSet,
    free: Sequence[str] = SLIP_FREE,
    initial: Mapping[str, float] | None = None,
    yaw_rates: bool = True,
    measured: tuple[np.ndarray, np.ndarray] | None = None,
    currents: bool = False,
    measured_currents: np.ndarray | None = None,
) -> SlipFit:
    """Fit the slip contact (``free`` of ``SLIP_FREE``, or of ``CONTACT_FREE`` with ``currents``) to the
    runs' speeds over the ground and, with ``yaw_rates``, their yaw rates, both from the camera over each
    run's second half (``measured_body_speeds``, ``measured_yaw_rates``, or ``measured``), and, with
    ``currents``, to their steady motor currents too (``measured_steady_currents``, or
    ``measured_currents``), each weighted by ``CURRENT_SCALE``.

    The weight's offset explains how the speed over the ground varies with the direction of motion; the
    wheels' skew and the yaw friction how the heading drifts with it. ``initial`` gives starting values
    (default ``SLIP_START``, with ``f3`` at ``LIMIT_SURFACE_F3_START`` under ``implicit_limit_surface``; ``f1``
    and ``f2`` start at ``parameters``' own, the f1 skews at 0)."""
    speed, yaw = measured if measured is not None else (measured_body_speeds(runs), measured_yaw_rates(runs))
    current = None
    if currents:
        current = measured_steady_currents(runs) if measured_currents is None else np.asarray(measured_currents)
    slipping = with_slip(parameters)
    start = {**SLIP_START, "f1": parameters.value("f1"), "f2": parameters.value("f2")}
    if parameters.robot.friction == "implicit_limit_surface":
        start["f3"] = LIMIT_SURFACE_F3_START
    start.update(initial or {})
    start = {name: start[name] for name in free}
    bounds = {name: (-LOAD_OFFSET_BOUND, LOAD_OFFSET_BOUND) for name in free if name.startswith("load_offset")}
    bounds.update({name: (-MISALIGNMENT_BOUND, MISALIGNMENT_BOUND) for name in free if name in SKEW})
    bounds.update({name: (-F1_SKEW_BOUND, F1_SKEW_BOUND) for name in free if name in F1_SKEW})
    if "f3" in free:
        bounds["f3"] = (0.0, YAW_FRICTION_BOUND)

    def residuals(values: dict[str, np.ndarray]) -> np.ndarray:
        model = model_steady(runs, slipping, _with_misalignments(values))
        parts = [(model.body_speed - speed[None]) / GROUND_SPEED_SCALE]
        if yaw_rates:
            parts.append((model.yaw_rate - yaw[None]) / YAW_RATE_SCALE)
        if current is not None:
            k = model.motor_current.shape[0]
            parts.append((model.motor_current - current[None]).reshape(k, -1) / CURRENT_SCALE)
        return np.concatenate(parts, axis=1)

    found, _ = least_squares_on_model(residuals, start, linear=bounds)
    values = {name: float(value) for name, value in _with_misalignments(found).items()}
    model = model_steady(runs, with_slip(parameters, **values))
    return SlipFit(
        values,
        float(np.median(np.abs(model.body_speed[0] - speed) / speed)),
        float(np.sqrt(np.mean((model.yaw_rate[0] - yaw) ** 2))),
        None if current is None else float(np.median(relative_current_error(model.motor_current[0], current))),
    )


LIFTED = {"contact": "slip", "traction_limit": 0.0, "friction": "implicit", "f1": 0.0}
"""The robot of the motor step tests: its wheels off the ground (``lifted``)."""

MOTOR_TEST_FREE = ("proportional_gain", "feedforward_gain", "coulomb_friction", "viscous_friction", "rotor_inertia")
"""What a motor step test's speed and current responses fix, with the integral gain, which the logs
show to be near zero either way (``fit_motor_test``)."""

SPEED_SCALE = 3.0
"""rad/s: a motor speed residual's weight (about the logs' speed quantisation step)."""

CURRENT_SCALE = 0.1
"""A: a current residual's weight (the spread of a steady logged current)."""


def lifted(parameters: ParameterSet) -> ParameterSet:
    """``parameters`` with the wheels off the ground (the slip contact without traction)."""
    return dataclasses.replace(parameters, robot=parameters.robot.replace(**LIFTED))


def motor_test_residuals(
    runs: Sequence[RobotinoRun],
    parameters: ParameterSet,
    values: Mapping[str, np.ndarray],
    dead_time: float,
) -> np.ndarray:
    """(K, M): the weighted speed and current errors of every sample of the runs, for K parameter rows
    (``values`` as in ``model_steady_currents``)."""
    n = len(runs)
    table, k = _table(parameters, values, n)
    results = replay_batch(list(runs) * k, table, replay_simulator(parameters, fidelity="reference"), dead_time)
    out = []
    for j in range(k):
        parts = []
        for i, run in enumerate(runs):
            result = results[j * n + i]
            parts.append(((result.motor_speed - run.motor_speed) / SPEED_SCALE).ravel())
            parts.append(((result.motor_current - run.motor_current) / CURRENT_SCALE).ravel())
        out.append(np.concatenate(parts))
    return np.stack(out)


@dataclass(frozen=True)
class MotorFit:
    """The result of ``fit_motor_test``: the fitted values, the dead time (s), the parameter set with
    them (wheels on the ground again), and the RMS of the weighted residuals."""

    values: dict[str, float]
    dead_time: float
    parameters: ParameterSet
    rms: float
    evaluations: int


def fit_motor_test(
    runs: Sequence[RobotinoRun],
    parameters: ParameterSet | None = None,
    free: Sequence[str] = MOTOR_TEST_FREE,
    initial: Mapping[str, float] | None = None,
    dead_times: Sequence[float] = tuple(np.arange(0.0, 0.201, 0.02)),
) -> MotorFit:
    """Fit the motor and speed controller to motor step tests (lifted wheels): least squares on the
    replayed speeds and currents for each dead time of ``dead_times`` (s; a replay is piecewise constant
    in it, so it is searched, not differentiated), keeping the best."""
    base = parameters or ParameterSet()
    base = with_values(base, {"integral_gain": 0.0}) if "integral_gain" not in free else base
    base_lifted = lifted(base)
    best: MotorFit | None = None
    for dead_time in dead_times:
        start = {name: (initial or {}).get(name, base.value(name) or 1e-3) for name in free}

        def residuals(values: dict[str, np.ndarray], dead_time: float = float(dead_time)) -> np.ndarray:
            return motor_test_residuals(runs, base_lifted, values, dead_time)

        values, evaluations = least_squares_on_model(residuals, start)
        final = residuals({name: np.array([value]) for name, value in values.items()})[0]
        rms = float(np.sqrt(np.mean(final**2)))
        if best is None or rms < best.rms:
            best = MotorFit(values, float(dead_time), with_values(base, values), rms, evaluations)
    assert best is not None
    return best


__all__ = [
    "FRICTION_LAWS",
    "ControllerFit",
    "SteadyOutputs",
    "fit_controller",
    "fit_slip",
    "SlipFit",
    "CONTACT_FREE",
    "F1_SKEW",
    "f1_scales_of_skew",
    "skew_of_misalignments",
    "measured_body_speeds",
    "measured_yaw_rates",
    "measured_steady_speeds",
    "model_steady",
    "with_slip",
    "LIFTED",
    "MotorFit",
    "fit_motor_test",
    "least_squares_on_model",
    "lifted",
    "motor_test_residuals",
    "FrictionFit",
    "FrictionLaw",
    "fit_steady_currents",
    "held_out",
    "measured_steady_currents",
    "model_steady_currents",
    "relative_current_error",
    "split",
    "with_values",
]
