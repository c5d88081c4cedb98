"""The native vector env against SyncVectorEnv over single envs, step for step."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from omni3_gym import ENV_IDS, REALISTIC_IDS
from omni3_gym.envs.vector import Omni3VectorEnv
from omni3_gym.physics import blocks
from tests.support.trees import assert_identical as compare

N = 6
STEPS = 500
SHORT_LIMIT = 60  # several episode boundaries within the run


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_native_vector_env_equals_sync_vector_env(env_id):
    kwargs = {"max_episode_steps": SHORT_LIMIT}
    native = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.make_vec(env_id, num_envs=N, vectorization_mode="sync", **kwargs)
    assert isinstance(native, Omni3VectorEnv)
    assert native.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert native.single_observation_space == sync.single_observation_space
    assert native.observation_space == sync.observation_space
    assert native.action_space == sync.action_space
    obs_n, info_n = native.reset(seed=42)
    obs_s, info_s = sync.reset(seed=42)
    compare(obs_n, obs_s)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(STEPS):
        actions = rng.uniform(-1.2, 1.2, size=(N, 3)).astype(np.float32)
        out_n = native.step(actions)
        out_s = sync.step(actions)
        for x, y in zip(out_n[:4], out_s[:4], strict=True):
            compare(x, y)
        # every key of the single envs' info (``RobotBatch.single_info``) against the batch's (``info_arrays``);
        # a single env's reset adds its drawn parameters, which the native env gives by ``drawn_parameters()``
        keys = set(out_s[4]) - {"parameters", "_parameters"}
        assert set(out_n[4]) == keys
        for key in keys:
            compare(out_n[4][key], out_s[4][key])
        ends += int(np.sum(out_n[2] | out_n[3]))
    assert ends >= 2 * N  # the comparison crossed episode boundaries in every sub-env


def test_next_step_autoreset_semantics():
    envs = gym.make_vec("Omni3GoToPose-v0", num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=3)
    envs.reset(seed=0)
    for _ in range(2):
        _, _, term, trunc, _ = envs.step(np.zeros((2, 3), dtype=np.float32))
        assert not trunc.any()
    obs, rew, term, trunc, _ = envs.step(np.zeros((2, 3), dtype=np.float32))
    assert trunc.all()
    obs, rew, term, trunc, info = envs.step(np.full((2, 3), np.float32(1.0)))  # ignored: this step resets
    np.testing.assert_array_equal(rew, 0.0)
    assert not term.any() and not trunc.any()
    np.testing.assert_array_equal(info["wheel_torque"], 0.0)
    np.testing.assert_array_equal(info["velocity"], 0.0)


def test_seed_s_plays_the_single_env_episodes_of_seed_s_plus_i():
    envs = gym.make_vec("Omni3PathFollowing-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=7)
    for i in range(3):
        single = gym.make("Omni3PathFollowing-v0")
        o, _ = single.reset(seed=7 + i)
        np.testing.assert_array_equal(obs[i], o)


def test_seeds_are_an_int_or_one_per_sub_env_and_anything_else_is_named():
    envs = gym.make_vec("Omni3GoToPose-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=7)
    np.testing.assert_array_equal(envs.reset(seed=np.int64(7))[0], obs)
    np.testing.assert_array_equal(envs.reset(seed=[7, 8, 9])[0], obs)
    kept = envs.reset(seed=[7, None, 9])[0]  # None: sub-env 1 draws on from its own generator
    np.testing.assert_array_equal(kept[[0, 2]], obs[[0, 2]])
    assert not np.array_equal(kept[1], obs[1])
    for bad, error, message in [
        (1.5, TypeError, r"seed must be an int, None, or a list of 3 ints .*got float 1.5"),
        ("7", TypeError, "got str '7'"),
        (True, TypeError, "got bool True"),
        ([1, 2], ValueError, "got a list of 2"),
        ([1, 2.0, 3], TypeError, r"seed\[1\] must be an int or None, got float 2.0"),
    ]:
        with pytest.raises(error, match=message):
            envs.reset(seed=bad)


def test_partial_reset_with_mask_and_options():
    envs = gym.make_vec("Omni3GoToPose-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    envs.step(np.full((3, 3), 0.5, dtype=np.float32))
    before = envs.unwrapped.batch.state.copy()
    obs2, info = envs.reset(options={"reset_mask": [False, True, False], "goal": [1.0, 1.0, 0.0]})
    state = envs.unwrapped.batch.state
    np.testing.assert_array_equal(state[[0, 2]], before[[0, 2]])
    np.testing.assert_array_equal(envs.unwrapped.batch.buffers["goal"][1], [1.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": [True]})


@pytest.mark.parametrize("env_id", REALISTIC_IDS)
def test_a_mask_of_no_rows_or_some_resets_just_those(env_id):
    """Randomised robots too: a mask of no rows changes nothing, one of some rows redraws those rows' episodes
    and parameters only (the table's derived columns of a few rows are computed row by row)."""
    envs = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    envs.step(np.full((4, 3), 0.25, dtype=np.float32))
    batch = envs.unwrapped.batch
    state, table = batch.state.copy(), batch.table.copy()
    envs.reset(options={"reset_mask": np.zeros(4, dtype=bool)})
    np.testing.assert_array_equal(batch.state, state)
    np.testing.assert_array_equal(batch.table, table)
    obs, _ = envs.reset(options={"reset_mask": np.array([True, False, True, False])})
    np.testing.assert_array_equal(batch.state[[1, 3]], state[[1, 3]])
    np.testing.assert_array_equal(batch.table[[1, 3]], table[[1, 3]])
    assert not np.array_equal(batch.table[[0, 2]], table[[0, 2]])
    assert np.all(np.isfinite(obs if not isinstance(obs, dict) else obs["observation"]))


def test_vector_errors_name_the_entry():
    envs = gym.make_vec("Omni3GoToPose-v0", num_envs=2, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    actions = np.zeros((2, 3), dtype=np.float32)
    actions[1, 0] = np.inf
    with pytest.raises(ValueError, match=r"action\[1, 0\] \(wheel 1\) is not finite"):
        envs.step(actions)
    with pytest.raises(ValueError, match=r"action must have shape \(2, 3\)"):
        envs.step(np.zeros(3))
    with pytest.raises(ValueError, match="number of environments"):
        gym.make_vec("Omni3GoToPose-v0", num_envs=0, vectorization_mode="vector_entry_point")


def test_stepping_sub_envs_that_have_no_episode_is_refused():
    """A step before the first reset would step robots at the origin toward a goal at the origin (a reward of 10
    for a success no policy made); a first reset whose mask leaves sub-envs out leaves those without an episode."""
    envs = gym.make_vec("Omni3GoToPose-v0", num_envs=3, vectorization_mode="vector_entry_point")
    actions = np.zeros((3, 3), dtype=np.float32)
    with pytest.raises(gym.error.ResetNeeded, match=r"step\(\) before reset\(\): call reset\(\) first"):
        envs.step(actions)
    envs.reset(seed=0, options={"reset_mask": [True, False, True]})
    with pytest.raises(gym.error.ResetNeeded, match=r"sub-env\(s\) \[1\] had an episode: the reset_mask"):
        envs.step(actions)
    envs.reset(seed=0, options={"reset_mask": [False, True, False]})
    _, reward, *_ = envs.step(actions)
    assert np.all(reward < 0)


def test_vector_render_draws_the_chosen_sub_env():
    import os

    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    envs = gym.make_vec(
        "Omni3GoToPose-v0", num_envs=3, vectorization_mode="vector_entry_point", render_mode="rgb_array", render_index=2
    )
    envs.reset(seed=0)
    envs.step(np.zeros((3, 3), dtype=np.float32))
    frame = envs.render()
    single = gym.make("Omni3GoToPose-v0", render_mode="rgb_array")
    single.reset(seed=2)
    single.step(np.zeros(3, dtype=np.float32))
    np.testing.assert_array_equal(frame, single.render())


def test_goal_vector_env_compute_reward_is_batched():
    envs = gym.make_vec("Omni3GoToPoseGoal-v0", num_envs=4, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    reward = envs.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], None)
    assert reward.shape == (4,)
    np.testing.assert_array_equal(envs.unwrapped.compute_reward(obs["achieved_goal"], obs["achieved_goal"], None), 0)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_two_threads_give_the_vector_env_of_one_bit_for_bit(env_id, monkeypatch):
    # the physics, the sensors and the task's scoring run in blocks of rows on two threads: every stage is
    # split, however cheap (``blocks.ALWAYS_SPLIT``); the steps with resets draw their new episodes while the
    # worker steps the other rows (``RobotBatch.step_and_reset``), which one thread does after the step
    monkeypatch.setattr(blocks, "ALWAYS_SPLIT", True)
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, size=(120, 301, 3)).astype(np.float32)
    runs = []
    for threads in (1, 2):
        envs = gym.make_vec(
            env_id, num_envs=301, vectorization_mode="vector_entry_point", num_threads=threads, max_episode_steps=50
        )
        out = [envs.reset(seed=4)[0]]
        for t, a in enumerate(actions):
            if t == 20:  # a third of the rows start again here: from then on some rows end while others go on
                out.append(envs.reset(options={"reset_mask": np.arange(301) % 3 == 0})[0])
            obs, reward, terminated, truncated, info = envs.step(a)
            out += [obs, reward, terminated, truncated, *(info[key] for key in sorted(info))]
        runs.append(out)
    for one, two in zip(*runs, strict=True):
        if isinstance(one, dict):
            for key in one:
                np.testing.assert_array_equal(one[key], two[key])
        else:
            np.testing.assert_array_equal(one, two)


