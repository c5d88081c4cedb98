"""Task quantities on analytic cases: errors, success, progress, look-ahead, goal rewards."""

import math

import gymnasium as gym
import numpy as np
import pytest

from omni3_gym.tasks import paths
from tests.support.resets import assert_resets_rows_as_row_by_row


def test_robot_at_the_goal_at_rest_succeeds_and_terminates():
    env = gym.make("Omni3GoToPose-v0")
    env.reset(seed=0, options={"pose": [0.5, 0.5, 1.0], "goal": [0.52, 0.49, 1.05]})
    _, reward, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
    assert terminated and not truncated and info["is_success"]
    assert info["reward_success"] == 10.0
    assert info["position_error"] == pytest.approx(np.hypot(0.02, 0.01), rel=1e-9)
    assert info["heading_error"] == pytest.approx(0.05, rel=1e-9)


def test_goal_observation_in_the_robot_frame():
    env = gym.make("Omni3GoToPose-v0")
    obs, _ = env.reset(options={"pose": [0.0, 0.0, np.pi / 2], "goal": [0.0, 1.0, 0.0]})
    np.testing.assert_allclose(obs[:4], [1.0, 0.0, np.sin(-np.pi / 2), np.cos(-np.pi / 2)], atol=1e-6)


def test_leaving_the_arena_terminates_with_the_penalty():
    env = gym.make("Omni3GoToPose-v0", friction_iterations=4)
    env.reset(seed=0, options={"pose": [1.98, 0.0, 0.0], "velocity": [1.0, 0.0, 0.0], "goal": [0.0, 0.0, 0.0]})
    for _ in range(10):
        _, _, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
        if terminated:
            break
    assert terminated and not info["is_success"]
    assert info["reward_out_of_arena"] == -10.0


def test_sparse_reward():
    env = gym.make("Omni3GoToPose-v0", reward_type="sparse")
    env.reset(options={"pose": [0, 0, 0], "goal": [1, 0, 0]})
    assert env.step(np.zeros(3, dtype=np.float32))[1] == -1.0
    env.reset(options={"pose": [0, 0, 0], "goal": [0.01, 0, 0]})
    _, reward, terminated, _, _ = env.step(np.zeros(3, dtype=np.float32))
    assert reward == 0.0 and terminated


def test_progress_reward_telescopes_to_the_potential_change():
    env = gym.make("Omni3GoToPose-v0")
    env.reset(seed=2, options={"pose": [0, 0, 0], "goal": [1.0, 0.0, 0.0]})
    total = 0.0
    for _ in range(25):
        _, _, _, _, info = env.step(np.array([1.0, 0.0, -1.0], dtype=np.float32))
        total += info["reward_progress"]
    expected = 10.0 * ((1.0 + 0.0) - (info["position_error"] + 0.2 * info["heading_error"]))
    assert total == pytest.approx(expected, rel=1e-9)


def test_circle_path_errors_and_lookahead():
    env = gym.make("Omni3PathFollowing-v0", start_noise=(0.0, 0.0))
    obs, info = env.reset(options={"path": {"family": "circle", "radius": 1.0}, "speed": 0.3, "pose": [0.0, 0.0, 0.0]})
    # the robot at the centre of a unit circle: 1 m to the left of a counter-clockwise path
    assert info["cross_track_error"] == pytest.approx(1.0, abs=1e-4)
    obs, info = env.reset(
        options={"path": {"family": "circle", "radius": 1.0}, "speed": 0.3, "pose": [1.1, 0.0, np.pi / 2]}
    )
    assert info["cross_track_error"] == pytest.approx(-0.1, abs=1e-4)  # outside = right of a ccw circle
    assert info["heading_error"] == pytest.approx(0.0, abs=np.pi / 512 + 1e-9)
    # look-ahead: the point 0.3 m ahead on the unit circle, in the robot frame (facing +y at (1.1, 0))
    a = 0.3  # rad = m on a unit circle
    px, py = np.cos(a) - 1.1, np.sin(a)
    assert obs[12 + 4] == pytest.approx(py, abs=2e-3)  # robot x axis = world +y
    assert obs[13 + 4] == pytest.approx(-px, abs=2e-3)
    assert obs[11] == pytest.approx(0.3)


