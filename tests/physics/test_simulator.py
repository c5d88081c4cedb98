"""Time stepping: convergence order, accuracy at the default, energy, constraint, friction behaviour."""

import gymnasium as gym
import numpy as np
import pytest

from omni3_gym import RobotParams, Simulator, make_state
from omni3_gym.params import Col
from omni3_gym.physics import simulator as simmod
from omni3_gym.reference import dynamics as dyn
from tests.support.reference import reference_rollout

FRICTIONLESS = RobotParams(friction="none")


def random_torques(steps, seed=0, tau_max=0.7):
    return np.random.default_rng(seed).uniform(-tau_max, tau_max, size=(steps, 3))


def test_default_settings():
    sim = Simulator()
    assert (sim.dt, sim.substeps, sim.integrator) == (0.02, 2, "rk4")
    assert sim.params.friction == "implicit"


@pytest.fixture(scope="module")
def reference_10s():
    torques = random_torques(500, seed=0)
    start = make_state([0.0, 0.0, 0.3], [0.1, -0.2, 1.0])
    return start, torques, reference_rollout(FRICTIONLESS, start, torques, 0.02)


def test_default_position_error_after_10s_is_below_a_micrometre(reference_10s):
    start, torques, ref = reference_10s
    sim = Simulator(robot=FRICTIONLESS)
    states = sim.rollout(start, torques)
    error = np.abs(states[:, :2] - ref[:, :2]).max()
    print(f"default (rk4, dt=0.02, substeps=2) position error after 10 s: {error:.2e} m")
    assert error <= 1e-6
    wheel_error = np.abs(states[:, 6:] - ref[:, 6:]).max()
    print(f"wheel angle error after 10 s: {wheel_error:.2e} rad")
    assert wheel_error <= 1e-6 / sim.params.r  # the same arc length at the rim


@pytest.mark.parametrize("integrator,order", [("rk4", 4), ("semi_implicit_euler", 1)])
def test_integrators_converge_at_their_order(reference_10s, integrator, order):
    start, torques, ref = reference_10s
    steps = 100  # 2 s
    errors = []
    substeps = [1, 2, 4, 8] if integrator == "rk4" else [4, 8, 16, 32]
    for n in substeps:
        states = Simulator(robot=FRICTIONLESS, integrator=integrator, substeps=n).rollout(start, torques[:steps])
        errors.append(np.abs(states[-1, :6] - ref[steps, :6]).max())
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    print(integrator, "errors", errors, "observed orders", rates)
    np.testing.assert_allclose(rates, order, atol=0.3)


@pytest.mark.slow
def test_energy_is_conserved_without_torque_over_60s():
    sim = Simulator(robot=FRICTIONLESS)
    state = make_state([0, 0, 0], [0.6, -0.3, 4.0])[None]
    e0 = dyn.kinetic_energy(FRICTIONLESS, state[0, :3], state[0, 3:6])
    zero = np.zeros((1, 3))
    energies = []
    for _ in range(3000):
        sim.step_inplace(state, zero)
        energies.append(dyn.kinetic_energy(FRICTIONLESS, state[0, :3], state[0, 3:6]))
    drift = np.abs(np.array(energies) - e0).max() / e0
    print(f"relative energy drift over 60 s (rk4, dt=0.02, substeps=2): {drift:.2e}")
    assert drift < 1e-9


def test_kinetic_energy_change_equals_motor_work():
    """With friction off, T(t) - T(0) = sum of tau . (psi_{k+1} - psi_k) under held torques."""
    sim = Simulator(robot=FRICTIONLESS)
    torques = random_torques(500, seed=3)
    states = sim.rollout(make_state([0, 0, 0]), torques)
    energy = dyn.kinetic_energy(FRICTIONLESS, states[:, :3], states[:, 3:6])
    work = np.concatenate([[0.0], np.cumsum(np.einsum("ti,ti->t", torques, np.diff(states[:, 6:], axis=0)))])
    np.testing.assert_allclose(energy - energy[0], work, atol=1e-7 * energy.max())


def test_constraint_holds_at_every_step():
    sim = Simulator(robot=RobotParams(friction="coulomb"))
    states = sim.rollout(make_state([0, 0, 0]), random_torques(300, seed=4))
    from omni3_gym.reference.kinematics import world_jacobian

    wheel_speed = sim.wheel_speeds(states)
    residual = sim.params.r * wheel_speed - (world_jacobian(states[:, 2], sim.params.L) @ states[:, 3:6, None])[..., 0]
    assert np.abs(residual).max() <= 4e-16 * max(1.0, np.abs(wheel_speed).max())


