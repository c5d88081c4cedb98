"""Sensor noise, quantisation and odometry against their configured statistics and exact cases."""

import math

import gymnasium as gym
import numba as nb
import numpy as np
import pytest
from scipy import stats

from omni3_gym import ROBOTINO
from omni3_gym.reference.kinematics import wheel_speeds
from omni3_gym.sensing import sensors as sensing

GROUPS = {  # noise field -> how to read the measured value and the true value from a step
    "position_std": lambda m, s: (m[:, 0], s[:, 0]),
    "heading_std": lambda m, s: (m[:, 2], s[:, 2]),
    "yaw_rate_std": lambda m, s: (m[:, 5], s[:, 5]),
    "wheel_speed_std": lambda m, s: (m[:, 6] / ROBOTINO.r, wheel_speeds(ROBOTINO, s[:, 2], s[:, 3:6])[:, 0]),
}


def measured_and_true(n, steps, seed=0, **kwargs):
    envs = gym.make_vec("Omni3GoToPose-v0", num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    envs.reset(seed=seed)
    batch = envs.unwrapped.batch
    rng = np.random.default_rng(seed)
    measured, true = [], []
    for _ in range(steps):
        envs.step(rng.uniform(-0.3, 0.3, (n, 3)).astype(np.float32))
        measured.append(batch.measurement.copy())
        true.append(batch.state.copy())
    return np.concatenate(measured), np.concatenate(true)


@pytest.mark.parametrize("group", sorted(GROUPS))
def test_empirical_std_is_within_5_percent_over_1e5_samples(group):
    std = {"position_std": 0.01, "heading_std": 0.02, "yaw_rate_std": 0.05, "wheel_speed_std": 0.3}[group]
    measured, true = measured_and_true(1000, 100, noise={group: std})
    m, t = GROUPS[group](measured, true)
    error = m - t
    if group == "heading_std":
        error = (error + np.pi) % (2 * np.pi) - np.pi
    assert error.size == 100_000
    assert abs(np.std(error) / std - 1.0) < 0.05
    assert abs(np.mean(error)) < 4 * std / np.sqrt(error.size)


def test_body_velocity_noise_is_added_in_the_robot_frame():
    measured, true = measured_and_true(500, 200, noise={"velocity_std": 0.02})
    theta = true[:, 2]
    c, s = np.cos(theta), np.sin(theta)
    body_m = np.stack([c * measured[:, 3] + s * measured[:, 4], -s * measured[:, 3] + c * measured[:, 4]], 1)
    body_t = np.stack([c * true[:, 3] + s * true[:, 4], -s * true[:, 3] + c * true[:, 4]], 1)
    np.testing.assert_allclose(np.std(body_m - body_t, axis=0), 0.02, rtol=0.05)


def test_bias_is_drawn_per_episode_and_held_within_it():
    measured, true = measured_and_true(2000, 5, noise={"position_bias": 0.05})
    error = (measured[:, 0] - true[:, 0]).reshape(5, 2000)
    assert np.max(np.abs(error - error[0])) < 1e-12  # constant within the episode
    assert abs(np.std(error[0]) / 0.05 - 1.0) < 0.05  # and distributed across episodes as configured


def test_encoder_quantisation_measures_tick_counts():
    ticks = 200.0
    measured, true = measured_and_true(50, 50, noise={"encoder_ticks": ticks})
    tick = 2 * np.pi / ticks
    counts = measured[50:, 6] / ROBOTINO.r * 0.02 / tick  # wheel speed x dt in ticks
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    exact = wheel_speeds(ROBOTINO, true[50:, 2], true[50:, 3:6])[:, 0]
    assert np.max(np.abs(measured[50:, 6] / ROBOTINO.r - exact)) < 2 * tick / 0.02


def test_zero_noise_measures_the_true_state_exactly():
    measured, true = measured_and_true(16, 50, noise={"position_std": 0.0}, observation_delay=0, odometry=False)
    np.testing.assert_array_equal(measured[:, :6], true[:, :6])  # no sensing: the state itself


def odometry_error(dt, torques):
    env = gym.make("Omni3GoToPose-v0", odometry=True, dt=dt, arena_size=100.0, robot={"friction": "none"}).unwrapped
    env.reset(seed=0, options={"pose": [0.3, -0.2, 0.5], "velocity": [0.1, 0.2, 0.0]})
    for torque in torques:
        for _ in range(round(0.02 / dt)):
            env.step(torque)
    return env.batch.measurement[0, :3] - env.batch.state[0, :3]


def test_odometry_without_noise_is_exact_for_translation_and_second_order_otherwise():
    rng = np.random.default_rng(0)
    translating = rng.uniform(-0.6, 0.6, (100, 3))
    translating -= translating.mean(axis=1, keepdims=True)  # wheel torques summing to zero (unclipped): no yaw
    np.testing.assert_allclose(odometry_error(0.02, translating), 0.0, atol=1e-12)
    turning = rng.uniform(-1, 1, (100, 3)).astype(np.float32)
    coarse, fine = odometry_error(0.02, turning), odometry_error(0.01, turning)
    assert np.max(np.abs(coarse)) < 1e-3
    assert np.max(np.abs(fine)) < np.max(np.abs(coarse)) / 3.5  # second order in the period


def test_odometry_drifts_with_gyro_noise_while_reward_uses_the_truth():
    env = gym.make("Omni3GoToPose-v0", odometry=True, noise={"gyro_std": 0.05, "encoder_ticks": 32000}).unwrapped
    env.reset(seed=0)
    for _ in range(200):
        _, _, terminated, _, info = env.step(np.array([0.3, -0.1, 0.2], np.float32))
    drift = info["measured_pose"] - info["pose"]
    assert 1e-4 < np.max(np.abs(drift)) < 0.5
    assert info["position_error"] == pytest.approx(np.hypot(*(env.batch.buffers["goal"][0, :2] - info["pose"][:2])))


def test_ziggurat_strips_have_equal_areas():
    # strip i (1..255) spans [0, x_i] across and [f(x_i), f(x_{i-1})] up, f(x_0) = f(0) = 1; every strip and
    # the base (its rectangle up to f(r) plus the tail beyond r) has the same area
    edges = sensing._ZIG_W * 2.0**52
    density = np.exp(-0.5 * edges[1:] ** 2)
    np.testing.assert_allclose(density, sensing._ZIG_F[1:], rtol=1e-15)
    assert edges[-1] == sensing.ZIGGURAT_R
    r = sensing.ZIGGURAT_R
    base = r * math.exp(-0.5 * r * r) + math.sqrt(0.5 * math.pi) * math.erfc(r / math.sqrt(2.0))
    strips = edges[1:] * (sensing._ZIG_F[:-1] - sensing._ZIG_F[1:])
    np.testing.assert_allclose(strips, base, rtol=1e-9)
    # the quick-accept bound of strip i is the share of its width under the strip above it
    np.testing.assert_allclose(sensing._ZIG_K[2:] / 2.0**52, edges[1:-1] / edges[2:], rtol=1e-15, atol=2.0**-52)


@nb.njit
def _draws(seed, n, chunk):
    rng_state = np.full(2, seed, dtype=np.uint64)
    out = np.empty(n)
    for k in range(0, n, chunk):
        sensing.standard_normals(rng_state, 1, out[k : k + chunk])
    return out, rng_state


def test_standard_normals_are_standard_normal_in_the_bulk_and_the_tail():
    draws, rng_state = _draws(np.uint64(12345), 1_000_000, 10)
    assert rng_state[0] == 12345  # only robot 1's stream moved
    assert stats.kstest(draws, "norm").pvalue > 1e-3
    edges = stats.norm.ppf(np.linspace(0.0, 1.0, 101)[1:-1])
    counts = np.bincount(np.searchsorted(edges, draws), minlength=100)
    assert stats.chisquare(counts).pvalue > 1e-3
    # the tail beyond the base strip's edge comes from its own sampler: as often as the normal's
    expected = math.erfc(sensing.ZIGGURAT_R / math.sqrt(2.0)) * draws.size
    tail = np.abs(draws) > sensing.ZIGGURAT_R
    assert abs(tail.sum() - expected) < 5.0 * math.sqrt(expected)
    tail_square = stats.norm.expect(lambda x: x**2, lb=sensing.ZIGGURAT_R, conditional=True)
    assert abs(np.mean(draws[tail] ** 2) - tail_square) < 0.5
    # the same seed, the same draws: a stream is all a robot's noise depends on
    np.testing.assert_array_equal(_draws(np.uint64(12345), 1000, 7)[0], draws[:1000])


def test_noise_that_would_leave_the_observation_space_is_refused_set_or_drawn():
    from omni3_gym.params import ENCODER_TICKS_LIMIT, NOISE_LIMIT, NoiseParams
    from omni3_gym.tasks.base import OBSERVATION_LIMIT

    assert NOISE_LIMIT == OBSERVATION_LIMIT / 10  # noise and bias at the limit: the bound at 7 standard deviations
    NoiseParams(position_std=NOISE_LIMIT, velocity_bias=NOISE_LIMIT, encoder_ticks=1e6)  # at the limit; ticks are not
    NoiseParams(encoder_ticks=ENCODER_TICKS_LIMIT)
    for ticks in (0.5, 3.7, ENCODER_TICKS_LIMIT + 1):
        with pytest.raises(ValueError, match=r"NoiseParams.encoder_ticks must be a whole number of ticks"):
            gym.make("Omni3GoToPose-v0", noise={"encoder_ticks": ticks})
    with pytest.raises(ValueError, match=r"NoiseParams.position_std = 1000000.0 is beyond 100 .* ±1000 bound"):
        gym.make("Omni3GoToPose-v0", noise={"position_std": 1e6})
    with pytest.raises(ValueError, match=r"randomize\['wheel_speed_bias'\] reaches 200.0, which is invalid"):
        gym.make("Omni3GoToPose-v0", randomize={"wheel_speed_bias": {"range": (0.0, 200.0)}})
    env = gym.make("Omni3GoToPose-v0", noise={"position_std": NOISE_LIMIT, "position_bias": NOISE_LIMIT})
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        assert env.observation_space.contains(obs)
        obs, *_ = env.step(env.action_space.sample())
