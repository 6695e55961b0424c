"""``cstsim replay``, ``cstsim fit`` and ``cstsim synth-log``: plant logs (thesis
Ch. 7) and synthetic logs with known truth."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import CstError
from ..files import builtin_names, builtin_path, check_output_folder
from ..io.signals import SIGNALS as LOG_SIGNALS
from .common import (
    add_implausible_option,
    finite_float,
    int_list,
    positive_int,
    safe_name,
    seed_int,
    write,
)

COLUMN_OPTIONS = ("time", *LOG_SIGNALS)


def log_options(p: argparse.ArgumentParser) -> None:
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
        type=finite_float,
        metavar="N_M",
        help="idle torque at the motor [N m] instead of measuring it (Eq. 7.5)",
    )
    p.add_argument(
        "--idle-window",
        type=finite_float,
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
        type=finite_float,
        metavar="FRACTION",
        help="pressure rise that marks an engagement (default 0.05 of the range)",
    )
    p.add_argument("--out", required=True, help="output directory")
    add_overwrite_option(p)
    add_implausible_option(p)


def add_overwrite_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an output folder that holds files other than an earlier run's",
    )


# engagement figures a replay draws unless told otherwise: each costs about a second
MAX_FIGURES = 50


def add_commands(sub, common: argparse.ArgumentParser) -> None:
    rp = sub.add_parser(
        "replay",
        parents=[common],
        help="replay a plant log: heat per start, disc temperature (thesis Ch. 7)",
    )
    log_options(rp)
    rp.add_argument(
        "--max-figures",
        type=positive_int,
        default=MAX_FIGURES,
        help=f"draw the figures of the first N engagements only (default {MAX_FIGURES}): "
        "a long log's figures are most of a replay's time",
    )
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
    fp.add_argument(
        "--engagements", type=int_list, help="comma-separated engagement numbers (default all)"
    )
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
    sp.add_argument("--name", type=safe_name, default="site-log")
    sp.add_argument("--seed", type=seed_int, default=0)
    sp.add_argument("--no-noise", action="store_true", help="no sensor noise or offsets")
    sp.add_argument("--sample-interval", type=finite_float, default=1.0, metavar="S")
    add_overwrite_option(sp)
    sp.set_defaults(func=cmd_synth_log)


def _read_log(args):
    from ..io.logs import default_map_path, find_map, load_map, map_from_options, read_log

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


def _overrides(args) -> dict:
    from ..model.params import parse_assignments

    return parse_assignments(args.set)


def _replay(args):
    """The log of ``args`` read and replayed, as cstsim replay and fit do it."""
    from ..analysis import replay as rp

    log = _read_log(args)
    return rp.replay(
        log,
        args.params,
        _replay_options(args),
        overrides=_overrides(args),
        allow_implausible=args.allow_implausible,
    )


def _replay_options(args):
    from ..analysis.replay import ReplayOptions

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
    from ..analysis import replay as rp

    res = _replay(args)
    out = Path(args.out)
    files = write(
        out,
        lambda: rp.save(res, out, max_figures=args.max_figures, overwrite=args.overwrite),
    )
    print(
        f"cstsim replay: {res.log.source}, {res.samples} samples, "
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
    if len(res.engagements) > args.max_figures:
        print(
            f"  note: figures of the first {args.max_figures} of {len(res.engagements)} "
            "engagements (--max-figures)"
        )
    print(f"  wrote {len(files)} files to {out}/")
    return 0


def cmd_fit(args) -> int:
    from ..analysis import fit as ft

    out = Path(args.out)
    check_output_folder(out, args.overwrite)  # before the fit's model runs
    res = _replay(args)
    free = [n.strip() for n in args.free.split(",") if n.strip()]
    engagements = args.engagements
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
    files = write(out, lambda: ft.save(res, fitted, values, out, overwrite=args.overwrite))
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
    from ..io.synthlog import write_site_log

    out = Path(args.out)
    paths = write(
        out,
        lambda: write_site_log(
            out,
            name=args.name,
            seed=args.seed,
            noise=not args.no_noise,
            sample_interval=args.sample_interval,
            overwrite=args.overwrite,
        ),
    )
    print(
        f"cstsim synth-log: a SYNTHETIC two-start site log (seed {args.seed}, noise "
        f"{'off' if args.no_noise else 'on'})"
    )
    for kind, p in paths.items():
        print(f"  {kind:6s} {p}")
    return 0
