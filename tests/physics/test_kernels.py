"""The compiled fast path against the NumPy reference."""

import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numba as nb
import numpy as np
import pytest

from omni3_gym import FRICTION_MODELS, HOBBY_BASE, RobotParams, Simulator, codes, make_state
from omni3_gym.actuators import motors
from omni3_gym.params import IMPLICIT_FRICTION, ParameterSet, kernel_row
from omni3_gym.physics import blocks, friction, rigid, stepper
from omni3_gym.reference import dynamics as dyn
from omni3_gym.reference.numpy_reference import implicit_friction_numpy, step_numpy

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("law", ["none", "coulomb", "coulomb_isotropic", "tanh", "tanh_isotropic"])
def test_compiled_accelerations_equal_reference(law):
    p = RobotParams(friction=law)
    rng = np.random.default_rng(0)
    pose, velocity = rng.normal(size=(500, 3)), rng.normal(size=(500, 3))
    torque = rng.uniform(-0.7, 0.7, size=(500, 3))
    out = np.empty((500, 3))
    rigid.accelerations_batch(ParameterSet(robot=p).table(500), p.friction_code, pose, velocity, torque, out)
    np.testing.assert_allclose(out, dyn.forward_dynamics(p, pose, velocity, torque), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("law", list(FRICTION_MODELS))
@pytest.mark.parametrize("integrator", ["rk4", "semi_implicit_euler"])
def test_compiled_step_equals_numpy_step(law, integrator):
    sim = Simulator(robot=HOBBY_BASE.replace(friction=law), integrator=integrator, substeps=3)
    rng = np.random.default_rng(1)
    state = make_state(rng.normal(size=(200, 3)), rng.normal(scale=0.2, size=(200, 3)))
    state[:20, 3:6] = 0.0  # some robots at rest, where the implicit models stick
    torque = rng.uniform(-0.2, 0.2, size=(200, 3))
    torque[:10] *= 0.01
    np.testing.assert_allclose(sim.step(state, torque), step_numpy(sim, state, torque), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("law", ["implicit", "implicit_isotropic", "implicit_limit_surface"])
def test_implicit_friction_solves_the_coulomb_conditions(law):
    """Each friction row either sticks (zero speed) or slides against its full bound."""
    p = RobotParams(friction=law)
    rng = np.random.default_rng(2)
    h = 0.01
    theta = rng.uniform(-3, 3, 300)
    v_in = rng.normal(scale=0.02, size=(300, 3))
    v_out = implicit_friction_numpy(p, theta, v_in, h, 200)
    compiled = np.array(
        [
            friction.implicit_friction(kernel_row(p), p.friction_code, math.sin(t), math.cos(t), *v, h, 200)
            for t, v in zip(theta, v_in, strict=True)
        ]
    )
    np.testing.assert_allclose(compiled, v_out, atol=1e-14)
    # impulse implied by the velocity change, mapped back through the rows
    impulse = (v_out - v_in) * p.reduced_inertia  # = D^T lam
    assert np.all(np.einsum("ni,ni->n", impulse, v_out) <= 1e-15)  # dissipative
    ke_in = 0.5 * np.einsum("ni,i,ni->n", v_in, p.reduced_inertia, v_in)
    ke_out = 0.5 * np.einsum("ni,i,ni->n", v_out, p.reduced_inertia, v_out)
    assert np.all(ke_out <= ke_in + 1e-18)
    # slow inputs are stopped completely: the bounds can absorb them
    slow = implicit_friction_numpy(p, theta, v_in * 1e-4, h, 200)
    np.testing.assert_allclose(slow, 0.0, atol=1e-12)


def test_compiled_six_accelerations_equal_the_kkt_solve():
    p = RobotParams(friction="coulomb")
    rng = np.random.default_rng(3)
    pose, velocity = rng.normal(size=(300, 3)), rng.normal(size=(300, 3))
    torque = rng.uniform(-0.7, 0.7, size=(300, 3))
    out = np.empty((300, 6))
    rigid.full_accelerations_batch(ParameterSet(robot=p).table(300), p.friction_code, pose, velocity, torque, out)
    kkt = dyn.forward_dynamics_kkt(p, pose, velocity, torque)
    assert np.max(np.abs(out - kkt) / np.abs(kkt).max(axis=1, keepdims=True)) <= 1e-12


@nb.njit
def _one_at_a_time(
    table, code, integrator, drive, h, substeps, update_every, iterations, state, command, drive_state, active
):
    for i in range(state.shape[0]):
        if active[i]:
            rigid.step_one(
                table[i],
                code,
                integrator,
                drive,
                h,
                substeps,
                update_every,
                iterations,
                state[i],
                command[i],
                drive_state[i],
            )


@pytest.mark.parametrize(
    ("friction", "integrator", "actuator", "n"),
    [
        ("implicit", "rk4", "ideal", 1),
        ("implicit", "rk4", "ideal", 2),
        ("implicit", "rk4", "ideal", 7),
        ("implicit", "rk4", "ideal", 64),
        ("implicit_isotropic", "semi_implicit_euler", "ideal", 7),
        ("tanh", "rk4", "ideal", 7),
        ("implicit", "rk4", "dc_motor", 7),
        ("implicit", "rk4", "wheel_velocity", 7),
        ("coulomb", "semi_implicit_euler", "wheel_velocity", 7),
    ],
)
def test_paired_step_is_bit_for_bit_one_robot_at_a_time(friction, integrator, actuator, n):
    # a batch of two or more robots is stepped in pairs: the pairing, an odd last robot and inactive rows
    # in between must not change a single bit of any robot's result, or of its drive's state; nor may the
    # one-robot stepper that a batch of one gets (stepped here on every batch as well)
    sim = Simulator(robot={"friction": friction}, integrator=integrator, actuator=actuator)
    rng = np.random.default_rng(n)
    state = make_state(rng.normal(size=(n, 3)), rng.normal(scale=0.5, size=(n, 3)))
    state[: n // 3, 3:6] = 0.0  # at rest: the friction solve sticks and runs more sweeps
    bound = {"ideal": 0.7, "dc_motor": 20.0, "wheel_velocity": 8.0}[actuator]
    command = rng.uniform(-bound, bound, size=(n, 3))
    active = rng.random(n) < 0.8 if n > 2 else np.ones(n, dtype=bool)
    table = sim.nominal_table(n)
    code, integ, drive, h, substeps, update_every, iterations = sim._kernel_args
    paired, alone, single = state.copy(), state.copy(), state.copy()
    drive_paired, drive_alone, drive_single = (np.zeros((n, motors.DRIVE_STATE_SIZE)) for _ in range(3))
    single_stepper = stepper._stepper(code, integ, drive, paired=False)
    for _ in range(25):
        sim.step_inplace(paired, command, active, table, drive_paired)
        _one_at_a_time(
            table, code, integ, drive, h, substeps, update_every, iterations, alone, command, drive_alone, active
        )
        assert single_stepper(table, h, substeps, update_every, iterations, single, command, drive_single, active) == (
            codes.OK,
            -1,
        )
    np.testing.assert_array_equal(paired, alone)
    np.testing.assert_array_equal(drive_paired, drive_alone)
    np.testing.assert_array_equal(single, alone)
    np.testing.assert_array_equal(drive_single, drive_alone)
    assert np.array_equal(paired[~active], state[~active])
    assert not np.array_equal(paired[active], state[active])


@pytest.mark.parametrize(("actuator", "motor"), [("wheel_velocity", {}), ("dc_motor", {"inductance": 2e-3})])
def test_an_odd_last_row_updates_its_drive_once(actuator, motor):
    # the paired stepper steps an odd last row beside itself: its drive's state (the PI loop's integrals and
    # voltages, the currents where the inductance is kept) must advance once a substep, not once for each
    sim = Simulator(actuator=actuator, motor=motor)
    n = 3
    rng = np.random.default_rng(11)
    state = make_state(rng.normal(size=(n, 3)), rng.normal(scale=0.5, size=(n, 3)))
    command = rng.uniform(-8.0, 8.0, size=(n, 3))
    active = np.ones(n, dtype=bool)
    table = sim.nominal_table(n)
    code, integ, drive, h, substeps, update_every, iterations = sim._kernel_args
    paired, alone = state.copy(), state.copy()
    drive_paired, drive_alone = np.zeros((n, motors.DRIVE_STATE_SIZE)), np.zeros((n, motors.DRIVE_STATE_SIZE))
    for _ in range(10):
        sim.step_inplace(paired, command, active, table, drive_paired)
        _one_at_a_time(
            table, code, integ, drive, h, substeps, update_every, iterations, alone, command, drive_alone, active
        )
    np.testing.assert_array_equal(drive_paired, drive_alone)
    np.testing.assert_array_equal(paired, alone)
    assert np.all(drive_alone[:, motors.CURRENT if motor else motors.INTEGRAL] != 0.0)


@pytest.mark.parametrize("actuator", ["ideal", "body_velocity"])
def test_two_threads_step_a_batch_bit_for_bit_as_one(actuator, monkeypatch):
    monkeypatch.setattr(blocks, "ALWAYS_SPLIT", True)  # split however cheap the step
    rng = np.random.default_rng(5)
    n = 301  # odd, and above the size where the threads start: blocks of 150 and 151 rows
    state = make_state(rng.normal(size=(n, 3)), rng.normal(scale=0.5, size=(n, 3)))
    command = rng.uniform(-0.7, 0.7, size=(n, 3)) * (1.0 if actuator == "ideal" else 20.0)
    active = rng.random(n) < 0.9
    results = []
    for threads in (1, 2):
        sim = Simulator(actuator=actuator, num_threads=threads)
        s, d = state.copy(), np.zeros((n, motors.DRIVE_STATE_SIZE))
        for _ in range(20):
            sim.step_inplace(s, command, active, None, d)
        results.append((s, d))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1], results[1][1])
    assert not np.array_equal(results[0][0], state)


@pytest.mark.parametrize("threads", [1, 2])
def test_after_block_sees_each_block_stepped_on_its_own_thread_and_skips_a_failed_one(threads, monkeypatch):
    """``Simulator.step_inplace(after_block=)``: every row is handed to ``after_block`` once, already
    stepped, on the thread that stepped it; a block with a non-finite result is not, and the step raises."""
    monkeypatch.setattr(blocks, "ALWAYS_SPLIT", True)
    n = 300
    rng = np.random.default_rng(2)
    state = make_state(rng.normal(size=(n, 3)), rng.normal(scale=0.5, size=(n, 3)))
    command = rng.uniform(-0.5, 0.5, size=(n, 3))
    sim = Simulator(num_threads=threads)
    expected = sim.step(state, command)
    seen: list[tuple[int, int, bool, int]] = []

    def after_block(lo: int, hi: int) -> None:  # what the rows hold when handed over, and on which thread
        seen.append((lo, hi, bool(np.array_equal(stepped[lo:hi], expected[lo:hi])), threading.get_ident()))

    stepped = state.copy()
    sim.step_inplace(stepped, command, after_block=after_block)
    assert sorted((lo, hi) for lo, hi, _, _ in seen) == ([(0, n)] if threads == 1 else [(0, 150), (150, n)])
    assert all(ready for _, _, ready, _ in seen)
    assert len({thread for *_, thread in seen}) == threads
    # a state the integrator cannot follow in the second block: the first is handed over, the second is not
    seen.clear()
    stepped = state.copy()
    stepped[200, 3:6] = 1e300  # as in test_diverging_step_raises_instead_of_returning_nan
    with pytest.raises(ValueError, match="robot 200 produced .* the integration diverged"):
        sim.step_inplace(stepped, command, after_block=after_block)
    assert [(lo, hi) for lo, hi, _, _ in seen] == ([] if threads == 1 else [(0, 150)])


FORKED = """
import os, sys
import numpy as np, gymnasium as gym
from omni3_gym.physics import blocks
blocks.ALWAYS_SPLIT = True  # split every stage: the pool's workers exist before the fork
envs = gym.make_vec("Omni3GoToPose-v0", num_envs=300, vectorization_mode="vector_entry_point", num_threads=2)
envs.reset(seed=0)
action = np.full((300, 3), 0.5, dtype=np.float32)
for _ in range(3):
    envs.step(action)
assert blocks._POOLS, "the two-thread step used no worker"
read, write = os.pipe()
child = os.fork()
if child == 0:  # steps on both threads again, then hands its state to the parent
    for _ in range(3):
        envs.step(action)
    os.write(write, envs.batch.state.tobytes())
    os._exit(0)
for _ in range(3):
    envs.step(action)
expected = envs.batch.state.tobytes()
received = b""
while len(received) < len(expected):
    received += os.read(read, len(expected))
_, status = os.waitpid(child, 0)
print("same" if status == 0 and received == expected else f"differ (status {status})")
"""


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_steps_on_two_threads_as_its_parent():
    """The thread pool of a parent does not survive a fork: the child starts its own, rather than handing
    its blocks to a worker that does not exist in it and waiting for ever."""
    env = dict(os.environ, OMNI3_GYM_QUIET="1")
    done = subprocess.run(
        [sys.executable, "-c", FORKED], capture_output=True, text=True, timeout=300, env=env, cwd=ROOT
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == "same"


def test_a_stage_runs_the_way_its_timed_runs_found_faster(monkeypatch):
    """``in_row_blocks`` with a ``StageTiming``: ``TIMED_RUNS`` runs on the calling thread and as many split, in
    turns, then the faster way; after ``RETIME_EVERY`` more runs it times both ways again."""
    calls: list[tuple[int, int]] = []
    lock = threading.Lock()

    def parallel(lo: int, hi: int) -> int:  # sleeps without the GIL: two blocks take half as long as one
        calls.append((lo, hi))
        time.sleep(0.02 * (hi - lo) / 200)
        return hi - lo

    def serial(lo: int, hi: int) -> int:  # a fixed cost a call, one call at a time: two blocks take twice as long
        calls.append((lo, hi))
        with lock:
            time.sleep(0.01)
        return hi - lo

    timed = [[(0, 200)], [(0, 100), (100, 200)]] * blocks.TIMED_RUNS  # each run's blocks
    for work, chosen in ((parallel, [(0, 100), (100, 200)]), (serial, [(0, 200)])):
        timing = blocks.StageTiming()
        calls.clear()
        runs = []
        for _ in range(2 * blocks.TIMED_RUNS):
            calls.clear()
            assert sum(size for _, size in blocks.in_row_blocks(200, 2, work, timing)) == 200
            runs.append(sorted(calls))
        assert runs == timed
        assert timing.whole >= 0.01 and timing.split >= 0.01
        calls.clear()
        blocks.in_row_blocks(200, 2, work, timing)
        assert sorted(calls) == chosen
    assert timing.split > timing.whole  # the serial work's
    # timed again after RETIME_EVERY runs: the first of them on one thread
    monkeypatch.setattr(blocks, "RETIME_EVERY", 3)
    timing = blocks.StageTiming(runs=2 * blocks.TIMED_RUNS + 3, whole=1.0, split=0.5)
    calls.clear()
    blocks.in_row_blocks(200, 2, parallel, timing)
    assert calls == [(0, 200)] and timing.runs == 1 and timing.split == math.inf
    # without a timing, or with ALWAYS_SPLIT, every call with enough rows splits; too few rows never do
    assert len(blocks.in_row_blocks(200, 2, parallel)) == 2
    monkeypatch.setattr(blocks, "ALWAYS_SPLIT", True)
    assert len(blocks.in_row_blocks(200, 2, serial, blocks.StageTiming())) == 2
    assert len(blocks.in_row_blocks(2 * blocks.PARALLEL_MIN_ROWS - 1, 2, parallel)) == 1


@pytest.mark.parametrize(("threads", "n"), [(1, 1000), (2, 1000), (2, 2 * blocks.PARALLEL_MIN_ROWS - 1)])
def test_work_alongside_runs_once_on_the_calling_thread_while_the_workers_take_the_blocks(threads, n):
    """``in_row_blocks(alongside=)``: on one thread the blocks' work then ``alongside``; on two, blocks of rows
    that together cover every row once, which the worker takes while the calling thread does ``alongside``."""
    events: list[tuple[str, int, int, int]] = []
    lock = threading.Lock()

    def work(lo: int, hi: int) -> int:
        with lock:
            events.append(("work", lo, hi, threading.get_ident()))
        time.sleep(0.002)
        return hi - lo

    def alongside() -> None:
        time.sleep(0.01)  # the worker steps meanwhile
        with lock:
            events.append(("alongside", 0, 0, threading.get_ident()))

    results = blocks.in_row_blocks(n, threads, work, blocks.StageTiming(), alongside)
    worked = sorted((lo, hi) for kind, lo, hi, _ in events if kind == "work")
    assert results == [(lo, hi - lo) for lo, hi in worked]  # in the order of the rows, each block's result
    assert worked[0][0] == 0 and worked[-1][1] == n
    assert all(a[1] == b[0] for a, b in zip(worked, worked[1:], strict=False))  # contiguous, no overlap
    along = [e for e in events if e[0] == "alongside"]
    assert len(along) == 1 and along[0][3] == threading.get_ident()
    if threads == 1 or n < 2 * blocks.PARALLEL_MIN_ROWS:
        assert events[-1][0] == "alongside" and len(worked) == 1
    else:
        assert len(worked) == threads * blocks.ALONGSIDE_BLOCKS
        # the worker took blocks before the calling thread was done with its other work
        assert events.index(along[0]) > 0 and events[0][3] != threading.get_ident()


@nb.njit
def _limit_surface_call(u0, u1, u2, mass, inertia, move_bound, yaw_bound, guess):  # pragma: no cover - compiled
    return friction.limit_surface_impulse(u0, u1, u2, mass, inertia, move_bound, yaw_bound, guess)


def _limit_surface(free, mass=12.0, inertia=0.4, move_bound=0.05, yaw_bound=0.01, guess=0.0):
    """``friction.limit_surface_impulse`` (callable from compiled code only) of ``free`` (3,): the impulse."""
    return np.array(_limit_surface_call(*map(float, free), mass, inertia, move_bound, yaw_bound, guess)[:3])


def test_limit_surface_is_the_disk_for_a_pure_slide_and_coulomb_for_a_pure_turn():
    slide = _limit_surface((0.3, -0.4, 0.0))
    np.testing.assert_allclose(slide, [-0.05 * 0.6, 0.05 * 0.8, 0.0], rtol=1e-14, atol=1e-18)
    turn = _limit_surface((0.0, 0.0, -2.0))
    np.testing.assert_allclose(turn, [0.0, 0.0, 0.01], rtol=1e-14, atol=1e-18)


def test_limit_surface_impulse_is_on_the_ellipsoid_and_normal_to_it_along_the_velocity_it_leaves():
    rng = np.random.default_rng(7)
    mass, inertia, bounds = 12.0, 0.4, np.array([0.05, 0.05, 0.01])
    metric = np.array([mass, mass, inertia])
    for free in rng.normal(scale=[0.3, 0.3, 1.0], size=(200, 3)):
        p = _limit_surface(free, mass, inertia, *bounds[1:])
        # the same from any guess of the multiplier (a sweep passes the last one's)
        for guess in (1e-4, 0.05, 3.0):
            np.testing.assert_allclose(
                _limit_surface(free, mass, inertia, *bounds[1:], guess), p, rtol=1e-12, atol=1e-18
            )
        after = free + p / metric
        if np.sum((metric * free / bounds) ** 2) <= 1.0:
            np.testing.assert_allclose(after, 0.0, atol=1e-15)
            continue
        assert np.sum((p / bounds) ** 2) == pytest.approx(1.0, rel=1e-12)
        # maximal dissipation: the velocity left is -kappa-scaled p / B², the same kappa on every row
        ratio = -after * bounds**2 / p
        np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)
        assert ratio[0] > 0.0


def test_limit_surface_with_a_bound_of_zero():
    # no yaw friction: the translation's disk, no yaw impulse; slow enough, the translation stops
    np.testing.assert_allclose(_limit_surface((0.3, 0.4, 1.0), yaw_bound=0.0), [-0.03, -0.04, 0.0], rtol=1e-14)
    stopped = _limit_surface((1e-4, 0.0, 1.0), yaw_bound=0.0)
    np.testing.assert_allclose(stopped, [-12.0 * 1e-4, 0.0, 0.0], rtol=1e-14)
    # no friction at all
    np.testing.assert_array_equal(_limit_surface((0.3, 0.4, 1.0), move_bound=0.0, yaw_bound=0.0), 0.0)
    # no translational friction: Coulomb on the turn alone
    np.testing.assert_allclose(_limit_surface((0.3, 0.4, 1.0), move_bound=0.0), [0.0, 0.0, -0.01], rtol=1e-14)


def test_limit_surface_resists_a_turn_in_proportion_to_it_while_the_body_slides():
    """A body sliding at |v| = 0.5 m/s that turns at 0.02 rad/s meets f3² w / (f2 |v|) (to first order in
    w), far below f3: the separate yaw term of ``implicit_isotropic`` would hold its heading."""
    f2, f3 = 25.0, 4.0
    q = dyn.friction_forces(
        RobotParams(friction="implicit_limit_surface", f1=0.0, f2=f2, f3=f3), [0, 0, 0], [0.5, 0, 0.02]
    )
    assert q[5] == pytest.approx(-(f3**2) * 0.02 / (f2 * 0.5), rel=1e-3)
    assert np.hypot(q[3], q[4]) == pytest.approx(f2, rel=1e-3)
    ellipse = (np.hypot(q[3], q[4]) / f2) ** 2 + (q[5] / f3) ** 2
    assert ellipse == pytest.approx(1.0, rel=1e-12)


def test_the_kernels_implicit_laws_are_the_parameters():
    implicit = [name for name, code in FRICTION_MODELS.items() if friction._implicit_law(code)]
    assert implicit == list(IMPLICIT_FRICTION)
