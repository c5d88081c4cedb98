"""The rigid contact's two steppers against each other: the paired one (two robots a loop iteration, for batches)
and the one-robot one (a single env's), in compile time and in throughput.

Usage: python bench/steppers.py [--n 4096] [--steps 20] [--repeats 15]

For the ideal id's physics (implicit friction, RK4, torques) and the realistic go-to-pose id's (its PI speed loop
on DC motors). Compile: each stepper alone in a fresh process with an empty numba cache, on one core. Throughput:
both steppers on the same N robots on one core, timed in alternation, ``--repeats`` blocks of ``--steps`` steps
each; the median robot-steps/s of each and of their per-block ratio. Both compute the same states to the bit
(``tests/physics/test_kernels.py``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

CONFIGS = {"ideal": {}, "realistic go-to-pose": {"actuator": "body_velocity", "robot": "robotino"}}

COMPILE = """
import sys, time
import numpy as np
from omni3_gym import codes
from omni3_gym.actuators import motors
from omni3_gym.physics import stepper as steppers
from omni3_gym.physics.simulator import Simulator
sim = Simulator(actuator=sys.argv[1] or None)
code, integrator, drive, h, substeps, update_every, iterations = sim._kernel_args
stepper = steppers._stepper(code, integrator, drive, codes.RIGID, paired=sys.argv[2] == "paired")
n = 2
args = (sim.nominal_table(1), h, substeps, update_every, iterations, np.zeros((n, 9)), np.zeros((n, 3)),
        np.zeros((n, motors.DRIVE_STATE_SIZE)), np.ones(n, dtype=bool))
start = time.perf_counter()
stepper(*args)
print(time.perf_counter() - start)
"""


def compile_seconds(actuator: str, kind: str) -> float:
    with tempfile.TemporaryDirectory(prefix="omni3-steppers-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, OMNI3_GYM_QUIET="1")
        out = subprocess.run(
            [sys.executable, "-c", COMPILE, actuator, kind], env=env, capture_output=True, text=True, check=True,
            preexec_fn=lambda: os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]}),
        )  # fmt: skip
    return float(out.stdout.split()[-1])


def throughput(kwargs: dict, n: int, steps: int, repeats: int) -> tuple[float, float, float]:
    import numpy as np

    from omni3_gym import codes
    from omni3_gym.actuators import motors
    from omni3_gym.physics import stepper as steppers
    from omni3_gym.physics.simulator import Simulator

    sim = Simulator(**kwargs)
    code, integrator, drive, h, substeps, update_every, iterations = sim._kernel_args
    rng = np.random.default_rng(0)
    table = sim.nominal_table(1)
    command = rng.uniform(-0.3, 0.3, (n, 3))  # N·m for the torques, rad/s for the speed loop
    active = np.ones(n, dtype=bool)
    states = {}
    timings: dict[str, list[float]] = {"paired": [], "single": []}
    made = {kind: steppers._stepper(code, integrator, drive, codes.RIGID, kind == "paired") for kind in timings}
    for kind in timings:
        state, drive_state = states[kind] = (np.zeros((n, 9)), np.zeros((n, motors.DRIVE_STATE_SIZE)))
        made[kind](table, h, substeps, update_every, iterations, state, command, drive_state, active)  # compiles
    for block in range(repeats):
        for kind in ("paired", "single") if block % 2 == 0 else ("single", "paired"):
            state, drive_state = states[kind]
            start = time.perf_counter()
            for _ in range(steps):
                made[kind](table, h, substeps, update_every, iterations, state, command, drive_state, active)
            timings[kind].append(time.perf_counter() - start)
    ratio = statistics.median(s / p for p, s in zip(timings["paired"], timings["single"], strict=True))
    rate = {kind: n * steps / statistics.median(t) for kind, t in timings.items()}
    return rate["paired"], rate["single"], ratio


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=15)
    common.add_write_flag(parser)
    args = parser.parse_args()
    common.check_at_least_one(parser, n=args.n, steps=args.steps, repeats=args.repeats)
    common.pin_one_core()
    with common.page_section("steppers", write=not args.no_write):
        measure(args)


def measure(args: argparse.Namespace) -> None:
    print(
        f"N = {args.n}; compile times from an empty cache; the median of {args.repeats} repeats of {args.steps} steps:"
    )
    print("| physics | compile paired, s | compile one-robot, s | paired robot-steps/s | one-robot robot-steps/s |"
          " paired speed / one-robot |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|")
    for name, kwargs in CONFIGS.items():
        actuator = kwargs.get("actuator", "")
        paired_s, single_s = compile_seconds(actuator, "paired"), compile_seconds(actuator, "single")
        paired, single, ratio = throughput(kwargs, args.n, args.steps, args.repeats)
        print(
            f"| {name} | {paired_s:.2f} | {single_s:.2f} | {paired:,.0f} | {single:,.0f} | {ratio:.2f}× |", flush=True
        )


if __name__ == "__main__":
    main()
