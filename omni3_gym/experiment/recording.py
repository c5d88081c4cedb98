"""Roll out a policy on chosen scenarios and write a video, the trajectory (CSV) and a figure (PNG)."""

from __future__ import annotations

import csv
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from omni3_gym.envs.vector import make_vector_env
from omni3_gym.experiment.evaluation import EVAL_SEED, Act


def rollout(
    env_id: str,
    make_act: Callable[[Any], Act],
    scenario: int,
    env_kwargs: dict[str, Any] | None = None,
    options: dict[str, Any] | None = None,
    frames: bool = True,
) -> dict[str, Any]:
    """One episode of scenario ``scenario`` (seed ``EVAL_SEED + scenario``); its per-step records and frames."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    kwargs = dict(env_kwargs or {})
    if frames:
        kwargs["render_mode"] = "rgb_array"
    venv = make_vector_env(env_id, 1, **kwargs)
    native = venv
    act = make_act(native)
    obs, info = venv.reset(seed=[EVAL_SEED + scenario], options=options)
    dt = native.dt
    error_keys = list(native.batch.error_columns)
    records: list[dict[str, float]] = []
    images = [venv.render()] if frames else []
    targets = native.task.render_targets(native.batch.buffers, 0)

    def record(t: float, info: dict[str, Any]) -> None:
        row = {"t": t}
        for k, name in enumerate(("x", "y", "theta")):
            row[name] = float(info["pose"][0, k])
        for k, name in enumerate(("x_dot", "y_dot", "theta_dot")):
            row[name] = float(info["velocity"][0, k])
        for k in range(3):
            row[f"psi_dot{k + 1}"] = float(info["wheel_speed"][0, k])
        for k in range(3):
            row[f"tau{k + 1}"] = float(info["wheel_torque"][0, k])
        for name in error_keys:
            row[name] = float(info[name][0])
        row["reward"] = float(info.get("_reward", 0.0))
        records.append(row)

    record(0.0, info)
    step = 0
    while True:
        obs, reward, terminated, truncated, info = venv.step(act(obs))
        step += 1
        info["_reward"] = reward[0]
        record(step * dt, info)
        if frames:
            images.append(venv.render())
        if terminated[0] or truncated[0]:
            break
    success = bool(info["is_success"][0])
    venv.close()
    return {"records": records, "frames": images, "targets": targets, "success": success, "dt": dt,
            "tau_max": native.params.tau_max}  # fmt: skip


def write_csv(path: Path, records: list[dict[str, float]]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(records[0]))
        writer.writeheader()
        writer.writerows(records)


def write_video(path: Path, frames: list[Any], fps: float) -> None:
    import imageio.v2 as imageio

    if path.suffix == ".gif":
        imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)
    else:
        imageio.mimsave(path, frames, fps=fps, codec="libx264", quality=7, macro_block_size=8)


def draw_obstacles(ax: Any, obstacles: np.ndarray, half_arena: float) -> None:
    """Obstacle rows (``omni3_gym.tasks.obstacles``) and the arena's walls on a matplotlib axis, in metres."""
    from matplotlib.patches import Circle, Polygon, Rectangle

    from omni3_gym.tasks.obstacles import CIRCLE, COS, KIND, SIN, A, B, X, Y

    ax.add_patch(Rectangle((-half_arena, -half_arena), 2 * half_arena, 2 * half_arena, fill=False, lw=2, color="0.3"))
    for ob in obstacles:
        if ob[KIND] == CIRCLE:
            ax.add_patch(Circle((ob[X], ob[Y]), ob[A], color="0.6"))
            continue
        c, s = ob[COS], ob[SIN]
        corners = [
            (ob[X] + c * u * ob[A] - s * v * ob[B], ob[Y] + s * u * ob[A] + c * v * ob[B])
            for u, v in ((1, 1), (1, -1), (-1, -1), (-1, 1))
        ]
        ax.add_patch(Polygon(corners, color="0.6"))


def write_figure(path: Path, episodes: list[dict[str, Any]], labels: list[str], title: str) -> None:
    """x-y trajectories against the target, errors over time, wheel torques over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax_xy, ax_err, ax_tau = axes
    for number, (episode, label) in enumerate(zip(episodes, labels, strict=True)):
        rec = episode["records"]
        t = np.array([r["t"] for r in rec])
        x, y = np.array([r["x"] for r in rec]), np.array([r["y"] for r in rec])
        line = ax_xy.plot(x, y, label=f"{label} trajectory")[0]
        ax_xy.plot(x[0], y[0], "o", color=line.get_color())
        targets = episode["targets"]
        if "goal" in targets:
            gx, gy, gth = targets["goal"]
            if number == 0:  # every episode of a scenario has the same target
                ax_xy.plot(gx, gy, "k*", markersize=14, label="goal")
                ax_xy.arrow(gx, gy, 0.2 * np.cos(gth), 0.2 * np.sin(gth), width=0.01, color="k")
            ax_err.plot(t, 100 * np.array([r["position_error"] for r in rec]), color=line.get_color(),
                        label=f"{label} position error (cm)")  # fmt: skip
            ax_err.plot(t, np.degrees([r["heading_error"] for r in rec]), "--", color=line.get_color(),
                        label=f"{label} heading error (°)")  # fmt: skip
        if "obstacles" in targets:
            if number == 0:
                draw_obstacles(ax_xy, targets["obstacles"], float(targets["half_arena"]))
                gx, gy = targets["goal_position"]
                ax_xy.plot(gx, gy, "k*", markersize=14, label="goal")
            ax_err.plot(t, 100 * np.array([r["position_error"] for r in rec]), color=line.get_color(),
                        label=f"{label} distance to goal (cm)")  # fmt: skip
            ax_err.plot(t, 100 * np.array([r["clearance"] for r in rec]), "--", color=line.get_color(),
                        label=f"{label} clearance (cm)")  # fmt: skip
        if "path" in targets:
            if number == 0:
                p = np.vstack([targets["path"], targets["path"][:1]])
                ax_xy.plot(p[:, 0], p[:, 1], "k:", lw=1, label="reference path")
            ax_err.plot(t, 100 * np.array([r["cross_track_error"] for r in rec]), color=line.get_color(),
                        label=f"{label} cross-track error (cm)")  # fmt: skip
            ax_err.plot(t, np.degrees([r["heading_error"] for r in rec]), "--", color=line.get_color(),
                        label=f"{label} heading error (°)")  # fmt: skip
        for k, style in enumerate(("-", "--", ":")):
            ax_tau.plot(
                t, [r[f"tau{k + 1}"] for r in rec], style, color=line.get_color(), label=f"{label} wheel {k + 1}"
            )
    tau_max = episodes[0]["tau_max"]
    for sign in (1, -1):
        ax_tau.axhline(sign * tau_max, color="gray", lw=0.8)
    ax_xy.set(xlabel="x (m)", ylabel="y (m)", title="trajectory")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_err.set(xlabel="time (s)", ylabel="error (cm, °)", title="errors")
    ax_tau.set(xlabel="time (s)", ylabel="wheel torque (N·m)", title=f"torques (limit ±{tau_max} N·m)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
