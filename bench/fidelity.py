"""The fast model of each calibrated preset against its reference: held-out figures and command sequences.

Usage: python bench/fidelity.py [--data DIR] [--sequences 100] [--seconds 10] [--out docs/real_robot/fidelity.md]

For each surface: the report's held-out figures (steady current, motor speed, ground speed, final position;
``omni3_gym.real.fidelity.held_out_gaps``) on every held-out run at both fidelities, and the distance between
the two models' final positions under ``--sequences`` random sequences of body-velocity commands of
``--seconds`` s (median and 95th percentile, over the distance travelled). Also times one 20 ms step of
4,096 robots at each fidelity. Prints the tables and writes them to ``--out`` with the machine and the date.
Pinned to one core.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
import numpy as np  # noqa: E402

from omni3_gym.actuators.drives import new_drive_state  # noqa: E402
from omni3_gym.physics.simulator import Simulator  # noqa: E402
from omni3_gym.real import fidelity, identify, load_folder, presets  # noqa: E402

HERE = Path(__file__).resolve().parents[1]
DEFAULT_DATA = HERE.parent / "shared" / "data" / "robotino"
CALIBRATION = HERE / "docs" / "real_robot" / "calibration.json"


def _step_time(name: str, fidelity_name: str, n: int = 4096) -> float:
    """Median s per robot of one control period of ``n`` robots of preset ``name`` driven straight at 0.3 m/s."""
    simulator = Simulator(**presets.simulator_kwargs(name, fidelity=fidelity_name))
    commands = fidelity.random_body_commands(np.random.default_rng(0), n, 0.02, presets.DEFAULT_DT)[0]
    commands[:] = (0.3, 0.0, 0.0)
    state, drive_state = np.zeros((n, 9)), new_drive_state(n)
    wheel = np.ascontiguousarray(fidelity.wheel_speeds_from_body(simulator.params, commands))
    return common.median_seconds(lambda: simulator.step_inplace(state, wheel, drive_state=drive_state), 3) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--sequences", type=int, default=100)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    common.pin_one_core()
    calibration = json.loads(CALIBRATION.read_text())
    rows, command_rows, speed_rows = [], [], []
    for name in presets.CALIBRATED:
        surface = name.removeprefix("robotino_")
        _, held = identify.split(load_folder(args.data / surface))
        gaps = fidelity.held_out_gaps(
            held, presets.calibrated(name), calibration["speed_bias"], calibration["direction_run_dead_time"]
        )
        for figure, (fast, reference) in gaps.items():
            rows.append([name, figure, f"{fast:.2%}", f"{reference:.2%}", f"{100 * (fast - reference):+.2f} pp"])
        gap = fidelity.command_gaps(name, args.sequences, args.seconds)
        command_rows.append([name, f"{np.median(gap):.2%}", f"{np.percentile(gap, 95):.2%}", f"{gap.max():.2%}"])
        times = {f: _step_time(name, f) for f in presets.FIDELITIES}
        speed_rows.append(
            [
                name,
                *(f"{times[f] * 1e6:.2f} µs" for f in presets.FIDELITIES),
                f"{times['reference'] / times['fast']:.1f}×",
            ]
        )
        print(name, len(held), "held-out runs done", flush=True)
    text = "\n\n".join(
        [
            f"Held-out runs of each surface (`python bench/fidelity.py`, {datetime.date.today()}, {common.machine()}):",
            common.table(["preset", "figure", "fast", "reference", "difference"], rows),
            f"{args.sequences} random sequences of {args.seconds:g} s of body-velocity commands per preset: the "
            "distance between the two models' final positions over the distance travelled:",
            common.table(["preset", "median", "95th percentile", "largest"], command_rows),
            "One 20 ms step of 4,096 robots on one core, per robot:",
            common.table(["preset", "fast", "reference", "ratio"], speed_rows),
        ]
    )
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
