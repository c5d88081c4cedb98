"""Per-robot parameter rows and domain randomisation: exact, seeded, in range, the same in single and vector envs."""

import gymnasium as gym
import numpy as np
import pytest

from omni3_gym import ROBOTINO
from omni3_gym.params import COLUMN_GROUP, Col, ParameterSet
from omni3_gym.randomization import PRESETS, Randomization


def test_a_batch_of_different_robots_steps_each_exactly_as_a_single_env_of_that_robot():
    n = 12
    envs = gym.make_vec("Omni3GoToPose-v0", num_envs=n, vectorization_mode="vector_entry_point", randomize="wide")
    envs.reset(seed=100)
    drawn = envs.unwrapped.drawn_parameters
    assert len({float(v) for v in drawn["m2"]}) == n  # every robot differs
    singles = []
    for i in range(n):
        robot = ROBOTINO.replace(**{name: float(values[i]) for name, values in drawn.items()})
        env = gym.make("Omni3GoToPose-v0", robot=robot).unwrapped  # no randomisation: that robot, fixed
        env.reset(seed=100 + i)  # the same start and goal: randomisation draws after the task
        np.testing.assert_array_equal(env.robot_row, envs.unwrapped.batch.table[i])
        singles.append(env)
    rng = np.random.default_rng(0)
    for _ in range(100):
        actions = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        envs.unwrapped.batch.step(actions)  # no autoreset: the episodes stay the drawn robots'
        for i, env in enumerate(singles):
            env.batch.step(actions[i])
            np.testing.assert_array_equal(env.batch.state[0], envs.unwrapped.batch.state[i])
            np.testing.assert_array_equal(env.batch.obs[0], envs.unwrapped.batch.obs[i])


def test_sub_env_i_draws_what_a_single_env_seeded_s_plus_i_draws():
    envs = gym.make_vec("Omni3GoToPoseRealistic-v0", num_envs=5, vectorization_mode="vector_entry_point")
    envs.reset(seed=7)
    vector = envs.unwrapped.drawn_parameters
    for i in range(5):
        _, info = gym.make("Omni3GoToPoseRealistic-v0").reset(seed=7 + i)
        assert info["parameters"] == {name: float(values[i]) for name, values in vector.items()}


def test_draws_are_reproducible_and_new_at_every_reset():
    env = gym.make("Omni3PathFollowingRealistic-v0")
    first = env.reset(seed=3)[1]["parameters"]
    second = env.reset()[1]["parameters"]
    assert first != second
    assert env.reset(seed=3)[1]["parameters"] == first


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_drawn_values_stay_inside_their_ranges_and_derived_columns_follow(preset):
    # the calibrated presets draw the slip contact's and the speed loop's parameters: a calibrated robot's
    robot = {"calibrated": "robotino_gray", "actuator": "wheel_velocity"} if "calibrated" in preset else {}
    envs = gym.make_vec(
        "Omni3GoToPose-v0", num_envs=2000, vectorization_mode="vector_entry_point", randomize=preset,
        **({"actuator": "dc_motor"} | robot),
    )  # fmt: skip
    envs.reset(seed=0)
    nominal = envs.unwrapped.batch.parameters
    table = envs.unwrapped.batch.table
    for name, spec in PRESETS[preset].items():
        ((kind, (low, high)),) = spec.items()
        values = table[:, Col[name]]
        lo, hi = (low, high) if kind == "range" else (nominal.value(name) * low, nominal.value(name) * high)
        assert values.min() >= lo and values.max() <= hi, name
        assert values.max() - values.min() >= 0.5 * (hi - lo), name  # the range is used
    expected = table.copy()
    from omni3_gym.params import derive_columns

    derive_columns(expected, motorized=True)
    np.testing.assert_array_equal(table, expected)


