"""Physics step throughput on one core: compiled simulator vs a plain NumPy step.

Usage: python bench/physics.py [--quick]

Prints steps/s for one robot and for batches of 1, 64, 1,024 and 4,096 robots at
the simulation default (rk4, dt = 0.02 s, 2 substeps, implicit friction), beside
the same step written in plain NumPy (``numpy_reference.step_numpy``), and their ratio;
then the cost of one Gaussian draw of the sensors' noise (``sensing.standard_normals``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

common.pin_one_core()

import numba as nb  # noqa: E402
import numpy as np  # noqa: E402

from omni3_gym import Simulator, codes, make_state  # noqa: E402
from omni3_gym.actuators import motors  # noqa: E402
from omni3_gym.jit import entry_point  # noqa: E402
from omni3_gym.physics import rigid  # noqa: E402
from omni3_gym.reference.numpy_reference import step_numpy  # noqa: E402
from omni3_gym.sensing import sensors as sensing  # noqa: E402


@nb.njit(cache=True)
def _fill_normals(rng_state, out, per_call):  # pragma: no cover - compiled
    """``out`` filled ``per_call`` normals at a time, as the sensors draw them (ten per robot and step)."""
    for k in range(0, out.shape[0], per_call):
        sensing.standard_normals(rng_state, 0, out[k : k + per_call])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repeats (for tests; writes nothing)")
    common.add_write_flag(parser)
    args = parser.parse_args()
    with common.page_section("physics", write=not (args.quick or args.no_write)):
        measure(args.quick)


def measure(quick: bool) -> None:
    repeats = 3 if quick else 7
    sim = Simulator()
    rng = np.random.default_rng(0)
    print(f"Simulator: {sim.integrator}, dt={sim.dt} s, substeps={sim.substeps}, friction={sim.params.friction}")

    # one robot, the compiled step of one state without the batch wrapper
    state1 = make_state([0.0, 0.0, 0.1], [0.3, -0.2, 1.0])
    row, code, integ = sim.nominal_table(1)[0], sim.params.friction_code, codes.INTEGRATORS[sim.integrator]
    h, n, iters = sim.substep, sim.substeps, sim.friction_iterations
    command, drive_state = np.array([0.3, -0.1, 0.2]), np.zeros(motors.DRIVE_STATE_SIZE)

    # called at its entry point, as the envs call their kernels: numba's dispatch would type the drive argument
    args = (row, code, integ, sim.drive, h, n, 1, iters, state1, command, drive_state)
    step_one = entry_point(rigid.step_one, args)

    def one_robot() -> None:
        step_one(*args)

    t_kernel = common.median_seconds(one_robot, 20000 if not quick else 2000, repeats)
    print(f"One robot, compiled `rigid.step_one`: {t_kernel * 1e6:.2f} µs a step ({1 / t_kernel:,.0f} steps/s).")

    rows, at_4096 = [], 0.0
    for batch in (1, 64, 1024, 4096):
        state = make_state(rng.normal(size=(batch, 3)), rng.normal(scale=0.3, size=(batch, 3)))
        torque = rng.uniform(-0.5, 0.5, size=(batch, 3))
        calls = max(5, (20000 if not quick else 2000) // batch)
        t_fast = common.median_seconds(lambda: sim.step_inplace(state, torque), calls, repeats)  # noqa: B023
        np_state = state.copy()
        t_numpy = common.median_seconds(lambda: step_numpy(sim, np_state, torque), max(3, calls // 20), repeats)  # noqa: B023
        at_4096 = batch / t_fast
        rows.append(
            [
                f"{batch:,}",
                f"{t_fast * 1e6:,.1f}",
                f"{batch / t_fast:,.0f}",
                f"{t_fast / batch * 1e9:,.0f}",
                f"{batch / t_numpy:,.0f}",
                f"{t_numpy / t_fast:,.1f}x",
            ]
        )
    print()
    print(
        common.table(
            [
                "robots",
                "µs per step call",
                "robot-steps/s",
                "ns per robot-step",
                "NumPy robot-steps/s",
                "speed-up vs NumPy",
            ],
            rows,
        )
    )
    print()
    print(
        f"Targets: one robot's step ≤ 5 µs: {common.verdict(t_kernel <= 5e-6)}; ≥ 1,000,000 robot-steps/s at 4,096 "
        f"robots: {common.verdict(at_4096 >= 1e6)}."
    )

    draws = np.empty(400_000 if quick else 4_000_000)
    rng_state = np.ones(1, dtype=np.uint64)
    t_draws = common.median_seconds(lambda: _fill_normals(rng_state, draws, 10), 1, repeats)
    print(f"Sensor noise: {t_draws / draws.size * 1e9:.1f} ns a standard normal (ziggurat, in calls of 10).")


if __name__ == "__main__":
    main()
