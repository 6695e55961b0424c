"""``cstsim sensitivity``: one-at-a-time, Sobol, Morris and Monte Carlo studies."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..files import check_output_folder, out_name
from ..text import count
from .common import batch_status, positive_int, seed_int, write

METHODS = {
    "oat": (
        "one at a time: each factor alone moved by the study's steps (thesis Ch. 6)",
        "Each factor alone is moved by the relative steps of [oat] steps (default +-10 %, "
        "+-20 %) from its nominal value, every other factor nominal. Writes R_comp, R_norm "
        "and dT_max per factor and step (thesis Table 6.2), a ranking, the temperature curves "
        "and a tornado chart. Study settings: [oat] steps, series_points.",
    ),
    "sobol": (
        "global variance-based indices S1 and ST (Saltelli sampling, SALib)",
        "First-order and total Sobol indices of every output from a Saltelli sample of "
        "n x (2 k + 2) runs over the factors' laws, with bootstrap 95 % intervals and the "
        "outputs' spread. Study settings: [sobol] n, second_order, resamples.",
    ),
    "morris": (
        "elementary effects mu* and sigma (Morris screening, SALib)",
        "Morris screening: r trajectories of k + 1 runs on a grid of levels; mu* ranks the "
        "factors, sigma shows interaction or nonlinearity. Study settings: [morris] "
        "trajectories, levels, resamples, quantiles.",
    ),
    "mc": (
        "Monte Carlo: the outputs' distributions and the temperature band over time",
        "n random runs over the factors' laws: percentiles of every output, the probability "
        "of exceeding a temperature limit, and the disc temperature band over time. Study "
        "settings: [mc] n, percentiles, series_points, temperature_limit.",
    ),
}


def add_commands(sub, common: argparse.ArgumentParser) -> None:
    se = sub.add_parser(
        "sensitivity",
        parents=[common],
        help="one-at-a-time, Sobol, Morris or Monte Carlo study (tables, plots, HTML report)",
        description="Sensitivity studies of a study file (docs/sensitivity.md): "
        + "; ".join(f"{k}: {short}" for k, (short, _) in METHODS.items())
        + ". cstsim sensitivity METHOD --help tells more.",
    )
    methods = se.add_subparsers(dest="method", required=True, metavar="METHOD")
    for name, (short, long) in METHODS.items():
        m = methods.add_parser(name, parents=[common], help=short, description=long)
        m.add_argument("study", help="study TOML file or built-in study name (thesis-ch6, ...)")
        m.add_argument("--out", help=f"output directory (default out/<study>-{name})")
        where = m.add_mutually_exclusive_group()
        where.add_argument(
            "--workers",
            type=positive_int,
            help="local worker threads, at least 1 (default: all cores)",
        )
        where.add_argument(
            "--scheduler",
            metavar="ADDR",
            help="run on the Dask cluster at ADDR, e.g. tcp://10.0.0.5:8786",
        )
        m.add_argument("--seed", type=seed_int, help="override the study's seed")
        m.add_argument(
            "--overwrite",
            action="store_true",
            help="replace an output folder that holds files other than an earlier run's",
        )
        m.set_defaults(func=cmd_sensitivity)


def cmd_sensitivity(args) -> int:
    from ..analysis import sensitivity
    from ..analysis.batch import dask_executor
    from ..analysis.study import load_study

    study = load_study(args.study)
    if args.seed is not None:
        study.seed = args.seed
    out = Path(args.out) if args.out else Path("out") / out_name(f"{study.name}-{args.method}")
    check_output_folder(out, args.overwrite)  # before a study of minutes or hours
    if args.scheduler:
        with dask_executor(args.scheduler) as executor:
            result = sensitivity.ANALYSES[args.method](study, executor=executor)
    else:
        result = sensitivity.ANALYSES[args.method](study, workers=args.workers)
    files = write(out, lambda: sensitivity.save(result, out, overwrite=args.overwrite))
    print(
        f"cstsim sensitivity {args.method}: {study.name}, {count(result.n_runs, 'run')} "
        f"({result.n_failed} failed) in {result.wall_time:.2f} s"
    )
    for w in result.warnings:
        print(f"  warning: {w}")
    for name in sensitivity.WIDE_TABLES:
        if name in result.tables:
            print(f"\n{sensitivity.title(name)}")
            print(result.tables[name].to_string(float_format=lambda v: f"{v:.4g}", na_rep=""))
    for name, table in result.tables.items():
        if name.startswith(("sobol_", "morris_")) or name in ("nominal", "outputs", "exceedance"):
            print(f"\n{sensitivity.title(name)}")
            shown = sensitivity.display_table(name, table)
            print(shown.to_string(index=False, float_format=lambda v: f"{v:.4g}", na_rep=""))
    for note in result.notes:
        print(f"\n  note: {note}")
    print(f"\n  wrote {len(files)} files to {out}/ (open report.html)")
    return batch_status(result.n_failed)
