"""Rendered frames: size, type, and the drawn robot moving with the pose."""

import os
import sys

import gymnasium as gym
import numpy as np
import pytest

from omni3_gym.envs.rendering import BODY, WHEEL_DRIVE_DIRECTIONS, wheel_positions

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


def body_centroid(frame):
    mask = np.all(frame == np.array(BODY, dtype=np.uint8), axis=-1)
    rows, cols = np.nonzero(mask)
    assert rows.size > 50
    return cols.mean(), rows.mean()


@pytest.mark.parametrize("env_id", ["Omni3GoToPose-v0", "Omni3PathFollowing-v0", "Omni3GoToPoseGoal-v0"])
def test_frames_of_a_rollout_follow_the_pose(env_id, tmp_path):
    import imageio.v3 as iio

    env = gym.make(env_id, render_mode="rgb_array", render_size=400)
    env.reset(seed=0, options={"pose": [0.0, 0.0, 0.0]})
    half = env.unwrapped.task.view_bounds(env.unwrapped.task_buffers, 0)
    scale = 400 / (2 * half)
    for k in range(30):
        _, _, terminated, truncated, info = env.step(np.array([0.9, 0.0, -0.9], dtype=np.float32))
        frame = env.render()
        assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
        iio.imwrite(tmp_path / f"frame_{k:03d}.png", frame)
        cx, cy = body_centroid(frame)
        x, y = info["pose"][:2]
        assert cx == pytest.approx((x + half) * scale, abs=2.0)
        assert cy == pytest.approx((half - y) * scale, abs=2.0)
    assert info["pose"][0] > 0.05  # it did move: two opposed wheels drive along +x
    assert len(list(tmp_path.glob("*.png"))) == 30


def test_rendering_does_not_change_the_simulation():
    actions = np.random.default_rng(0).uniform(-1, 1, (40, 3)).astype(np.float32)
    plain = gym.make("Omni3GoToPose-v0")
    drawn = gym.make("Omni3GoToPose-v0", render_mode="rgb_array")
    plain.reset(seed=1)
    drawn.reset(seed=1)
    for a in actions:
        o1, r1, *_ = plain.step(a)
        drawn.render()
        o2, r2, *_ = drawn.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


def test_wheels_sit_where_the_kinematics_puts_them():
    L = 0.125
    p = wheel_positions(L)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), L)
    # rim speed of a pure rotation w is d . (w × p) = -L w for every wheel (eq. 2.4)
    for d, pk in zip(WHEEL_DRIVE_DIRECTIONS, p, strict=True):
        assert d @ np.array([-pk[1], pk[0]]) == pytest.approx(-L)
    np.testing.assert_allclose(np.degrees(np.arctan2(p[:, 1], p[:, 0])) % 360, [60, 180, 300])


def test_render_without_mode_warns_and_returns_none():
    env = gym.make("Omni3GoToPose-v0").unwrapped
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_human_mode_draws_to_a_window_headless():
    env = gym.make("Omni3PathFollowing-v0", render_mode="human", render_size=128)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(3, dtype=np.float32))  # human mode renders on every step
    assert env.render() is None
    env.close()


def test_missing_pygame_gives_the_install_command(monkeypatch):
    from gymnasium.error import DependencyNotInstalled

    monkeypatch.setitem(sys.modules, "pygame", None)  # import pygame now raises ImportError
    env = gym.make("Omni3GoToPose-v0", render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(DependencyNotInstalled, match=r'pip install "omni3_gym\[render\]"'):
        env.render()


def test_render_size_is_bounded():
    for size in (63, 4097, 100_000, 256.0, True):
        with pytest.raises(ValueError, match=r"render_size must be an integer in \[64, 4096\] \(pixels\)"):
            gym.make("Omni3GoToPose-v0", render_mode="rgb_array", render_size=size)
