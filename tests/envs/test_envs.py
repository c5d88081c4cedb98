"""Every registered environment against Gymnasium's and SB3's checks, and against the physics core."""

import copy
import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import omni3_gym
from omni3_gym import ENV_IDS, IDEAL_IDS, Simulator, make_state
from tests.support.rollouts import random_rollout_counts
from tests.support.trees import assert_identical as assert_same


def rollout(env, actions, seed):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for a in actions:
        step = env.step(a)
        out.append(step)
        if step[2] or step[3]:
            out.append((*env.reset(), None, None, None))
    return out


def random_actions(n, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, size=(n, 3)).astype(np.float32)


def test_all_ids_are_registered():
    assert set(IDEAL_IDS) == {
        "Omni3GoToPose-v0",
        "Omni3PathFollowing-v0",
        "Omni3GoToPoseGoal-v0",
        "Omni3Navigation-v0",
        "Omni3NavigationGoal-v0",
    }
    assert set(ENV_IDS) == set(IDEAL_IDS) | {
        name.replace("-v0", f"Realistic-v{version}") for name in IDEAL_IDS for version in (0, 1)
    }
    for env_id in ENV_IDS:
        assert env_id in gym.registry


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env_passes_without_warnings(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=False)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env_passes_without_warnings(env_id):
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id)
    if hasattr(env.unwrapped, "compute_reward"):
        env = env.unwrapped  # SB3's checker calls env.compute_reward, which Gymnasium wrappers do not forward
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_actions_same_everything(env_id):
    actions = random_actions(400)
    a = rollout(gym.make(env_id), actions, seed=3)
    b = rollout(gym.make(env_id), actions, seed=3)
    assert_same(a, b)
    c = rollout(gym.make(env_id), actions, seed=4)
    assert not np.array_equal(
        np.asarray(c[0][0] if not isinstance(c[0][0], dict) else c[0][0]["desired_goal"]),
        np.asarray(a[0][0] if not isinstance(a[0][0], dict) else a[0][0]["desired_goal"]),
    )


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_deepcopy_and_pickle_continue_identically(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=5)
    actions = random_actions(50, seed=1)
    for a in actions[:20]:
        env.step(a)
    env.render()  # a renderer exists and must not travel
    clones = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    rest = [[env.step(a) for a in actions[20:]]]
    for clone in clones:
        rest.append([clone.step(a) for a in actions[20:]])
    for other in rest[1:]:
        assert_same(rest[0], other)
    assert clones[1].render().shape == (512, 512, 3)


