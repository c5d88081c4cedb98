"""Identification of the model's parameters from logged Robotino runs, by least squares on the simulator.

Every evaluation of the model is a ``replay_batch`` of the runs: the fit never uses a linearised or
hand-derived copy of the model. The Jacobian is taken by forward differences, all of its columns in the
same batch (one robot per run and per perturbed parameter), and ``scipy.optimize.least_squares`` does the
rest. Parameters are fitted in log space, so each stays positive.

**Steady-state currents** (``fit_steady_currents``): the measured current of each motor averaged over the
second half of a run against the model's, averaged over ``STEADY_WINDOW`` once it has settled (the model
reaches its steady state within a second of the start; simulating only ``SETTLE_TIME`` keeps a fit to
seconds). The friction laws compared (``FRICTION_LAWS``) each leave free the parameters that matter to
those currents. What these runs cannot fix is held: the yaw friction ``f3`` (no run turns the robot on
purpose), the gear efficiency (a current fixes only friction / efficiency) and the mass and inertias
(a steady state does not depend on them).

Held-out runs: the direction runs are split by direction (``held_out``): directions 20°, 50°, 80°...
(every third of the 10° steps the logs hold) are never fitted; the rest are.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from omni3_gym.params import COLUMN_GROUP, Col, ParameterSet, derive_columns
from omni3_gym.real.logs import RobotinoRun
from omni3_gym.real.replay import REPLAY_SUBSTEPS, replay_batch
from omni3_gym.simulator import Simulator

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
            ("f1", "f2"),
            meaning="eq. 2.13: Coulomb on each wheel spin, on world x, on world y and on yaw (heading-dependent)",
        ),
        FrictionLaw(
            "isotropic",
            "implicit_isotropic",
            ("f1", "f2"),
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


def _table(parameters: ParameterSet, n: int, values: Mapping[str, np.ndarray]) -> np.ndarray:
    table = parameters.table(n, motorized=True)
    for name, column in values.items():
        table[:, Col[name]] = column
    derive_columns(table, motorized=True)
    return table


def model_steady_currents(
    runs: Sequence[RobotinoRun],
    parameters: ParameterSet,
    values: Mapping[str, np.ndarray] | None = None,
    dead_time: float = 0.0,
) -> np.ndarray:
    """(K, N, 3) A: the model's steady currents for each of the N runs under each of K parameter rows.

    ``values`` maps column names to (K,) values that replace ``parameters``' (K = 1 without it).
    """
    values = {name: np.atleast_1d(np.asarray(v, dtype=np.float64)) for name, v in (values or {}).items()}
    k = max((v.shape[0] for v in values.values()), default=1)
    n = len(runs)
    short = [_truncated(run, SETTLE_TIME) for run in runs]
    # robot (j, i): parameter row j replaying run i
    table = _table(parameters, k * n, {name: np.repeat(np.broadcast_to(v, (k,)), n) for name, v in values.items()})
    simulator = Simulator(
        robot=parameters.robot,
        dt=parameters.controller.period,
        substeps=REPLAY_SUBSTEPS,
        actuator="wheel_velocity",
        motor=parameters.motor,
        controller=parameters.controller,
    )
    results = replay_batch(short * k, table, simulator, dead_time)
    out = np.empty((k, n, 3))
    for index, result in enumerate(results):
        window = result.t >= SETTLE_TIME - STEADY_WINDOW
        out[index // n, index % n] = result.motor_current[window].mean(axis=0)
    return out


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

    ``initial`` gives starting values (default: ``parameters``' own, or 0.1 where that is zero).
    """
    from scipy.optimize import least_squares

    law = FRICTION_LAWS[law] if isinstance(law, str) else law
    base = parameters or ParameterSet()
    base = dataclasses.replace(base, robot=dataclasses.replace(base.robot, friction=law.model))
    base = with_values(base, {name: 0.0 for name in law.zero})
    target = measured_steady_currents(runs) if measured is None else np.asarray(measured, dtype=np.float64)
    start = {name: (initial or {}).get(name, base.value(name) or 0.1) for name in law.free}
    x0 = np.log([start[name] for name in law.free])
    p = len(law.free)
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
    count = [0]

    def evaluate(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = x.tobytes()
        if key not in cache:
            # the point and its p forward-difference neighbours, in one batch
            points = np.repeat(x[None, :], p + 1, axis=0)
            points[1:] += np.eye(p) * relative_step
            values = {name: np.exp(points[:, j]) for j, name in enumerate(law.free)}
            currents = model_steady_currents(runs, base, values)
            residuals = (currents - target[None]).reshape(p + 1, -1)
            jacobian = ((residuals[1:] - residuals[0]) / relative_step).T
            cache.clear()
            cache[key] = (residuals[0], jacobian)
            count[0] += 1
        return cache[key]

    solution = least_squares(lambda x: evaluate(x)[0], x0, jac=lambda x: evaluate(x)[1], method="lm", xtol=1e-10)
    values = {name: float(np.exp(solution.x[j])) for j, name in enumerate(law.free)}
    values.update({name: 0.0 for name in law.zero})
    fitted = with_values(base, values)
    predicted = model_steady_currents(runs, fitted)[0]
    return FrictionFit(
        law=law,
        values=values,
        parameters=fitted,
        fit_error=float(np.median(relative_current_error(predicted, target))),
        evaluations=count[0],
    )


__all__ = [
    "FRICTION_LAWS",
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
