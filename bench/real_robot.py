"""The model against the logged Robotino: which friction law explains the steady motor currents.

Usage: python bench/real_robot.py [--data DIR] [--surfaces gray green table]

For each surface, each law of ``omni3_gym.real.identify.FRICTION_LAWS`` is fitted by least squares on the
simulator to the steady currents (mean over each run's second half, per motor) of the fitting runs, and
scored on the held-out runs (directions 20°, 50°, 80°..., ``identify.held_out``): the median over runs of
|i_pred - i_meas| / |i_meas| over the three motors. ``--data`` defaults to ``../shared/data/robotino``
beside the repository. Pinned to one core.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "robotino"
INITIAL = {"f1": 0.1, "f2": 20.0, "viscous_friction": 1e-4}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--surfaces", nargs="*", default=["gray", "green", "table"])
    args = parser.parse_args()
    common.pin_one_core()
    from omni3_gym.real import identify, load_folder

    if not args.data.is_dir():
        sys.exit(f"error: no Robotino logs at {args.data}; pass --data DIR")
    print(f"machine: {common.machine()}; one core; data: {args.data}")
    rows = []
    for surface in args.surfaces:
        fitting, held = identify.split(load_folder(args.data / surface))
        measured = identify.measured_steady_currents(held)
        for name in identify.FRICTION_LAWS:
            start = time.perf_counter()
            fit = identify.fit_steady_currents(fitting, name, initial=INITIAL)
            predicted = identify.model_steady_currents(held, fit.parameters)[0]
            error = float(np.median(identify.relative_current_error(predicted, measured)))
            values = ", ".join(f"{k} {v:.4g}" for k, v in fit.values.items() if k in fit.law.free)
            rows.append(
                [
                    surface,
                    name,
                    f"{len(fitting)} / {len(held)}",
                    values,
                    f"{100 * fit.fit_error:.1f} %",
                    f"{100 * error:.1f} %",
                    f"{time.perf_counter() - start:.1f}",
                ]
            )
            print(" | ".join(rows[-1]), file=sys.stderr, flush=True)
    headers = ["surface", "law", "runs fit / held out", "fitted", "fit error", "held-out error", "s"]
    print(common.table(headers, rows))


if __name__ == "__main__":
    main()
