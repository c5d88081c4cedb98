"""The SB3 VecEnv: DummyVecEnv's behaviour, same numbers as the native vector env, and training runs."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env

from omni3_gym import ENV_IDS
from omni3_gym.sb3 import Omni3SB3VecEnv, make_sb3_vec_env
from tests.support.trees import assert_identical as same

N = 6
KWARGS = {"max_episode_steps": 60}


def flat(obs):
    if isinstance(obs, dict):
        return np.concatenate([obs["observation"], obs["desired_goal"]], axis=-1)
    return obs


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_vec_env_equals_dummy_vec_env(env_id):
    ours = make_sb3_vec_env(env_id, N, seed=11, env_kwargs=KWARGS, monitor=False)
    dummy = make_vec_env(env_id, n_envs=N, seed=11, env_kwargs=KWARGS)
    same(ours.reset(), dummy.reset())
    rng = np.random.default_rng(1)
    dones_seen = 0
    for _ in range(500):
        actions = rng.uniform(-1, 1, size=(N, 3)).astype(np.float32)
        obs, rew, done, infos = ours.step(actions)
        obs_d, rew_d, done_d, infos_d = dummy.step(actions)
        same(obs, obs_d)
        np.testing.assert_array_equal(rew, rew_d)
        assert rew.dtype == rew_d.dtype
        np.testing.assert_array_equal(done, done_d)
        for i in np.flatnonzero(done):
            same(infos[i]["terminal_observation"], infos_d[i]["terminal_observation"])
            assert infos[i]["TimeLimit.truncated"] == infos_d[i]["TimeLimit.truncated"]
            assert infos[i]["is_success"] == infos_d[i]["is_success"]
        dones_seen += int(done.sum())
    assert dones_seen >= 2 * N


def test_env_kwargs_that_are_not_a_mapping_are_named():
    with pytest.raises(TypeError, match="env_kwargs must be a mapping of the env's arguments, got list"):
        make_sb3_vec_env("Omni3GoToPose-v0", 2, env_kwargs=[("dt", 0.02)])


def test_a_step_before_reset_is_refused_as_by_dummy_vec_env():
    actions = np.zeros((2, 3), dtype=np.float32)
    with pytest.raises(RuntimeError, match="needs reset"):  # SB3's Monitor, before Gymnasium's ResetNeeded
        make_vec_env("Omni3GoToPose-v0", n_envs=2).step(actions)
    for monitor in (False, True):
        with pytest.raises(gym.error.ResetNeeded, match=r"step\(\) before reset\(\)"):
            make_sb3_vec_env("Omni3GoToPose-v0", 2, monitor=monitor).step(actions)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_vec_env_plays_the_native_vector_env_episodes(env_id):
    """Under a policy of the observation, both play the same episodes; NEXT_STEP only shifts them in time."""
    ours = make_sb3_vec_env(env_id, N, seed=21, env_kwargs=KWARGS, monitor=False)
    native = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", **KWARGS)
    weights = np.random.default_rng(2).normal(scale=0.5, size=(flat(ours.reset()).shape[1], 3))
    ours.seed(21)

    def policy(obs):
        return np.tanh(flat(obs) @ weights).astype(np.float32)

    episodes_ours: list[list[list[float]]] = [[[]] for _ in range(N)]
    episodes_native: list[list[list[float]]] = [[[]] for _ in range(N)]
    obs = ours.reset()
    obs_n, _ = native.reset(seed=21)
    resetting = np.zeros(N, dtype=bool)
    for _ in range(500):
        obs, rew, done, _ = ours.step(policy(obs))
        for i in range(N):
            episodes_ours[i][-1].append(float(rew[i]))
            if done[i]:
                episodes_ours[i].append([])
        obs_n, rew_n, term, trunc, _ = native.step(policy(obs_n))
        for i in range(N):
            if not resetting[i]:
                episodes_native[i][-1].append(float(np.float32(rew_n[i])))
                if term[i] or trunc[i]:
                    episodes_native[i].append([])
        resetting = term | trunc
    for i in range(N):
        complete = min(len(episodes_ours[i]), len(episodes_native[i])) - 1
        assert complete >= 2
        assert episodes_ours[i][:complete] == episodes_native[i][:complete]


def test_seed_then_reset_matches_single_envs():
    venv = make_sb3_vec_env("Omni3GoToPose-v0", 3, seed=5, monitor=False)
    obs = venv.reset()
    for i in range(3):
        o, _ = gym.make("Omni3GoToPose-v0").reset(seed=5 + i)
        np.testing.assert_array_equal(obs[i], o)


def test_env_method_get_attr_and_info_keys():
    venv = make_sb3_vec_env("Omni3GoToPoseGoal-v0", 4, seed=0, info_keys=("position_error", "pose"))
    obs = venv.reset()
    rewards = venv.env_method("compute_reward", obs["achieved_goal"], obs["desired_goal"], [{}] * 4, indices=[0])
    assert len(rewards) == 1 and rewards[0].shape == (4,)
    assert venv.get_attr("render_mode") == [None] * 4
    _, _, _, infos = venv.step(np.zeros((4, 3), dtype=np.float32))
    assert set(infos[0]) >= {"is_success", "TimeLimit.truncated", "position_error", "pose"}
    single = gym.make("Omni3GoToPoseGoal-v0")
    for i in range(4):  # what the single env seeded 0 + i holds, of the same Python types
        single.reset(seed=i)
        info = single.step(np.zeros(3, dtype=np.float32))[4]
        assert type(infos[i]["position_error"]) is float and infos[i]["position_error"] == info["position_error"]
        assert type(infos[i]["is_success"]) is bool and infos[i]["is_success"] == info["is_success"]
        assert infos[i]["TimeLimit.truncated"] is False
        np.testing.assert_array_equal(infos[i]["pose"], info["pose"], strict=True)
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 4
    with pytest.raises(ValueError, match=r"unknown info key\(s\) \['nope'\]"):
        Omni3SB3VecEnv(gym.make_vec("Omni3GoToPose-v0", 2, vectorization_mode="vector_entry_point"), info_keys=["nope"])
    # indices as DummyVecEnv's list takes them (a negative one from the end), and none beyond it
    assert venv.get_attr("render_mode", indices=[-1, 3]) == [None, None]
    with pytest.raises(IndexError, match=r"indices: 4 is not a sub-environment \(there are 4: 0 to 3\)"):
        venv.get_attr("render_mode", indices=[0, 4])
    with pytest.raises(IndexError, match="indices: -5 is not a sub-environment"):
        venv.env_is_wrapped(gym.Wrapper, indices=-5)
    # seeds are ints: SB3 adds the sub-env's index to them
    assert venv.seed(np.int64(3)) == [3, 4, 5, 6]
    for bad in (1.5, "3", True):
        with pytest.raises(TypeError, match="seed must be an int or None"):
            venv.seed(bad)


def test_ppo_trains_on_the_sb3_vec_env():
    from stable_baselines3 import PPO

    venv = make_sb3_vec_env("Omni3GoToPose-v0", 8, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=128, n_epochs=2, seed=0, device="cpu")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # SB3's GPU-recommendation notice for PPO on CPU
        model.learn(2048)
    assert model.num_timesteps >= 2048


def test_sac_trains_on_the_sb3_vec_env():
    from stable_baselines3 import SAC

    venv = make_sb3_vec_env("Omni3PathFollowing-v0", 4, seed=0)
    model = SAC("MlpPolicy", venv, learning_starts=200, batch_size=64, train_freq=4, seed=0, device="cpu")
    model.learn(1200)
    assert model.num_timesteps >= 1200


def test_sac_with_her_trains_on_the_goal_env():
    from stable_baselines3 import SAC, HerReplayBuffer

    venv = make_sb3_vec_env("Omni3GoToPoseGoal-v0", 2, seed=0)
    model = SAC(
        "MultiInputPolicy",
        venv,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_starts=400,
        batch_size=64,
        seed=0,
        device="cpu",
    )
    model.learn(1000)
    assert model.num_timesteps >= 1000
    assert model.replay_buffer.size() > 0
