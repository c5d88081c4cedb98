"""The bench scripts' own measuring code runs on the package as it is (their figures go to docs/performance.md,
so a script that no longer runs leaves its table unreproducible)."""

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import threads  # noqa: E402


def test_physics_split_anatomy_times_both_blocks():
    env = gym.make_vec(
        "Omni3GoToPoseRealistic-v0", num_envs=256, vectorization_mode="vector_entry_point", num_threads=2
    )
    env.reset(seed=0)
    env.step(np.zeros((256, 3), dtype=np.float32))
    state_before = env.unwrapped.batch.state.copy()
    figures = threads.physics_split_anatomy(env.unwrapped, rounds=3)
    assert set(figures) == {
        "one thread", "split", "calling thread's block", "worker's block", "worker starts after", "returns after both"
    }  # fmt: skip
    assert all(np.isfinite(value) and value >= 0.0 for value in figures.values())
    assert figures["calling thread's block"] > 0.0 and figures["worker's block"] > 0.0
    # it steps copies: the env's own batch is where it was
    np.testing.assert_array_equal(env.unwrapped.batch.state, state_before)
    env.close()


def test_vector_speed_restarts_episodes_in_every_timed_step():
    """``bench/vector_speed.py --resets R``: R rows marked for the autoreset before each timed step (they are
    reset in it), and an R beyond the batch refused."""
    import subprocess

    script = Path(__file__).resolve().parents[1] / "bench" / "vector_speed.py"
    run = [sys.executable, str(script), "--n", "16", "--steps", "4", "--repeats", "1", "--ids", "Omni3GoToPose-v0"]
    run += ["--no-write"]
    out = subprocess.run([*run, "--resets", "4"], capture_output=True, text=True, check=True).stdout
    assert "(N = 16, 1 thread(s), 4 episodes restarted a step)" in out
    assert "| Omni3GoToPose-v0 | " in out and "wrote section" not in out
    refused = subprocess.run([*run, "--resets", "17"], capture_output=True, text=True)
    assert refused.returncode == 2 and "--resets must be in [0, --n]" in refused.stderr


