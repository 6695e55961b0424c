"""Parameter sets: TOML files of named, validated model parameters.

A parameter set file has one table per section of the model (``gearbox``,
``clutch``, ``thermal``, ``actuator``, ``controller``, ``motor``, ``load``)
and an optional ``[set]`` table with ``name``, ``description`` and ``base``
(the name or path of a set this one starts from and overrides).  The keys are
the dotted parameter names of the C core's table (``cstsim params list``).

Values are numbers in the parameter's own unit or strings with a unit
(``"69 bar"``).  Enumerated parameters take words (``lockup_model =
"stick-slip"``).  ``thermal.htc`` is either a number (a constant HTC), the
name of a built-in table or a path to a CSV table, or ``"groove-flow"`` (the
HTC from the lube flow through the grooves, ``thermal.htc_model``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..core import ENUMS, PARAMETERS, CoreModel
from ..errors import ParameterError
from ..files import (
    FileCache,
    builtin_names,
    builtin_path,
    decode_text,
    flatten,
    is_file,
    read_toml,
    resolve_builtin,
)
from ..text import suggest
from .units import RAD_S_PER_RPM, RPM_PER_RAD_S, UnitError, describe, to_unit

# words that stand for "not a number here: use the rule in the description"
SPECIAL_WORDS: dict[str, str] = {
    "clutch.viscous_drag": "from-oil",
    "controller.lockup_pressure": "supply",
    "thermal.initial_temperature": "ambient",
    "thermal.separator_heat_fraction": "effusivity",
    "thermal.htc_delay": "from-flow",
}
# thermal.htc = "groove-flow" chooses the groove-flow HTC (thermal.htc_model) instead of a
# constant or a table
GROOVE_FLOW = "groove-flow"

SECTIONS = sorted({p.section for p in PARAMETERS.values()} - {"scenario"})
SET_KEYS = {"name", "description", "base", "source"}
BUILTIN_HTC_TABLE = "ivanovic2009-illustrative"


@dataclass(frozen=True)
class HtcTable:
    """HTC(F_app, |omega_slip|): force [N] x slip speed [rad/s] -> HTC [W/m^2K]."""

    force: np.ndarray
    speed: np.ndarray
    values: np.ndarray
    label: str
    path: Path | None = None  # the CSV file it was read from


@dataclass
class ParameterSet:
    """A validated parameter set: the values given, in SI, and where each came from."""

    name: str
    description: str = ""
    values: dict[str, float] = field(default_factory=dict)
    origin: dict[str, str] = field(default_factory=dict)
    text: dict[str, object] = field(default_factory=dict)
    htc_table: HtcTable | None = None
    files: list[str] = field(default_factory=list)
    path: Path | None = None  # the file the set was loaded from, absolute; None if built here
    builtin: bool = False  # the file is a built-in set (cstsim/data/params)
    sources: list[Path] = field(default_factory=list)  # every file read: set, bases, table

    @property
    def ref(self) -> str | None:
        """How to name the set's file from anywhere: the built-in name or the absolute path."""
        if self.path is None:
            return None
        return self.path.stem if self.builtin else str(self.path)

    def copy(self) -> ParameterSet:
        """A copy whose values, origins, texts and files can change without touching this one."""
        return replace(
            self,
            values=dict(self.values),
            origin=dict(self.origin),
            text=dict(self.text),
            files=list(self.files),
            sources=list(self.sources),
        )

    def resolved(self) -> dict[str, float]:
        """All parameters, the given values over the core's defaults."""
        out = {name: info.default for name, info in PARAMETERS.items()}
        out.update(self.values)
        return out

    def with_overrides(self, overrides: Mapping[str, object] | None, origin: str) -> ParameterSet:
        """A copy with ``overrides`` (dotted name -> value) applied."""
        new, problems = self.try_overrides(overrides, origin)
        if problems:
            raise ParameterError(problems)
        return new

    def try_overrides(
        self, overrides: Mapping[str, object] | None, origin: str
    ) -> tuple[ParameterSet, list[str]]:
        """A copy with the valid ``overrides`` applied, and the problems of the others."""
        if not overrides:
            return self, []
        new = self.copy()
        problems: list[str] = []
        for key, value in overrides.items():
            if key.startswith("scenario."):
                problems.append(
                    f"{origin}: {key}: scenario settings belong to a run "
                    "(cstsim run --set ...), not to a parameter set"
                )
                continue
            _apply(new, key, value, origin, Path.cwd(), problems)
        return new, problems

    def apply_to(self, model: CoreModel) -> None:
        for key, value in self.values.items():
            model.set_param(key, value)
        if self.htc_table is not None and math.isnan(self.values.get("thermal.htc", math.nan)):
            t = self.htc_table
            model.set_htc_table(t.force, t.speed, t.values)

    def display(self, key: str) -> object:
        """The value of ``key`` for a person: words for enumerations, SI otherwise."""
        value = self.values.get(key, PARAMETERS[key].default)
        if key in ENUMS and not math.isnan(value):
            for word, code in ENUMS[key].items():
                if code == int(value):
                    return word
        if key == "thermal.htc" and math.isnan(value):
            if self.values.get("thermal.htc_model", 0.0) == ENUMS["thermal.htc_model"][GROOVE_FLOW]:
                return GROOVE_FLOW
            if self.htc_table is not None:
                return self.htc_table.label
        if key in SPECIAL_WORDS and math.isnan(value):
            return SPECIAL_WORDS[key]
        return None if math.isnan(value) else value

    def nested(self) -> dict:
        """Resolved values nested by section, for JSON (SI units, temperatures in degC)."""
        out: dict[str, dict] = {}
        for key in PARAMETERS:
            section, name = key.split(".", 1)
            if section == "scenario":
                continue  # how a run is driven belongs to a scenario, not to a set
            out.setdefault(section, {})[name] = self.display(key)
        return out