@pytest.mark.parametrize("env_id", IDEAL_IDS)
def test_env_adds_nothing_to_the_dynamics(env_id):
    """Stepping from a fixed pose and velocity reproduces the simulator to the last bit."""
    env = gym.make(env_id).unwrapped
    pose, velocity = np.array([0.2, -0.1, 0.4]), np.array([0.1, 0.05, -0.3])
    env.reset(seed=0, options={"pose": pose, "velocity": velocity})
    actions = random_actions(200, seed=2) * 1.3  # some beyond [-1, 1]: clipped
    sim = Simulator()
    state = make_state(pose, velocity)
    for a in actions:
        _, _, terminated, _, info = env.step(a)
        torque = sim.params.tau_max * np.clip(a.astype(np.float64), -1, 1)
        state = sim.step(state, torque)
        np.testing.assert_array_equal(env.state, state)
        np.testing.assert_array_equal(info["wheel_torque"], torque)
        np.testing.assert_array_equal(info["pose"], state[:3])
        np.testing.assert_array_equal(info["velocity"], state[3:6])
        np.testing.assert_allclose(info["wheel_speed"], sim.wheel_speeds(state), rtol=1e-15, atol=1e-15)
        if terminated:
            break


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_info_carries_every_documented_key(env_id):
    env = gym.make(env_id)
    _, info = env.reset(seed=0)
    _, reward, _, _, info = env.step(env.action_space.sample())
    for key in ("pose", "velocity", "wheel_speed", "wheel_torque", "is_success"):
        assert key in info
    task = env.unwrapped.task
    terms = [info[f"reward_{name}"] for name in task.term_names]
    assert reward == pytest.approx(sum(terms), abs=1e-12)
    for name in task.error_names:
        assert np.isfinite(info[name])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_bad_actions_are_named(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action\[1\] \(wheel 2\) is not finite: nan"):
        env.step(np.array([0.0, np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match=r"action must have shape \(3,\)"):
        env.step(np.zeros(2))


def test_bad_arguments_are_named():
    with pytest.raises(TypeError, match=r"unknown argument\(s\) \['arena'\]"):
        gym.make("Omni3GoToPose-v0", arena=3.0)
    with pytest.raises(ValueError, match="dt must be"):
        gym.make("Omni3GoToPose-v0", dt=-0.01)
    with pytest.raises(ValueError, match="arena_size must be"):
        gym.make("Omni3GoToPose-v0", arena_size=0)
    with pytest.raises(ValueError, match="unknown reward weight 'speed'"):
        gym.make("Omni3GoToPose-v0", reward_weights={"speed": 1.0})
    with pytest.raises(ValueError, match="RobotParams.m2"):
        gym.make("Omni3GoToPose-v0", robot={"m2": -1.0})
    with pytest.raises(ValueError, match="render_mode must be one of"):
        omni3_gym.envs.GoToPoseEnv(render_mode="ascii")
    with pytest.raises(ValueError, match="unknown path family 'spiral'"):
        gym.make("Omni3PathFollowing-v0", path_families=["spiral"])
    env = gym.make("Omni3GoToPose-v0")
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['target'\]"):
        env.reset(options={"target": [0, 0, 0]})
    with pytest.raises(ValueError, match=r"options\['goal'\]\[1\] must be a finite real number, got nan"):
        env.reset(options={"goal": [0, np.nan, 0]})
    with pytest.raises(ValueError, match="outside the arena"):
        env.reset(options={"goal": [5.0, 0, 0]})


@pytest.mark.parametrize(
    ("env_id", "options", "message"),
    [
        (
            "Omni3GoToPose-v0",
            {"velocity": [1e200, 0, 0]},
            r"options\['velocity'\]\[0\] = 1e\+200 is beyond its bound of ±10",
        ),
        (
            "Omni3GoToPose-v0",
            {"velocity": [0, 0, 60.0]},
            r"options\['velocity'\]\[2\] = 60.0 is beyond its bound of ±50",
        ),
        ("Omni3GoToPose-v0", {"goal": "abc"}, r"options\['goal'\] must be a sequence of 3 numbers, got 'abc'"),
        ("Omni3GoToPose-v0", {"pose": [0, 0]}, r"options\['pose'\] must be a sequence of 3 numbers"),
        ("Omni3GoToPose-v0", {"pose": [True, 0, 0]}, r"options\['pose'\]\[0\] must be a finite real number, got True"),
        ("Omni3GoToPose-v0", {"pose": [0, 1j, 0]}, r"options\['pose'\]\[1\] must be a finite real number, got 1j"),
        ("Omni3GoToPose-v0", {"pose": [0, 0, 1e6]}, r"options\['pose'\]\[2\] = 1000000.0 is beyond its bound of ±100"),
        ("Omni3GoToPose-v0", [("pose", [0, 0, 0])], r"reset options must be a mapping .* got list"),
        (
            "Omni3PathFollowing-v0",
            {"pose": [500.0, 0, 0]},
            r"options\['pose'\]\[0\] = 500.0 is beyond its bound of ±100",
        ),
        ("Omni3PathFollowing-v0", {"speed": 50.0}, r"options\['speed'\] = 50.0 m/s is beyond its bound of 10 m/s"),
        ("Omni3PathFollowing-v0", {"speed": "fast"}, r"options\['speed'\] must be a finite number > 0, got 'fast'"),
    ],
)
def test_reset_options_are_checked_and_the_error_names_the_key(env_id, options, message):
    env = gym.make(env_id)
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)
    obs, _ = env.reset(seed=0, options={"velocity": [9.9, -9.9, 49.0]})  # within the bounds: accepted, finite
    assert np.all(np.isfinite(obs))


def test_robot_argument_takes_params_mapping_and_preset():
    a = gym.make("Omni3GoToPose-v0", robot=omni3_gym.HOBBY_BASE).unwrapped
    b = gym.make("Omni3GoToPose-v0", robot="hobby").unwrapped
    c = gym.make("Omni3GoToPose-v0", robot=omni3_gym.HOBBY_BASE.as_dict()).unwrapped
    assert a.params == b.params == c.params == omni3_gym.HOBBY_BASE


def test_render_fps_follows_dt():
    env = gym.make("Omni3GoToPose-v0", dt=0.05)
    assert env.unwrapped.metadata["render_fps"] == pytest.approx(20.0)
    assert gym.make("Omni3GoToPose-v0").unwrapped.metadata["render_fps"] == pytest.approx(50.0)


@pytest.mark.slow
def test_random_policy_million_steps_stay_finite():
    rng = np.random.default_rng(0)
    total = 0
    per_id = 1_000_000 // len(ENV_IDS) + 1
    for env_id in ENV_IDS:
        env = gym.make(env_id)
        env.reset(seed=0)
        actions = rng.uniform(-1, 1, size=(per_id, 3)).astype(np.float32)
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(a)
            if isinstance(obs, dict):
                obs = obs["observation"]
            if not (np.isfinite(reward) and np.isfinite(obs).all()):
                raise AssertionError(f"{env_id}: non-finite output at step {total}")
            if terminated or truncated:
                env.reset()
            total += 1
    assert total >= 1_000_000


EVERY_OPTION = {
    "odometry": True,
    "motor": {"inductance": 8.9e-3, "viscous_friction": 1e-5, "coulomb_friction": 2e-3},
    "substeps": 4,
    "noise": {
        "position_std": 2e-4, "heading_std": 3e-3, "velocity_std": 2e-3, "yaw_rate_std": 1e-2, "wheel_speed_std": 0.05,
        "position_bias": 1e-3, "heading_bias": 1e-3, "velocity_bias": 1e-3, "yaw_rate_bias": 1e-3,
        "wheel_speed_bias": 1e-2, "gyro_std": 0.01, "gyro_bias": 0.002, "encoder_ticks": 32000,
    },
    "randomize": {
        "m2": {"scale": (0.9, 1.5)}, "f2": {"log_scale": (0.5, 2.0)}, "supply_voltage": {"range": (22.0, 25.5)},
        "action_delay": {"range": (0, 3)}, "observation_delay": {"range": (0, 2)},
        "position_std": {"range": (0.0, 1e-3)},
    },
}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("env_id", omni3_gym.REALISTIC_IDS)
def test_realistic_ids_with_every_option_run_a_million_random_steps_finite(env_id):
    n, steps = 1000, 1000
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **EVERY_OPTION)
    ends, _ = random_rollout_counts(envs, steps)
    assert n * steps == 1_000_000 and ends > 0


@pytest.mark.parametrize(
    ("env_id", "seconds"),
    [
        ("Omni3GoToPose-v0", 10.0),
        ("Omni3PathFollowing-v0", 60.0),
        ("Omni3GoToPoseGoal-v0", 4.0),
        ("Omni3Navigation-v0", 20.0),
        ("Omni3NavigationGoal-v0", 10.0),
    ],
)
@pytest.mark.parametrize("dt", [0.02, 0.05])
def test_time_limits_are_in_seconds_whatever_dt(env_id, seconds, dt):
    env = gym.make(env_id, dt=dt, substeps=max(1, round(dt / 0.01)))
    assert env.unwrapped.dt == dt and env.unwrapped.time_limit == seconds
    assert env.unwrapped.max_episode_steps == round(seconds / dt)
    # no step-counted TimeLimit from the registration; the env's spec gives its own limit, for wrappers that read it
    assert gym.spec(env_id).max_episode_steps is None and not isinstance(env, gym.wrappers.TimeLimit)
    assert env.spec.max_episode_steps == round(seconds / dt)
    timed = gym.wrappers.TimeAwareObservation(env, flatten=False, normalize_time=True)  # it reads that limit
    timed.reset(seed=0)
    for _ in range(round(seconds / dt)):
        obs, _, terminated, truncated, _ = timed.step(np.zeros(3, dtype=np.float32))
        if terminated or truncated:
            break
    assert truncated and not terminated and obs["time"][0] == 1.0  # 1 at the env's own truncation, at rest
    vec = gym.make_vec(
        env_id, num_envs=2, vectorization_mode="vector_entry_point", dt=dt, substeps=max(1, round(dt / 0.01))
    )
    assert vec.max_episode_steps == round(seconds / dt)


def _steps_to_truncation(env, limit=10_000):
    env.reset(seed=0)
    for k in range(1, limit + 1):
        _, _, terminated, truncated, _ = env.step(np.zeros(3, dtype=np.float32))
        assert not terminated
        if truncated:
            return k
    return None


def test_the_env_truncates_after_its_time_limit_and_max_episode_steps_caps_it():
    # goal-conditioned: never terminated, so only the limits end an episode
    assert _steps_to_truncation(gym.make("Omni3GoToPoseGoal-v0", dt=0.04, substeps=4)) == 100  # 4 s
    assert _steps_to_truncation(gym.make("Omni3GoToPoseGoal-v0", max_episode_steps=30)) == 30  # the earlier
    assert _steps_to_truncation(gym.make("Omni3GoToPoseGoal-v0", max_episode_steps=900)) == 200
    env = gym.make("Omni3GoToPoseGoal-v0", time_limit=math.inf, max_episode_steps=900)
    assert _steps_to_truncation(env) == 900
    assert _steps_to_truncation(gym.make("Omni3GoToPoseGoal-v0", time_limit=0.5)) == 25
    vec = gym.make_vec(
        "Omni3GoToPoseGoal-v0", num_envs=3, vectorization_mode="vector_entry_point", max_episode_steps=900
    )
    assert vec.max_episode_steps == 200
    with pytest.raises(ValueError, match=r"time_limit must be a number of seconds > 0 \(math.inf for none\), got 0"):
        gym.make("Omni3GoToPose-v0", time_limit=0)


@pytest.mark.parametrize(
    ("action", "dtype"),
    [([True, False, True], "bool"), ([0.1 + 1j, 0, 0], "complex128"), (["0.1", "0", "0"], "<U3")],
)
def test_actions_that_are_not_real_numbers_are_refused(action, dtype):
    env = gym.make("Omni3GoToPose-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=f"action must hold real numbers \\(float\\), got dtype {dtype}"):
        env.unwrapped.step(np.array(action))


def test_path_families_takes_one_family_as_a_string():
    env = gym.make("Omni3PathFollowing-v0", path_families="circle")
    assert env.unwrapped.task.path_families == ("circle",)
    with pytest.raises(ValueError, match="unknown path family 'spiral'"):
        gym.make("Omni3PathFollowing-v0", path_families="spiral")
