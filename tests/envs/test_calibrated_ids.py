"""The ``...Realistic-v1`` ids: the calibrated Robotino, stepped fast, its robots drawn around every surface."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import omni3_gym
from omni3_gym.real import presets
from omni3_gym.registration import CALIBRATED_ACTION_HISTORY
from tests.support.rollouts import random_rollout_counts


def test_every_task_has_a_calibrated_id_on_the_fast_model():
    assert len(omni3_gym.CALIBRATED_IDS) == 5
    for env_id in omni3_gym.CALIBRATED_IDS:
        env = gym.make(env_id).unwrapped
        simulator = env.config.simulator
        assert (simulator.integrator, simulator.substeps, simulator.params.contact) == ("multirate", 2, "slip")
        assert simulator.params == presets.ROBOTINO_GRAY.robot and simulator.drive.name == "body_velocity"
        assert env.config.action_history == CALIBRATED_ACTION_HISTORY
        low, high = env.config.randomization.distributions["action_delay"].bounds(0.0)
        assert (low, high) == (
            5,
            7,
        ) and CALIBRATED_ACTION_HISTORY == high + env.config.parameters.latency.observation_delay


@pytest.mark.slow
@pytest.mark.parametrize("env_id", omni3_gym.CALIBRATED_IDS)
def test_a_million_random_steps_stay_finite(env_id):
    envs = gym.make_vec(env_id, num_envs=1000, vectorization_mode="vector_entry_point")
    ends, _ = random_rollout_counts(envs, 1000)
    assert ends > 0


def _ground_speed_ratios(env_id: str, episodes: int, **kwargs) -> np.ndarray:
    """Each episode's robot driven straight ahead at 0.3 m/s for 3 s from rest, towards a goal it does not reach:
    its speed over the ground in the last second over the command's."""
    envs = gym.make_vec(env_id, num_envs=episodes, vectorization_mode="vector_entry_point", time_limit=10.0, **kwargs)
    envs.reset(seed=0, options={"pose": [-1.5, 0.0, 0.0], "velocity": [0.0, 0.0, 0.0], "goal": [1.9, 0.0, 0.0]})
    straight = np.tile(np.array([0.3 / 0.8, 0.0, 0.0], dtype=np.float32), (episodes, 1))
    batch = envs.unwrapped.batch
    for _ in range(100):
        envs.step(straight)
    start = batch.state[:, :2].copy()
    for _ in range(50):
        envs.step(straight)
    return np.hypot(*(batch.state[:, :2] - start).T) / (0.3 * 1.0)


def test_straight_runs_spread_over_episodes_as_the_surfaces_do():
    """Driven straight at 0.3 m/s the calibrated robots move at 0.63x (gray), 0.35x (green) and 0.87x (table) of
    the command, and the v1 robots of 400 episodes from below green's to above the table's."""
    env_id = "Omni3GoToPoseRealistic-v1"
    surfaces = {
        name: _ground_speed_ratios(env_id, 1, calibrated=name, randomize=None)[0] for name in presets.CALIBRATED
    }
    assert surfaces["robotino_green"] < surfaces["robotino_gray"] < surfaces["robotino_table"]
    np.testing.assert_allclose(
        [surfaces[name] for name in ("robotino_gray", "robotino_green", "robotino_table")],
        [0.63, 0.35, 0.87],
        atol=0.05,
    )
    ratios = _ground_speed_ratios(env_id, 400)
    assert ratios.min() < surfaces["robotino_green"] and ratios.max() > surfaces["robotino_table"]
    between = np.mean((ratios > surfaces["robotino_green"]) & (ratios < surfaces["robotino_table"]))
    assert between > 0.5  # most robots lie between the surfaces, not at the ends
    v0 = _ground_speed_ratios("Omni3GoToPoseRealistic-v0", 100)
    assert np.all(np.abs(v0 - 1.0) < 0.05)  # the v0 robots do not slip: 1.00x, whatever the draw


def test_a_calibrated_robot_by_name_and_what_clashes_with_it():
    env = gym.make("Omni3GoToPose-v0", calibrated="robotino_table", fidelity="reference", actuator="body_velocity")
    simulator = env.unwrapped.config.simulator
    assert simulator.params == presets.ROBOTINO_TABLE.robot and simulator.integrator == "semi_implicit_euler"
    with pytest.raises(ValueError, match=r"calibrated='robotino_gray' sets the robot.*\['substeps'\] beside it"):
        gym.make("Omni3GoToPoseRealistic-v1", substeps=4)
    with pytest.raises(ValueError, match="fidelity='reference' chooses how a calibrated robot is stepped"):
        gym.make("Omni3GoToPose-v0", fidelity="reference")
    with pytest.raises(ValueError, match="unknown calibrated preset 'robotino_ice'"):
        gym.make("Omni3GoToPoseRealistic-v1", calibrated="robotino_ice")
    with pytest.raises(ValueError, match="action_history must be a whole number of actions >= 0, got -1"):
        gym.make("Omni3GoToPoseRealistic-v1", action_history=-1)
    torque = gym.make("Omni3GoToPose-v0", calibrated="robotino_green")  # the ideal drive reads no motor or loop
    assert torque.unwrapped.config.simulator.drive.name == "ideal"


def test_the_baseline_controller_reaches_the_goal_on_the_nominal_v1_robot():
    from omni3_gym.experiment.evaluation import baseline_act, run_scenarios, summarize

    episodes = run_scenarios("Omni3GoToPoseRealistic-v1", baseline_act, 20, {"randomize": None})
    assert summarize(episodes)["success_rate"] == 1.0
