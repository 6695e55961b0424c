"""FMI 2.0 FMU export of the cstsim C core (Co-Simulation and Model Exchange).

One pass writes both ``modelDescription.xml`` and the adapter's
``cstsim_fmu_config.h`` (value references, start values, the HTC table, the motor's
curve), from
the core's own parameter, signal and output tables, so the two cannot drift
apart. The FMU is compiled from the same C sources the Python package uses,
with the flags of ``core/flags.mk``, against the FMI 2.0 standard headers shipped in
``core/fmi/include``, and carries those sources under ``sources/``.

Value references: outputs 1.. (the core's output id), inputs 1000 + signal id,
parameters 2000 + parameter id, the belt's channels 2900 + channel id, states 3000 + i,
state derivatives 13000 + i.
"""

from __future__ import annotations

import hashlib
import html
import math
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import __version__ as VERSION
from .._cflags import flags
from ..core import BELT_OUTPUTS, ENUMS, EVENT_INDICATOR_COUNT, OUTPUTS, PARAMETERS, SIGNALS
from ..errors import CstError
from ..model.belt import has_belt
from ..model.params import ParameterSet
from ..model.scenario import Scenario, Signal
from ..model.simulation import DEFAULT_RTOL, build_model, prepare


def model_identifier(out: Path) -> str:
    """The FMU's modelIdentifier (and binary's name), from the file name: importers
    unpack and load FMUs by it, so two different FMUs in one model need two names."""
    ident = re.sub(r"[^A-Za-z0-9_]", "_", out.stem)
    return ident if ident[:1].isalpha() else f"cstsim_{ident}"


# Parameters whose zero removes a state (no lag, no delay, an ideal valve): fixed
# parameters of the FMU, and Model Exchange refuses a value that changes the
# number of states it declares.
SHAPE = {"thermal.htc_rise_time", "thermal.htc_fall_time", "actuator.time_constant"}
VR_INPUT, VR_PARAM, VR_BELT = 1000, 2000, 2900
# states at 3000 + i and their derivatives at 13000 + i: room for the 2 000 states of an
# elastic belt of 500 elements per strand
VR_STATE, VR_DERIVATIVE = 3000, 13000
# inputs that default to a parameter (as in cstsim run): while the importer leaves
# the input unset, the FMU takes the parameter's value at initialisation
INPUT_DEFAULTS = {
    "ambient_temperature": "thermal.ambient_temperature",
    "load_torque": "load.torque",
    "motor_speed_reference": "motor.speed",
}
# outputs that are functions of the continuous states (and time) only, in every
# configuration; the others may depend directly on an input
STATE_ONLY = {
    "omega_sun",
    "omega_carrier",
    "omega_motor",
    "disc_temperature",
    "friction_coefficient",
    "clutch_heat",
    "cooling_heat",
    "input_work",
    "load_work",
    "kinetic_energy",
    "locked",
    "carrier_stuck",
    "ring_speed_reference",
}
# display units an engineer reads (value_display = factor * value + offset)
DISPLAY_UNITS = {
    "rad/s": ("rpm", 60.0 / (2.0 * math.pi)),
    "Pa": ("bar", 1e-5),
    "N": ("kN", 1e-3),
    "N*m": ("kN.m", 1e-3),
    "J": ("MJ", 1e-6),
}