def test_the_held_out_preset_lies_beyond_the_training_preset_in_every_shared_parameter():
    beyond, training = PRESETS["beyond_robotino"], PRESETS["robotino"]
    assert set(beyond) <= set(training)
    for name in beyond:
        ((kind, (low, _)),) = beyond[name].items()
        ((kind_t, (_, high_t)),) = training[name].items()
        assert kind == kind_t or {kind, kind_t} <= {"scale", "log_scale"}, name
        if name == "supply_voltage":  # lower is the harder direction for a battery
            assert beyond[name]["range"][1] <= training[name]["range"][0], name
        else:
            assert low >= high_t, name


def test_log_uniform_scale_is_uniform_in_the_logarithm():
    r = Randomization({"f2": {"log_scale": (0.25, 4.0)}})
    rng = np.random.default_rng(0)
    draws = np.array([r.distributions["f2"].draw(rng, 2.0) for _ in range(20000)])
    logs = np.log(draws / 2.0) / np.log(4.0)  # uniform on [-1, 1]
    assert abs(np.mean(logs)) < 0.02 and abs(np.std(logs) - 1 / np.sqrt(3)) < 0.01


def test_every_parameter_name_is_accepted_and_bad_specs_are_named():
    for name in COLUMN_GROUP:  # robot, motor, controller, latency and noise alike
        Randomization({name: {"range": (1, 2)}})
    with pytest.raises(ValueError, match=r"randomize\['mass'\]: unknown parameter"):
        Randomization({"mass": {"scale": (0.9, 1.1)}})
    with pytest.raises(ValueError, match=r"randomize\['m2'\] must be one of"):
        Randomization({"m2": (0.9, 1.1)})
    with pytest.raises(ValueError, match=r"low <= high"):
        Randomization({"m2": {"scale": (1.1, 0.9)}})
    with pytest.raises(ValueError, match="unknown randomize preset 'extreme'"):
        Randomization("extreme")
    with pytest.raises(
        ValueError, match=r"randomize\['m2'\] reaches 0.0, which is invalid: RobotParams.m2 must be > 0"
    ):
        gym.make("Omni3GoToPose-v0", randomize={"m2": {"range": (0.0, 5.0)}})
    with pytest.raises(ValueError, match=r"randomize\['f2'\]\['range'\] must be >= 0"):
        Randomization({"f2": {"range": (-1.0, 1.0)}})


def test_signed_parameters_draw_both_signs_where_their_contact_takes_them():
    """Offsets and misalignments are signed: a range across zero is drawn as given under the slip
    contact, and a misalignment is refused on the rigid contact, which keeps eq. 2.7's directions."""
    spec = {"misalignment_2": {"range": (-0.02, 0.02)}, "load_offset_y": {"range": (-0.01, 0.01)}}
    slipping = ParameterSet(robot=ROBOTINO.replace(contact="slip"))
    Randomization(spec).check(slipping)
    rng = np.random.default_rng(0)
    draws = np.array([Randomization(spec).distributions["misalignment_2"].draw(rng, 0.0) for _ in range(2000)])
    assert draws.min() < -0.015 and draws.max() > 0.015 and np.all(np.abs(draws) <= 0.02)
    with pytest.raises(ValueError, match=r"randomize\['misalignment_2'\] reaches -0.02.*needs contact='slip'"):
        Randomization(spec).check(ParameterSet())


def test_a_preset_randomises_what_the_drive_has_and_a_mapping_may_name_nothing_more():
    motor_free = {name for name in PRESETS["robotino"] if COLUMN_GROUP[name] not in ("motor", "controller")}
    assert {"m2", "action_delay"} <= motor_free < set(PRESETS["robotino"])
    ideal = gym.make("Omni3GoToPose-v0", randomize="robotino").unwrapped
    _, info = ideal.reset(seed=0)
    assert set(ideal.randomization.names) == set(info["parameters"]) == motor_free
    motors = gym.make("Omni3GoToPose-v0", actuator="dc_motor", randomize="robotino").unwrapped
    assert set(motors.randomization.names) == set(PRESETS["robotino"])
    with pytest.raises(
        ValueError, match=r"^randomize\['resistance'\] sets the DC motors, which actuator='ideal' does not have, "
    ):
        gym.make("Omni3GoToPose-v0", randomize={"m2": {"scale": (0.9, 1.1)}, "resistance": {"scale": (0.9, 1.1)}})
    with pytest.raises(ValueError, match=r"randomize\['integral_gain'\] sets the speed loop .*, or leave it out$"):
        gym.make_vec(
            "Omni3GoToPose-v0", 2, vectorization_mode="vector_entry_point", actuator="dc_motor",
            randomize={"integral_gain": {"scale": (0.9, 1.1)}},
        )  # fmt: skip