def test_a_vector_env_too_large_for_the_memory_fails_before_allocating_and_says_how_much_it_needs():
    import time

    start = time.perf_counter()
    with pytest.raises(
        MemoryError, match=r"^100,000,000 environments need about [\d.]+ GiB of arrays \([\d.]+ kB each\)"
    ):
        gym.make_vec("Omni3PathFollowing-v0", 10**8, vectorization_mode="vector_entry_point")
    assert time.perf_counter() - start < 5.0  # nothing of 100 GiB was allocated


def test_num_threads_beyond_the_cores_is_refused_and_close_ends_the_pools_threads(monkeypatch):
    import os
    import threading

    from omni3_gym.physics import blocks

    cores = len(os.sched_getaffinity(0))
    with pytest.raises(ValueError, match=rf"^num_threads={cores + 1} is more than the {cores} core\(s\)"):
        gym.make("Omni3GoToPose-v0", num_threads=cores + 1)
    if cores < 2:
        pytest.skip("one core: no pool to end")
    monkeypatch.setattr(blocks, "ALWAYS_SPLIT", True)
    monkeypatch.setattr(blocks, "_POOLS", {})  # pools of the suite's earlier simulators, never closed, left aside
    monkeypatch.setattr(blocks, "_HOLDERS", {})
    before = threading.active_count()
    envs = gym.make_vec("Omni3GoToPose-v0", 256, vectorization_mode="vector_entry_point", num_threads=2)
    envs.reset(seed=0)
    envs.step(envs.action_space.sample())
    assert threading.active_count() > before  # the pool's workers
    envs.close()
    assert threading.active_count() == before