# FMI unit names and SI base-unit exponents for the units the core uses
UNITS = {
    "m": ("m", {"m": 1}),
    "m^2": ("m2", {"m": 2}),
    "m^3": ("m3", {"m": 3}),
    "kg*m^2": ("kg.m2", {"kg": 1, "m": 2}),
    "kg/m^3": ("kg/m3", {"kg": 1, "m": -3}),
    "N": ("N", {"kg": 1, "m": 1, "s": -2}),
    "N*m": ("N.m", {"kg": 1, "m": 2, "s": -2}),
    "N*m*s": ("N.m.s", {"kg": 1, "m": 2, "s": -1}),
    "Pa": ("Pa", {"kg": 1, "m": -1, "s": -2}),
    "Pa*s": ("Pa.s", {"kg": 1, "m": -1, "s": -1}),
    "s": ("s", {"s": 1}),
    "rad/s": ("rad/s", {"rad": 1, "s": -1}),
    "degC": ("degC", {"K": 1}),
    "1/K": ("1/K", {"K": -1}),
    "W/m^2/K": ("W/(m2.K)", {"kg": 1, "s": -3, "K": -1}),
    "J/kg/K": ("J/(kg.K)", {"m": 2, "s": -2, "K": -1}),
    "m^2/s": ("m2/s", {"m": 2, "s": -1}),
    "W": ("W", {"kg": 1, "m": 2, "s": -3}),
    "J": ("J", {"kg": 1, "m": 2, "s": -2}),
    # the cooling's (docs/model.md section 11)
    "K": ("K", {"K": 1}),
    "K*s": ("K.s", {"K": 1, "s": 1}),
    "h": ("h", {"s": 1, "factor": 3600}),
    "kg": ("kg", {"kg": 1}),
    "kg/s": ("kg/s", {"kg": 1, "s": -1}),
    "m^3/s": ("m3/s", {"m": 3, "s": -1}),
    "W/K": ("W/K", {"kg": 1, "m": 2, "s": -3, "K": -1}),
    "W/m/K": ("W/(m.K)", {"kg": 1, "m": 1, "s": -3, "K": -1}),
    "W/m/K^2": ("W/(m.K2)", {"kg": 1, "m": 1, "s": -3, "K": -2}),
    "J/kg/K^2": ("J/(kg.K2)", {"m": 2, "s": -2, "K": -2}),
    # the belt's (docs/model.md section 12)
    "m/s": ("m/s", {"m": 1, "s": -1}),
    "kg/m": ("kg/m", {"kg": 1, "m": -1}),
    "N/m": ("N/m", {"kg": 1, "s": -2}),
    "N*s/m": ("N.s/m", {"kg": 1, "s": -1}),
    "rad": ("rad", {"rad": 1}),
    # the induction motor's (docs/model.md section 13)
    "A": ("A", {"A": 1}),
}


@dataclass
class Variable:
    name: str
    vr: int
    kind: str  # output, input, param, state, derivative
    id: int
    unit: str = ""
    description: str = ""
    causality: str = "local"
    variability: str = "continuous"
    start: float | None = None
    integer: bool = False
    index: int = 0  # inputs: position in the input list
    derivative_of: int = 0  # derivatives: 1-based index of the state variable

    @property
    def tunable(self) -> bool:
        return self.variability == "tunable"

    @property
    def settable(self) -> bool:
        return self.causality in ("parameter", "input")


def core_sources() -> Path:
    """The C core shipped with this cstsim (the repository's core/)."""
    package = Path(__file__).resolve().parents[1]  # cstsim/
    for cand in (package.parents[1] / "core", package / "core_src"):
        if (cand / "include" / "cstsim.h").is_file():
            return cand
    raise CstError(
        "the C sources of cstsim are not available to build an FMU; install "
        "cstsim from its source tree (pip install -e .)"
    )


def fmi_headers() -> Path:
    """The FMI 2.0 standard headers shipped with the C core (core/fmi/include)."""
    d = core_sources() / "fmi" / "include"
    if not (d / "fmi2Functions.h").is_file():
        raise CstError(f"the FMI 2 headers of cstsim are missing from {d}")
    return d


def platform_folder() -> str:
    bits = "64" if sys.maxsize > 2**32 else "32"
    system = platform.system()
    if system == "Linux":
        return f"linux{bits}"
    if system == "Darwin":
        return f"darwin{bits}"
    if system == "Windows":
        return f"win{bits}"
    raise CstError(f"no FMI platform name for {system}")


def variables(scn, pset, model, defaulted=()) -> tuple[list[Variable], dict]:
    """All model variables of the FMU, and facts for the XML: the outputs, the inputs,
    the parameters this configuration uses, and the continuous states with their
    derivatives.

    ``defaulted``: the inputs whose start value is a parameter's (INPUT_DEFAULTS)."""
    values = {name: model.get_param(name) for name in PARAMETERS}
    inputs = input_names(scn, values)
    out = _output_variables() + _belt_variables(model, has_belt(scn, pset))
    out += _input_variables(inputs)
    out += _parameter_variables(model, values, {INPUT_DEFAULTS[k]: k for k in defaulted})
    out += _state_variables(model.state_names(), len(out) + 1)
    return out, {"n_states": len(model.state_names()), "inputs": inputs, "values": values}


def _output_variables() -> list[Variable]:
    out = []
    for c in OUTPUTS:
        if c.name == "time":
            continue
        discrete = c.name in ("locked", "carrier_stuck")
        out.append(
            Variable(
                c.name,
                c.id,
                "output",
                c.id,
                c.unit,
                c.description,
                "output",
                "discrete" if discrete else "continuous",
            )
        )
    return out


def _belt_variables(model, with_belt: bool) -> list[Variable]:
    """With a belt (load.model = belt), its channels (cstsim_belt.def) as outputs named
    belt.*: those the configuration computes (a rigid belt has no strain, no take-up
    travel and no works of its own)."""
    if not with_belt:
        return []
    row = model.belt_outputs()
    return [
        Variable(
            f"belt.{c.name}",
            VR_BELT + c.id,
            "belt_output",
            c.id,
            c.unit,
            c.description,
            "output",
            "continuous",
        )
        for c in BELT_OUTPUTS
        if np.isfinite(row[c.id])
    ]


