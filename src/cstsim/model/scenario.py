"""Scenarios: what is done to the CST in a run.

A scenario file has a ``[scenario]`` table (the parameter set it runs on,
duration, output interval, how the clutch is driven), optional
``[inputs.<signal>]`` tables (a constant ``value``, or ``time`` and ``value``
lists with an optional ``interpolation = "previous"``; a repeated time is a
jump) and an optional ``[overrides]`` table of parameter values that this
scenario needs, in the same sections as a parameter file.

On the command line and in :func:`cstsim.simulate`, scenario settings are
addressed as ``scenario.<key>`` (``scenario.duration=300``) and a constant
input as ``scenario.inputs.<signal>``.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..core import ENUMS, PARAMETERS, SIGNALS
from ..errors import ParameterError, ScenarioError
from ..files import FileCache, builtin_names, flatten, read_toml, resolve_builtin
from ..text import suggest
from . import DEFAULT_SCENARIO
from .output import OutputOptions
from .params import unknown_parameter
from .scales import SCALES
from .units import UnitError, to_unit

SCENARIO_KEYS = {
    "name",
    "description",
    "params",
    "duration",
    "output_interval",
    "kinematics",
    "clutch_control",
    "thesis",
}


@dataclass
class Signal:
    time: np.ndarray
    value: np.ndarray
    interpolation: str = "linear"


@dataclass
class DutySpec:
    """A ``[duty]`` table: repeated starts of the scenario (``cstsim duty``).

    ``starts`` starts, one every ``interval`` seconds, each the scenario's start from its
    own initial mechanical state with every temperature carried over; the limits are
    those of the allowed starts per hour."""

    starts: int = 10
    interval: float = 360.0
    separator_limit: float = 150.0
    sump_limit: float = 80.0


DUTY_KEYS = {"starts", "interval", "separator_limit", "sump_limit"}


@dataclass
class DriveSpec:
    """A ``[[drives]]`` entry: a follower drive on the elastic belt (docs/model.md section
    14). It runs on the scenario's parameter set with ``overrides`` (same sections as a
    parameter file) and ``drive.position`` and ``drive.share`` set."""

    name: str
    position: str = "tail"
    share: float = 1.0
    overrides: dict[str, object] = field(default_factory=dict)
    distance: float | None = None  # an intermediate drive's, from the head along the carry

    def settings(self) -> dict[str, object]:
        """Its parameter overrides, the position, distance and share among them."""
        out = {**self.overrides, "drive.position": self.position, "drive.share": self.share}
        if self.distance is not None:
            out["drive.distance"] = self.distance
        return out


DRIVE_KEYS = {"name", "position", "distance", "share", "overrides"}
DRIVE_POSITIONS = ("tail", "carry")
# the parameters a [[drives]] entry sets for its drive from its own keys
ENTRY_PARAMETERS = {
    "drive.position": "position",
    "drive.distance": "distance",
    "drive.share": "share",
}


def _positive(value: object, unit: str, where: str, what: str, problems: list[str]):
    """``value`` in ``unit``, or None with a problem if it is not a finite number > 0."""
    try:
        number = to_unit(value, unit)
    except UnitError as exc:
        problems.append(f"{where}: {exc}")
        return None
    if not (math.isfinite(number) and number > 0):
        problems.append(f"{where}: must be {what} > 0 (got {value!r})")
        return None
    return number


def _read_drive(entry: Mapping, where: str, default_name: str, problems: list[str]) -> DriveSpec:
    spec = DriveSpec(name=str(entry.get("name", default_name)))
    if spec.name == "head":
        problems.append(f'{where}.name: "head" names the scenario\'s own drive; give another')
    if not re.fullmatch(r"[A-Za-z0-9_+-][A-Za-z0-9._+-]{0,39}", spec.name):
        problems.append(
            f"{where}.name: must be 1 to 40 letters, digits, '.', '_', '+' or '-', not "
            f"starting with '.' (it names the file drive-NAME.csv; got {spec.name[:40]!r})"
        )
    for key, value in entry.items():
        if key not in DRIVE_KEYS:
            problems.append(f"{where}.{key}: unknown drive setting{suggest(key, DRIVE_KEYS)}")
        elif key == "position":
            if value not in DRIVE_POSITIONS:
                problems.append(
                    f"{where}.position: a follower sits on the tail pulley or on the carry "
                    f'strand: give "tail" or "carry" (got {value!r}; the scenario\'s own '
                    "drive is the master at the head, belt.drives its identical twins)"
                )
            spec.position = str(value)
        elif key == "distance":
            spec.distance = _positive(value, "m", f"{where}.distance", "a length", problems)
        elif key == "share":
            share = _positive(value, "", f"{where}.share", "a ratio", problems)
            spec.share = share if share is not None else spec.share
        elif key == "overrides":
            if not isinstance(value, Mapping):
                problems.append(f"{where}.overrides: must be a table of parameter sections")
            else:
                spec.overrides = flatten(value)
                for param, own in ENTRY_PARAMETERS.items():
                    if param in spec.overrides:
                        problems.append(
                            f"{where}.overrides.{param}: the entry's own `{own}` sets it: "
                            f"give {own} = ... in the [[drives]] entry, not in its overrides"
                        )
    if spec.position == "tail" and "distance" in entry:
        problems.append(
            f"{where}.distance: a drive on the tail pulley has no distance (give position = "
            '"carry" for an intermediate drive)'
        )
    if spec.position == "carry" and spec.distance is None and "distance" not in entry:
        problems.append(
            f'{where}.distance: an intermediate drive (position = "carry") needs its '
            "distance from the head pulley along the carry strand"
        )
    return spec


def read_drives(entries: object, label: str, problems: list[str]) -> list[DriveSpec]:
    """The ``[[drives]]`` array of a scenario file; its problems are added to ``problems``."""
    if not isinstance(entries, list) or not all(isinstance(e, Mapping) for e in entries):
        problems.append(f"{label}: drives: must be an array of tables [[drives]]")
        return []
    drives = [
        _read_drive(entry, f"{label}: drives[{i}]", f"drive{i + 2}", problems)
        for i, entry in enumerate(entries)
    ]
    names = [d.name for d in drives]
    for name in sorted({n for n in names if names.count(n) > 1}):
        problems.append(f"{label}: drives: the name {name!r} is given twice")
    return drives


DUTY_UNITS = {"interval": "s", "separator_limit": "degC", "sump_limit": "degC"}


def duty_value_problem(key: str, number: float | int) -> str | None:
    """What is wrong with a duty setting's value in its unit (DUTY_UNITS), or None: the
    [duty] table's and cstsim duty's options' one rule."""
    if key == "starts":
        whole = isinstance(number, int) and not isinstance(number, bool)
        return None if whole and number >= 1 else "must be a whole number >= 1"
    if key == "interval" and not (math.isfinite(number) and number > 0.0):
        return "must be a time > 0"
    if key != "interval" and not (math.isfinite(number) and number > -273.15):
        return "must be a temperature above absolute zero"
    return None


