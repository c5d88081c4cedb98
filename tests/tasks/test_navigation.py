"""The navigation task and its envs: scenarios, observation, collisions, contacts, goals, baselines, frames."""

import functools
import math
import os

import gymnasium as gym
import numpy as np
import pytest

import omni3_gym
from omni3_gym.baselines.controllers import BaselinePolicy
from omni3_gym.experiment.evaluation import baseline_act, run_scenarios, summarize
from omni3_gym.tasks import obstacles as geometry
from tests.support.resets import assert_resets_rows_as_row_by_row
from tests.support.rollouts import random_rollout_counts

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
ZERO = np.zeros(3, dtype=np.float32)
FORWARD = np.array([1.0, 0.0, -1.0], dtype=np.float32)  # wheels 1 and 3 drive the body along +x


def corridor(**options):
    """A fixed scenario: one circle between start and goal on the x axis."""
    return {"obstacles": [[0.0, 0.0, 0.3]], "pose": [-1.5, 0.0, 0.0], "goal": [1.5, 0.0]} | options


def test_fixed_scenario_observation():
    env = gym.make("Omni3Navigation-v0", range_sensor={"beams": 4})
    obs, _ = env.reset(seed=0, options=corridor(pose=[-1.5, 0.0, math.pi / 2]))
    # beam 0 along the heading (+y) meets the wall at 2.5 m; beam 3 (-pi/2 from the heading) looks along +x
    # and meets the circle at x = -0.3; beam 1 (-x) the wall at 1 m, beam 2 (-y) the wall at 2.5 m
    np.testing.assert_allclose(obs[:4] * 4.0, [2.5, 1.0, 2.5, 1.2], atol=1e-6)
    np.testing.assert_allclose(obs[4:6], [0.0, -3.0], atol=1e-6)  # the goal 3 m to the robot's right
    np.testing.assert_allclose(obs[6:], 0.0)  # at rest
    buffers = env.unwrapped.task_buffers
    assert buffers["n_obstacles"][0] == 1 and np.allclose(buffers["goal"][0], [1.5, 0.0])


def test_driving_into_an_obstacle_is_a_collision_that_ends_the_episode():
    env = gym.make("Omni3Navigation-v0")
    env.reset(seed=0, options=corridor())
    for _ in range(500):
        _, reward, terminated, truncated, info = env.step(FORWARD)
        if terminated:
            break
    assert terminated and not info["is_success"] and info["collision"] == 1.0
    assert info["reward_collision"] == -50.0
    assert -0.1 < info["clearance"] < 0.0  # just into the disc: the step that touched
    assert info["pose"][0] < -0.3  # stopped on the near side of the circle


def test_contacts_stop_the_robot_at_the_surface():
    env = gym.make("Omni3Navigation-v0", collision="contact")
    env.reset(seed=0, options=corridor())
    contacts = 0
    for _ in range(300):
        _, _, terminated, _, info = env.step(FORWARD)
        assert not terminated
        contacts += info["collision"]
        assert info["clearance"] >= -1e-12  # never inside
    assert contacts > 100  # pushed against the circle
    assert info["pose"][0] == pytest.approx(-0.3 - 0.185, abs=0.05)  # on the circle's near side, off the axis a little
    assert abs(info["velocity"][0]) < 0.05


def test_reaching_the_goal_succeeds_and_terminates():
    env = gym.make("Omni3Navigation-v0")
    env.reset(seed=0, options={"obstacles": [], "pose": [0.0, 0.0, 0.0], "goal": [0.05, 0.0]})
    _, reward, terminated, _, info = env.step(ZERO)
    assert terminated and info["is_success"] and info["reward_success"] == 10.0
    assert info["position_error"] == pytest.approx(0.05, abs=1e-6)


def test_progress_reward_telescopes_to_the_distance_gained():
    env = gym.make("Omni3Navigation-v0", collision="contact")
    env.reset(seed=0, options={"obstacles": [], "pose": [-1.0, 0.0, 0.0], "goal": [1.5, 0.0]})
    total = 0.0
    for _ in range(40):
        _, _, _, _, info = env.step(FORWARD)
        total += info["reward_progress"]
    assert total == pytest.approx(10.0 * (2.5 - info["position_error"]), rel=1e-9)