def _input_variables(inputs: dict[str, float]) -> list[Variable]:
    out = []
    for k, (name, start) in enumerate(inputs.items()):
        s = SIGNALS[name]
        out.append(
            Variable(
                f"{name}_in",
                VR_INPUT + s.id,
                "input",
                s.id,
                s.unit,
                f"input: {name.replace('_', ' ')}",
                "input",
                "continuous",
                start,
                index=k,
            )
        )
    return out


def _parameter_variables(model, values: dict, shadow: dict[str, str]) -> list[Variable]:
    """The parameters set and used; ``shadow``: parameter -> the input it starts."""
    out = []
    for name, info in PARAMETERS.items():
        v = values[name]
        if not math.isfinite(v):
            continue  # not set, or a rule (from-oil, supply, ambient): not exposed
        if not model.param_used(name):
            continue  # this configuration does not use it
        enum = name in ENUMS
        if enum:  # a choice of equations and states: export again to change it
            causality, variability = "local", "constant"
        elif info.tunable and name not in shadow:
            causality, variability = "parameter", "tunable"
        else:
            causality, variability = "parameter", "fixed"
        desc = info.description
        if name in SHAPE:
            desc += " (0 removes a state: refused by a Model Exchange import)"
        if name in shadow:
            desc += (
                f" (also the start of input {shadow[name]}_in, while the importer leaves "
                "that input unset)"
            )
        if enum:
            desc += " (" + ", ".join(f"{c} = {w}" for w, c in ENUMS[name].items()) + ")"
        out.append(
            Variable(
                name,
                VR_PARAM + info.id,
                "param",
                info.id,
                info.unit,
                desc,
                causality,
                variability,
                float(v),
                integer=enum or info.is_count,
            )
        )
    return out


def _state_variables(state_names: list[str], first_state: int) -> list[Variable]:
    """The continuous states, then their derivatives (``first_state``: the 1-based index
    of the first state among all variables)."""
    out: list[Variable] = []
    n = len(state_names)
    for i, sname in enumerate(state_names):
        ident = re.sub(r"[^A-Za-z0-9_]+", "_", sname).strip("_")
        out.append(
            Variable(
                f"state.{ident}",
                VR_STATE + i,
                "state",
                i,
                description=f"continuous state {i}: {sname}",
            )
        )
    for i in range(n):
        sname = out[i].name
        out.append(
            Variable(
                f"der({sname})",
                VR_DERIVATIVE + i,
                "derivative",
                i,
                description=f"time derivative of {sname}",
                derivative_of=first_state + i,
            )
        )
    return out


def input_names(scn, values) -> dict[str, float]:
    """The FMU's inputs for this configuration, with their start values."""
    names: dict[str, float] = {}
    # a scenario's input (constant or table) gives the start value: its value at t = 0
    const = {k: float(np.interp(0.0, s.time, s.value)) for k, s in scn.inputs.items()}
    if scn.kinematics == "prescribed-slip":
        names["slip_speed"] = const.get("slip_speed", 0.0)
    if scn.clutch_control == "prescribed-torque":
        names["clutch_torque"] = const.get("clutch_torque", 0.0)
    if scn.clutch_control == "prescribed-force" or "applied_force" in const:
        names["applied_force"] = const.get("applied_force", 0.0)
    if scn.clutch_control == "pressure-command":
        names["pressure_command"] = const.get("pressure_command", 0.0)
    if scn.kinematics == "gearbox":
        motor = int(values["motor.model"])
        if motor == ENUMS["motor.model"]["pi"]:
            names["motor_speed_reference"] = const.get(
                "motor_speed_reference", values["motor.speed"]
            )
        if motor == ENUMS["motor.model"]["torque"]:
            names["motor_torque"] = const.get("motor_torque", 0.0)
        if int(values["load.model"]) == ENUMS["load.model"]["torque"]:
            names["load_torque"] = const.get("load_torque", values["load.torque"])
    names["ambient_temperature"] = const.get(
        "ambient_temperature", values["thermal.ambient_temperature"]
    )
    return names


def _num(x: float) -> str:
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return repr(float(x))