def read_duty(table: Mapping, label: str, problems: list[str]) -> DutySpec:
    """The ``[duty]`` table of a scenario file; its problems are added to ``problems``."""
    duty = DutySpec()
    for key, value in table.items():
        where = f"{label}: duty.{key}"
        try:
            if key == "starts":
                bad = duty_value_problem(key, value)
                if bad:
                    raise ValueError(f"{bad} (got {value!r})")
                duty.starts = value
            elif key in DUTY_UNITS:
                number = to_unit(value, DUTY_UNITS[key])
                bad = duty_value_problem(key, number)
                if bad:
                    raise ValueError(f"{bad} (got {value!r})")
                setattr(duty, key, number)
            else:
                problems.append(f"{where}: unknown duty setting{suggest(key, DUTY_KEYS)}")
        except (UnitError, ValueError) as exc:
            problems.append(f"{where}: {exc}")
    return duty


@dataclass
class Scenario:
    name: str
    description: str = ""
    params: str = ""
    duration: float = 100.0
    output_interval: float = 0.1
    kinematics: str = "gearbox"
    clutch_control: str = "pressure-pi"
    inputs: dict[str, Signal] = field(default_factory=dict)
    overrides: dict[str, object] = field(default_factory=dict)
    thesis: str = ""
    path: str = ""
    output: OutputOptions | None = None  # how its runs are written, if the file says
    duty: DutySpec | None = None  # repeated starts, if the file has a [duty] table
    drives: list[DriveSpec] = field(default_factory=list)  # follower drives on the belt

    @property
    def pressure_driven(self) -> bool:
        """The clutch is driven by a pressure (a pressure PI or a pressure command)."""
        return self.clutch_control in ("pressure-pi", "pressure-command")

    @property
    def torque_driven(self) -> bool:
        """The clutch torque is given (prescribed, or by the torque PI)."""
        return self.clutch_control in ("prescribed-torque", "torque-pi")

    @property
    def closed_loop(self) -> bool:
        """A PI controller drives the clutch to the ring speed reference."""
        return self.clutch_control in ("pressure-pi", "torque-pi")

    def settings(self) -> dict[str, float]:
        """The scenario.* parameters of the C core."""
        return {
            "scenario.kinematics": float(ENUMS["scenario.kinematics"][self.kinematics]),
            "scenario.clutch_control": float(ENUMS["scenario.clutch_control"][self.clutch_control]),
        }

    def with_settings(self, settings: Mapping[str, object], origin: str = "--set") -> Scenario:
        """A copy with ``scenario.*`` assignments applied."""
        if not settings:
            return self
        new = replace(self, inputs=dict(self.inputs), overrides=dict(self.overrides))
        problems: list[str] = []
        for key, value in settings.items():
            sub = key.removeprefix("scenario.")
            if sub.startswith("inputs."):
                name = sub.removeprefix("inputs.")
                _set_input(new, name, {"value": value}, origin, problems)
            else:
                _set_key(new, sub, value, origin, problems)
        if problems:
            raise ScenarioError(problems)
        return new


