"""``cstsim params``: the built-in parameter sets and every parameter's name, unit and
meaning."""

from __future__ import annotations

import argparse
import json

from ..errors import CstError


def add_commands(sub, common: argparse.ArgumentParser) -> None:
    pp = sub.add_parser("params", parents=[common], help="parameter sets")
    psub = pp.add_subparsers(dest="params_command", required=True)
    pl = psub.add_parser(
        "list", parents=[common], help="list built-in sets and every parameter name"
    )
    pl.add_argument(
        "--set",
        metavar="NAME",
        help="a parameter set (built-in name or TOML file) whose values to show beside the names",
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


def cmd_params_list(args) -> int:
    from ..core import ENUMS, PARAMETERS
    from ..model.params import (
        KLOSS,
        MOTOR_CURVE,
        SPECIAL_WORDS,
        builtin_motor_curves,
        builtin_sets,
        load_parameter_set,
    )

    print("built-in parameter sets:")
    for name in builtin_sets():
        pset = load_parameter_set(name)
        print(f"  {name:14s} {pset.description}")
    shown = load_parameter_set(args.set) if args.set else None
    if shown is None:
        print("\nparameters (dotted names, unit of plain numbers, meaning):")
    else:
        print(f"\nparameters, with the values of {shown.name} (SI; * = set by the file):")
    for key, info in PARAMETERS.items():
        unit = info.unit or "-"
        extra = ""
        if key == MOTOR_CURVE:  # the word, or a table by name or path
            unit = "word/file"
            extra = f" [{KLOSS} | a CSV file | {' | '.join(builtin_motor_curves())}]"
        elif key in ENUMS:
            unit = "word"
            extra = f" [{' | '.join(ENUMS[key])}]"
        elif key in SPECIAL_WORDS:
            extra = f' [or "{SPECIAL_WORDS[key]}"]'
        value = ""
        if shown is not None:
            v = shown.display(key)
            mark = "*" if key in shown.origin else " "
            text = "-" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))
            value = f"{mark}{text:>14s} "
        print(f"  {key:36s} {value}{unit:10s} {info.description}{extra}")
    from ..model.scales import SCALES

    print("\nmultipliers (nominal 1; in --set, sweeps and studies, setting the parameters named):")
    for key, (label, sets, _) in SCALES.items():
        print(f"  {key:36s} {'-':10s} {label}: {', '.join(sets)}")
    return 0


def cmd_params_show(args) -> int:
    from ..core import PARAMETERS
    from ..model.params import load_parameter_set, parse_assignments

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
    from ..core import PARAMETERS
    from ..model.params import describe_parameter

    for key in args.keys:
        if key not in PARAMETERS:
            raise CstError(f"{key}: unknown parameter")
        print(f"{key}: {describe_parameter(key)}")
    return 0