def config_header(
    vars_: list[Variable], pset, facts: dict, guid: str, rtol: float, interfaces: set[str]
) -> str:
    values = facts["values"]
    table = pset.htc_table if math.isnan(values["thermal.htc"]) else None
    induction = values["motor.model"] == ENUMS["motor.model"]["induction"]
    curve = pset.curve_in_use() if induction else None
    kinds = {
        "output": "CST_FMU_OUTPUT",
        "belt_output": "CST_FMU_BELT_OUTPUT",
        "input": "CST_FMU_INPUT",
        "param": "CST_FMU_PARAM",
        "state": "CST_FMU_STATE",
        "derivative": "CST_FMU_DERIVATIVE",
    }
    lines = [
        "/* Generated by cstsim fmu export together with modelDescription.xml: do not edit. */",
        "#ifndef CSTSIM_FMU_CONFIG_H",
        "#define CSTSIM_FMU_CONFIG_H",
        "#include <math.h>",
        "#include <stddef.h>",
        "",
        f'#define CST_FMU_GUID "{guid}"',
        f"#define CST_FMU_N_STATES {facts['n_states']}",
        f"#define CST_FMU_RTOL {rtol!r}",
        f"#define CST_FMU_HAS_CS {int('cs' in interfaces)}",
        f"#define CST_FMU_HAS_ME {int('me' in interfaces)}",
        "",
        "enum {",
        "    CST_FMU_OUTPUT,",
        "    CST_FMU_INPUT,",
        "    CST_FMU_PARAM,",
        "    CST_FMU_STATE,",
        "    CST_FMU_DERIVATIVE,",
        "    CST_FMU_BELT_OUTPUT",
        "};",
        "typedef struct cst_fmu_var {",
        "    unsigned vr;",
        "    int kind, id, index, is_integer, settable, tunable;",
        "    const char *name;",
        "} cst_fmu_var;",
        "",
        "static const cst_fmu_var CST_FMU_VARS[] = {",
    ]
    for v in sorted(vars_, key=lambda v: v.vr):  # the adapter looks them up by bisection
        lines.append(
            f"    {{{v.vr}u, {kinds[v.kind]}, {v.id}, {v.index}, {int(v.integer)}, "
            f'{int(v.settable)}, {int(v.tunable)}, "{v.name}"}},'
        )
    lines += [
        "};",
        "#define CST_FMU_N_VARS (sizeof CST_FMU_VARS / sizeof CST_FMU_VARS[0])",
        "",
        "static const double CST_FMU_PARAM_START[] = {",
    ]
    for name in PARAMETERS:
        lines.append(f"    {_num(values[name])}, /* {name} */")
    lines.append("};")
    inputs = facts["inputs"]
    ids = [str(SIGNALS[k].id) for k in inputs] or ["0"]
    starts = [_num(v) for v in inputs.values()] or ["0.0"]
    param_of = [
        str(PARAMETERS[INPUT_DEFAULTS[k]].id) if k in facts["defaulted"] else "-1" for k in inputs
    ] or ["-1"]
    lines += [
        f"#define CST_FMU_N_INPUTS {len(inputs)}",
        f"static const int CST_FMU_INPUT_PARAM[] = {{{', '.join(param_of)}}};",
        f"static const int CST_FMU_INPUT_IDS[] = {{{', '.join(ids)}}};",
        f"static const double CST_FMU_INPUT_START[] = {{{', '.join(starts)}}};",
    ]
    if table is not None:
        nf, nn = len(table.force), len(table.speed)
        lines += [
            f"#define CST_FMU_HTC_NF {nf}",
            f"#define CST_FMU_HTC_NN {nn}",
            "static const double CST_FMU_HTC_FORCE[] = {"
            + ", ".join(_num(x) for x in table.force)
            + "};",
            "static const double CST_FMU_HTC_SPEED[] = {"
            + ", ".join(_num(x) for x in table.speed)
            + "};",
            "static const double CST_FMU_HTC_VALUES[] = {"
            + ", ".join(_num(x) for x in np.ravel(table.values))
            + "};",
        ]
    else:
        lines += [
            "#define CST_FMU_HTC_NF 0",
            "#define CST_FMU_HTC_NN 0",
            "static const double CST_FMU_HTC_FORCE[] = {0.0};",
            "static const double CST_FMU_HTC_SPEED[] = {0.0};",
            "static const double CST_FMU_HTC_VALUES[] = {0.0};",
        ]
    # the induction motor's curve as points, in the core's units (what build_model gave it)
    slip, torque, current = (np.zeros(1), np.zeros(1), None)
    if curve is not None:
        slip, torque, current, _ = curve.core_arrays(values)
    lines += [
        f"#define CST_FMU_MOTOR_CURVE_N {len(slip) if curve is not None else 0}",
        f"#define CST_FMU_MOTOR_CURVE_HAS_CURRENT {int(current is not None)}",
        "static const double CST_FMU_MOTOR_CURVE_SLIP[] = {"
        + ", ".join(_num(x) for x in slip)
        + "};",
        "static const double CST_FMU_MOTOR_CURVE_TORQUE[] = {"
        + ", ".join(_num(x) for x in torque)
        + "};",
        "static const double CST_FMU_MOTOR_CURVE_CURRENT[] = {"
        + ", ".join(_num(x) for x in (current if current is not None else [0.0]))
        + "};",
    ]
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def dependencies(vars_: list[Variable], facts: dict) -> dict[int, list[int]]:
    """For each output's value reference, the 1-based indices of the knowns (inputs and
    states) it may depend on directly; conservative where the model has a choice."""
    index = {v.vr: k for k, v in enumerate(vars_, start=1)}
    states = [index[v.vr] for v in vars_ if v.kind == "state"]
    inputs = {v.name.removesuffix("_in"): index[v.vr] for v in vars_ if v.kind == "input"}
    values = facts["values"]
    lagged_htc = values["thermal.htc_rise_time"] > 0
    valve_lag = values["actuator.time_constant"] > 0
    deps = {}
    for v in vars_:
        if v.kind == "belt_output":  # the belt's states and the carrier's speed
            deps[v.vr] = states
            continue
        if v.kind != "output":
            continue
        if v.name == "ambient_temperature":
            direct = [inputs["ambient_temperature"]]
        elif (
            v.name in STATE_ONLY
            or (v.name == "htc" and lagged_htc)
            or (v.name == "pressure" and valve_lag)
            or (v.name == "omega_ring" and "slip_speed" not in inputs)
        ):
            direct = []
        else:  # the algebraic part of the model: every input but the oil temperature
            direct = [k for name, k in inputs.items() if name != "ambient_temperature"]
        deps[v.vr] = sorted(direct + states)
    return deps