def test_set_attr_changes_the_randomisation_from_each_sub_envs_next_reset():
    """A curriculum's change of ``randomize`` between episodes, on the native vector env and on the SB3 VecEnv:
    the episodes under way keep their robots, the next resets draw from the new randomisation, exactly as an env
    made with it does, and back to None gives the nominal robot again; other settings are refused by name."""
    from omni3_gym.params import Col
    from omni3_gym.sb3 import make_sb3_vec_env

    heavier = {"m2": {"scale": (1.4, 1.6)}, "f2": {"log_scale": (0.5, 2.0)}}
    envs = gym.make_vec("Omni3GoToPose-v0", num_envs=6, vectorization_mode="vector_entry_point")
    envs.reset(seed=5)
    nominal = envs.unwrapped.batch.table.copy()
    envs.unwrapped.set_attr("randomize", heavier)
    np.testing.assert_array_equal(envs.unwrapped.batch.table, nominal)  # until the next reset
    made = gym.make_vec("Omni3GoToPose-v0", num_envs=6, vectorization_mode="vector_entry_point", randomize=heavier)
    actions = np.random.default_rng(0).uniform(-1, 1, (20, 6, 3)).astype(np.float32)
    for vec in (envs, made):
        vec.reset(seed=9)
        for a in actions:
            vec.step(a)
    np.testing.assert_array_equal(envs.unwrapped.batch.table, made.unwrapped.batch.table)
    np.testing.assert_array_equal(envs.unwrapped.batch.state, made.unwrapped.batch.state)
    m2 = envs.unwrapped.batch.table[:, Col.m2]
    assert np.all(m2 >= 1.4 * nominal[0, Col.m2]) and np.all(m2 <= 1.6 * nominal[0, Col.m2])
    envs.unwrapped.set_attr("randomize", [None] * 6)
    envs.reset(seed=1)
    np.testing.assert_array_equal(envs.unwrapped.batch.table, nominal)
    with pytest.raises(ValueError, match=r"set_attr changes \['randomize'\].*'dt' is fixed once the env is made"):
        envs.unwrapped.set_attr("dt", 0.01)
    with pytest.raises(ValueError, match="beyond the 0 this env's delay buffers were made for"):
        envs.unwrapped.set_attr("randomize", {"action_delay": {"range": (1, 2)}})
    with pytest.raises(ValueError, match="unknown randomize preset 'widest'"):
        envs.unwrapped.set_attr("randomize", "widest")
    with pytest.raises(ValueError, match="6 equal ones"):
        envs.unwrapped.set_attr("randomize", [None, "wide", None, None, None, None])
    venv = make_sb3_vec_env("Omni3GoToPose-v0", n_envs=4, seed=0)
    venv.reset()
    native = venv.unwrapped.native if hasattr(venv, "unwrapped") else venv.venv.native
    venv.set_attr("randomize", "wide")
    venv.reset()
    assert not np.array_equal(native.batch.table[:, Col.m2], np.full(4, nominal[0, Col.m2]))
    with pytest.raises(ValueError, match="'substeps' is fixed"):
        venv.set_attr("substeps", 4)