def builtin_sets() -> list[str]:
    return builtin_names("params")


def builtin_htc_tables() -> list[str]:
    return builtin_names("htc", ".csv")


_TABLES = FileCache()
_SETS = FileCache()


def load_htc_table(ref: str, base_dir: Path) -> HtcTable:
    """Read an HTC table: a built-in name or a CSV path.

    The CSV holds one header row: a first cell naming the units as
    ``F [kN] / n [rpm]`` followed by the slip speeds, then one row per force:
    the force followed by the HTC values in W/m^2K.  Lines starting with '#'
    are comments.
    """
    path = builtin_path("htc", ref, ".csv")
    if path is None:
        path = Path(ref)
        if not path.is_absolute():
            path = base_dir / path
        if not path.is_file():
            raise ValueError(
                f"no HTC table {ref!r}: not a built-in table ({', '.join(builtin_htc_tables())}) "
                f"and no file {path}"
            )
    key = (ref, str(path.resolve()))
    cached = _TABLES.get(key)
    if isinstance(cached, HtcTable):
        return cached
    table = _read_htc_table(path, ref)
    _TABLES.put(key, table, [path])
    return table


HTC_TABLE_MAX = 1e12


def _read_htc_table(path: Path, ref: str) -> HtcTable:
    """The table of ``path``.  Its messages say where a fault is (line, column), never
    what the file holds: a file named by mistake (``thermal.htc=/etc/passwd``) is not
    quoted."""
    text = decode_text(path.read_bytes(), path, ParameterError)
    numbered = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines())]
    numbered = [(i, ln) for i, ln in numbered if ln and not ln.startswith("#")]
    if len(numbered) < 2:
        raise ValueError(f"{path}: an HTC table needs a header row and at least one force row")
    head_line, head_text = numbered[0]
    head = [c.strip() for c in head_text.split(",")]
    units = _table_units(head[0], path)
    try:
        speed = np.array([to_unit(f"{c} {units[1]}", "rad/s") for c in head[1:]])
    except (ValueError, UnitError):
        raise ValueError(
            f"{path}: line {head_line}: the header's speeds must be numbers in {units[1]!r}"
        ) from None
    rows = []
    for line, ln in numbered[1:]:
        try:
            rows.append([float(c) for c in ln.split(",")])
        except ValueError:
            raise ValueError(
                f"{path}: line {line}: every cell of a force row must be a number"
            ) from None
    if any(len(r) != len(head) for r in rows):
        raise ValueError(f"{path}: every row needs {len(head)} columns like the header")
    data = np.array(rows)
    force = np.array([to_unit(f"{x} {units[0]}", "N") for x in data[:, 0]])
    values = data[:, 1:]
    if not (np.all(np.diff(force) > 0) and np.all(np.diff(speed) > 0)):
        raise ValueError(f"{path}: forces and speeds must be strictly increasing")
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValueError(f"{path}: HTC values must be finite and >= 0")
    # the core's limit of physical plausibility (CST_PLAUSIBLE_MAX in cstsim.h), which a
    # table's cells do not pass through: an HTC of 1e300 W/m^2/K reached timeseries.csv
    if max(np.max(values), np.max(np.abs(force)), np.max(np.abs(speed))) > HTC_TABLE_MAX:
        raise ValueError(
            f"{path}: forces, speeds and HTC values must be at most {HTC_TABLE_MAX:g} "
            "(in N, rad/s, W/m^2/K): beyond physical plausibility"
        )
    return HtcTable(force, speed, values, ref, path.resolve())