def builtin_scenarios() -> list[str]:
    return builtin_names("scenarios")


def _set_key(scn: Scenario, key: str, value: object, origin: str, problems: list[str]) -> None:
    where = f"{origin}: scenario.{key}"
    if key not in SCENARIO_KEYS:
        problems.append(f"{where}: unknown scenario setting{suggest(key, SCENARIO_KEYS)}")
        return
    try:
        if key in ("duration", "output_interval"):
            number = to_unit(value, "s")
            if not (math.isfinite(number) and number > 0):
                raise ValueError(f"must be a time > 0 (got {value!r})")
            setattr(scn, key, number)
        elif key in ("kinematics", "clutch_control"):
            choices = ENUMS[f"scenario.{key}"]
            if not isinstance(value, str) or value not in choices:
                raise ValueError(
                    f"must be one of {', '.join(choices)} (got {value!r})"
                    f"{suggest(str(value), choices)}"
                )
            setattr(scn, key, value)
        else:
            setattr(scn, key, str(value))
    except (UnitError, ValueError) as exc:
        problems.append(f"{where}: {exc}")


def _set_input(scn: Scenario, name: str, body: object, origin: str, problems: list[str]) -> None:
    where = f"{origin}: inputs.{name}"
    if name not in SIGNALS:
        problems.append(
            f"{where}: unknown input signal{suggest(name, SIGNALS)}; "
            f"inputs are {', '.join(SIGNALS)}"
        )
        return
    if not isinstance(body, Mapping):
        problems.append(f"{where}: expected a table with 'value' (and 'time')")
        return
    unit = SIGNALS[name].unit
    extra = set(body) - {"time", "value", "interpolation"}
    if extra:
        problems.append(f"{where}: unknown key(s) {', '.join(sorted(extra))}")
        return
    interp = body.get("interpolation", "linear")
    if interp not in ("linear", "previous"):
        problems.append(f"{where}.interpolation: must be 'linear' or 'previous' (got {interp!r})")
        return
    value = body.get("value")
    time = body.get("time")
    try:
        if time is None:
            if isinstance(value, list):
                raise ValueError("a list of values needs a matching 'time' list")
            v = np.array([to_unit(value, unit)])
            t = np.array([0.0])
        else:
            if not isinstance(time, list) or not isinstance(value, list) or len(time) != len(value):
                raise ValueError("'time' and 'value' must be lists of the same length")
            if not time:
                raise ValueError("'time' is empty")
            t = np.array([to_unit(x, "s") for x in time])
            v = np.array([to_unit(x, unit) for x in value])
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValueError("times and values must be finite")
        if np.any(np.diff(t) < 0):
            raise ValueError("'time' must not decrease")
    except (UnitError, ValueError) as exc:
        problems.append(f"{where}: {exc}")
        return
    scn.inputs[name] = Signal(t, v, interp)