def test_a_preset_keeps_a_value_given_beside_it_and_a_mapping_replaces_it():
    """A preset's absolute range on a parameter given beside it (the realistic id's battery voltage, its action
    delay) would never read the value given: the preset leaves it out and draws the rest; a scale reads the given
    value, and stays. A mapping says what to draw: its range replaces the value given (the realistic id's own
    observation delay, say)."""
    ranged = {name for name, dist in PRESETS["robotino"].items() if "range" in dist}
    assert ranged == {"gear_efficiency", "supply_voltage", "action_delay"}
    default = gym.make("Omni3GoToPoseRealistic-v0").unwrapped
    assert set(default.randomization.names) == set(PRESETS["robotino"])
    kept = gym.make("Omni3GoToPoseRealistic-v0", action_delay=3, motor={"supply_voltage": 12.0, "resistance": 5.0})
    _, info = kept.reset(seed=0)
    assert set(info["parameters"]) == set(PRESETS["robotino"]) - {"action_delay", "supply_voltage"}
    table = kept.unwrapped._batch.table
    assert table[0, Col.action_delay] == 3 and table[0, Col.supply_voltage] == 12.0
    assert 0.95 * 5.0 <= info["parameters"]["resistance"] <= 1.2 * 5.0  # its scale, of the value given
    drawn = gym.make("Omni3GoToPoseRealistic-v0", randomize={"observation_delay": {"range": (2, 2)}})
    _, info = drawn.reset(seed=0)
    assert info["parameters"] == {"observation_delay": 2.0}


def test_nominal_row_holds_every_group():
    row = ParameterSet().row()
    for name in COLUMN_GROUP:
        assert row[Col[name]] == ParameterSet().value(name)


@pytest.mark.parametrize(
    "spec",
    [
        "robotino",
        {
            "action_delay": {"range": (0, 3)},  # whole numbers between uniform runs, and side by side
            "encoder_ticks": {"range": (500, 2000)},
            "f1": {"log_scale": (0.5, 2.0)},
            "m2": {"scale": (0.8, 1.5)},
            "observation_delay": {"range": (1, 2)},
            "supply_voltage": {"range": (22.0, 25.5)},
        },
    ],
)
def test_a_row_draws_exactly_what_one_draw_per_parameter_in_name_order_draws(spec):
    """``draw_rows`` draws a run of uniforms in one generator call; the values must be those of one
    ``Distribution.draw`` per name, in sorted order, from the same generator, bit for bit."""
    randomization = Randomization(spec)
    nominal = ParameterSet().row(True)
    table = np.tile(nominal, (30, 1))
    randomization.draw_rows(table, np.arange(30), [np.random.default_rng(s) for s in range(30)], nominal, True)
    for i in range(30):
        rng = np.random.default_rng(i)
        for name, dist in randomization.distributions.items():
            assert table[i, Col[name]] == dist.draw(rng, float(nominal[Col[name]])), (i, name)
    # after the row's draws, both generators stand at the same place in their streams
    rng_rows, rng_names = np.random.default_rng(99), np.random.default_rng(99)
    randomization.draw_rows(table, np.arange(1), [rng_rows], nominal, True)
    for name, dist in randomization.distributions.items():
        dist.draw(rng_names, float(nominal[Col[name]]))
    assert rng_rows.random() == rng_names.random()
