"""``cstsim fmu export``: an FMI 2.0 FMU of the model."""

from __future__ import annotations

import argparse
import shlex

from ..model import DEFAULT_RTOL, DEFAULT_SCENARIO
from .common import finite_float


def add_commands(sub, common: argparse.ArgumentParser) -> None:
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
        type=finite_float,
        default=DEFAULT_RTOL,
        help="default tolerance of the co-simulation solver (an importer may set another)",
    )
    fe.set_defaults(func=cmd_fmu_export)


def cmd_fmu_export(args) -> int:
    from ..export import fmu
    from ..model.params import parse_assignments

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
