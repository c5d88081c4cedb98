"""The report's numbers, from a reduced run, against the physics tests' expectations."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

import report  # noqa: E402


@pytest.fixture(scope="module")
def data():
    return report.compute(quick=True)


def test_formulations_agree(data):
    names = {r["formulation"] for r in data["formulations"]}
    assert len(names) == 5
    assert max(r["max_relative_difference_to_kkt"] for r in data["formulations"]) <= 1e-10


def test_manoeuvres_match_their_analytic_expectation(data):
    cases = data["manoeuvres"]["cases"]
    spin = cases["all wheels equal (spin in place)"]
    straight = cases["wheels 1 and 3 opposed (straight along wheel 2's axle)"]
    assert spin["max_pose_error"] < 1e-12  # constant accelerations: RK4 is exact
    assert straight["max_pose_error"] < 1e-12
    assert cases["wheel 1 alone"]["max_pose_error"] < 1e-7
    np.testing.assert_allclose(spin["states"][:, :2], 0.0, atol=1e-15)


def test_friction_numbers(data):
    f = data["friction"]
    assert f["analytic"]["distance"] == pytest.approx(0.25 / (2 * (2.2 + np.sqrt(3) * 0.02 / 0.04) / 11.134375))
    for model in ("implicit", "implicit_isotropic"):
        assert f["coast"][model]["distance"] == pytest.approx(f["analytic"]["distance"], abs=1e-4)
        assert f["hold"][model]["verdict"] == "sticks" and f["hold"][model]["displacement"] == 0.0
    assert f["hold"]["tanh"]["verdict"] == "creeps"
    assert f["hold"]["coulomb"]["displacement"] > 1e-3
    assert f["heading"]["implicit_isotropic"][45.0] == pytest.approx(f["heading"]["implicit_isotropic"][0.0], rel=1e-9)
    assert f["heading"]["implicit"][45.0] < 0.85 * f["heading"]["implicit"][0.0]


def test_limit_surface_differs_only_when_sliding_and_turning(data):
    f = data["friction"]
    # a slide alone meets f2 under the limit surface as under the isotropic law (to round-off, and to the
    # projected Gauss-Seidel solve's tolerance in the last steps before the robot stops)
    np.testing.assert_allclose(
        f["coast"]["implicit_limit_surface"]["v"], f["coast"]["implicit_isotropic"]["v"], rtol=0, atol=1e-9
    )
    assert f["hold"]["implicit_limit_surface"]["verdict"] == "sticks"
    # sliding while turning, the two share the ellipse: each is braked less, so each lasts longer
    separate, coupled = f["turning"]["implicit_isotropic"], f["turning"]["implicit_limit_surface"]
    assert coupled["slide_stop"] > separate["slide_stop"] + 0.1
    assert coupled["turn_stop"] > separate["turn_stop"] + 0.1
    assert coupled["distance"] > 1.05 * separate["distance"] and coupled["turned"] > 1.2 * separate["turned"]


def test_energy_and_constraint(data):
    e = data["energy"]
    assert e["none"]["balance_residual"] < 1e-6
    assert e["implicit"]["friction_work_increases"] == 0
    assert max(e["none"]["constraint_residual"], e["implicit"]["constraint_residual"]) < 1e-13


def test_integrator_orders_and_default_accuracy(data):
    g = data["integrators"]["results"]
    np.testing.assert_allclose(g["rk4"]["orders"], 4.0, atol=0.3)
    np.testing.assert_allclose(g["semi_implicit_euler"]["orders"], 1.0, atol=0.3)
    default = next(r for r in g["rk4"]["rows"] if r["substeps"] == 2)
    assert default["error"] <= 1e-6


def test_coupling_and_kinematic_sections(data):
    assert data["coupling"]["position_difference"] > 0.1  # leaving the term out is not a small error
    k = data["kinematic"]
    assert 0.0 < k["rise_time_90"] < 1.0 and k["final_position_difference"] > 0.01


def test_report_writes_markdown_and_figures(data, tmp_path):
    figs = report.figures(data, tmp_path / "figures")
    text = report.markdown(data, figs, 1.0)
    for name in figs.values():
        assert (tmp_path / "figures" / name).stat().st_size > 10_000
        assert f"figures/{name}" in text
    assert "Four formulations" in text and "| implicit |" in text


def test_the_report_and_rl_zoo3_write_into_folders_git_ignores():
    """``bench/report.py`` writes the tracked docs/model_report.md only with ``--refresh-docs``; by default, and
    rl_zoo3's ``logs/``, into folders that git ignores."""
    import shutil
    import subprocess

    root = Path(__file__).resolve().parents[2]
    assert report.DEFAULT_OUT.is_relative_to(root) and not report.DEFAULT_OUT.is_relative_to(root / "docs")
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("not a git checkout")
    for path in (report.DEFAULT_OUT / "model_report.md", root / "logs" / "ppo" / "Omni3GoToPose-v0_1"):
        ignored = subprocess.run(["git", "check-ignore", "-q", str(path.relative_to(root))], cwd=root)
        assert ignored.returncode == 0, path