_SCENARIOS = FileCache()


def load_scenario(ref: str | Path | Scenario = DEFAULT_SCENARIO) -> Scenario:
    """Load a scenario by built-in name or path, reporting every problem at once."""
    if isinstance(ref, Scenario):
        return ref
    path, label = resolve_builtin("scenarios", ref, "scenario", "scenarios", error=ScenarioError)
    # a file read before and unchanged since is not read again
    key = (str(ref), os.path.abspath(path))
    scn = _SCENARIOS.get(key)
    if not isinstance(scn, Scenario):
        scn = _read_scenario(path, label)
        _SCENARIOS.put(key, scn, [path])
    return replace(scn, inputs=dict(scn.inputs), overrides=dict(scn.overrides))


def _read_overrides(table, label: str, problems: list[str]) -> dict[str, object]:
    """The ``[overrides]`` table, flat; its unknown names are the file's problems now,
    with its others (the values are checked on the parameter set)."""
    if not isinstance(table, Mapping):
        return {}
    overrides = flatten(table)
    for key in overrides:
        why = None if key in SCALES else unknown_parameter(key)
        if why:
            problems.append(f"{label}: overrides.{key}: {why}")
    return overrides


def _read_scenario(path: Path, label: str) -> Scenario:
    data = read_toml(path)
    if "scenario" not in data and (
        "set" in data or set(data) & {p.section for p in PARAMETERS.values()}
    ):
        raise ScenarioError(
            f"{label}: this is a parameter set, not a scenario: give it with --params "
            "(and a scenario, or none for the default)"
        )
    problems: list[str] = []
    scn = Scenario(name=path.stem, path=str(path))
    body = data.pop("scenario", None)
    if not isinstance(body, Mapping):
        problems.append(f"{label}: a scenario file needs a [scenario] table")
        body = {}
    for key, value in body.items():
        _set_key(scn, key, value, label, problems)
    inputs = data.pop("inputs", {})
    for name, sig in inputs.items() if isinstance(inputs, Mapping) else []:
        _set_input(scn, name, sig, label, problems)
    scn.overrides = _read_overrides(data.pop("overrides", {}), label, problems)
    output = data.pop("output", None)
    if output is not None:
        if not isinstance(output, Mapping):
            problems.append(f"{label}: output: must be a table [output]")
        else:
            try:
                scn.output = OutputOptions.from_table(output, label)
            except ParameterError as exc:
                problems += exc.problems
    duty = data.pop("duty", None)
    if duty is not None:
        if not isinstance(duty, Mapping):
            problems.append(f"{label}: duty: must be a table [duty]")
        else:
            scn.duty = read_duty(duty, label, problems)
    drives = data.pop("drives", None)
    if drives is not None:
        scn.drives = read_drives(drives, label, problems)
    tables = ["scenario", "inputs", "overrides", "output", "duty", "drives"]
    for extra in data:
        problems.append(f"{label}: {extra}: unknown table{suggest(extra, tables)}")
    if not scn.params:
        problems.append(f"{label}: scenario.params: name the parameter set to run on")
    if problems:
        raise ScenarioError(problems)
    scn.path = label
    return scn