@pytest.mark.parametrize(
    "law", ["implicit", "implicit_isotropic", "coulomb", "coulomb_isotropic", "tanh", "tanh_isotropic"]
)
def test_friction_dissipates_at_every_step(law):
    sim = Simulator(robot=RobotParams(friction=law))
    state = make_state([0, 0, 0.2], [0.4, -0.3, 2.0])[None]
    zero = np.zeros((1, 3))
    energy = [dyn.kinetic_energy(sim.params, state[0, :3], state[0, 3:6])]
    for _ in range(150):
        sim.step_inplace(state, zero)
        energy.append(dyn.kinetic_energy(sim.params, state[0, :3], state[0, 3:6]))
    energy = np.array(energy)
    assert np.all(np.diff(energy) <= 1e-12 * energy[0])
    assert energy[-1] < 0.1 * energy[0]


# --- friction: the two cases the docs promise -------------------------------------------------

SUB_BREAKAWAY = np.array([0.05, 0.0, -0.05])  # pushes along +x with 2.17 N against 3.07 N of friction


def hold_for(law, seconds=10.0):
    sim = Simulator(robot=RobotParams(friction=law))
    state = make_state([0.0, 0.0, 0.0])[None]
    speeds = []
    for _ in range(int(seconds / sim.dt)):
        sim.step_inplace(state, SUB_BREAKAWAY[None])
        speeds.append(state[0, 3])
    return state[0], np.array(speeds)


def test_breakaway_level_is_above_the_test_torque():
    p = RobotParams()
    drive = np.sqrt(3) * SUB_BREAKAWAY[0] / p.r
    assert drive < p.f2 + np.sqrt(3) * p.f1 / p.r  # below the sliding friction along x


@pytest.mark.parametrize("law", ["implicit", "implicit_isotropic"])
def test_implicit_friction_holds_the_robot_at_rest(law):
    final, speeds = hold_for(law)
    assert np.abs(final[:6]).max() < 1e-15
    assert np.abs(speeds).max() < 1e-15


def test_exact_coulomb_chatters_under_a_sub_breakaway_torque():
    final, speeds = hold_for("coulomb")
    assert final[0] > 1e-3  # creeps instead of sticking
    assert np.sum(np.diff(np.sign(speeds)) != 0) > 50 or np.abs(speeds).max() > 1e-4  # never settles


def test_tanh_friction_creeps_at_the_balance_speed():
    final, speeds = hold_for("tanh")
    p = RobotParams(friction="tanh")
    # steady state: drive = f2 tanh(v / vs) + sqrt(3) f1 tanh(v sqrt(3)/2 / vs) / r
    drive = np.sqrt(3) * SUB_BREAKAWAY[0] / p.r
    from scipy.optimize import brentq

    def balance(v):
        return (
            p.f2 * np.tanh(v / p.friction_velocity)
            + np.sqrt(3) * p.f1 / p.r * np.tanh(np.sqrt(3) / 2 * v / p.friction_velocity)
            - drive
        )

    v_creep = brentq(balance, 0.0, 1.0)
    assert speeds[-1] == pytest.approx(v_creep, rel=1e-6)
    assert 0 < v_creep < p.friction_velocity


# coasting from 0.5 m/s along world x at theta = 0: wheels 1 and 3 slide, wheel 2 does not spin
COAST_DECELERATION = (2.2 + np.sqrt(3) * 0.02 / 0.04) / RobotParams().reduced_inertia[0]


def coast(law, heading=0.0, speed=0.5, seconds=3.0, integrator="rk4"):
    """Coast along the body x axis of a robot facing ``heading``; final state (9,)."""
    sim = Simulator(robot=RobotParams(friction=law), integrator=integrator)
    direction = np.array([np.cos(heading), np.sin(heading)])
    state = make_state([0.0, 0.0, heading], [*(speed * direction), 0.0])[None]
    for _ in range(int(seconds / sim.dt)):
        sim.step_inplace(state, np.zeros((1, 3)))
    return state[0]


@pytest.mark.parametrize("law", ["implicit", "implicit_isotropic", "coulomb", "coulomb_isotropic"])
def test_coast_down_matches_the_analytic_stopping_distance(law):
    final = coast(law)
    expected = 0.5**2 / (2 * COAST_DECELERATION)  # 0.4540 m
    tolerance = 1e-4 if law.startswith("implicit") else 2e-3  # sgn laws chatter at the end
    assert final[0] == pytest.approx(expected, abs=tolerance)
    assert abs(final[1]) < 1e-6
    if law.startswith("implicit"):
        assert np.abs(final[3:6]).max() == 0.0  # stopped for good


def test_coast_deceleration_is_constant_while_sliding():
    sim = Simulator(robot=RobotParams(friction="implicit"))
    state = make_state([0, 0, 0], [0.5, 0, 0])[None]
    speeds = [0.5]
    for _ in range(50):
        sim.step_inplace(state, np.zeros((1, 3)))
        speeds.append(state[0, 3])
    np.testing.assert_allclose(-np.diff(speeds) / sim.dt, COAST_DECELERATION, rtol=1e-9)