def model_description(
    vars_: list[Variable],
    scn,
    pset,
    facts: dict,
    guid: str,
    rtol: float,
    interfaces: set[str],
    duration: float,
) -> str:
    """modelDescription.xml: the head and interfaces, the units, the variables and the
    model structure."""
    lines = _xml_head(scn, pset, facts, guid, interfaces)
    lines += _xml_units(sorted({v.unit for v in vars_ if v.unit}))
    lines += [
        "  <LogCategories>",
        '    <Category name="logStatusError" description="errors"/>',
        '    <Category name="logAll" description="everything"/>',
        "  </LogCategories>",
        f'  <DefaultExperiment startTime="0" stopTime="{duration:g}" tolerance="{rtol:g}" '
        f'stepSize="{scn.output_interval:g}"/>',
        "  <ModelVariables>",
    ]
    lines += [_xml_variable(k, v) for k, v in enumerate(vars_, start=1)]
    lines.append("  </ModelVariables>")
    lines += _xml_structure(vars_, facts)
    lines += ["</fmiModelDescription>", ""]
    return "\n".join(lines)


def _xml_head(scn, pset, facts: dict, guid: str, interfaces: set[str]) -> list[str]:
    e = html.escape
    sources = "".join(f'<File name="{e(n)}"/>' for n in facts["c_files"])
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName="cstsim {e(scn.name)} on '
        f'{e(pset.name)}" guid="{guid}" description="Controlled Start Transmission: planetary '
        'gearbox, wet clutch and separator disc temperature (cstsim, after Martinsson 2015)" '
        f'generationTool="cstsim {VERSION}" version="{VERSION}" license="MIT" '
        'copyright="cstsim contributors" '
        f'variableNamingConvention="structured" '
        f'numberOfEventIndicators="{EVENT_INDICATOR_COUNT}">',
    ]
    common = (
        'canGetAndSetFMUstate="true" canSerializeFMUstate="true" '
        'providesDirectionalDerivative="false" canNotUseMemoryManagementFunctions="true"'
    )
    if "me" in interfaces:
        lines.append(
            f'  <ModelExchange modelIdentifier="{facts["identifier"]}" {common} '
            f'completedIntegratorStepNotNeeded="false"><SourceFiles>{sources}</SourceFiles>'
            "</ModelExchange>"
        )
    if "cs" in interfaces:
        lines.append(
            f'  <CoSimulation modelIdentifier="{facts["identifier"]}" {common} '
            'canHandleVariableCommunicationStepSize="true" '
            'canInterpolateInputs="false" maxOutputDerivativeOrder="0">'
            f"<SourceFiles>{sources}</SourceFiles></CoSimulation>"
        )
    return lines


