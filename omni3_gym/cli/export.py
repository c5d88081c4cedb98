"""Export a trained run's policy as ONNX (and TorchScript), to run on the robot without SB3.

    omni3-export --run-dir DIR --out FILE.onnx [--model best|final|latest] [--torchscript FILE.pt]

The model's one input, ``observation``, is the raw observation, float32 (batch, D), as the env
returns it (omni3_gym.deploy.Observer builds it from a robot's measurements); its output, ``action``,
is the deterministic action in [-1, 1], (batch, 3). The run's VecNormalize statistics are inside.
The export is checked before it is kept: onnxruntime (and TorchScript) must reproduce SB3's actions
to 1e-5 on 1,000 observations drawn from the env's own episodes; the largest difference is printed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from omni3_gym.experiment.evaluation import DamagedFileError, writable_output
    from omni3_gym.experiment.export import export_run
    from omni3_gym.experiment.imports import import_learners
    from omni3_gym.experiment.run_files import TRUST_PICKLES_HELP

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run-dir", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True, help="the ONNX file to write")
    parser.add_argument("--model", choices=["best", "final", "latest"], default="best")
    parser.add_argument(
        "--trust-pickles",
        action="store_true",
        help=TRUST_PICKLES_HELP,
    )
    parser.add_argument("--torchscript", type=Path, metavar="FILE.pt", help="also write a TorchScript module")
    parser.add_argument("--tolerance", type=float, default=1e-5, help="largest action difference accepted")
    args = parser.parse_args(argv)
    if args.out.suffix != ".onnx":
        parser.error(f"--out must name a .onnx file, got {args.out}")
    if not (math.isfinite(args.tolerance) and args.tolerance >= 0):
        parser.error(f"--tolerance must be a finite number >= 0 (the largest action difference), got {args.tolerance}")
    if args.torchscript is not None and args.torchscript.resolve() in (
        args.out.resolve(),
        Path(f"{args.out}.json").resolve(),
    ):
        parser.error(f"--torchscript {args.torchscript} would overwrite the ONNX export or its report; name another")
    import_learners()  # torch's import with Ctrl-C held back (omni3_gym.experiment.imports)
    try:
        writable_output(args.out, "--out")  # before the minute an export and its check take
        if args.torchscript is not None:
            writable_output(args.torchscript, "--torchscript")
        report = export_run(
            args.run_dir, args.out, args.model, args.torchscript, args.tolerance, trust_pickles=args.trust_pickles
        )
    except (FileNotFoundError, ValueError, DamagedFileError, RuntimeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(json.dumps(report, indent=2))
    return 0


def run() -> int:
    """The console script ``omni3-export``."""
    return main()


if __name__ == "__main__":
    sys.exit(run())
