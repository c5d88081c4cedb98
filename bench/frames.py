"""Render the README's example frames: go-to-pose, path-following and navigation episodes under the baseline.

Usage: python bench/frames.py [--out docs/figures]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import imageio.v3 as iio  # noqa: E402

import omni3_gym  # noqa: E402, F401
from omni3_gym.baselines.controllers import BaselinePolicy  # noqa: E402


def frame(env_id: str, options: dict, steps: int, path: Path) -> None:
    env = gym.make(env_id, render_mode="rgb_array", render_size=480)
    obs, _ = env.reset(seed=3, options=options)
    policy = BaselinePolicy(env)
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(policy.predict(obs)[0])
        if terminated or truncated:
            break
    iio.imwrite(path, env.render())
    env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "figures")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    frame(
        "Omni3GoToPose-v0", {"pose": [-1.2, -1.0, 0.0], "goal": [1.0, 0.8, 2.5]}, 75, args.out / "go_to_pose_frame.png"
    )
    frame("Omni3PathFollowing-v0", {"path": {"family": "figure_eight", "size": 1.5}, "speed": 0.5}, 400,
          args.out / "path_following_frame.png")  # fmt: skip
    frame("Omni3Navigation-v0", {}, 160, args.out / "navigation_frame.png")
    print(f"wrote go_to_pose_frame.png, path_following_frame.png and navigation_frame.png in {args.out}")


if __name__ == "__main__":
    main()
