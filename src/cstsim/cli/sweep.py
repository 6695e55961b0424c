"""``cstsim sweep``: a grid of runs over one or two parameters, with a table and a
figure."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..files import out_name
from ..model import DEFAULT_RTOL, DEFAULT_SCENARIO
from ..text import count
from .common import (
    add_implausible_option,
    add_limit_option,
    add_output_options,
    add_params_option,
    add_set_option,
    batch_status,
    finite_float,
    output_options,
    positive_int,
    write,
)


def add_commands(sub, common: argparse.ArgumentParser) -> None:
    sw = sub.add_parser(
        "sweep",
        parents=[common],
        help="run a grid over one or two parameters: a table and a figure of the results",
        description="Run a scenario over a grid of parameter values in the batch engine and "
        "write the chosen results as a table (sweep.csv, sweep.md) and a figure (sweep.png): "
        "a line for one swept parameter, a contour for two.",
    )
    sw.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help=f"built-in scenario name or scenario TOML (default {DEFAULT_SCENARIO})",
    )
    sw.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="NAME=LOW..HIGH:N",
        help="a swept parameter: N values from LOW to HIGH, or NAME=V1,V2,...; values take "
        "units (controller.ramp_time=30s..90s:7); NAME may be a multiplier such as "
        "load.scale or clutch.area_scale; repeatable (a grid)",
    )
    sw.add_argument(
        "--output",
        default="peak_disc_temperature,clutch_heat,lockup_time",
        help="comma-separated results to tabulate and plot (default %(default)s); with several "
        "drives also each follower's, as <drive>.<result> (tail.share_after_ramp)",
    )
    add_params_option(sw)
    add_set_option(sw, " or scenario setting for every run")
    sw.add_argument("--out", help="output folder (default out/<scenario>-sweep)")
    sw.add_argument(
        "--rtol", type=finite_float, default=DEFAULT_RTOL, help="solver relative tolerance"
    )
    sw.add_argument(
        "--workers", type=positive_int, help="local worker threads, at least 1 (default: all cores)"
    )
    sw.add_argument("--no-plot", action="store_true", help="skip the figure")
    add_output_options(sw)
    add_limit_option(sw)
    add_implausible_option(sw)
    sw.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    from ..analysis import sweep
    from ..analysis.batch import RunSpec
    from ..analysis.limits import parse_limits, unjudged
    from ..errors import ParameterError
    from ..model.params import parse_assignments

    axes = [sweep.parse_axis(text) for text in args.vary]
    limits = parse_limits(args.limit)
    outputs = [o.strip() for o in args.output.split(",") if o.strip()]
    given = parse_assignments(args.set)
    both = [a.name for a in axes if a.name in given]
    if both:
        raise ParameterError(
            [
                f"--set {n}: also swept by --vary {n}; give it once (the sweep's values)"
                for n in both
            ]
        )
    spec = RunSpec.create(
        args.scenario,
        args.params,
        given,
        rtol=args.rtol,
        allow_implausible=args.allow_implausible,
        several_drives=True,
    )
    res = sweep.run_sweep(spec, axes, outputs, limits, workers=args.workers)
    res.overrides = given
    ran = [v for v, ok in zip(res.verdicts, res.table["status"] == 0, strict=True) if ok]
    problems = unjudged(ran)
    if problems:
        raise ParameterError(problems)
    out = Path(args.out) if args.out else Path("out") / out_name(f"{spec.scenario.name}-sweep")
    output = output_options(args, spec.scenario.output)
    files = write(
        out,
        lambda: sweep.save(res, out, output, overwrite=args.overwrite, plot=not args.no_plot),
    )
    print(
        f"cstsim sweep: {spec.scenario.name} on {spec.params.name}, {count(len(res.table), 'run')} "
        f"({res.n_failed} failed) over {', '.join(a.name for a in res.axes)}"
    )
    # a result a run does not have (no lockup) is an empty cell, as in the files
    shown = sweep.with_units(sweep.shown_table(res))
    print(shown.to_string(index=False, na_rep="", float_format=lambda v: f"{v:.4g}"))
    print_failures(res)
    print_warnings(res)
    if res.limits:
        which = ", ".join(a.text for a in res.limits)
        print(f"  limits: {sum(res.passed)} of {len(res.passed)} runs pass {which}")
    print(f"  wrote {', '.join(f.name for f in files)} to {out}/")
    return batch_status(res.n_failed, bool(res.limits) and not all(res.passed))


def print_failures(res, most: int = 5) -> None:
    """Each failed run's point and the core's reason (the first ``most`` of them; all
    are in the table's ``error`` column)."""
    failed = res.table[res.table["status"] != 0]
    for _, row in failed.head(most).iterrows():
        point = ", ".join(f"{a.name} = {a.text(row[a.name])}" for a in res.axes)
        print(f"  failed: {point}: {row['error'] or 'status ' + str(row['status'])}")
    if len(failed) > most:
        print(f"  ... and {len(failed) - most} more failed runs (see the error column)")


def print_warnings(res, most: int = 3) -> None:
    """The runs' warnings (a simulated run's, with several drives: a belt slipping on a
    pulley, a share not reached): those every run has once, then what each of the first
    ``most`` runs has beyond them; all are in the table's warnings column."""
    from ..analysis.batch import WARNING_SEPARATOR

    if "warnings" not in res.table:
        return
    ok = res.table[res.table["status"] == 0]
    lists = [w.split(WARNING_SEPARATOR) if w else [] for w in ok["warnings"]]
    if not any(lists):
        return
    common = [w for w in lists[0] if all(w in other for other in lists[1:])]
    for w in common:
        print(f"  warning (every run): {w}")
    shown = 0
    for (_, row), own in zip(ok.iterrows(), lists, strict=True):
        extra = [w for w in own if w not in common]
        if not extra:
            continue
        if shown == most:
            print("  ... more runs warned (see the warnings column)")
            break
        point = ", ".join(f"{a.name} = {a.text(row[a.name])}" for a in res.axes)
        for w in extra[:most]:
            print(f"  warning at {point}: {w}")
        if len(extra) > most:
            print(f"  ... and {len(extra) - most} more at {point}")
        shown += 1