def _table_units(cell: str, path: Path) -> tuple[str, str]:
    import re

    found = re.findall(r"\[([^\]]+)\]", cell)
    if len(found) != 2:
        raise ValueError(
            f"{path}: the first header cell must name the force and speed units, "
            "like 'F [kN] / n [rpm]' (is this an HTC table?)"
        )
    return found[0], found[1]


def _apply(
    pset: ParameterSet, key: str, value: object, origin: str, base_dir: Path, problems: list[str]
) -> None:
    """Parse one value into ``pset``; append a message to ``problems`` if it is bad."""
    where = f"{origin}: {key}"
    info = PARAMETERS.get(key)
    if info is None:
        known = list(PARAMETERS)
        section = key.split(".", 1)[0]
        if section not in {p.section for p in PARAMETERS.values()}:
            problems.append(f"{where}: unknown section {section!r}{suggest(section, SECTIONS)}")
        else:
            problems.append(f"{where}: unknown parameter{suggest(key, known)}")
        return
    try:
        number = _parse(info.name, info.unit, value, base_dir, pset)
    except (UnitError, ValueError) as exc:
        problems.append(f"{where}: {exc}")
        return
    pset.values[key] = number
    pset.origin[key] = origin
    pset.text[key] = value
    if key == "thermal.htc":  # a number or a table is the thesis's HTC, the word groove flow
        model = GROOVE_FLOW if value == GROOVE_FLOW else "thesis"
        pset.values["thermal.htc_model"] = float(ENUMS["thermal.htc_model"][model])
        pset.origin["thermal.htc_model"] = origin
        pset.text["thermal.htc_model"] = model


def _parse(key: str, unit: str, value: object, base_dir: Path, pset: ParameterSet) -> float:
    if key in ENUMS:
        choices = ENUMS[key]
        if isinstance(value, bool) and "true" in choices:  # TOML's true and false
            value = "true" if value else "false"
        if not isinstance(value, str) or value not in choices:
            raise ValueError(
                f"must be one of {', '.join(choices)} (got {value!r}){suggest(str(value), choices)}"
            )
        return float(choices[value])
    if key in SPECIAL_WORDS and value == SPECIAL_WORDS[key]:
        return math.nan
    if key == "thermal.htc" and value == GROOVE_FLOW:
        pset.htc_table = None
        return math.nan
    if key == "thermal.htc" and isinstance(value, str):
        if value.strip()[:1].isdigit() or value.strip()[:1] in "+-.":
            number = to_unit(value, unit)  # a number with a unit: a constant HTC
        else:
            pset.htc_table = load_htc_table(value, base_dir)
            return math.nan
    else:
        number = to_unit(value, unit)
    if not math.isfinite(number):
        raise ValueError(f"must be a finite number (got {value!r})")
    return number