def test_the_speed_term_is_the_speed_above_the_limit():
    env = gym.make("Omni3Navigation-v0", collision="contact")
    env.reset(
        seed=0, options={"obstacles": [], "pose": [-1.5, 0.0, 0.0], "goal": [1.5, 1.0], "velocity": [1.2, 0.5, 0]}
    )
    _, _, _, _, info = env.step(ZERO)
    assert info["reward_speed"] == pytest.approx(-(math.hypot(*info["velocity"][:2]) - 0.8), rel=1e-12)
    env.reset(seed=0, options={"obstacles": [], "pose": [-1.5, 0.0, 0.0], "goal": [1.5, 1.0], "velocity": [0.5, 0, 0]})
    assert env.step(ZERO)[4]["reward_speed"] == 0.0


def test_sparse_reward():
    env = gym.make("Omni3Navigation-v0", reward_type="sparse")
    env.reset(seed=0, options=corridor())
    assert env.step(ZERO)[1] == 0.0
    while True:
        _, reward, terminated, _, info = env.step(FORWARD)
        if terminated:
            break
    assert reward == -1.0 and info["collision"] == 1.0


def test_difficulty_sets_the_number_of_obstacles():
    for difficulty, (low, high) in (("sparse", (3, 5)), ("medium", (8, 12)), ("cluttered", (16, 24))):
        envs = gym.make_vec(
            "Omni3Navigation-v0", num_envs=64, vectorization_mode="vector_entry_point", difficulty=difficulty
        )
        envs.reset(seed=0)
        counts = envs.unwrapped.batch.buffers["n_obstacles"]
        assert counts.min() >= low and counts.max() <= high and len(set(counts)) > 1


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"difficulty": "hard"}, r"unknown difficulty 'hard'; known: \['cluttered', 'medium', 'sparse'\]"),
        ({"num_obstacles": (5, 2)}, "num_obstacles must satisfy"),
        ({"num_obstacles": 2.5}, "num_obstacles entries must each be an integer"),
        ({"circle_radius": (0.0, 0.2)}, "circle_radius must satisfy 0 < low"),
        ({"box_fraction": 2.0}, r"box_fraction must be a probability in \[0, 1\]"),
        ({"arena_size": 0.3}, "leaves no room for a robot"),
        ({"min_goal_distance": 10.0}, r"min_goal_distance must be in \[0, 4.43\) m"),
        ({"collision": "bounce"}, r"collision must be one of \('terminate', 'contact'\)"),
        ({"range_sensor": {"beams": 0}}, "RangeSensorParams.beams must be an integer >= 1"),
        ({"range_sensor": {"rays": 8}}, r"unknown range_sensor field\(s\) \['rays'\]"),
        ({"reward_weights": {"velocity": 1.0}}, "unknown reward weight 'velocity'"),
        ({"speed_limit": 0.0}, "speed_limit must be a finite number > 0"),
        ({"arena_size": 1e6}, r"reachability grid of 10000000 cells a side, more than 2000; use a larger grid_cell"),
        ({"grid_cell": 1e-4}, r"grid_cell \(at least 0.0025 m\)"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        gym.make("Omni3Navigation-v0", **kwargs)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"obstacles": [[0.0, 0.0]]}, r"options\['obstacles'\]\[0\] must be a circle \(x, y, radius\) or a box"),
        ({"obstacles": [{"box": [0, 0, 1, 1, 0]}]}, r"options\['obstacles'\]\[0\] must be a circle .* got \{'box'"),
        ({"obstacles": [[0, 0, 0.3], "abc"]}, r"options\['obstacles'\]\[1\] must be a circle .* got 'abc'"),
        ({"obstacles": [[0.0, 0.0, -0.3]]}, r"options\['obstacles'\]\[0\] = \[0.0, 0.0, -0.3\]: sizes must be > 0 m"),
        ({"obstacles": [[0.0, 0.0, np.nan]]}, r"options\['obstacles'\]\[0\]\[2\] must be a finite real number"),
        ({"obstacles": [[9.0, 0.0, 0.3]]}, r"centred outside the arena"),
        ({"obstacles": "none"}, r"options\['obstacles'\] must be a list of circles"),
        ({"obstacles": [[0, 0, 0.1]] * 13}, r"has 13 obstacles; this env holds at most 12"),
        (corridor(pose=[0.1, 0.0, 0.0]), r"options\['pose'\] = \[0.1, 0.0, 0.0\] overlaps an obstacle"),
        (corridor(goal=[0.0, 0.2]), r"options\['goal'\] = \[0.0, 0.2\] overlaps an obstacle"),
        ({"pose": [2.4, 0.0, 0.0]}, r"options\['pose'\] = \[2.4, 0.0, 0.0\] puts the robot through a wall"),
        ({"goal": [0.0, 0.0, 0.0]}, r"options\['goal'\] must be a sequence of 2 numbers"),
        ({"path": []}, r"unknown reset option\(s\) \['path'\]"),
    ],
)
def test_bad_reset_options_are_named(options, message):
    env = gym.make("Omni3Navigation-v0")
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)


