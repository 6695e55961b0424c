"""``cstsim htc fit``: the groove-flow HTC's coefficients fitted to a measured map."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import add_params_option, write


def add_commands(sub, common: argparse.ArgumentParser) -> None:
    h = sub.add_parser("htc", parents=[common], help="the groove-flow HTC: fit it to a map")
    hs = h.add_subparsers(dest="htc_command", required=True)
    f = hs.add_parser(
        "fit",
        parents=[common],
        help="fit the groove-flow coefficients to a measured HTC map",
        description="Fit thermal.groove_coefficient, thermal.slip_coefficient and "
        "thermal.htc_pressure_reference of the groove-flow HTC (docs/model.md section 11) "
        "to a map HTC(F_app, |omega_slip|) measured on the clutch whose grooves, lube flow "
        "and oil the parameter set gives; the model's value is the table-equivalent HTC of "
        "one face with the oil and the separator at the set's ambient temperature. Writes "
        "the coefficients to a TOML file that a set can take as its base or copy.",
    )
    f.add_argument("map", help="built-in HTC table name or a CSV table (the format of thermal.htc)")
    add_params_option(f, "ivanovic2009")
    f.add_argument(
        "--no-pressure", action="store_true", help="fit C_g and C_r only, no pressure factor"
    )
    f.add_argument("--out", help="TOML file to write (default out/htc-fit-<set>.toml)")
    f.set_defaults(func=cmd_fit)


def cmd_fit(args) -> int:
    from ..analysis.htcfit import fit_htc_map

    fit = fit_htc_map(args.map, args.params, fit_pressure=not args.no_pressure)
    out = Path(args.out) if args.out else Path("out") / f"htc-fit-{fit.params}.toml"

    def save():
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(fit.toml())
        return out

    write(out, save)
    print(f"cstsim htc fit: {fit.table.label} with the geometry of {fit.params}")
    for k, v in fit.coefficients.items():
        unit = " Pa" if k == "htc_pressure_reference" else ""
        print(f"  thermal.{k:24s} {v:.4g}{unit}")
    n_f, n_n = fit.model.shape
    print(
        f"  RMS {fit.rms:.3g} W/(m^2 K) over the {n_f} x {n_n} grid "
        f"({100 * fit.rms_relative:.2g} % relative), largest error {fit.max_abs:.3g} W/(m^2 K)"
    )
    print(f"  wrote {out}")
    return 0