def _xml_units(used: list[str]) -> list[str]:
    e = html.escape
    lines = ["  <UnitDefinitions>"]
    for u in used:
        name, base = UNITS[u]
        attrs = " ".join(f'{k}="{v}"' for k, v in base.items())
        if u == "degC":
            attrs += ' offset="273.15"'
        display = ""
        if u in DISPLAY_UNITS:
            dname, factor = DISPLAY_UNITS[u]
            display = f'<DisplayUnit name="{e(dname)}" factor="{factor!r}"/>'
        lines.append(f'    <Unit name="{e(name)}"><BaseUnit {attrs}/>{display}</Unit>')
    lines.append("  </UnitDefinitions>")
    return lines


def _xml_variable(k: int, v: Variable) -> str:
    """The ScalarVariable of ``v``, the ``k``-th (1-based, as the structure counts)."""
    e = html.escape
    fields = [
        f'name="{e(v.name)}"',
        f'valueReference="{v.vr}"',
        f'description="{e(v.description)}"',
    ]
    if v.causality != "local" or v.kind in ("param",):
        fields.append(f'causality="{v.causality}"')
    fields.append(f'variability="{v.variability}"')
    if v.kind == "param":
        fields.append('initial="exact"')
    elif v.kind in ("state", "output", "derivative"):
        fields.append('initial="calculated"')
    typ = "Integer" if v.integer else "Real"
    tattrs = []
    if not v.integer and v.unit:
        tattrs.append(f'unit="{e(UNITS[v.unit][0])}"')
        if v.unit in DISPLAY_UNITS:
            tattrs.append(f'displayUnit="{e(DISPLAY_UNITS[v.unit][0])}"')
    if v.kind == "derivative":
        tattrs.append(f'derivative="{v.derivative_of}"')
    if v.start is not None:
        tattrs.append(f'start="{int(v.start) if v.integer else repr(float(v.start))}"')
    return (
        f"    <ScalarVariable {' '.join(fields)}><{typ} {' '.join(tattrs)}/>"
        f"</ScalarVariable> <!-- {k} -->"
    )


def _xml_structure(vars_: list[Variable], facts: dict) -> list[str]:
    lines = ["  <ModelStructure>", "    <Outputs>"]
    index = {v.vr: k for k, v in enumerate(vars_, start=1)}
    outs = [v for v in vars_ if v.kind == "output"]
    ders = [v for v in vars_ if v.kind == "derivative"]
    deps = dependencies(vars_, facts)
    for v in outs:
        listed = " ".join(map(str, deps[v.vr]))
        lines.append(f'      <Unknown index="{index[v.vr]}" dependencies="{listed}"/>')
    lines.append("    </Outputs>")
    if ders:
        lines.append("    <Derivatives>")
        for v in ders:
            lines.append(f'      <Unknown index="{index[v.vr]}"/>')
        lines.append("    </Derivatives>")
    lines.append("    <InitialUnknowns>")
    for v in sorted(
        outs + ders + [v for v in vars_ if v.kind == "state"], key=lambda v: index[v.vr]
    ):
        lines.append(f'      <Unknown index="{index[v.vr]}"/>')
    lines += ["    </InitialUnknowns>", "  </ModelStructure>"]
    return lines


def documentation(scn, pset, facts, interfaces) -> str:
    e = html.escape
    inputs = ", ".join(e(f"{k}_in") for k in facts["inputs"]) or "none"
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>cstsim FMU</title></head>"
        "<body><h1>cstsim FMU</h1>"
        f"<p>Controlled Start Transmission model of cstsim {VERSION}, configured as scenario "
        f"<b>{e(scn.name)}</b> ({e(scn.kinematics)}, clutch {e(scn.clutch_control)}) on the "
        f"parameter set <b>{e(pset.name)}</b>. Interfaces: "
        f"{', '.join(sorted(interfaces)).upper()}.</p>"
        f"<p>Inputs: {inputs}. Outputs: speeds [rad/s], torques [N.m], pressure [Pa], "
        "applied force [N], clutch power [W], separator disc temperature [degC], HTC, "
        "locked (0/1) and the energy integrals.</p>"
        "<p>Signs follow the thesis: in normal operation the sun and the carrier turn "
        "negative, the ring positive; load and clutch torques are positive when they brake. "
        "Co-Simulation runs cstsim's own adaptive Rosenbrock solver with event location "
        "between communication points; inputs are held over a step. Model Exchange exposes "
        f"{facts['n_states']} states and the event indicators of lockup, breakaway, "
        "controller limits, engagement and HTC switching; it interpolates the delayed HTC "
        "between completed integrator steps, so keep the importer's output interval well "
        "below the HTC delay.</p>"
        "<p>Enumerations (lockup, motor, load model, kinematics, clutch control) are "
        "constants of this FMU: export it again (cstsim fmu export --scenario/--set) to "
        "change them. Tunable parameters may change during a run, fixed ones before "
        "initialisation.</p>"
        "<p>The C sources are under sources/: compile all .c files with the FMI 2 headers on "
        "the include path, e.g. <code>cc -shared -fPIC -O2 -std=c11 -I. -I&lt;fmi2 headers&gt; "
        f"*.c -lm -o {facts['identifier']}.so</code> (the name is the modelIdentifier)."
        "</p></body></html>\n"
    )