def test_seed_friction_depends_on_heading_and_isotropic_does_not():
    """The same body-frame coast with the robot facing 0° and 45°."""
    iso = [np.linalg.norm(coast("implicit_isotropic", a)[:2]) for a in (0.0, np.pi / 4)]
    seed = [np.linalg.norm(coast("implicit", a)[:2]) for a in (0.0, np.pi / 4)]
    assert iso[1] == pytest.approx(iso[0], rel=1e-9)
    # per-axis: the translational friction grows from f2 to sqrt(2) f2 at 45°
    expected_45 = 0.5**2 / (2 * (np.sqrt(2) * 2.2 + np.sqrt(3) * 0.02 / 0.04) / RobotParams().reduced_inertia[0])
    assert seed[0] == pytest.approx(0.5**2 / (2 * COAST_DECELERATION), abs=1e-4)
    assert seed[1] == pytest.approx(expected_45, abs=1e-4)


# --- validation -----------------------------------------------------------------------------


def test_bad_torques_are_named():
    sim = Simulator()
    state = make_state(np.zeros((2, 3)))
    torque = np.zeros((2, 3))
    torque[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"torque\[1, 2\] \(wheel 3 of robot 1\) is not finite"):
        sim.step(state, torque)
    torque[1, 2] = 0.8
    with pytest.raises(ValueError, match=r"torque\[1, 2\] = 0.8 N·m exceeds tau_max = 0.7"):
        sim.step(state, torque)


def test_bad_state_is_named_and_left_unchanged():
    sim = Simulator()
    state = make_state(np.zeros((3, 3)))
    state[2, 5] = np.inf
    before = state.copy()
    with pytest.raises(ValueError, match=r"state\[2, 5\] \(theta_dot of robot 2\) is not finite"):
        sim.step(state, np.zeros((3, 3)))
    np.testing.assert_array_equal(state, before)


def test_diverging_step_raises_instead_of_returning_nan():
    sim = Simulator(robot=FRICTIONLESS, substeps=1)
    state = make_state([0, 0, 0], [1e300, 1e300, 1e300])
    with pytest.raises(ValueError, match=r"produced a non-finite x \(nan\): the integration diverged"):
        sim.step(state, np.zeros(3))


def test_a_finite_result_beyond_the_divergence_bound_is_a_diverged_step():
    """``geometry.DIVERGED`` (1e10, MuJoCo's bound for the same check): a 100 s step of two RK4 substeps flings the
    robot to 1e16 m: finite, but no model of it, and two steps on it overflows a float32 observation to inf."""
    sim = Simulator(dt=100.0)
    torque = sim.params.tau_max * np.array([1.0, -0.5, 0.3])
    diverged = (
        r"robot 0 produced x = -3.58\d*e\+16, beyond ±1e\+10: the integration diverged; .* at dt=100.0, substeps=2: "
        r"take more substeps"
    )
    with pytest.raises(ValueError, match=diverged):
        sim.step(make_state([0, 0, 0]), torque)
    # the bound itself: a robot at rest 9.9e9 m out steps; one at 1.01e10 m is reported, though the input was finite
    still = Simulator(robot=FRICTIONLESS)
    assert still.step(make_state([9.9e9, 0, 0]), np.zeros(3))[0] == 9.9e9
    with pytest.raises(ValueError, match=r"produced x = 1.01e\+10, beyond ±1e\+10"):
        still.step(make_state([1.01e10, 0, 0]), np.zeros(3))
    env = gym.make("Omni3GoToPose-v0", dt=100.0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="the integration diverged"):
        env.step(np.array([1.0, -0.5, 0.3], dtype=np.float32))


