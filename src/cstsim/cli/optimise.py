"""``cstsim optimise``: the start profile that heats the clutch least within limits."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import positive_int, seed_int, write


def add_commands(sub, common: argparse.ArgumentParser) -> None:
    op = sub.add_parser(
        "optimise",
        aliases=["optimize"],
        parents=[common],
        help="find the start profile that heats the clutch least within the given limits",
        description="Search a study's decision variables (fill, ramp, profile shape, ...) for "
        "the best start: one objective by derivative-free local searches from several starts, "
        "two or more as a Pareto front (NSGA-II), optionally robust to uncertain parameters. "
        "Writes the best start(s) as scenario files for cstsim run, tables, figures and an "
        "HTML report. docs/optimise.md describes the study file.",
    )
    op.add_argument("study", help="optimisation study TOML file or built-in name")
    op.add_argument("--out", help="output folder (default out/<study>-optimise)")
    where = op.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=positive_int, help="local worker threads (default: all cores)"
    )
    where.add_argument("--scheduler", metavar="ADDR", help="run on the Dask cluster at ADDR")
    op.add_argument("--seed", type=seed_int, help="override the study's seed")
    op.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an output folder that holds files other than an earlier run's",
    )
    op.set_defaults(func=cmd_optimise)


def cmd_optimise(args) -> int:
    from ..analysis import optimise, optreport
    from ..analysis.batch import dask_executor
    from ..model.units import display_unit

    prob = optimise.load_problem(args.study)
    if args.seed is not None:
        prob.seed = args.seed
    if args.scheduler:
        with dask_executor(args.scheduler) as executor:
            out = optimise.optimise(prob, executor=executor)
    else:
        out = optimise.optimise(prob, workers=args.workers)
    folder = Path(args.out) if args.out else Path("out") / f"{prob.name}-optimise"
    files = write(folder, lambda: optreport.save(out, folder, overwrite=args.overwrite))
    print(
        f"cstsim optimise: {prob.name}, {out.method}, {len(out.table)} candidates "
        f"({out.evaluations.runs} runs) in {out.wall_time:.1f} s, "
        f"{out.evaluations.batch_time:.1f} s of it in the batch engine"
    )
    shown = optreport.best_table(out, picked=True)
    if len(out.best) > 1:
        print(f"Pareto set of {len(out.best)} starts (best.csv); along it:")
    print(shown.T.to_string(float_format=lambda v: f"{v:.4g}"))
    first = "best.toml" if len(out.best) == 1 else "best-1.toml"
    for m in optreport.margins(out):
        print(f"  margin of {m['constraint']} at {first}: {m['text']}")
    d = out.default
    for o in prob.objectives:
        unit, f = display_unit(optimise.METRIC_UNITS.get(o, ""), "engineering")
        own, best = d.get(o, float("nan")), float(out.best_rows[o].min())
        change = f" ({best / own - 1:+.1%})" if own else ""
        where = "the best" if len(out.best) == 1 else "its least on the front"
        print(
            f"  {o}: {own * f:.4g} {unit} at the default start, {best * f:.4g} {unit} "
            f"at {where}{change}"
        )
    for n in out.notes:
        print(f"  note: {n}")
    print(f"  wrote {len(files)} files to {folder}/ (open report.html; run a best*.toml)")
    return 0