def test_options_fix_what_they_name_and_the_rest_is_drawn_to_fit():
    env = gym.make("Omni3Navigation-v0")
    env.reset(seed=3, options={"obstacles": [[0.0, 0.0, 0.4], [1.0, 1.0, 0.3, 0.1, 0.5]]})
    buffers = env.unwrapped.task_buffers
    np.testing.assert_allclose(
        buffers["obstacles"][0, :2], [geometry.circle(0, 0, 0.4), geometry.box(1, 1, 0.3, 0.1, 0.5)]
    )
    start = env.unwrapped.state[:2]
    assert math.dist(start, buffers["goal"][0]) >= 2.0
    first = (env.unwrapped.state.copy(), buffers["goal"][0].copy())
    env.reset(seed=3, options={"obstacles": [[0.0, 0.0, 0.4], [1.0, 1.0, 0.3, 0.1, 0.5]]})
    np.testing.assert_array_equal(env.unwrapped.state, first[0])
    np.testing.assert_array_equal(env.unwrapped.task_buffers["goal"][0], first[1])


def test_an_unreachable_goal_with_a_drawn_start_is_explained():
    ring = [
        [1.5 + 0.6 * math.cos(a), 0.6 * math.sin(a), 0.35, 0.06, a + math.pi / 2]
        for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ]  # noqa: E501
    env = gym.make("Omni3Navigation-v0", min_goal_distance=0.5)
    with pytest.raises(ValueError, match=r"no scenario found with the options \['goal', 'obstacles'\]"):
        env.reset(seed=0, options={"obstacles": ring, "goal": [1.5, 0.0]})


