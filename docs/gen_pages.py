"""Writes the task pages of the documentation site at build time (mkdocs-gen-files), from the env classes'
docstrings and the registered ids, so that the pages and the docstrings cannot disagree."""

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
