"""Writes the task pages and the API reference of the documentation site at build time (mkdocs-gen-files), from
the env classes' and the modules' docstrings and the registered ids, so that the pages and the docstrings cannot
disagree."""

from __future__ import annotations

import inspect

import mkdocs_gen_files

import omni3_gym
from omni3_gym import envs

TASKS = {
    "go_to_pose": (envs.GoToPoseEnv, "Omni3GoToPose", "go_to_pose_frame.png"),
    "path_following": (envs.PathFollowingEnv, "Omni3PathFollowing", "path_following_frame.png"),
    "go_to_pose_goal": (envs.GoToPoseGoalEnv, "Omni3GoToPoseGoal", "go_to_pose_frame.png"),
    "navigation": (envs.NavigationEnv, "Omni3Navigation", "navigation_frame.png"),
    "navigation_goal": (envs.NavigationGoalEnv, "Omni3NavigationGoal", "navigation_frame.png"),
}

for page, (env_class, name, frame) in TASKS.items():
    ids = [env_id for env_id in omni3_gym.ENV_IDS if env_id.split("-")[0] in (name, f"{name}Realistic")]
    doc = inspect.cleandoc(env_class.__doc__ or "")
    summary, _, body = doc.partition("\n")
    listed = ", ".join(f"`{env_id}`" for env_id in ids)
    text = (
        f"# {env_class.__name__}\n\n{summary}\n\n"
        f"Ids: {listed} (the ideal model; a Robotino-class realistic robot; the calibrated Robotino).\n\n"
        f"![a rendered frame](../figures/{frame})\n\n{body.strip()}\n"
    )
    with mkdocs_gen_files.open(f"tasks/{page}.md", "w") as out:
        out.write(text)

API = {
    "environments": ("Environments", ["envs.base", "envs.vector", "sb3", "registration"]),
    "tasks": (
        "Tasks",
        [
            "tasks.base",
            "tasks.go_to_pose",
            "tasks.path_following",
            "tasks.go_to_pose_goal",
            "tasks.navigation",
            "tasks.navigation_goal",
            "tasks.paths",
            "tasks.obstacles",
        ],
    ),  # fmt: skip
    "parameters": ("Parameters and randomisation", ["params", "randomization", "codes"]),
    "physics": (
        "Physics",
        [
            "physics.simulator",
            "physics.geometry",
            "physics.friction",
            "physics.rigid",
            "physics.slip",
            "physics.multirate",
            "physics.stepper",
        ],
    ),  # fmt: skip
    "drives_and_sensing": (
        "Drives and sensing",
        [
            "actuators.drives",
            "actuators.base",
            "actuators.ideal",
            "actuators.dc_motor",
            "actuators.wheel_velocity",
            "actuators.body_velocity",
            "actuators.motors",
            "sensing.sensors",
            "sensing.latency",
            "sensing.range_sensor",
        ],
    ),
    "reference_models": (
        "Reference models",
        [
            "reference.kinematics",
            "reference.dynamics",
            "reference.rosenberg",
            "reference.newton_euler",
            "reference.numpy_reference",
        ],
    ),  # fmt: skip
    "baselines": ("Baselines", ["baselines.controllers", "baselines.planner"]),
    "real_robot": (
        "The real Robotino",
        [
            "real.logs",
            "real.calibrate",
            "real.identify",
            "real.presets",
            "real.replay",
            "real.validate",
            "real.fidelity",
        ],
    ),  # fmt: skip
    "experiment": (
        "Training and experiments",
        [
            "experiment.config",
            "experiment.training",
            "experiment.evaluation",
            "experiment.recording",
            "experiment.checkpoints",
            "experiment.run_files",
            "experiment.sweep",
            "experiment.benchmark",
            "experiment.intervals",
            "experiment.export",
        ],
    ),  # fmt: skip
    "deploy": ("On the robot", ["deploy"]),
    "compilation": ("Compilation", ["jit", "precompile"]),
}
"""The API reference's pages: each a title and the modules it documents, from their docstrings."""

for page, (title, modules) in API.items():
    blocks = "\n".join(f"::: omni3_gym.{module}\n" for module in modules)
    with mkdocs_gen_files.open(f"reference/{page}.md", "w") as out:
        out.write(f"# {title}\n\nGenerated from the docstrings.\n\n{blocks}")
