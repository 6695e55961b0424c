"""``cstsim run`` and ``cstsim scenarios``: one run of a scenario, and the built-in
scenarios."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..files import out_name
from ..model import DEFAULT_RTOL, DEFAULT_SCENARIO
from .common import (
    LIMIT_FAILED,
    add_implausible_option,
    add_limit_option,
    add_output_options,
    add_params_option,
    add_set_option,
    finite_float,
    fmt_time,
    output_options,
    write,
)


def add_commands(sub, common: argparse.ArgumentParser) -> None:
    r = sub.add_parser(
        "run", parents=[common], help="run a scenario and write timeseries, summary and a figure"
    )
    r.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help=f"built-in scenario name or scenario TOML (default {DEFAULT_SCENARIO})",
    )
    add_params_option(r)
    add_set_option(r, " or scenario setting, e.g. thermal.htc=375 or scenario.duration=200")
    r.add_argument("--out", help="output directory (default out/<scenario>)")
    r.add_argument("--output-interval", type=finite_float, help="seconds between output rows")
    r.add_argument("--duration", type=finite_float, help="end time in seconds")
    r.add_argument(
        "--rtol", type=finite_float, default=DEFAULT_RTOL, help="solver relative tolerance"
    )
    r.add_argument(
        "--max-step",
        type=finite_float,
        default=0.0,
        help="largest solver step in s (0, the default: no limit)",
    )
    r.add_argument(
        "--fixed-step",
        type=finite_float,
        default=0.0,
        help="integrate with this fixed step in s (real-time use) instead of adaptively "
        "(0, the default: adaptive)",
    )
    r.add_argument("--no-plot", action="store_true", help="skip the PNG overview")
    add_output_options(r)
    add_limit_option(r)
    add_implausible_option(r)
    r.set_defaults(func=cmd_run)

    s = sub.add_parser("scenarios", parents=[common], help="list the built-in scenarios")
    s.set_defaults(func=cmd_scenarios)


def print_summary(result, files) -> None:
    from ..model.belt import ratio_text

    s = result.summary
    e = s["energy"]
    sv = s["solver"]
    print(f"cstsim run: {result.scenario.name} on {result.params.name}, {s['duration']:g} s")
    print(
        f"  peak disc temperature  {s['peak_disc_temperature']:.2f} degC at "
        f"{s['time_of_peak']:.2f} s"
    )
    print(f"  clutch heat            {s['clutch_heat'] / 1e6:.4g} MJ")
    if result.scenario.kinematics == "gearbox":
        if result.params.display("load.model") == "conveyor":
            print(f"  conveyor breakaway     {fmt_time(s['conveyor_breakaway_time'])}")
        print(f"  lockup                 {fmt_time(s['lockup_time'])}")
        if s["peak_motor_current"] is not None:
            print(f"  peak motor current     {s['peak_motor_current']:.0f} A")
        if "mesh_heat" in e:
            print(f"  mesh and bearing loss  {e['mesh_heat'] / 1e6:.4g} MJ into the oil")
        print(f"  energy balance         relative residual {e['relative_residual']:.1e}")
    c = s["cooling"]
    if c["peak_outlet_temperature"] is not None:
        sump = c["peak_sump_temperature"]
        print(
            f"  oil                    pack outlet peak {c['peak_outlet_temperature']:.2f} degC"
            + ("" if sump is None else f", sump peak {sump:.2f} degC")
        )
    b = s.get("belt", {})
    if b.get("peak_tension") is not None:  # an elastic belt
        ratio = b.get("peak_dynamic_ratio")
        print(
            f"  belt peak tension      {b['peak_tension'] / 1e3:.0f} kN at "
            f"{b['peak_tension_time']:.1f} s"
            + ("" if ratio is None else f" ({ratio:.2f} x steady running)")
            + f", sag margin {min(b['sag_margin_carry'], b['sag_margin_return']) / 1e3:.0f} kN"
        )
        print(
            f"  head pulley            {ratio_text(b['max_tension_ratio'], b['slip_limit'])} "
            f"(slip margin {b['min_slip_margin'] / 1e3:.0f} kN at "
            f"{b['min_slip_margin_time']:.1f} s)"
        )
    for d in s.get("drives", [])[1:]:  # the followers; the lines above are the head drive's
        share = d["share_after_ramp"]
        got = "no share after the ramp" if share is None else f"share {share:.4f}"
        pulley = (
            ""
            if d.get("min_slip_margin") is None
            else f", {ratio_text(d.get('max_tension_ratio'), d['slip_limit'])} (slip margin "
            f"{d['min_slip_margin'] / 1e3:.0f} kN at {d['min_slip_margin_time']:.1f} s)"
        )
        print(
            f"  drive {d['name']} ({d['position']}) {got} (set {d['share_set']:g}), "
            f"{d['clutch_heat'] / 1e6:.4g} MJ, peak {d['peak_disc_temperature']:.2f} degC"
            f"{pulley}"
        )
    if "belt" in s and "relative_residual" in s["belt"].get("energy", {}):
        print(
            "  belt energy balance    relative residual "
            f"{s['belt']['energy']['relative_residual']:.1e} (the belt and all its drives)"
        )
    print(
        f"  heat balance           relative residual "
        f"{s['thermal_balance']['relative_residual']:.1e}"
    )
    print(
        f"  solver                 {sv['method']}, {sv['steps']} steps "
        f"({sv['rejected_steps']} rejected), {sv['rhs_evaluations']} RHS evaluations, "
        f"{sv['state_events']} events, {sv['wall_time'] * 1e3:.2f} ms"
    )
    for w in s.get("warnings", []):
        print(f"  warning: {w}")
    if files:
        folder = files[0].parent
        print(f"  wrote {', '.join(str(f.name) for f in files)} to {folder}/")


def cmd_run(args) -> int:
    from ..analysis.limits import judge, judge_drives, parse_limits, unjudged
    from ..errors import ParameterError
    from ..model.params import parse_assignments
    from ..model.simulation import simulate

    overrides = parse_assignments(args.set)
    limits = parse_limits(args.limit)
    result = simulate(
        args.scenario,
        args.params,
        overrides=overrides,
        rtol=args.rtol,
        output_interval=args.output_interval,
        duration=args.duration,
        max_step=args.max_step,
        fixed_step=args.fixed_step,
        overrides_origin="--set",
        allow_implausible=args.allow_implausible,
    )
    if args.out:
        out = Path(args.out)
    else:
        name = result.scenario.name
        if args.params:
            name += f"-{result.params.name}"
        out = Path("out") / out_name(name)
    if result.drives:  # every drive judged, the followers by their own runs
        verdicts = judge_drives(
            limits,
            [("head", result.results, result.outputs)]
            + [(d.spec.name, d.results, d.outputs) for d in result.drives],
        )
    else:
        verdicts = judge(limits, result.results, result.outputs)
    problems = unjudged([verdicts])
    if problems:
        raise ParameterError(problems)
    if limits:
        result.summary["limits"] = [v.describe() for v in verdicts]
        result.summary["limits_passed"] = all(v.passed for v in verdicts)
    output = output_options(args, result.scenario.output)
    files = write(
        out,
        lambda: result.save(out, plot=not args.no_plot, output=output, overwrite=args.overwrite),
    )
    print_summary(result, files)
    for v in verdicts:
        print(f"  {v}")
    return LIMIT_FAILED if not all(v.passed for v in verdicts) else 0


def cmd_scenarios(args) -> int:
    from ..model.scenario import builtin_scenarios, load_scenario

    scenarios = [(name, load_scenario(name)) for name in builtin_scenarios()]
    wide = max((len(name) for name, _ in scenarios), default=14)
    sets = max((len(scn.params) for _, scn in scenarios), default=14)
    for name, scn in scenarios:
        print(f"{name:{wide}s} on {scn.params:{sets}s} {scn.duration:6g} s  {scn.description}")
    return 0
