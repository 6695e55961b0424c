"""The ``cstsim`` command line."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from . import __version__
from .core import PARAMETERS
from .errors import CstError
from .logs import SIGNALS as LOG_SIGNALS
from .params import (
    ENUMS,
    SPECIAL_WORDS,
    builtin_names,
    builtin_path,
    builtin_sets,
    describe_parameter,
    load_parameter_set,
    parse_assignments,
)
from .scenario import DEFAULT_SCENARIO, builtin_scenarios, load_scenario
from .simulation import DEFAULT_RTOL, simulate


def _fmt_time(t):
    return "none" if t is None else f"{t:.3f} s"


def _write(out: Path, save):
    """Run ``save()``; a file system error becomes a one-line error naming ``out``."""
    try:
        return save()
    except OSError as exc:
        raise CstError(f"cannot write the results to {out}: {exc.strerror or exc}") from None


def print_summary(result, files) -> None:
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
            print(f"  conveyor breakaway     {_fmt_time(s['conveyor_breakaway_time'])}")
        print(f"  lockup                 {_fmt_time(s['lockup_time'])}")
        print(f"  energy balance         relative residual {e['relative_residual']:.1e}")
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
    overrides = parse_assignments(args.set)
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
    )
    if args.out:
        out = Path(args.out)
    else:
        name = result.scenario.name
        if args.params:
            name += f"-{result.params.name}"
        out = Path("out") / name
    files = _write(out, lambda: result.save(out, plot=not args.no_plot))
    print_summary(result, files)
    return 0


def cmd_scenarios(args) -> int:
    for name in builtin_scenarios():
        scn = load_scenario(name)
        print(f"{name:14s} on {scn.params:14s} {scn.duration:6g} s  {scn.description}")
    return 0


def cmd_params_list(args) -> int:
    print("built-in parameter sets:")
    for name in builtin_sets():
        pset = load_parameter_set(name)
        print(f"  {name:14s} {pset.description}")
    print("\nparameters (dotted names, unit of plain numbers, meaning):")
    for key, info in PARAMETERS.items():
        unit = info.unit or "-"
        extra = ""
        if key in ENUMS:
            unit = "word"
            extra = f" [{' | '.join(ENUMS[key])}]"
        elif key in SPECIAL_WORDS:
            extra = f' [or "{SPECIAL_WORDS[key]}"]'
        print(f"  {key:36s} {unit:10s} {info.description}{extra}")
    return 0


def cmd_params_show(args) -> int:
    pset = load_parameter_set(args.name)
    pset = pset.with_overrides(parse_assignments(args.set), "--set")
    nested = pset.nested()
    if args.json:
        print(json.dumps(nested, indent=2, allow_nan=False))
        return 0
    print(f"{pset.name}: {pset.description}")
    for section, values in nested.items():
        print(f"[{section}]")
        for key, value in values.items():
            full = f"{section}.{key}"
            unit = PARAMETERS[full].unit
            if value is None:
                shown = "(not set)"
            elif isinstance(value, float):
                shown = f"{value:.6g} {unit}".rstrip()
            else:
                shown = str(value)
            origin = pset.origin.get(full, "default")
            print(f"  {key:28s} = {shown:24s} # {origin}")
    return 0


def cmd_params_describe(args) -> int:
    for key in args.keys:
        if key not in PARAMETERS:
            raise CstError(f"{key}: unknown parameter")
        print(f"{key}: {describe_parameter(key)}")
    return 0


def cmd_sensitivity(args) -> int:
    from . import sensitivity
    from .batch import dask_executor
    from .study import load_study

    study = load_study(args.study)
    if args.seed is not None:
        study.seed = args.seed
    if args.scheduler:
        with dask_executor(args.scheduler) as executor:
            result = sensitivity.ANALYSES[args.method](study, executor=executor)
    else:
        result = sensitivity.ANALYSES[args.method](study, workers=args.workers)
    out = Path(args.out) if args.out else Path("out") / f"{study.name}-{args.method}"
    files = _write(out, lambda: sensitivity.save(result, out))
    print(
        f"cstsim sensitivity {args.method}: {study.name}, {result.n_runs} runs "
        f"({result.n_failed} failed) in {result.wall_time:.2f} s"
    )
    for w in result.warnings:
        print(f"  warning: {w}")
    for name in sensitivity.WIDE_TABLES:
        if name in result.tables:
            print(f"\n{sensitivity.title(name)}")
            print(result.tables[name].to_string(float_format=lambda v: f"{v:.4g}"))
    for name, table in result.tables.items():
        if name.startswith(("sobol_", "morris_")) or name in ("nominal", "outputs", "exceedance"):
            print(f"\n{sensitivity.title(name)}")
            shown = sensitivity.display_table(name, table)
            print(shown.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for note in result.notes:
        print(f"\n  note: {note}")
    print(f"\n  wrote {len(files)} files to {out}/ (open report.html)")
    return 0


COLUMN_OPTIONS = ("time", *LOG_SIGNALS)


def _read_log(args):
    from .logs import default_map_path, find_map, load_map, map_from_options, read_log

    log_path = Path(args.log)
    columns = {k: getattr(args, k) for k in COLUMN_OPTIONS if getattr(args, k, None)}
    if not log_path.exists():
        shipped = builtin_path("logs", args.log, ".csv")
        if shipped is None:
            names = builtin_names("logs", ".csv")
            raise CstError(
                f"{args.log}: no such file (nor a shipped log: {', '.join(names)} "
                f"{'is one' if len(names) == 1 else 'are'})"
            )
        log_path = shipped
    map_ref = args.map
    if columns:
        if map_ref is not None:
            raise CstError("give the columns either with --map or with column options, not both")
        return read_log(log_path, map_from_options(**columns))
    if map_ref is None:
        map_ref = find_map(log_path)
        if map_ref is None:
            raise CstError(
                f"{log_path}: no column map: give --map MAP.toml (or put "
                f"{default_map_path(log_path).name} next to the log)"
            )
    return read_log(log_path, load_map(map_ref))


def _replay(args):
    """The log of ``args`` read and replayed, as cstsim replay and fit do it."""
    from . import replay as rp

    log = _read_log(args)
    return rp.replay(log, args.params, _replay_options(args), overrides=parse_assignments(args.set))


def _replay_options(args):
    from .replay import ReplayOptions

    opts = ReplayOptions(derivative=args.derivative)
    if args.tau_comp is not None:
        opts.tau_comp = args.tau_comp
    if args.idle_window is not None:
        opts.idle_window = args.idle_window
    if args.pressure_threshold is not None:
        opts.pressure_threshold = args.pressure_threshold
    return opts


def _print_diagnostics(res) -> None:
    """The log's repairs and notes and the replay's warnings, as cstsim replay and fit
    print them (and write them to summary.json)."""
    found = res.diagnostics()
    for label, key in (("repaired", "repairs"), ("note", "notes"), ("warning", "warnings")):
        for line in found[key]:
            print(f"  {label}: {line}")


def cmd_replay(args) -> int:
    from . import replay as rp

    res = _replay(args)
    out = Path(args.out)
    files = _write(out, lambda: rp.save(res, out))
    print(
        f"cstsim replay: {res.log.source}, {len(res.signals)} samples, "
        f"{len(res.engagements)} engagement(s), parameter set {res.params.name}"
    )
    for e in res.engagements:
        lock = f"{e['lockup']:.1f} s" if e["lockup"] is not None else "none"
        print(
            f"  engagement {e['index']}: {e['start']:.1f} s -> lockup {lock} "
            f"({e['duration']:.1f} s)"
        )
        print(
            f"    heat {e['heat_model'] / 1e6:.3f} MJ (model) / {e['heat_static'] / 1e6:.3f} MJ "
            f"(input power), peak disc temperature {e['peak_disc_temperature']:.1f} degC"
        )
        print(
            f"    power overshoot {e['power_overshoot'] * 100:+.1f} %, onset difference "
            f"{e['onset_difference']:+.1f} s, idle torque {e['tau_comp']:.1f} N m"
        )
    _print_diagnostics(res)
    print(f"  wrote {len(files)} files to {out}/")
    return 0


def cmd_fit(args) -> int:
    from . import fit as ft

    res = _replay(args)
    out = Path(args.out)
    free = [n.strip() for n in args.free.split(",") if n.strip()]
    engagements = [int(x) for x in args.engagements.split(",")] if args.engagements else None
    if args.onset:
        if ft.resolve_names(free) != ["clutch.return_spring_force"]:
            raise CstError("--onset fits the return spring alone: use --free F_spring")
        est = ft.fit_spring_onset(res, engagements[0] if engagements else 1)
        print(
            f"cstsim fit --onset: return spring force {est['estimate'] / 1e3:.3f} kN puts the "
            f"modelled power onset on the measured one at {est['onset_measured']:.2f} s"
        )
        values = {est["parameter"]: est["estimate"]}
        fitted = None
    else:
        fitted = ft.fit(res, free, engagements=engagements)
        values = fitted.values()
    files = _write(out, lambda: ft.save(res, fitted, values, out))
    if fitted is not None:
        print(
            f"cstsim fit: {len(fitted.names)} parameter(s) from {res.log.source}, "
            f"{fitted.dof + len(fitted.names)} samples, {fitted.nfev} model runs, "
            f"{fitted.wall_time:.2f} s"
        )
        print(fitted.table().to_string(index=False, float_format=lambda v: f"{v:.6g}"))
        for n in fitted.notes:
            print(f"  note: {n}")
        print(f"  residual standard deviation {fitted.sigma:.4g} N m")
    _print_diagnostics(res)
    print(f"  wrote {len(files)} files to {out}/ (fitted.toml runs with cstsim run --params)")
    return 0


def cmd_synth_log(args) -> int:
    from .synthlog import write_site_log

    paths = write_site_log(
        args.out,
        name=args.name,
        seed=args.seed,
        noise=not args.no_noise,
        sample_interval=args.sample_interval,
    )
    print(
        f"cstsim synth-log: a SYNTHETIC two-start site log (seed {args.seed}, noise "
        f"{'off' if args.no_noise else 'on'})"
    )
    for kind, p in paths.items():
        print(f"  {kind:6s} {p}")
    return 0


def cmd_fmu_export(args) -> int:
    from . import fmu

    info = fmu.export(
        args.out,
        params=args.params,
        scenario=args.scenario,
        interface=args.interface,
        overrides=parse_assignments(args.set),
        rtol=args.rtol,
    )
    print(f"cstsim fmu export: {info.path} ({info.path.stat().st_size / 1024:.0f} KiB)")
    print(f"  model       {info.model_name}, FMI 2.0 {' and '.join(info.interfaces)}")
    print(f"  GUID        {info.guid}")
    print(f"  inputs      {', '.join(info.inputs) or 'none'}")
    print(
        f"  variables   {info.n_outputs} outputs, {info.n_tunable} tunable and "
        f"{info.n_fixed} fixed parameters, {info.n_states} states"
    )
    print(f"  platform    binaries/{info.platform}/ and sources/ for other platforms")
    for note in info.notes:
        print(f"  note: {note}")
    print(f"  try it      fmpy simulate {shlex.quote(str(info.path))} --show-plot")
    return 0


def cmd_validate(args) -> int:
    from .validation import format_table, run_checks

    checks = run_checks()
    print(format_table(checks))
    failed = [c for c in checks if not c.passed]
    print(f"\n{len(checks) - len(failed)} of {len(checks)} checks passed")
    return 1 if failed else 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="cstsim",
        description="Simulator of Controlled Start Transmissions: planetary gearbox, wet "
        "clutch and separator disc temperature.",
    )
    p.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    p.add_argument("--version", action="version", version=f"cstsim {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks of errors"
    )

    r = sub.add_parser(
        "run", parents=[common], help="run a scenario and write timeseries, summary and a figure"
    )
    r.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help=f"built-in scenario name or scenario TOML (default {DEFAULT_SCENARIO})",
    )
    r.add_argument(
        "--params", help="parameter set: built-in name or TOML file (default: the scenario's)"
    )
    r.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a parameter or scenario setting, e.g. thermal.htc=375 or "
        "scenario.duration=200; repeatable",
    )
    r.add_argument("--out", help="output directory (default out/<scenario>)")
    r.add_argument("--output-interval", type=float, help="seconds between output rows")
    r.add_argument("--duration", type=float, help="end time in seconds")
    r.add_argument("--rtol", type=float, default=DEFAULT_RTOL, help="solver relative tolerance")
    r.add_argument("--max-step", type=float, default=0.0, help="largest solver step in s")
    r.add_argument(
        "--fixed-step",
        type=float,
        default=0.0,
        help="integrate with this fixed step in s (real-time use) instead of adaptively",
    )
    r.add_argument("--no-plot", action="store_true", help="skip the PNG overview")
    r.set_defaults(func=cmd_run)

    s = sub.add_parser("scenarios", parents=[common], help="list the built-in scenarios")
    s.set_defaults(func=cmd_scenarios)

    pp = sub.add_parser("params", parents=[common], help="parameter sets")
    psub = pp.add_subparsers(dest="params_command", required=True)
    pl = psub.add_parser(
        "list", parents=[common], help="list built-in sets and every parameter name"
    )
    pl.set_defaults(func=cmd_params_list)
    ps = psub.add_parser(
        "show", parents=[common], help="validate a set and print its resolved SI values"
    )
    ps.add_argument("name", help="built-in name or TOML file")
    ps.add_argument("--set", action="append", metavar="KEY=VALUE")
    ps.add_argument("--json", action="store_true", help="print JSON nested by section")
    ps.set_defaults(func=cmd_params_show)
    pd = psub.add_parser("describe", parents=[common], help="describe parameters by dotted name")
    pd.add_argument("keys", nargs="+")
    pd.set_defaults(func=cmd_params_describe)

    se = sub.add_parser(
        "sensitivity",
        parents=[common],
        help="one-at-a-time, Sobol, Morris or Monte Carlo study (tables, plots, HTML report)",
    )
    se.add_argument("method", choices=["oat", "sobol", "morris", "mc"])
    se.add_argument("study", help="study TOML file or built-in study name (thesis-ch6, ...)")
    se.add_argument("--out", help="output directory (default out/<study>-<method>)")
    where = se.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker threads (default: all cores)")
    where.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="run on the Dask cluster at ADDR, e.g. tcp://10.0.0.5:8786",
    )
    se.add_argument("--seed", type=int, help="override the study's seed")
    se.set_defaults(func=cmd_sensitivity)

    def log_options(p):
        p.add_argument(
            "log",
            help="plant log, CSV or Parquet (or site-log-synthetic, the shipped synthetic example)",
        )
        p.add_argument("--map", help="column map TOML (default: LOG's name with .map.toml)")
        for name in COLUMN_OPTIONS:
            p.add_argument(
                f"--{name.replace('_', '-')}",
                dest=name,
                metavar="COLUMN[:UNIT]",
                help=f"instead of --map: the {name.replace('_', ' ')} column, e.g. "
                + {
                    "time": "t:s",
                    "input_power": "P:kW",
                    "motor_speed": "n:nominal=1490 rpm",
                    "output_speed": "v:rpm",
                    "clutch_pressure": "p:bar",
                    "oil_temperature": "T:degC",
                }[name],
            )
        p.add_argument(
            "--params",
            default="cst-example",
            help="parameter set of the drive (default cst-example)",
        )
        p.add_argument(
            "--set", action="append", metavar="KEY=VALUE", help="override a parameter; repeatable"
        )
        p.add_argument(
            "--tau-comp",
            type=float,
            metavar="N_M",
            help="idle torque at the motor [N m] instead of measuring it (Eq. 7.5)",
        )
        p.add_argument(
            "--idle-window",
            type=float,
            metavar="S",
            help="seconds of idle running before each engagement (default 30)",
        )
        p.add_argument(
            "--derivative",
            choices=["difference", "smooth"],
            default="difference",
            help="ring acceleration: Eq. 7.8 or a Savitzky-Golay derivative",
        )
        p.add_argument(
            "--pressure-threshold",
            type=float,
            metavar="FRACTION",
            help="pressure rise that marks an engagement (default 0.05 of the range)",
        )
        p.add_argument("--out", required=True, help="output directory")

    rp = sub.add_parser(
        "replay",
        parents=[common],
        help="replay a plant log: heat per start, disc temperature (thesis Ch. 7)",
    )
    log_options(rp)
    rp.set_defaults(func=cmd_replay)
    fp = sub.add_parser(
        "fit", parents=[common], help="identify parameters from a plant log, with 95 %% intervals"
    )
    log_options(fp)
    fp.add_argument(
        "--free",
        required=True,
        help="comma-separated parameters, dotted or F_spring, C1, C2, htc_scale, "
        "gamma, A_piston, beta_v",
    )
    fp.add_argument("--engagements", help="comma-separated engagement numbers (default all)")
    fp.add_argument(
        "--onset",
        action="store_true",
        help="the thesis's F_spring fit: match the onset of power (7.1.2)",
    )
    fp.set_defaults(func=cmd_fit)
    sp = sub.add_parser(
        "synth-log", parents=[common], help="write a synthetic two-start site log with known truth"
    )
    sp.add_argument("--out", required=True, help="output directory")
    sp.add_argument("--name", default="site-log")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--no-noise", action="store_true", help="no sensor noise or offsets")
    sp.add_argument("--sample-interval", type=float, default=1.0, metavar="S")
    sp.set_defaults(func=cmd_synth_log)

    fm = sub.add_parser("fmu", parents=[common], help="FMI 2.0 FMU of the model")
    fsub = fm.add_subparsers(dest="fmu_command", required=True)
    fe = fsub.add_parser(
        "export",
        parents=[common],
        help="build an FMU (Co-Simulation and/or Model Exchange) from the C core",
    )
    fe.add_argument("--out", required=True, help="path of the .fmu file to write")
    fe.add_argument(
        "--params", help="parameter set: built-in name or TOML file (default: the scenario's)"
    )
    fe.add_argument(
        "--scenario",
        default=DEFAULT_SCENARIO,
        help="configuration to export: kinematics, clutch control, inputs "
        f"(default {DEFAULT_SCENARIO})",
    )
    fe.add_argument(
        "--interface",
        choices=["cs", "me", "both"],
        default="both",
        help="Co-Simulation (the FMU's own solver), Model Exchange (the importer's) or both "
        "(default)",
    )
    fe.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a parameter or scenario setting before export, e.g. "
        "scenario.clutch_control=pressure-command; repeatable",
    )
    fe.add_argument(
        "--rtol",
        type=float,
        default=DEFAULT_RTOL,
        help="default tolerance of the co-simulation solver (an importer may set another)",
    )
    fe.set_defaults(func=cmd_fmu_export)

    v = sub.add_parser(
        "validate", parents=[common], help="run the thesis validation cases and analytic checks"
    )
    v.set_defaults(func=cmd_validate)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except CstError as exc:
        if args.debug:
            raise
        lines = getattr(exc, "problems", None) or str(exc).splitlines() or [type(exc).__name__]
        for line in lines:
            print(f"error: {line}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["main"]