def test_vector_speed_against_another_checkout_alternates_blocks_of_two_processes(tmp_path):
    """``bench/vector_speed.py --against CHECKOUT``: a worker of each revision (here this checkout twice) takes
    turns at timed blocks, and the per-pair ratio is printed; a folder without the package is refused."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    script = root / "bench" / "vector_speed.py"
    run = [sys.executable, str(script), "--n", "16", "--steps", "2", "--pairs", "3", "--resets", "2", "--no-write"]
    out = subprocess.run([*run, "--against", str(root), "--ids", "Omni3GoToPose-v0"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "(N = 16, at least 2 episodes restarted a step; " in out.stdout and "3 blocks of 2 steps" in out.stdout
    row = next(line for line in out.stdout.splitlines() if line.startswith("| Omni3GoToPose-v0 |"))
    here, other, ratio, quartiles = (cell.strip() for cell in row.strip("|").split("|")[1:])
    low, high = (float(q) for q in quartiles.split("–"))
    assert float(here.replace(",", "")) > 0 and float(other.replace(",", "")) > 0 and low <= float(ratio) <= high
    refused = subprocess.run([*run, "--against", str(tmp_path)], capture_output=True, text=True)
    assert refused.returncode == 2 and "no omni3_gym package in that folder" in refused.stderr


def test_vector_speed_times_the_single_env_with_single(tmp_path):
    """``bench/vector_speed.py --single``: the single env ``gym.make(id)``, alone and paired against a checkout
    (here this one); the vector env's settings that mean nothing for it are refused."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    run = [sys.executable, str(root / "bench" / "vector_speed.py"), "--single", "--ids", "Omni3GoToPose-v0"]
    run += ["--no-write"]
    out = subprocess.run([*run, "--steps", "30", "--repeats", "2"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "(the single env, a reset where an episode ends)" in out.stdout and "| id | steps/s |" in out.stdout
    assert "| Omni3GoToPose-v0 | " in out.stdout
    against = [*run, "--steps", "30", "--pairs", "2", "--against", str(root)]
    paired = subprocess.run(against, capture_output=True, text=True)
    assert paired.returncode == 0, paired.stderr
    assert "(the single env; " in paired.stdout and "2 blocks of 30 steps" in paired.stdout
    assert "| id | here, steps/s | other, steps/s |" in paired.stdout
    refused = subprocess.run([*run, "--resets", "2"], capture_output=True, text=True)
    assert refused.returncode == 2 and "--single times one env" in refused.stderr


def test_the_parallel_ceiling_of_the_physics_step_runs_two_probes_together():
    """``common.parallel_ceiling(physics=True)``: the compiled physics step in one process, then in two (both
    load the package before they start together), a ratio of work per second and a share of stolen time."""
    import common

    ratio, steal = common.parallel_ceiling(iterations=500_000, physics=True)  # five steps a probe
    assert 0.2 < ratio < 4.0 and 0.0 <= steal <= 1.0


def test_the_bench_scripts_name_an_unknown_id_and_a_count_below_one_before_any_work():
    import subprocess

    bench = Path(__file__).resolve().parents[1] / "bench"
    for script, flags, message in [
        ("vector_speed.py", ["--ids", "Nope-v0"], "--ids: unknown id(s) ['Nope-v0']; omni3_gym's ids:"),
        ("vector_speed.py", ["--n", "0"], "--n must be >= 1, got 0"),
        ("vector_speed.py", ["--threads", "0"], "--threads must be >= 1, got 0"),
        ("envs.py", ["--ids", "Omni3GoToPose-v9"], "--ids: unknown id(s) ['Omni3GoToPose-v9']"),
        ("cold_start.py", ["--cores", "1", "--warm-repeats", "0"], "--warm-repeats must be >= 1, got 0"),
    ]:
        result = subprocess.run([sys.executable, str(bench / script), *flags], capture_output=True, text=True)
        assert result.returncode == 2 and message in result.stderr, (script, result.stderr[-500:])


def test_a_benchmark_writes_what_it_printed_into_its_section_of_the_page(tmp_path, monkeypatch, capsys):
    """``common.page_section``: what is printed inside lands between the section's markers, as Markdown, under
    a line with the command, the date and the machine; the rest of the page is kept; an error inside writes
    nothing; a page without the section is refused before any work."""
    import datetime

    import common

    page = tmp_path / "performance.md"
    page.write_text("# P\n\nbefore\n\n<!-- bench:demo -->\nold\n<!-- /bench:demo -->\n\nafter\n")
    monkeypatch.setattr(common, "PERFORMANCE_PAGE", page)
    with common.page_section("demo"):
        print("One line.")
        print("| a | b |")
        print("|---|---:|")
        print("| x | 1 |")
        print("Target: met.")
    text = page.read_text()
    assert text.startswith("# P\n\nbefore\n\n<!-- bench:demo -->\n\n*`python ") and text.endswith("after\n")
    assert f" on {datetime.date.today().isoformat()} at " in text and "numba " in text and "reference loop" in text
    body = text.split("*\n\n", 1)[1].split("\n\n<!-- /bench:demo -->")[0]
    assert body == "One line.\n\n| a | b |\n|---|---:|\n| x | 1 |\n\nTarget: met."
    assert "old" not in text and "One line." in capsys.readouterr().out
    with pytest.raises(RuntimeError), common.page_section("demo"):
        print("half a result")
        raise RuntimeError("stopped")
    assert page.read_text() == text
    with pytest.raises(SystemExit, match="no section 'other'"), common.page_section("other"):
        raise AssertionError("the body runs only where the section exists")
    with common.page_section("demo", write=False):
        print("not written")
    assert page.read_text() == text