@dataclass
class Description:
    """Everything an FMU is made of, before anything is compiled: the configured model,
    its variables, the files' texts and the GUID (a hash over all of them)."""

    scenario: Scenario
    params: ParameterSet
    variables: list[Variable]
    facts: dict
    interfaces: set[str]
    rtol: float
    sources: list[Path]  # the C files shipped in sources/ (core, headers, adapter)
    guid: str
    config: str  # cstsim_fmu_config.h
    xml: str  # modelDescription.xml
    notes: list[str]

    @property
    def model_name(self) -> str:
        return f"cstsim {self.scenario.name} on {self.params.name}"


@dataclass
class ExportInfo:
    """What :func:`export` built."""

    path: Path
    guid: str
    model_name: str
    interfaces: list[str]
    inputs: list[str]
    n_outputs: int
    n_tunable: int
    n_fixed: int
    n_states: int
    platform: str
    notes: list[str]


def _check_out(out: Path) -> None:
    """``out`` may be a new file or a file to replace, not a symbolic link (whose target
    would be overwritten) or a folder."""
    try:
        link, other = out.is_symlink(), out.exists() and not out.is_file()
    except OSError as exc:
        raise CstError(f"cannot write the FMU to {out}: {exc.strerror or exc}") from None
    if link:
        raise CstError(f"{out} is a symbolic link: give the real path of the FMU to write")
    if other:
        raise CstError(f"{out} exists and is not a file")


def export(
    out: str | Path,
    *,
    params=None,
    scenario="cst-start",
    interface: str = "both",
    overrides=None,
    rtol: float = DEFAULT_RTOL,
    keep_build: bool = False,
) -> ExportInfo:
    """Build an FMI 2.0 FMU of ``scenario`` on ``params`` at ``out``.

    ``interface`` is "cs", "me" or "both"; ``overrides`` are dotted-name
    assignments as for :func:`cstsim.simulate` (``scenario.*`` included);
    ``rtol`` is the co-simulation solver's tolerance unless the importer sets
    one. With ``keep_build`` the unzipped build folder is left in the system's
    temporary directory.

    Two steps: :func:`describe` (the variables, files and GUID, no compiler needed)
    and :func:`build` (compile and zip)."""
    desc = describe(
        out, params=params, scenario=scenario, interface=interface, overrides=overrides, rtol=rtol
    )
    return build(desc, out, keep_build=keep_build)


def describe(
    out: str | Path,
    *,
    params=None,
    scenario="cst-start",
    interface: str = "both",
    overrides=None,
    rtol: float = DEFAULT_RTOL,
) -> Description:
    """The FMU that :func:`export` would write at ``out``, described but not built."""
    interfaces = {"cs": {"cs"}, "me": {"me"}, "both": {"cs", "me"}}.get(interface)
    if interfaces is None:
        raise CstError(f"interface must be 'cs', 'me' or 'both' (got {interface!r})")
    if not (isinstance(rtol, float | int) and 0 < rtol < 1):
        raise CstError(f"rtol must be in (0, 1) (got {rtol!r})")
    out = Path(out)
    if out.suffix != ".fmu" or out.name.startswith("."):
        raise CstError(f"{out}: an FMU's file name is a name ending in .fmu, e.g. cst-start.fmu")
    _check_out(out)
    scn, pset = prepare(scenario, params, overrides)
    # every input of the FMU is a constant signal of the model, at its start value
    inputs = input_names(scn, pset.resolved())
    defaulted = [k for k in inputs if k in INPUT_DEFAULTS and k not in scn.inputs]
    notes = [
        f"the scenario's time table for {k} is not part of the FMU: the importer "
        f"drives {k}_in (start value {inputs[k]:g} {SIGNALS[k].unit})"
        for k, sig in scn.inputs.items()
        if len(sig.value) > 1 and k in inputs
    ]
    notes += [
        f"the scenario's {k} is not an input in this configuration and is left out"
        for k in scn.inputs
        if k not in inputs
    ]
    scn = replace(
        scn,
        inputs={
            name: Signal(np.array([0.0]), np.array([start]), "previous")
            for name, start in inputs.items()
        },
    )
    model = build_model(scn, pset, rtol)
    model.initialize(0.0)
    vars_, facts = variables(scn, pset, model, defaulted)
    facts["identifier"] = model_identifier(out)
    facts["defaulted"] = defaulted
    core = core_sources()
    sources = sorted((core / "src").glob("*.[ch]")) + sorted((core / "include").glob("*"))
    sources += sorted((core / "fmi").glob("*.[ch]"))  # fmi2_cstsim.c and its parts
    facts["c_files"] = [f.name for f in sources if f.suffix == ".c"]
    # the GUID: a hash of everything the FMU is made of, with a placeholder for itself
    digest = hashlib.sha1()
    for f in sources:
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    digest.update(config_header(vars_, pset, facts, "{}", rtol, interfaces).encode())
    digest.update(
        model_description(vars_, scn, pset, facts, "{}", rtol, interfaces, scn.duration).encode()
    )
    h = digest.hexdigest()
    guid = "{" + f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}" + "}"
    return Description(
        scenario=scn,
        params=pset,
        variables=vars_,
        facts=facts,
        interfaces=interfaces,
        rtol=rtol,
        sources=sources,
        guid=guid,
        config=config_header(vars_, pset, facts, guid, rtol, interfaces),
        xml=model_description(vars_, scn, pset, facts, guid, rtol, interfaces, scn.duration),
        notes=notes,
    )


