"""The benchmark: algorithm x task x seed from configs, evaluated on fixed scenarios, with bootstrap intervals.

    omni3-benchmark run [--plan configs/benchmark.yaml] [--out runs/benchmark] [--workers K | --ray [ADDRESS]]
    omni3-benchmark report [--plan ...] [--out ...] [--doc docs/benchmark.md]
    omni3-benchmark cell ALGORITHM TASK SEED [--plan ...] [--out ...]   (one cell; SEED none: baseline)

``run`` works every cell of the plan that has no result yet: the baseline controller on each task,
then each algorithm on each task and seed, seeds outermost, as worker processes (``--workers``, by
default one) or Ray tasks (``--ray``). It can be stopped and started again at any time: finished cells
are skipped and an interrupted training continues from its checkpoint. Runners on several machines
that share OUT split its cells (each cell is claimed by one process). ``report`` writes
docs/benchmark.md, docs/benchmark.json and the figures in docs/benchmark/ from the results found.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from omni3_gym.cli import console


def main(argv: list[str] | None = None) -> int:
    from omni3_gym.experiment import benchmark
    from omni3_gym.experiment.config import ConfigError
    from omni3_gym.experiment.evaluation import OutputPathError, make_folder, writable_output
    from omni3_gym.experiment.imports import import_learners
    from omni3_gym.experiment.parallel import Job, python_command, report_failures, run_jobs

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=["run", "report", "cell"])
    parser.add_argument("cell", nargs="*", help="with 'cell': ALGORITHM TASK SEED")
    parser.add_argument("--plan", type=Path, default=None, help="the plan (default: the bundled benchmark.yaml)")
    parser.add_argument("--out", type=Path, default=Path("runs/benchmark"))
    parser.add_argument("--workers", type=int, default=1, metavar="K", help="worker processes at once")
    parser.add_argument("--ray", nargs="?", const="", metavar="ADDRESS", help="run the cells as Ray tasks")
    parser.add_argument("--doc", type=Path, default=Path("docs/benchmark.md"))
    parser.add_argument("--note", default="", help="with 'report': how the runs shared the machine, for the report")
    args = parser.parse_args(argv)
    import_learners()  # torch's import with Ctrl-C held back (omni3_gym.experiment.imports)
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.command == "cell":
        if len(args.cell) != 3:
            parser.error("cell takes ALGORITHM TASK SEED")
        if args.cell[2] != "none" and not args.cell[2].isdigit():
            parser.error(f"cell takes ALGORITHM TASK SEED, SEED a whole number or 'none'; got {args.cell[2]!r}")
    if args.plan is None:
        from omni3_gym.experiment.config import bundled_configs

        args.plan = bundled_configs() / "benchmark.yaml"
    try:
        plan = benchmark.load_plan(args.plan)
        out = args.out.resolve()
        if args.command == "report":
            writable_output(args.doc, "--doc")
        else:
            make_folder(out, "--out")
        if args.command == "cell":
            algorithm, task, seed_text = args.cell
            seed = None if seed_text == "none" else int(seed_text)
            result = benchmark.run_cell(plan, out, algorithm, task, seed)
            if result is None:
                print(f"{algorithm} {task} {seed_text}: claimed by another process, or stopped", file=sys.stderr)
                return 0
            print(json.dumps({k: result[k] for k in ("algorithm", "task", "seed", "success_rate", "precision")}))
            return 0
        if args.command == "report":
            from omni3_gym.experiment.benchmark_report import write_report

            command = " ".join(["omni3-benchmark", *(sys.argv[1:] if argv is None else argv)])
            written = write_report(plan, out, args.doc, command=command, note=args.note)
            for path in written:
                print(f"wrote {path}")
            return 0
    except (ConfigError, OutputPathError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    cells = [(benchmark.BASELINE, task, None) for task in plan.tasks] + plan.cells()
    todo = [c for c in cells if not benchmark.result_path(out, *c).exists()]
    jobs = [
        Job(
            python_command(
                "omni3_gym.cli.benchmark",
                "cell",
                a,
                t,
                "none" if s is None else str(s),
                "--plan",
                str(args.plan.resolve()),
                "--out",
                str(out),
            ),
            benchmark.cell_dir(out, a, t, s) / "cell.log",
            Path.cwd(),
            f"{a} {t} {'' if s is None else s}".strip(),
        )
        for a, t, s in todo
    ]
    where = f"Ray ({args.ray or 'this machine'})" if args.ray is not None else f"{args.workers} worker process(es)"
    print(f"{len(todo)} of {len(cells)} cells to run in {out}, on {where}", file=sys.stderr)
    outcomes = run_jobs(jobs, args.workers, ray_address=args.ray or None, use_ray=args.ray is not None)
    failed = report_failures(outcomes)
    done = sum(benchmark.result_path(out, *c).exists() for c in cells)
    print(f"{done} of {len(cells)} cells have results", file=sys.stderr)
    return 1 if failed else 0


def run() -> int:
    """The console script ``omni3-benchmark``."""
    return console(main, "finished cells are kept; run again to continue")


if __name__ == "__main__":
    sys.exit(run())