def test_goal_conditioned_rewards_are_the_goals_alone():
    env = gym.make("Omni3NavigationGoal-v0")
    obs, _ = env.reset(seed=1)
    assert obs["observation"].shape == (42,) and obs["desired_goal"].shape == (2,)
    rewards, computed = [], []
    for _ in range(50):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert not terminated
        rewards.append(reward)
        computed.append(env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
    np.testing.assert_array_equal(rewards, computed)
    batch = env.unwrapped.compute_reward(np.zeros((5, 2)), np.array([[0.05, 0.0]] * 5), None)
    np.testing.assert_array_equal(batch, np.zeros(5, dtype=np.float32))
    assert env.unwrapped.compute_reward(np.zeros(2), np.array([1.0, 0.0]), None) == -1.0


def test_goal_conditioned_collisions_are_contacts():
    env = gym.make("Omni3NavigationGoal-v0")
    env.reset(seed=0, options=corridor())
    hits = 0
    for _ in range(200):
        _, _, terminated, _, info = env.step(FORWARD)
        hits += info["collision"]
        assert not terminated and info["clearance"] >= -1e-12
    assert hits > 50


@pytest.mark.parametrize("env_id", ["Omni3NavigationRealistic-v0", "Omni3NavigationGoalRealistic-v0"])
def test_realistic_ids_have_a_noisy_range_sensor(env_id):
    env = gym.make(env_id)
    assert env.unwrapped.task.sensor.noise_std == 0.01 and env.unwrapped.task.sensor.dropout == 0.02
    assert env.unwrapped.simulator.drive.name == "body_velocity"


@pytest.mark.parametrize("planner", ["potential_field", "grid"])
def test_baselines_reach_the_goal_past_an_obstacle(planner):
    env = gym.make("Omni3Navigation-v0")
    obs, _ = env.reset(seed=0, options=corridor(goal=[1.5, 0.1]))
    policy = BaselinePolicy(env, planner=planner)
    for _ in range(1000):
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        assert info["collision"] == 0.0
        if terminated or truncated:
            break
    assert info["is_success"]


def test_the_grid_planner_is_a_privileged_reference():
    episodes = run_scenarios("Omni3Navigation-v0", functools.partial(baseline_act, planner="grid"), 30)
    summary = summarize(episodes)
    assert summary["success_rate"] == 1.0 and summary["collision_rate"] == 0.0
    assert 2.0 <= summary["path_length"]["median"] < 6.0


def test_unknown_planner_is_named():
    with pytest.raises(ValueError, match=r"planner must be one of \('potential_field', 'grid'\), got 'a_star'"):
        BaselinePolicy(gym.make("Omni3Navigation-v0"), planner="a_star")


def test_frame_shows_obstacles_beams_and_goal():
    from omni3_gym.envs.rendering import BEAM_HIT, GOAL, OBSTACLE

    env = gym.make("Omni3Navigation-v0", render_mode="rgb_array", render_size=400)
    env.reset(seed=0, options=corridor())
    env.step(ZERO)
    frame = env.render()
    half = env.unwrapped.task.view_bounds(None, 0)
    scale = 400 / (2 * half)
    assert tuple(frame[int(half * scale), int((0.0 + half) * scale)]) == OBSTACLE  # the circle's centre
    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    assert BEAM_HIT in colours and GOAL in colours


def test_ids_are_registered_with_their_variants():
    for name in ("Omni3Navigation", "Omni3NavigationGoal"):
        assert f"{name}-v0" in omni3_gym.IDEAL_IDS and f"{name}Realistic-v0" in omni3_gym.REALISTIC_IDS


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("Omni3Navigation-v0", {}),
        ("Omni3Navigation-v0", {"difficulty": "cluttered", "collision": "contact"}),
        ("Omni3NavigationGoal-v0", {"difficulty": "cluttered"}),
    ],
)
def test_a_million_random_steps_stay_finite(env_id, kwargs):
    n, steps = 1000, 1000
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    ends, collisions = random_rollout_counts(envs, steps)
    assert n * steps == 1_000_000 and ends > 0 and collisions > 0


@pytest.mark.parametrize("options", [{}, {"velocity": [0.1, 0.0, 0.2]}, {"pose": [0.0, 0.0, 0.5]}])
def test_navigation_resets_rows_together_as_row_by_row(options):
    """The batched reset (one compiled call for every row's scenario) gives reset_row's layouts, goals,
    sensor seeds and start states bit for bit, and leaves each generator where reset_row does, including
    rows whose layouts need the second batch of uniforms (18 obstacles use up 256 now and then)."""
    from omni3_gym.params import RobotParams
    from omni3_gym.tasks.navigation import UNIFORMS, Navigation

    task = Navigation(RobotParams(), 0.02, num_obstacles=(18, 18))
    rows = np.random.default_rng(0).permutation(150)[:120]
    assert_resets_rows_as_row_by_row(task, rows, 150, options)
    ran_out = 0
    for k in range(len(rows)):  # rows whose first uniforms ran out: the second draw was taken
        layout = np.zeros((task.capacity, geometry.OBSTACLE_SIZE))
        status, _ = geometry.sample_scenario(
            np.random.default_rng(k).random(UNIFORMS), layout, -1, *task._layout_settings(), np.full(3, np.nan),
            np.full(2, np.nan), np.zeros(3), np.zeros(2), *task._reachability,
        )  # fmt: skip
        ran_out += status == geometry.OUT_OF_UNIFORMS
    assert ran_out >= 1
