"""The computed-torque baseline: it reaches every goal and follows paths within a centimetre."""

import gymnasium as gym
import numpy as np
import pytest

from omni3_gym import RobotParams
from omni3_gym.baselines.controllers import BaselinePolicy, PoseGains, go_to_pose_torque, torques_for
from omni3_gym.envs.vector import make_vector_env
from omni3_gym.experiment.evaluation import baseline_act, run_scenarios, summarize
from omni3_gym.reference.dynamics import forward_dynamics


def test_baseline_reaches_every_goal_of_fifty_scenarios():
    episodes = run_scenarios("Omni3GoToPose-v0", baseline_act, 50)
    assert all(e["success"] for e in episodes), [e["scenario"] for e in episodes if not e["success"]]


@pytest.mark.parametrize("family", ["circle", "figure_eight"])
def test_baseline_follows_paths_at_0_3_m_s_within_a_centimetre(family):
    episodes = run_scenarios("Omni3PathFollowing-v0", baseline_act, 8, options={"path": family, "speed": 0.3})
    summary = summarize(episodes)
    assert summary["success_rate"] == 1.0
    assert summary["cross_track_rms"]["max"] <= 0.01


def test_torques_respect_the_limit_and_keep_their_direction():
    p = RobotParams()
    pose = np.zeros((1, 3))
    velocity = np.zeros((1, 3))
    huge = np.array([[50.0, 0.0, 0.0]])
    torque = torques_for(p.replace(friction="none"), pose, velocity, huge, velocity)
    assert np.max(np.abs(torque)) == pytest.approx(p.tau_max)
    acc = forward_dynamics(p.replace(friction="none"), pose, velocity, torque)
    assert acc[0, 1] == pytest.approx(0.0, abs=1e-12) and acc[0, 0] > 0


def test_computed_torque_produces_the_desired_acceleration_below_the_limit():
    """Without friction and below the torque limit, the model gives back the PD law's acceleration."""
    p = RobotParams(friction="none")
    state = np.zeros((1, 9))
    state[0, 3:6] = [0.1, -0.05, 0.2]
    goal = np.array([[0.02, 0.01, 0.01]])
    torque = go_to_pose_torque(p, state, goal)
    assert np.max(np.abs(torque)) < p.tau_max
    acc = forward_dynamics(p, state[:, :3], state[:, 3:6], torque)
    kp, kd = 6.0, 4.0
    np.testing.assert_allclose(acc[0, :2], kd * (kp / kd * goal[0, :2] - state[0, 3:5]), rtol=1e-10)


def test_baseline_policy_acts_like_a_policy():
    env = gym.make("Omni3GoToPose-v0")
    obs, _ = env.reset(seed=0)
    action, state = BaselinePolicy(env).predict(obs)
    assert action.shape == (3,) and action.dtype == np.float32 and state is None
    assert np.all(np.abs(action) <= 1.0 + 1e-6)
    venv = gym.make_vec("Omni3GoToPose-v0", num_envs=4, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=0)
    actions, _ = BaselinePolicy(venv).predict(obs)
    assert actions.shape == (4, 3)


def test_baseline_gains_are_checked_and_may_be_given_as_mappings():
    envs = make_vector_env("Omni3GoToPose-v0", 2)
    obs, _ = envs.reset(seed=0)
    policy = BaselinePolicy(envs, pose_gains={"kp": 3.0})
    assert policy.pose_gains == PoseGains(kp=3.0)
    assert policy.predict(obs)[0].shape == (2, 3)
    for kwargs, error, message in [
        ({"pose_gains": "fast"}, TypeError, "pose_gains must be a PoseGains or a mapping of its fields, got str"),
        ({"pose_gains": {"gain": 1.0}}, TypeError, r"unknown pose_gains field\(s\) \['gain'\]"),
        ({"pose_gains": {"kd": 0.0}}, ValueError, "PoseGains.kd must be > 0"),
        ({"path_gains": {"kp": -1.0}}, ValueError, "PathGains.kp must be >= 0"),
        ({"path_gains": {"curvature_window": 1.5}}, ValueError, "PathGains.curvature_window must be a whole number"),
        ({"path_velocity_gains": {"k": float("nan")}}, ValueError, "PathVelocityGains.k must be finite"),
    ]:
        with pytest.raises(error, match=message):
            BaselinePolicy(envs, **kwargs)
