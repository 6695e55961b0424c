"""``cstsim duty``: repeated starts with every temperature carried over, their peaks,
heats and damage per start, and the allowed starts per hour."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..core import OUTPUTS
from ..model import DEFAULT_RTOL, DEFAULT_SCENARIO
from .common import (
    LIMIT_FAILED,
    add_limit_option,
    add_output_options,
    add_params_option,
    add_set_option,
    write,
)


def quantity(unit: str):
    """An option's value in ``unit``: a plain number is in it, a number with a unit is
    converted (as the [duty] table's values are)."""
    from ..model.units import UnitError, to_unit

    def parse(text: str) -> float:
        try:
            return float(text)
        except ValueError:
            pass
        try:
            return to_unit(text, unit)
        except (UnitError, ValueError) as exc:
            raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from None

    return parse


def check_duty_options(interval, starts, dt_out, sep, sump) -> None:
    """The duty's options, refused as the [duty] table's are: a time > 0, a table of
    rows the machine can hold, temperatures above absolute zero."""
    from ..errors import ParameterError
    from ..model.scenario import DUTY_UNITS, duty_value_problem
    from ..model.simulation import check_grid

    problems = []
    bad = duty_value_problem("starts", starts)
    if bad:
        problems.append(f"--starts: {bad} (got {starts})")
    for key, value in (("interval", interval), ("separator_limit", sep), ("sump_limit", sump)):
        bad = duty_value_problem(key, value)
        if bad:
            option = "--" + key.replace("_", "-")
            problems.append(f"{option}: {bad} (got {value:g} {DUTY_UNITS[key]})")
    if not problems:
        try:
            check_grid(interval * starts, dt_out)
        except ParameterError as exc:
            problems += [f"--interval {interval:g} s x {starts} starts: {p}" for p in exc.problems]
    if problems:
        raise ParameterError(problems)


def add_commands(sub, common: argparse.ArgumentParser) -> None:
    d = sub.add_parser(
        "duty",
        parents=[common],
        help="repeated starts: peaks per start, the periodic steady state and the allowed "
        "starts per hour",
        description="Run N starts of a scenario one every S seconds, each from the "
        "scenario's own initial mechanical state with every temperature (separators, "
        "friction discs, pack oil, sump, the HTC lag) carried over; between the starts the "
        "clutch is locked and the lube pump and cooler keep running. A scenario file may "
        "give these settings in a [duty] table (starts, interval, separator_limit, "
        "sump_limit); the options override it.",
    )
    d.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help=f"built-in scenario name or scenario TOML (default {DEFAULT_SCENARIO})",
    )
    add_params_option(d)
    add_set_option(d, ", e.g. oil.lube_flow='400 L/min'")
    d.add_argument("--starts", type=int, help="number of starts (default 10, or the [duty])")
    d.add_argument(
        "--interval",
        type=quantity("s"),
        help="time from one start to the next: seconds, or with a unit ('6 min'; default 360)",
    )
    d.add_argument(
        "--separator-limit",
        type=quantity("degC"),
        help="separator temperature limit: degC, or with a unit (150)",
    )
    d.add_argument(
        "--sump-limit",
        type=quantity("degC"),
        help="sump temperature limit: degC, or with a unit (80)",
    )
    d.add_argument(
        "--allowed",
        action="store_true",
        help="also search the allowed starts per hour against the limits (periodic "
        "steady state, bisection to 0.01 per hour)",
    )
    d.add_argument("--out", help="output directory (default out/duty-<scenario>)")
    d.add_argument("--output-interval", type=float, default=1.0, help="seconds between rows")
    d.add_argument("--rtol", type=float, default=DEFAULT_RTOL, help="solver relative tolerance")
    d.add_argument("--no-plot", action="store_true", help="skip the PNG figure")
    add_limit_option(d)
    add_output_options(d, table=False)
    d.set_defaults(func=cmd_duty)


def print_duty(result, lining_limit: float) -> None:
    print(
        f"cstsim duty: {result.scenario} on {result.parameter_set}, {len(result.starts)} starts "
        f"every {result.interval:g} s ({3600.0 / result.interval:.3g} per hour)"
    )
    print("  start  peak T_SD [degC]  at [s]  peak T_out  peak T_sump  heat [MJ]  oxid. [h]")
    for s in result.starts:
        out = "-" if s.peak_outlet_temperature is None else f"{s.peak_outlet_temperature:.2f}"
        sump = "-" if s.peak_sump_temperature is None else f"{s.peak_sump_temperature:.2f}"
        print(
            f"  {s.index:5d}  {s.peak_separator_temperature:16.2f}  {s.time_of_peak:6.1f}  "
            f"{out:>10}  {sump:>11}  {s.clutch_heat / 1e6:9.4f}  {s.oxidation_index:9.4f}"
        )
    above = sum(s.time_above_limit for s in result.starts)
    print(
        f"  lining: {above:.1f} s above thermal.separator_limit = {lining_limit:g} degC in all; "
        f"heat balance relative "
        f"residual {result.relative_heat_residual:.1e}"
    )