def build(desc: Description, out: str | Path, keep_build: bool = False) -> ExportInfo:
    """Compile the described FMU for this platform and zip it at ``out``."""
    out = Path(out)
    build_dir = Path(tempfile.mkdtemp(prefix="cstsim-fmu-"))
    plat = platform_folder()
    try:
        sources = build_dir / "sources"
        sources.mkdir()
        for f in desc.sources:
            shutil.copy(f, sources / f.name)
        (sources / "cstsim_fmu_config.h").write_text(desc.config)
        (build_dir / "binaries" / plat).mkdir(parents=True)
        ext = {"linux": ".so", "darwin": ".dylib", "win": ".dll"}[plat.rstrip("0123456789")]
        lib_path = build_dir / "binaries" / plat / f"{desc.facts['identifier']}{ext}"
        compile_library(sources, [sources / f for f in desc.facts["c_files"]], lib_path)
        (build_dir / "documentation").mkdir()
        (build_dir / "documentation" / "index.html").write_text(
            documentation(desc.scenario, desc.params, desc.facts, desc.interfaces)
        )
        (build_dir / "modelDescription.xml").write_text(desc.xml)
        _check_out(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        # written beside ``out`` and renamed over it: an interrupted export leaves no
        # half-written FMU, and the rename replaces ``out`` itself, never a link's target
        part = out.with_name(f".{out.name}.{os.getpid()}.part")
        try:
            with zipfile.ZipFile(part, "x", zipfile.ZIP_DEFLATED) as z:
                for f in sorted(build_dir.rglob("*")):
                    if f.is_file():
                        z.write(f, f.relative_to(build_dir).as_posix())
            os.replace(part, out)
        finally:
            part.unlink(missing_ok=True)
    except OSError as exc:
        raise CstError(f"cannot write the FMU to {out}: {exc.strerror or exc}") from None
    finally:
        if not keep_build:
            shutil.rmtree(build_dir, ignore_errors=True)
    vars_ = desc.variables
    return ExportInfo(
        out,
        desc.guid,
        desc.model_name,
        [{"cs": "Co-Simulation", "me": "Model Exchange"}[k] for k in sorted(desc.interfaces)],
        [v.name for v in vars_ if v.kind == "input"],
        sum(v.kind == "output" for v in vars_),
        sum(v.tunable for v in vars_),
        sum(v.kind == "param" and v.variability == "fixed" for v in vars_),
        desc.facts["n_states"],
        plat,
        desc.notes,
    )


def compile_library(include: Path, c_files: list[Path], lib_path: Path) -> None:
    """Compile ``c_files`` (with the headers in ``include`` and the FMI headers) into the
    shared library ``lib_path``, with the compiler in CC (default cc)."""
    cc = shlex.split(os.environ.get("CC", "cc"))
    # the core's flags (core/flags.mk), but warnings are not errors here: this compiler
    # may be an importer's, which cstsim's own builds have not met
    cmd = [
        *cc,
        *flags("CST_STD", "CST_OPTIMIZE", "CST_SHARED", "CST_VISIBILITY"),
        "-I",
        str(include),
        "-I",
        str(fmi_headers()),
        *[str(f) for f in c_files],
        *flags("CST_LIBS"),
        "-o",
        str(lib_path),
    ]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        raise CstError(
            f"no C compiler: {cc[0]!r} was not found; building an FMU needs one "
            "(install gcc or clang, or set CC)"
        ) from None
    if proc.returncode != 0:
        raise CstError(f"compiling the FMU failed:\n{proc.stderr.strip()}")
