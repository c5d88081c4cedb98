"""experiment.intervals: the aggregates and their stratified-bootstrap intervals, against the benchmark's stored
report (written with rliable) and analytic cases."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from omni3_gym.experiment import intervals

pytest.importorskip("scipy")
STORED = Path(__file__).parents[2] / "docs" / "benchmark.json"


def _stored_matrices() -> tuple[dict[str, np.ndarray], dict]:
    report = json.loads(STORED.read_text())
    tasks, seeds = report["plan"]["tasks"], report["plan"]["seeds"]
    matrices = {}
    for algorithm, per_task in report["results"].items():
        chosen = [None] if algorithm == "baseline" else seeds
        rows = [[next(r["success_rate"] for r in per_task[t] if r["seed"] == s) for t in tasks] for s in chosen]
        matrices[algorithm] = np.array(rows)
    return matrices, report


def test_the_stored_benchmarks_intervals_agree_within_the_bootstraps_own_spread():
    """The report of docs/benchmark.json came from rliable's stratified bootstrap (20,000 resamples): the same
    scores give the same points and intervals within 0.005 (two seeds of either bootstrap differ by up to 0.003)."""
    matrices, report = _stored_matrices()
    points, bounds = intervals.interval_estimates(matrices)
    stored = report["aggregate_success"]
    for algorithm in matrices:
        for name in ("iqm", "mean"):
            assert points[algorithm][name] == pytest.approx(stored["points"][algorithm][name], abs=1e-12)
            np.testing.assert_allclose(bounds[algorithm][name], stored["intervals"][algorithm][name], atol=0.005)
    pairs = {a: (m, matrices["baseline"]) for a, m in matrices.items() if a != "baseline"}
    for algorithm, value in intervals.improvement_intervals(pairs).items():
        expected = report["probability_of_improvement_over_baseline"][algorithm]
        assert value["probability"] == pytest.approx(expected["probability"], abs=1e-12)
        np.testing.assert_allclose(value["ci"], expected["ci"], atol=0.03)


def test_the_bootstrap_is_stratified_by_task():
    """Every run of a task scores alike, the tasks differ: resampling runs within each task changes nothing, so
    the interval of the mean is the point (a bootstrap over all runs at once would mix the tasks)."""
    scores = np.tile([0.2, 0.9, 0.5], (6, 1))
    points, bounds = intervals.interval_estimates({"a": scores}, reps=2000)
    assert bounds["a"]["mean"] == pytest.approx([points["a"]["mean"]] * 2)
    assert points["a"]["optimality_gap"] == pytest.approx(1.0 - np.mean(scores))


def test_probability_of_improvement_counts_ties_as_half():
    x = np.array([[1.0, 0.5], [0.0, 0.5]])
    y = np.array([[0.5, 0.5]])
    # task 0: one run above, one below (0.5); task 1: ties (0.5)
    assert float(intervals.probability_of_improvement(x, y)) == pytest.approx(0.5)