def cmd_duty(args) -> int:
    from ..analysis.duty import allowed_starts_per_hour, plot_duty, prepare_duty
    from ..analysis.limits import parse_limits
    from ..files import RunOutput, json_ready, write_table
    from ..model.figures import set_overrides
    from ..model.params import parse_assignments

    overrides = parse_assignments(args.set)
    limits = parse_limits(args.limit)
    runner, spec = prepare_duty(args.scenario, args.params, overrides, args.rtol, "--set")
    starts = args.starts if args.starts is not None else spec.starts
    interval = args.interval if args.interval is not None else spec.interval
    sep = args.separator_limit if args.separator_limit is not None else spec.separator_limit
    sump = args.sump_limit if args.sump_limit is not None else spec.sump_limit
    check_duty_options(interval, starts, args.output_interval, sep, sump)
    result = runner.duty(starts, interval, dt_out=args.output_interval)
    print_duty(result, runner.params.resolved()["thermal.separator_limit"])
    summary = result.summary()
    verdicts = judge_starts(limits, result)
    if limits:
        summary["limits"] = [
            {"start": k, **v.describe()} for k, vs in enumerate(verdicts, 1) for v in vs
        ]
        summary["limits_passed"] = all(v.passed for vs in verdicts for v in vs)
    summary["duty_limits"] = {"separator": sep, "sump": sump}  # of --allowed
    summary["overrides"] = {k: str(v) for k, v in overrides.items()}
    if args.allowed:
        allowed = allowed_starts_per_hour(runner, sep, sump)
        summary["allowed"] = allowed.as_dict()
        print(
            f"  allowed starts per hour: {allowed.starts_per_hour:.2f}, so "
            f"{allowed.whole_starts} per hour (limit {sep:g} degC separator, {sump:g} degC "
            f"sump; binding: {allowed.binding})"
        )
        if allowed.state is not None:
            r = allowed.state.report
            sp = "-" if r.peak_sump_temperature is None else f"{r.peak_sump_temperature:.2f}"
            print(
                f"  periodic state there: separator {r.peak_separator_temperature:.2f} degC, "
                f"sump {sp} degC"
            )
    name = f"duty-{runner.scenario.name}"
    if args.params:
        name += f"-{runner.params.name}"
    out = Path(args.out) if args.out else Path("out") / name

    def save():
        with RunOutput(out, overwrite=args.overwrite) as run:
            import pandas as pd

            from ..core import OUTPUTS

            frame = pd.DataFrame(result.rows, columns=[c.name for c in OUTPUTS])
            frame.attrs["units"] = {c.name: c.unit for c in OUTPUTS}
            write_table(run.path("duty_timeseries.csv"), frame, "csv", False, run.run_id)
            if not args.no_plot:
                plot_duty(
                    result,
                    runner.params,
                    run.path("duty.png"),
                    separator_limit=sep,
                    sump_limit=sump,
                    overrides=set_overrides(runner.params),
                )
            return run.commit(json_ready(summary))

    files = write(out, save)
    print(f"  wrote {', '.join(f.name for f in files)} to {out}/")
    failed = 0
    for k, vs in enumerate(verdicts, 1):
        for v in vs:
            if not v.passed or k == len(verdicts):
                print(f"  start {k}: {v}")
            failed += not v.passed
    if failed:
        print(f"  {failed} limit verdicts failed over {len(verdicts)} starts")
    return LIMIT_FAILED if failed else 0


def judge_starts(limits, result) -> list:
    """Each start's verdicts: its run results (peak, heat, lockup) and, for a limit on an
    output channel (sump_temperature, ...), that channel's extreme over the start's own
    rows."""
    from ..analysis.limits import judge

    out = []
    t = result.rows[:, 0] if result.rows is not None else None
    for k, s in enumerate(result.starts):
        values = {
            "peak_disc_temperature": s.peak_separator_temperature,
            "time_of_peak": s.time_of_peak,
            "clutch_heat": s.clutch_heat,
            "lockup_time": math.nan if s.lockup_time is None else s.lockup_time,
        }
        series = None
        if t is not None:
            end = result.starts[k + 1].start_time if k + 1 < len(result.starts) else math.inf
            rows = result.rows[(t >= s.start_time) & (t < end)]
            series = {c.name: rows[:, c.id] for c in OUTPUTS}
        out.append(judge(limits, values, series))
    return out
