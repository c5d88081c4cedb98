"""The README's tour runs as written (from the repository's root, where its fixture path is)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_readmes_tour_runs(monkeypatch):
    text = (ROOT / "README.md").read_text()
    tour = text[text.index("## A tour") :]
    block = tour[tour.index("```python") + len("```python") : tour.index("```", tour.index("```python") + 9)]
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(block, "README.md (tour)", "exec"), namespace)  # noqa: S102 - the README's own code
    assert namespace["predicted"].pose.shape[1] == 3 and namespace["venv"].num_envs == 32
    assert namespace["env"].unwrapped.config.simulator.params.slip_stiffness == 29.95  # robotino_green
