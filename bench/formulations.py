"""The same accelerations computed four ways, timed side by side, and their agreement.

Usage: python bench/formulations.py [--quick]

On one batch of random states (the seed's Coulomb friction, eq. 2.13, random torques):

1. the generic theorem-2.1 embedding (``rosenberg.embed``: K, X, both acceleration lines),
2. the robot's fast path (the compiled closed form in ``kernels``; its NumPy twin beside it),
3. a Lagrange-multiplier (KKT) solve of the full 6-coordinate system,
4. Newton-Euler from the wheel contact forces (``newton_euler``).

Prints the cost of one evaluation for one robot and per robot in a batch of 4,096,
and the largest difference to the KKT solve, relative to each state's largest
acceleration. This measures remark 1 of the thesis ("lower dimension, higher
computational efficiency") instead of repeating it.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import numpy as np  # noqa: E402

from omni3_gym import RobotParams
from omni3_gym.params import ParameterSet  # noqa: E402
from omni3_gym.physics import rigid
from omni3_gym.reference import dynamics as dyn
from omni3_gym.reference.newton_euler import newton_euler_accelerations  # noqa: E402

BATCH = 4096


def random_states(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pose = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi], size=(n, 3))
    velocity = rng.normal(scale=[1.0, 1.0, 5.0], size=(n, 3))
    torque = rng.uniform(-0.7, 0.7, size=(n, 3))
    return pose, velocity, torque


def formulations(params: RobotParams) -> dict[str, Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]]:
    """name -> function of (pose, velocity, torque) giving all six accelerations [psi_ddot, q2_ddot]."""
    code = params.friction_code
    nominal = ParameterSet(robot=params)

    tables: dict[int, np.ndarray] = {}  # the parameter table a simulator holds, built once per batch size

    def fast_path(pose: np.ndarray, velocity: np.ndarray, torque: np.ndarray) -> np.ndarray:
        n = pose.shape[0]
        if n not in tables:
            tables[n] = nominal.table(n)
        out = np.empty((n, 6))
        rigid.full_accelerations_batch(tables[n], code, pose, velocity, torque, out)
        return out

    def closed_form(pose: np.ndarray, velocity: np.ndarray, torque: np.ndarray) -> np.ndarray:
        acc = dyn.forward_dynamics(params, pose, velocity, torque)
        return np.concatenate([dyn.wheel_accelerations(params, pose, velocity, acc), acc], axis=-1)

    return {
        "generic theorem 2.1 embedding (NumPy)": lambda *a: dyn.forward_dynamics_rosenberg(params, *a),
        "robot fast path (compiled closed form)": fast_path,
        "robot closed form (NumPy)": closed_form,
        "Lagrange multipliers, 9x9 KKT solve (NumPy)": lambda *a: dyn.forward_dynamics_kkt(params, *a),
        "Newton-Euler from contact forces, 6x6 solve (NumPy)": lambda *a: newton_euler_accelerations(params, *a),
    }


def measure(quick: bool = False) -> list[dict[str, Any]]:
    """One row per formulation: cost for one robot, cost per robot in a batch, largest relative difference to KKT."""
    params = RobotParams(friction="coulomb")
    pose, velocity, torque = random_states(BATCH)
    functions = formulations(params)
    reference = functions["Lagrange multipliers, 9x9 KKT solve (NumPy)"](pose, velocity, torque)
    scale = np.abs(reference).max(axis=1, keepdims=True)
    repeats = 3 if quick else 7
    rows = []
    one = (pose[:1], velocity[:1], torque[:1])
    for name, fn in functions.items():
        result = fn(pose, velocity, torque)
        t_one = common.median_seconds(lambda f=fn: f(*one), 200 if quick else 2000, repeats)
        t_batch = common.median_seconds(lambda f=fn: f(pose, velocity, torque), 2 if quick else 10, repeats)
        rows.append({
            "formulation": name,
            "one_robot_us": t_one * 1e6,
            "batch_ns_per_robot": t_batch / BATCH * 1e9,
            "max_relative_difference_to_kkt": float(np.max(np.abs(result - reference) / scale)),
        })  # fmt: skip
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    return common.table(
        ["formulation", "one robot (µs)", f"batch of {BATCH:,} (ns per robot)", "max rel. difference to KKT"],
        [[r["formulation"], f"{r['one_robot_us']:.2f}", f"{r['batch_ns_per_robot']:.1f}",
          f"{r['max_relative_difference_to_kkt']:.1e}"] for r in rows],
    )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    common.pin_one_core()
    print(f"machine: {common.machine()}; one core; friction: coulomb (eq. 2.13); states: {BATCH:,} random")
    print()
    print(table(measure(args.quick)))


if __name__ == "__main__":
    main()
