"""What the wheel ships: every subpackage, the bundled configs by name, the console scripts' entry points.
(``.ci/run`` builds the wheel, installs it in a fresh venv and trains and evaluates from another folder.)"""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest
import tomllib

from omni3_gym.experiment import config as config_module

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_subpackage_is_listed_for_the_wheel():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    found = {"omni3_gym"} | {f"omni3_gym.{p.parent.name}" for p in (ROOT / "omni3_gym").glob("*/__init__.py")}
    assert listed == found | {"omni3_gym.configs", "omni3_gym.configs.rl_zoo3"}


def test_console_scripts_name_each_tools_run():
    scripts = PYPROJECT["project"]["scripts"]
    assert set(scripts) == {f"omni3-{t}" for t in ("train", "evaluate", "record", "export", "sweep", "benchmark")}
    for name, target in scripts.items():
        module, function = target.split(":")
        assert module == f"omni3_gym.cli.{name.removeprefix('omni3-')}" and function == "run"
        assert callable(getattr(importlib.import_module(module), function))


def test_a_bundled_config_is_found_by_name_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = config_module.resolve("ppo_go_to_pose")
    assert path == config_module.bundled_configs() / "ppo_go_to_pose.yaml" and path.is_file()
    assert config_module.load("ppo_go_to_pose")["env"]["id"] == "Omni3GoToPose-v0"
    assert "ppo_go_to_pose_calibrated" in config_module.bundled_names()
    assert "ppo_go_to_pose.sweep" not in config_module.bundled_names()  # a search space, not a run config
    mine = tmp_path / "ppo_go_to_pose.yaml"  # a file of that name here is the file, not the bundled one
    mine.write_text((ROOT / "configs" / "ppo_go_to_pose.yaml").read_text().replace("seed: 0", "seed: 7"))
    assert config_module.resolve(Path("ppo_go_to_pose.yaml")) == Path("ppo_go_to_pose.yaml")
    with pytest.raises(config_module.ConfigError, match=r"ppo_nowhere: no such config file, and no bundled config"):
        config_module.resolve("ppo_nowhere")
    with pytest.raises(config_module.ConfigError, match="no such config file"):
        config_module.load("missing/ppo.yaml")


def test_the_version_is_the_packages():
    import omni3_gym

    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "omni3_gym.__version__"}
    assert omni3_gym.__version__.count(".") == 2