def resolve_set_path(ref: str | Path) -> Path:
    """Path of a parameter set given by built-in name or file path."""
    return resolve_builtin("params", ref, "parameter set", "sets")[0]


def load_parameter_set(ref: str | Path | ParameterSet, _depth: int = 0) -> ParameterSet:
    """Load and check a parameter set by built-in name or path.

    Every problem in the file is reported at once, in one
    :class:`ParameterError`.  Whether the set has every value a particular
    scenario needs is checked when the scenario is set up.
    """
    if isinstance(ref, ParameterSet):
        return ref
    if _depth > 8:
        raise ParameterError(f"{ref}: 'base' sets nest too deeply (a loop?)")
    path, label = resolve_builtin("params", ref, "parameter set", "sets")
    # a file read before and unchanged since (nor its bases and table) is not read again
    key = (str(ref), os.path.abspath(path))
    cached = _SETS.get(key)
    if isinstance(cached, ParameterSet):
        return cached.copy()
    pset = _read_parameter_set(path, label, _depth)
    _SETS.put(key, pset, pset.sources)
    return pset.copy()


# the longest name or path of a set, scenario or study cstsim takes (a file name
# has at most 255 bytes)
MAX_NAME = 255


def _base_set(
    base: object, path: Path, label: str, depth: int, problems: list[str]
) -> ParameterSet | None:
    """The set a file's ``base`` names, or None; its faults go to ``problems``, so that
    they are reported with the file's other ones."""
    if base is None:
        return None
    if not (isinstance(base, str) and 0 < len(base) <= MAX_NAME):
        problems.append(
            f"{label}: set.base: must be the name or path of a parameter set "
            f"(a string of 1 to {MAX_NAME} characters)"
        )
        return None
    local = path.parent / base
    try:
        return load_parameter_set(str(local) if is_file(local) else base, depth + 1)
    except ParameterError as exc:
        problems += [f"{label}: set.base: {p}" for p in exc.problems]
        return None


def _read_parameter_set(path: Path, label: str, depth: int) -> ParameterSet:
    builtin = builtin_path("params", path.stem) == path
    if builtin:
        label = path.name  # also when given by its path inside cstsim/data
    data = read_toml(path)
    meta = data.pop("set", {})
    problems: list[str] = []
    if not isinstance(meta, Mapping):
        problems.append(f"{label}: set: must be a table")
        meta = {}
    for k in meta:
        if k not in SET_KEYS:
            problems.append(f"{label}: set.{k}: unknown key{suggest(k, SET_KEYS)}")
    base = meta.get("base")
    pset = _base_set(base, path, label, depth, problems)
    if pset is None:
        pset, base = ParameterSet(name=path.stem), None
    pset.path, pset.builtin = path.resolve(), builtin
    pset.name = str(meta.get("name", path.stem))
    if "description" in meta:
        pset.description = str(meta["description"])
    elif base is not None:
        pset.description = f"{pset.name}: based on {base}"
    pset.files.append(label)
    pset.sources.append(path.resolve())
    for section, body in data.items():
        if not isinstance(body, Mapping):
            problems.append(f"{label}: {section}: expected a table [{section}]")
            continue
        if section not in SECTIONS:
            problems.append(f"{label}: {section}: unknown section{suggest(section, SECTIONS)}")
            continue
        for key, value in flatten(body, section + ".").items():
            _apply(pset, key, value, label, path.parent, problems)
    problems += value_problems(pset, label)
    if problems:
        raise ParameterError(problems)
    if pset.htc_table is not None and pset.htc_table.path is not None:
        pset.sources.append(pset.htc_table.path)
    return pset