def test_progress_follows_arc_length_and_completion_ends_the_episode():
    env = gym.make("Omni3PathFollowing-v0", start_noise=(0.0, 0.0), laps=0.05)
    _, info = env.reset(options={"path": {"family": "circle", "radius": 1.0}, "speed": 0.3})
    assert info["progress"] == 0.0
    done = False
    for _ in range(400):
        # a rough feed-forward: push along the body x (facing the tangent)
        _, _, done, _, info = env.step(np.array([0.6, 0.0, -0.6], dtype=np.float32))
        if done:
            break
    assert done and info["is_success"] and info["progress"] >= 1.0


def test_straying_ends_the_episode():
    env = gym.make("Omni3PathFollowing-v0", max_cross_track_error=0.05)
    env.reset(seed=0, options={"path": "circle", "pose": [0.0, 0.0, 0.0]})
    _, _, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
    assert terminated and info["reward_off_path"] == -10.0 and not info["is_success"]


@pytest.mark.parametrize("family", list(paths.FAMILIES))
def test_paths_are_resampled_at_equal_arc_length(family):
    points, s, length = paths.make_path(family, np.random.default_rng(0), 512)
    closed = np.vstack([points, points[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    np.testing.assert_allclose(seg, length / 512, rtol=0.02)
    np.testing.assert_allclose(s, np.arange(512) * length / 512, rtol=1e-9)


def test_path_lengths_are_analytic():
    assert paths.make_path("circle", radius=1.5)[2] == pytest.approx(2 * np.pi * 1.5)
    assert paths.make_path("figure_eight", size=1.0)[2] == pytest.approx(5.2441151, rel=1e-5)  # Bernoulli lemniscate
    assert paths.make_path("rounded_square", side=2.0, corner_radius=0.3)[2] == pytest.approx(
        4 * 1.4 + 2 * np.pi * 0.3, rel=1e-5
    )


def test_transform_rotates_shifts_and_reverses_keeping_the_start():
    points = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    angle = 0.3
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    expected = points @ rotation.T + [0.5, -0.25]
    np.testing.assert_allclose(paths.transform(points, angle, [0.5, -0.25]), expected, rtol=0, atol=1e-15)
    out = np.full((4, 2), np.nan)
    result = paths.transform(points, angle, [0.5, -0.25], reverse=True, out=out)
    assert result is out
    np.testing.assert_allclose(out, expected[[0, 3, 2, 1]], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match=r"path offset must be two finite numbers \(x, y\)"):
        paths.transform(points, 0.0, [1.0, 2.0, 3.0])


@pytest.mark.parametrize("family", list(paths.FAMILIES))
def test_sampled_path_is_make_path_then_transform(family):
    parameters = {"circle": {"radius": 1.2}, "figure_eight": {"size": 1.7}, "rounded_square": {"side": 2.1}}
    parameters["random"] = {"radius": 1.1}
    for seed in range(4):  # both directions
        rng = np.random.default_rng(seed)
        out = np.empty((512, 2))
        length = paths.sample_into(out, family, parameters[family], rng)
        rng = np.random.default_rng(seed)
        points, _, expected_length = paths.make_path(family, rng, 512, **parameters[family])
        expected = paths.transform(points, float(rng.uniform(-np.pi, np.pi)), None, bool(rng.random() < 0.5))
        np.testing.assert_array_equal(out, expected)
        assert length == expected_length


def test_path_options_are_checked():
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['radius'\] for path family 'figure_eight'"):
        paths.make_path("figure_eight", radius=1.0)
    env = gym.make("Omni3PathFollowing-v0")
    with pytest.raises(ValueError, match="options\\['path'\\] needs 'family' or 'points'"):
        env.reset(options={"path": {"radius": 1.0}})
    obs, info = env.reset(options={"path": {"points": [[1, 0], [0, 1], [-1, 0], [0, -1]]}})
    assert np.isfinite(obs).all()
    # paths with no direction to follow, or out of bounds, and malformed placements: named, never a NaN
    for path, message in [
        ({"points": [[0, 0], [0, 0], [0, 0]]}, r"options\['path'\] is 0 m long; a path must be at least 0.01 m"),
        ({"family": "circle", "radius": 1e-300}, "a path must be at least 0.01 m"),
        ({"points": [[0, 0], [1e200, 0], [0, 1e200]]}, r"options\['path'\] is too long to measure"),
        ({"family": "circle", "offset": [1e300, 0]}, r"reaches 1e\+300 m from the origin on an axis; keep it within"),
        ({"family": "circle", "rotation": float("nan")}, r"options\['path'\]\['rotation'\] must be a finite angle"),
        ({"family": "circle", "offset": "x"}, r"options\['path'\]\['offset'\] must be two finite numbers"),
        ({"family": "circle", "reverse": "no"}, r"options\['path'\]\['reverse'\] must be True or False, got 'no'"),
        ({"points": "abc"}, r"options\['path'\]\['points'\] must be a finite \(P, 2\) array .* got 'abc'"),
        ({"points": [[0, 0], [1, 0], [1]]}, r"options\['path'\]\['points'\] must be a finite \(P, 2\) array"),
        ({"family": "rounded_square", "corner_radius": 1.5}, r"'corner_radius' must be in \(0, side / 2\], got 1.5"),
    ]:
        with pytest.raises(ValueError, match=message):
            env.reset(options={"path": path})
    obs, _ = env.reset(options={"path": {"family": "circle", "rotation": 1.0, "offset": [1.0, -2.0], "reverse": True}})
    assert np.isfinite(obs).all()


def test_goal_env_reward_is_compute_reward_of_its_goals():
    env = gym.make("Omni3GoToPoseGoal-v0")
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    achieved, desired, rewards = [], [], []
    for _ in range(100):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        assert reward == env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        assert info["is_success"] == (reward == 0.0)
        achieved.append(obs["achieved_goal"])
        desired.append(obs["desired_goal"])
        rewards.append(reward)
        if terminated or truncated:
            break
    batch = env.unwrapped.compute_reward(np.array(achieved), np.array(desired), [{}] * len(achieved))
    assert batch.shape == (len(achieved),)
    np.testing.assert_array_equal(batch, rewards)
    # relabelled with the achieved goal, every step is a success
    np.testing.assert_array_equal(env.unwrapped.compute_reward(np.array(achieved), np.array(achieved), None), 0.0)


@pytest.mark.parametrize("env_id", ["Omni3GoToPoseGoal-v0", "Omni3NavigationGoal-v0"])
def test_goal_env_compute_terminated_and_truncated_agree_with_step(env_id):
    """Gymnasium-Robotics' GoalEnv methods: a relabelled transition is terminal or truncated by its goals as the
    step was; here never, a success included (the goal is relabelled to the achieved one)."""
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    achieved, desired = [], []
    for _ in range(30):
        obs, _, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
        for goal in (obs["desired_goal"], obs["achieved_goal"]):
            assert env.unwrapped.compute_terminated(obs["achieved_goal"], goal, info) is terminated is False
            assert env.unwrapped.compute_truncated(obs["achieved_goal"], goal, info) is False
        achieved.append(obs["achieved_goal"])
        desired.append(obs["desired_goal"])
    batch = env.unwrapped.compute_terminated(np.array(achieved), np.array(desired), [{}] * 30)
    assert batch.dtype == np.bool_ and batch.shape == (30,) and not batch.any()
    assert env.unwrapped.compute_truncated(np.array(achieved)[None], np.array(desired)[None], None).shape == (1, 30)
    mismatch = r"achieved_goal \(30, \d\), desired_goal \(29, \d\) do not broadcast to one batch: give one desired"
    with pytest.raises(ValueError, match=mismatch):
        env.unwrapped.compute_terminated(np.array(achieved), np.array(desired[1:]), None)
    with pytest.raises(ValueError, match=r"goals must have shape \(\.\.\., \d\)"):
        env.unwrapped.compute_reward(np.zeros(7), np.zeros(7), None)


def test_goal_env_success_does_not_end_the_episode():
    env = gym.make("Omni3GoToPoseGoal-v0")
    env.reset(options={"pose": [0, 0, 0], "goal": [0.01, 0, 0]})
    _, reward, terminated, _, info = env.step(np.zeros(3, dtype=np.float32))
    assert info["is_success"] and reward == 0.0 and not terminated


def test_goal_env_leaving_the_arena_does_not_end_the_episode():
    """Under -1 per step a terminal exit would reward leaving; only the time limit ends an episode."""
    env = gym.make("Omni3GoToPoseGoal-v0")
    env.reset(options={"pose": [1.98, 0.0, 0.0], "velocity": [1.0, 0.0, 0.0], "goal": [0.0, 0.0, 0.0]})
    for _ in range(20):
        _, reward, terminated, truncated, _ = env.step(np.zeros(3, dtype=np.float32))
        assert not terminated and not truncated and reward == -1.0


def test_path_transform_writes_only_into_an_out_that_fits_the_points():
    """The compiled placement writes every point into ``out``: one of another shape would be written past."""
    points = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    placed = paths.transform(points, math.pi / 2, offset=(1.0, 2.0))
    np.testing.assert_allclose(placed, [[1.0, 3.0], [0.0, 2.0], [1.0, 1.0]], atol=1e-15)
    with pytest.raises(ValueError, match=r"out must be a \(3, 2\) float64 array like the points, got \(2, 2\)"):
        paths.transform(points, 0.0, out=np.empty((2, 2)))
    with pytest.raises(ValueError, match=r"points must have shape \(P, 2\), got \(3,\)"):
        paths.transform(np.zeros(3), 0.0)


@pytest.mark.parametrize(
    "options", [{}, {"pose": [0.5, -0.25, 1.0]}, {"speed": 0.4, "velocity": [0.1, 0.0, 0.5]}, {"path": "circle"}]
)
def test_path_following_resets_rows_together_as_row_by_row(options):
    """The batched reset (one compiled placement of every row's path) gives reset_row's paths, lengths,
    speeds and start states bit for bit, over all four families, and leaves each generator where it does."""
    from omni3_gym.params import RobotParams
    from omni3_gym.tasks.path_following import PathFollowing

    task = PathFollowing(RobotParams(), 0.02)
    rows = np.array([7, 0, 3, 5, 1, 6, 2, 4] * 5) + np.repeat(np.arange(5) * 8, 8)  # 0-39, shuffled
    batched = assert_resets_rows_as_row_by_row(task, rows, 50, options)
    # the family a row drew is its generator's first call: every family was placed
    first_draws = {int(np.random.default_rng(k).integers(len(task.path_families))) for k in range(len(rows))}
    assert first_draws == set(range(len(task.path_families))) and len(task.path_families) == 4
    assert not batched["path"][40:].any()  # rows not reset are untouched


def _go_to_pose_reset_by_scalar_draws(task, rng, options):
    """The go-to-pose reset as the draws were first written, one ``uniform`` call an entry: the reference
    that the batched ``reset_rows`` must reproduce bit for bit. Returns (start, goal, poses drawn)."""
    lim = task.half_arena - task.start_margin
    drawn = 0

    def pose():
        nonlocal drawn
        drawn += 1
        return np.array([rng.uniform(-lim, lim), rng.uniform(-lim, lim), rng.uniform(-np.pi, np.pi)])

    sampled_start, sampled_goal = pose(), pose()
    start = sampled_start if "pose" not in options else np.asarray(options["pose"], dtype=float)
    goal = sampled_goal
    if "goal" in options:
        goal = np.asarray(options["goal"], dtype=float)
    else:
        while np.hypot(*(goal[:2] - start[:2])) < task.min_goal_distance:
            goal = pose()
    return start, goal, drawn


@pytest.mark.parametrize("options", [{}, {"pose": [0.5, -0.25, 1.0]}, {"goal": [1.0, 1.0, 0.0]}])
def test_go_to_pose_resets_rows_together_as_with_one_draw_an_entry(options):
    from omni3_gym.params import RobotParams
    from omni3_gym.tasks.go_to_pose import GoToPose

    # a min_goal_distance near its bound makes many first goals too close: the redraws run
    task = GoToPose(RobotParams(), 0.02, min_goal_distance=2.0)
    rows = np.array([4, 0, 7, 2, 9, 5])
    buffers = task.new_buffers(10)
    rngs = [np.random.default_rng(k) for k in range(len(rows))]
    states = task.reset_rows(rngs, rows, buffers, options)
    redrawn = 0
    for k, i in enumerate(rows):
        reference = np.random.default_rng(k)
        start, goal, drawn = _go_to_pose_reset_by_scalar_draws(task, reference, options)
        np.testing.assert_array_equal(states[k, :3], start, strict=True)
        np.testing.assert_array_equal(states[k, 3:], np.zeros(6))
        np.testing.assert_array_equal(buffers["goal"][i], goal, strict=True)
        assert rngs[k].random() == reference.random()  # each generator left where the scalar draws leave it
        redrawn += drawn > 2
    assert set(buffers["goal"].nonzero()[0]) <= set(rows)
    if "goal" not in options:
        assert redrawn >= 1  # the redraw path was taken
