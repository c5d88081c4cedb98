"""Delays are exact: k steps of action delay replay the undelayed env under actions shifted by k."""

import math

import gymnasium as gym
import numpy as np
import pytest

from tests.support.trees import assert_identical


def run(env_id, actions, seed=0, **kwargs):
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    poses, observations = [info["pose"]], [obs]
    for a in actions:
        obs, _, _, _, info = env.step(a)
        poses.append(info["pose"])
        observations.append(obs)
    return np.array(poses), observations


@pytest.mark.parametrize("actuator", ["ideal", "body_velocity"])
@pytest.mark.parametrize("k", [1, 3])
def test_action_delay_of_k_steps_is_the_actions_shifted_by_k(k, actuator):
    actions = np.random.default_rng(k).uniform(-1, 1, (60, 3)).astype(np.float32)
    shifted = np.concatenate([np.zeros((k, 3), np.float32), actions[:-k]])
    delayed, _ = run("Omni3PathFollowing-v0", actions, action_delay=k, actuator=actuator)
    reference, _ = run("Omni3PathFollowing-v0", shifted, actuator=actuator)
    np.testing.assert_array_equal(delayed, reference)
    assert not np.array_equal(delayed, run("Omni3PathFollowing-v0", actions, actuator=actuator)[0])


@pytest.mark.parametrize("env_id", ["Omni3GoToPose-v0", "Omni3PathFollowing-v0", "Omni3GoToPoseGoal-v0"])
@pytest.mark.parametrize("k", [1, 2])
def test_observation_delay_of_k_steps_returns_the_observation_of_k_steps_earlier(env_id, k):
    actions = np.random.default_rng(0).uniform(-1, 1, (40, 3)).astype(np.float32)
    poses_d, obs_d = run(env_id, actions, observation_delay=k)
    poses, obs = run(env_id, actions)
    np.testing.assert_array_equal(poses_d, poses)  # what the robot does is unchanged
    for t in range(len(obs)):
        if isinstance(obs[t], dict):  # the achieved goal is the true pose (the reward's), never delayed
            assert_identical(obs_d[t]["observation"], obs[max(t - k, 0)]["observation"])
            assert_identical(obs_d[t]["achieved_goal"], obs[t]["achieved_goal"])
        else:
            assert_identical(obs_d[t], obs[max(t - k, 0)])


def test_delays_randomised_per_episode_are_whole_steps_in_range():
    envs = gym.make_vec(
        "Omni3GoToPose-v0", num_envs=64, vectorization_mode="vector_entry_point",
        randomize={"action_delay": {"range": (0, 3)}, "observation_delay": {"range": (1, 2)}},
    )  # fmt: skip
    envs.reset(seed=0)
    drawn = envs.unwrapped.drawn_parameters
    assert set(np.unique(drawn["action_delay"])) == {0.0, 1.0, 2.0, 3.0}
    assert set(np.unique(drawn["observation_delay"])) == {1.0, 2.0}
    assert envs.unwrapped.batch.action_ring.shape[1] == 4


def test_bad_delays_are_named():
    with pytest.raises(ValueError, match="LatencyParams.action_delay must be a whole number of steps"):
        gym.make("Omni3GoToPose-v0", action_delay=1.5)
    with pytest.raises(ValueError, match="LatencyParams.observation_delay must be >= 0"):
        gym.make("Omni3GoToPose-v0", observation_delay=-1)
    with pytest.raises(ValueError, match=r"randomize\['action_delay'\] draws whole numbers"):
        gym.make("Omni3GoToPose-v0", randomize={"action_delay": {"scale": (1, 2)}})
    # a range where a number of steps belongs: the message says how to draw it per episode
    with pytest.raises(TypeError, match=r"to draw it per episode pass randomize=\{'observation_delay': \{'range'"):
        gym.make("Omni3GoToPose-v0", observation_delay=(1, 2))


def test_a_delay_as_long_as_the_episode_is_an_error_and_one_step_shorter_is_not():
    """A delay of the episode's length (given, or the most ``randomize`` draws) would leave no action acting, or no
    measurement arriving, before the episode ends; without a time limit (math.inf) any delay is allowed."""
    gym.make("Omni3GoToPose-v0", action_delay=499, observation_delay=499)  # 10 s of 20 ms steps: 500 steps
    refused = (
        r"^action_delay = 500 steps, not shorter than the episode \(500 steps of 0.02 s, time_limit=10 s\): no action "
        r"would reach the wheels before it ends$"
    )
    with pytest.raises(ValueError, match=refused):
        gym.make("Omni3GoToPose-v0", action_delay=500)
    with pytest.raises(ValueError, match=r"^observation_delay = 1000000000 steps, .* no measurement would reach"):
        gym.make("Omni3GoToPose-v0", observation_delay=10**9)
    drawn = r"^randomize\['action_delay'\] reaches 100 steps, not shorter than the episode \(100 steps of 0.04 s"
    with pytest.raises(ValueError, match=drawn):
        gym.make("Omni3GoToPose-v0", dt=0.04, time_limit=4.0, randomize={"action_delay": {"range": (1, 100)}})
    shorter = {"max_episode_steps": 100, "action_delay": 200}
    vector = r"^action_delay = 200 steps, not shorter than the episode \(100 steps of 0.02 s, max_episode_steps\)"
    with pytest.raises(ValueError, match=vector):  # the native vector env's own episode limit
        gym.make_vec("Omni3GoToPose-v0", 2, vectorization_mode="vector_entry_point", **shorter)
    env = gym.make("Omni3GoToPose-v0", action_delay=600, time_limit=math.inf)
    env.reset(seed=0)
    env.step(env.action_space.sample())