def value_problems(pset: ParameterSet, default_origin: str) -> list[str]:
    """Range problems of the given values, as checked by the C core."""
    model = CoreModel()
    pset.apply_to(model)
    return [
        f"{pset.origin.get(key, default_origin)}: {key}: {reason}{other_origins(pset, key, reason)}"
        for key, reason in model.validate(values_only=True)
    ]


def other_origins(pset: ParameterSet, key: str, reason: str) -> str:
    """Where the other parameters named in a problem were set, if not where ``key`` was."""
    own = pset.origin.get(key)
    notes = []
    for other in PARAMETERS:
        if other != key and other in reason and pset.origin.get(other, own) != own:
            notes.append(f"{other} from {pset.origin[other]}")
    return f" ({'; '.join(notes)})" if notes else ""


# plain numbers (no unit) that no CST could have: (smallest, largest plausible SI value,
# the unit a person likely meant, its factor per SI unit). A value written with its unit
# is taken as written; --allow-implausible lets a plain one through.
PLAUSIBLE: dict[str, tuple[float, float, str, float]] = {
    "motor.speed": (100.0 * RAD_S_PER_RPM, 4000.0 * RAD_S_PER_RPM, "rpm", RPM_PER_RAD_S),
    "thermal.ambient_temperature": (-40.0, 150.0, "K", 1.0),
    "thermal.initial_temperature": (-40.0, 400.0, "K", 1.0),
    "actuator.supply_pressure": (1e5, 1e8, "bar", 1e-5),
    "controller.fill_pressure": (0.0, 1e8, "bar", 1e-5),
    "controller.lockup_pressure": (1e4, 1e8, "bar", 1e-5),
    "clutch.outer_radius": (0.005, 5.0, "mm", 1e3),
    "clutch.inner_radius": (0.0, 5.0, "mm", 1e3),
    "gearbox.ring_radius": (0.01, 5.0, "mm", 1e3),
    "thermal.separator_thickness": (1e-4, 0.05, "mm", 1e3),
    "clutch.plate_clearance": (1e-6, 0.01, "mm", 1e3),
}


def implausible(pset: ParameterSet) -> list[str]:
    """Plain numbers of ``pset`` outside :data:`PLAUSIBLE`, each naming the unit a person
    likely meant and where the value was set."""
    out = []
    for key, (lo, hi, meant, factor) in PLAUSIBLE.items():
        text = pset.text.get(key)
        if isinstance(text, bool) or not isinstance(text, (int, float)):
            continue  # not given, or given with a unit: taken as written
        v = pset.values[key]
        if lo <= v <= hi:
            continue
        unit = PARAMETERS[key].unit or "-"
        shown = unit if meant == "K" else meant  # a temperature's range stays in degC
        out.append(
            f"{pset.origin.get(key, '?')}: {key}: the plain number {text:g} is read as "
            f"{v:g} {unit}, beyond any CST (plausible: {lo * factor:g} to {hi * factor:g} "
            f"{shown}); did you mean '{text:g} {meant}'? Write the unit, or pass "
            "--allow-implausible"
        )
    return out


def parse_assignments(items: list[str] | None) -> dict[str, object]:
    """``["a.b=1", ...]`` -> ``{"a.b": "1"}``; values stay strings for the unit parser."""
    out: dict[str, object] = {}
    problems = []
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            problems.append(f"--set {item}: expected KEY=VALUE")
            continue
        out[key.strip()] = _coerce(value.strip())
    if problems:
        raise ParameterError(problems)
    return out


def _coerce(text: str) -> object:
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def describe_parameter(key: str) -> str:
    info = PARAMETERS[key]
    return f"{info.description} [{describe(info.unit)}]"