def test_a_parameter_table_with_a_non_finite_entry_is_named_not_blamed_on_the_integrator():
    sim = Simulator()
    table = np.repeat(sim.nominal_table(1), 3, axis=0)
    table[1, Col.m2] = np.nan
    before = make_state(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"^table\[1, Col.m2\] \(robot 1's m2\) is not finite: nan$"):
        sim.step(before, np.zeros((3, 3)), table)
    with pytest.raises(ValueError, match=r"^table must have shape \(1, \d+\), got \(1, 5\)$"):
        sim.step(make_state([0, 0, 0]), np.zeros(3), np.zeros((1, 5)))


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"dt": 0.0}, "dt must be"),
        ({"dt": float("nan")}, "dt must be"),
        ({"substeps": 0}, "substeps must be"),
        ({"substeps": 1.5}, "substeps must be"),
        ({"integrator": "euler"}, "integrator must be one of"),
        ({"friction_iterations": 0}, "friction_iterations must be"),
        (
            {"friction_iterations": 4, "robot": {"friction": "coulomb"}},
            r"^friction_iterations sets the sweeps of the solve of the implicit friction laws \['implicit', "
            r".*friction='coulomb' on the rigid contact has none, so it would change nothing",
        ),
    ],
)
def test_simulator_arguments_are_checked(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Simulator(**kwargs)


def test_friction_iterations_are_taken_where_a_solve_uses_them():
    assert Simulator(robot={"friction": "implicit_isotropic"}, friction_iterations=4).friction_iterations == 4
    slip = {"friction": "none", "contact": "slip"}
    assert Simulator(robot=slip, integrator="semi_implicit_euler", friction_iterations=4).friction_iterations == 4


def test_step_is_pure_and_batched():
    sim = Simulator()
    state = make_state(np.zeros((4, 5, 3)), np.full((4, 5, 3), 0.1))
    before = state.copy()
    new = sim.step(state, np.full(3, 0.2))
    np.testing.assert_array_equal(state, before)
    assert new.shape == (4, 5, 9)
    np.testing.assert_array_equal(new[0, 0], sim.step(state[0, 0], np.full(3, 0.2)))
    assert simmod.STATE_SIZE == 9


def test_step_inplace_names_an_array_of_the_wrong_type_or_shape_before_compiled_code_reads_it():
    """Compiled code checks no bounds: a command, active mask, table or drive state with fewer rows than
    the state would be read past its end, and a state of another dtype would be written through a copy."""
    sim, motor = Simulator(), Simulator(actuator="dc_motor")
    state, command = np.zeros((4, 9)), np.zeros((4, 3))
    float32, ints = np.zeros((4, 9), np.float32), np.zeros((4, 9), int)
    for call, message in [
        (lambda: sim.step_inplace(float32, command), "state must be a 2-D float64 array, got a 2-D float32"),
        (lambda: sim.step_inplace(ints, command), "got a 2-D int64 array"),
        (lambda: sim.step_inplace(np.zeros(9), np.zeros(3)), "state must be a 2-D float64 array, got a 1-D float64"),
        (lambda: sim.step_inplace([[0.0] * 9], [[0.0] * 3]), "state must be a 2-D float64 array, got list"),
        (lambda: sim.step_inplace(np.zeros((4, 8)), command), r"state must have shape \(N, 9\), got \(4, 8\)"),
        (lambda: sim.step_inplace(state, np.zeros((3, 3))), r"command must have shape \(4, 3\), one row per state"),
        (lambda: sim.step_inplace(state, command, np.ones(3, bool)), r"active must have shape \(4,\), got \(3,\)"),
        (lambda: sim.step_inplace(state, command, None, sim.nominal_table(3)), r"table must have shape \(1, \d+\)"),
        (lambda: motor.step_inplace(state, command, None, None, np.zeros((3, 12))), r"drive_state must have shape"),
    ]:
        with pytest.raises(ValueError, match=message):
            call()
    np.testing.assert_array_equal(state, 0.0)  # nothing was stepped


def test_the_pure_step_rollout_and_make_state_name_shapes_that_do_not_broadcast():
    sim = Simulator()
    state = make_state(np.zeros((4, 3)))
    one_per_robot = r"give one row per robot, or one for all$"
    with pytest.raises(
        ValueError, match=r"^state \(4, 9\), command \(3, 3\) do not broadcast to one batch: " + one_per_robot
    ):
        sim.step(state, np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"^state \(4, 9\), command \(2, 3\) do not broadcast"):
        sim.rollout(state, np.zeros((5, 2, 3)))
    assert sim.rollout(state, np.zeros((0, 4, 3))).shape == (1, 4, 9)  # no command: the start alone
    assert sim.step(state, np.zeros(3)).shape == (4, 9)  # one command for every robot
    with pytest.raises(ValueError, match=r"^pose \(2, 3\), velocity \(3, 3\), wheel_angle \(2, 3\) do not broadcast"):
        make_state(np.zeros((2, 3)), velocity=np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"^velocity must have shape \(\.\.\., 3\), got \(2, 2\)$"):
        make_state(np.zeros((2, 3)), velocity=np.zeros((2, 2)))


def test_a_simulators_settings_are_read_only_and_survive_a_pickle():
    import pickle

    sim = Simulator("hobby", dt=0.03, substeps=3)
    with pytest.raises(AttributeError, match=r"^a Simulator's settings are read-only \(dt\): make a new Simulator"):
        sim.dt = 0.01
    copy = pickle.loads(pickle.dumps(sim))
    assert (copy.dt, copy.substeps, copy.params) == (0.03, 3, sim.params)
    assert repr(copy) == repr(sim) and repr(sim).startswith("Simulator(robot=RobotParams(")
    state = np.zeros((2, 9))
    np.testing.assert_array_equal(copy.step(state, np.full((2, 3), 0.1)), sim.step(state, np.full((2, 3), 0.1)))
