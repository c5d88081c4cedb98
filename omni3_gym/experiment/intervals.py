"""Aggregate scores over runs and tasks with stratified-bootstrap confidence intervals (Agarwal et al., "Deep
Reinforcement Learning at the Edge of the Statistical Precipice", NeurIPS 2021), by ``scipy.stats.bootstrap``.

A score matrix is (runs, tasks): one row per seed, one column per task. "Stratified": each resample draws the
runs of every task apart, with replacement (each column is a sample of its own for ``scipy.stats.bootstrap``),
so that every task keeps its weight. Intervals are the bootstrap distribution's 2.5th and 97.5th percentiles.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

REPS = 20_000
"""Bootstrap resamples of an interval."""


def _stacked(columns: tuple[np.ndarray, ...]) -> np.ndarray:
    """The tasks' columns, each (..., runs), as one array (..., runs, tasks)."""
    return np.stack(columns, axis=-1)


def iqm(scores: np.ndarray) -> np.ndarray:
    """The interquartile mean over runs and tasks (the last two axes): the mean of the middle 50 % of the scores."""
    from scipy import stats

    flat = scores.reshape(*scores.shape[:-2], -1)
    return np.asarray(stats.trim_mean(flat, proportiontocut=0.25, axis=-1))


def mean(scores: np.ndarray) -> np.ndarray:
    """The mean over runs and tasks (the last two axes)."""
    return np.asarray(scores.mean(axis=(-2, -1)))


def optimality_gap(scores: np.ndarray, target: float = 1.0) -> np.ndarray:
    """How far the scores fall short of ``target`` on average, each counted up to it (a score above the target
    makes up for no other): ``target - mean(min(scores, target))`` over the last two axes."""
    return np.asarray(target - np.minimum(scores, target).mean(axis=(-2, -1)))


AGGREGATES: dict[str, Callable[[np.ndarray], np.ndarray]] = {"iqm": iqm, "mean": mean, "optimality_gap": optimality_gap}
"""The aggregates ``interval_estimates`` reports, by name."""


def _bootstrap(
    samples: list[np.ndarray], statistic: Callable[..., np.ndarray], reps: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The percentile interval (low, high) of ``statistic`` over ``samples``, each resampled apart."""
    from scipy import stats

    result = stats.bootstrap(
        samples, statistic, n_resamples=reps, vectorized=True, method="percentile", axis=-1, rng=rng
    )
    return np.asarray(result.confidence_interval.low), np.asarray(result.confidence_interval.high)


def interval_estimates(
    matrices: dict[str, np.ndarray], reps: int = REPS, seed: int = 0
) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, list[float]]]]:
    """``AGGREGATES`` of each algorithm's score matrix (runs, tasks) with their 95 % stratified-bootstrap
    intervals: ``({algorithm: {name: x}}, {algorithm: {name: [low, high]}})``. One run per task has no
    spread: its interval is the point."""
    names = tuple(AGGREGATES)

    def all_aggregates(*columns: np.ndarray, axis: int = -1) -> np.ndarray:
        scores = _stacked(columns)
        return np.stack([AGGREGATES[name](scores) for name in names])

    rng = np.random.default_rng(seed)
    points: dict[str, dict[str, float]] = {}
    intervals: dict[str, dict[str, list[float]]] = {}
    for algorithm, matrix in matrices.items():
        point = all_aggregates(*matrix.T)
        if matrix.shape[0] > 1:
            low, high = _bootstrap(list(matrix.T), all_aggregates, reps, rng)
        else:
            low, high = point, point
        points[algorithm] = {name: float(point[k]) for k, name in enumerate(names)}
        intervals[algorithm] = {name: [float(low[k]), float(high[k])] for k, name in enumerate(names)}
    return points, intervals


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 of a run of X against a run of Y on the same task, averaged over tasks: ``x``
    (..., runs_x, tasks) and ``y`` (..., runs_y, tasks) (the Mann-Whitney statistic over the pairs of runs)."""
    greater = (x[..., :, None, :] > y[..., None, :, :]).mean(axis=(-3, -2))
    equal = (x[..., :, None, :] == y[..., None, :, :]).mean(axis=(-3, -2))
    return np.asarray((greater + 0.5 * equal).mean(axis=-1))


def improvement_intervals(
    pairs: dict[str, tuple[np.ndarray, np.ndarray]], reps: int = REPS, seed: int = 0
) -> dict[str, dict[str, object]]:
    """``probability_of_improvement`` of each pair of score matrices (X, Y), each (runs, tasks) on the same tasks,
    with its 95 % interval, the runs of X and of Y resampled apart per task:
    ``{name: {"probability": p, "ci": [low, high]}}``."""
    rng = np.random.default_rng(seed)
    out: dict[str, dict[str, object]] = {}
    for name, (x, y) in pairs.items():
        point = float(probability_of_improvement(x, y))
        # a matrix of one run has no spread (scipy resamples samples of two or more): it is held as it is
        resampled = [m for m in (x, y) if m.shape[0] > 1]
        if not resampled:
            out[name] = {"probability": point, "ci": [point, point]}
            continue
        tasks = x.shape[1]

        def statistic(
            *columns: np.ndarray, axis: int = -1, x: np.ndarray = x, y: np.ndarray = y, tasks: int = tasks
        ) -> np.ndarray:
            drawn, start = [], 0
            for m in (x, y):
                if m.shape[0] > 1:
                    drawn.append(_stacked(columns[start : start + tasks]))
                    start += tasks
                else:
                    drawn.append(m)
            return probability_of_improvement(*drawn)

        low, high = _bootstrap([column for m in resampled for column in m.T], statistic, reps, rng)
        out[name] = {"probability": point, "ci": [float(low), float(high)]}
    return out


def performance_profiles(
    matrices: dict[str, np.ndarray], thresholds: np.ndarray, reps: int = 2_000, seed: int = 0
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The fraction of runs whose score exceeds each threshold (T,), averaged over tasks, with its 95 % interval:
    ``({algorithm: (T,)}, {algorithm: (2, T) [low, high]})``."""

    def profile(*columns: np.ndarray, axis: int = -1) -> np.ndarray:
        scores = _stacked(columns)  # (..., runs, tasks)
        above = scores[..., None] > thresholds  # (..., runs, tasks, T)
        return np.moveaxis(above.mean(axis=-3).mean(axis=-2), -1, 0)  # (T, ...)

    rng = np.random.default_rng(seed)
    points: dict[str, np.ndarray] = {}
    intervals: dict[str, np.ndarray] = {}
    for algorithm, matrix in matrices.items():
        points[algorithm] = profile(*matrix.T)
        if matrix.shape[0] > 1:
            low, high = _bootstrap(list(matrix.T), profile, reps, rng)
        else:
            low, high = points[algorithm], points[algorithm]
        intervals[algorithm] = np.stack([low, high])
    return points, intervals
