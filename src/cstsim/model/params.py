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
``motor.curve`` is ``"kloss"`` (the induction motor's Kloss curve from its
datasheet ratios) or the name of a built-in torque-speed curve or a path to a
CSV curve (:func:`load_motor_curve`).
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
from .units import RAD_S_PER_RPM, RPM_PER_RAD_S, UnitError, conversion, describe, to_unit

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
# motor.curve: the word for the Kloss curve; any other text names a curve table
MOTOR_CURVE = "motor.curve"
KLOSS = "kloss"


@dataclass(frozen=True)
class HtcTable:
    """HTC(F_app, |omega_slip|): force [N] x slip speed [rad/s] -> HTC [W/m^2K]."""

    force: np.ndarray
    speed: np.ndarray
    values: np.ndarray
    label: str
    path: Path | None = None  # the CSV file it was read from


class CurveNeeds(ValueError):
    """A motor curve's units need a parameter that is not (yet) given."""


# the columns of a motor curve's CSV: name -> the units it may be given in (a unit of the
# quantity, or "p.u." of the rated torque or current)
CURVE_COLUMNS = {
    "speed": "a rotational speed, like [rpm]",
    "slip": "[-] or [%]",
    "torque": "a torque, like [N*m] or [kN*m], or [p.u.] of the rated torque",
    "current": "a current, like [A], or [p.u.] of motor.rated_current",
}
PER_UNIT = {"p.u.", "pu", "p.u"}
# a slip this close to 0 (a speed within rounding of synchronous speed) is 0
SYNCHRONOUS_ROUNDING = 1e-9


@dataclass(frozen=True)
class MotorCurve:
    """An induction motor's torque-speed curve as its CSV file gives it: the first column
    speeds [rad/s] or slips [-], increasing from row to row; torques in N*m or per unit
    of the rated torque; currents in A or per unit of the rated current, or none. The
    conversion to the core's slips, torques and currents waits for the parameters it
    needs (:meth:`core_arrays`), which a scenario may set after the file names the curve.
    """

    axis: str  # "speed" or "slip"
    x: np.ndarray  # rad/s or -
    torque: np.ndarray
    torque_pu: bool
    current: np.ndarray | None
    current_pu: bool
    lines: tuple[int, ...]  # the file's line of each row
    columns: tuple[int, int, int]  # the file's column (from 1) of x, torque, current (0: none)
    label: str
    path: Path

    def core_arrays(
        self, values: Mapping[str, float]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, list[int]]:
        """Slips (increasing), torques [N*m] and currents [A] (or None) for the core, with
        the file's line of each point; :class:`CurveNeeds` names a parameter the units
        need that is not given."""

        def need(why: str, *keys: str) -> list[float]:
            missing = [k for k in keys if not math.isfinite(values.get(k, math.nan))]
            if missing:
                raise CurveNeeds(f"{self.path}: {why} needs {' and '.join(missing)}")
            return [values[k] for k in keys]

        if self.axis == "speed":
            (w_sync,) = need("a curve over speed", "motor.synchronous_speed")
            slip = 1.0 - self.x[::-1] / w_sync
            slip[np.abs(slip) <= SYNCHRONOUS_ROUNDING] = 0.0
            order = list(range(len(self.x)))[::-1]
        else:
            slip = self.x.copy()
            order = list(range(len(self.x)))
        torque = self.torque[order]
        if self.torque_pu:
            power, speed = need("a torque per unit", "motor.rated_power", "motor.speed")
            torque = torque * (power / speed)
        current = None
        if self.current is not None:
            current = self.current[order]
            if self.current_pu:
                (rated,) = need("a current per unit", "motor.rated_current")
                current = current * rated
        return slip, torque, current, [self.lines[k] for k in order]

    def apply_to(self, model: CoreModel, values: Mapping[str, float]) -> None:
        """Hand the curve to ``model``; a refused one raises ValueError naming the file,
        its line and column (the core's message names the point)."""
        slip, torque, current, lines = self.core_arrays(values)
        try:
            model.set_motor_curve(slip, torque, current)
        except ParameterError as exc:
            raise ValueError(self._where(str(exc), lines)) from None

    def _where(self, message: str, lines: list[int]) -> str:
        """The core's "motor.curve: point k, torque: reason" as the file's line and column."""
        import re

        text = message.removeprefix(f"{MOTOR_CURVE}: ")
        found = re.match(r"point (\d+), (slip|torque|current): (.*)$", text, re.S)
        if not found:
            return f"{self.path}: {text}"
        k, quantity, reason = int(found.group(1)), found.group(2), found.group(3)
        column = {"slip": self.columns[0], "torque": self.columns[1], "current": self.columns[2]}
        name = self.axis if quantity == "slip" else quantity
        line = lines[k - 1] if 0 < k <= len(lines) else lines[-1]
        return f"{self.path}: line {line}, column {column[quantity]} ({name}): {reason}"


@dataclass
class ParameterSet:
    """A validated parameter set: the values given, in SI, and where each came from."""

    name: str
    description: str = ""
    values: dict[str, float] = field(default_factory=dict)
    origin: dict[str, str] = field(default_factory=dict)
    text: dict[str, object] = field(default_factory=dict)
    htc_table: HtcTable | None = None
    motor_curve: MotorCurve | None = None  # motor.curve's table (used if it is "table")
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

    def curve_in_use(self) -> MotorCurve | None:
        """The motor curve table, if ``motor.curve`` names one."""
        code = self.values.get(MOTOR_CURVE, PARAMETERS[MOTOR_CURVE].default)
        return self.motor_curve if code == ENUMS[MOTOR_CURVE]["table"] else None

    def apply_to(self, model: CoreModel, partial: bool = False) -> None:
        """Set ``model`` up with the values and tables. A motor curve whose units need a
        parameter not given is an error if the motor is an induction motor, else (and
        with ``partial``: the values of a set alone, which a scenario completes) left
        out."""
        for key, value in self.values.items():
            model.set_param(key, value)
        if self.htc_table is not None and math.isnan(self.values.get("thermal.htc", math.nan)):
            t = self.htc_table
            model.set_htc_table(t.force, t.speed, t.values)
        curve = self.curve_in_use()
        if curve is not None:
            where = f"{self.origin.get(MOTOR_CURVE, self.name)}: {MOTOR_CURVE}"
            values = self.resolved()
            induction = values["motor.model"] == ENUMS["motor.model"]["induction"]
            try:
                curve.apply_to(model, values)
            except CurveNeeds as exc:
                if induction and not partial:
                    raise ParameterError(f"{where}: {exc}") from None
            except ValueError as exc:
                raise ParameterError(f"{where}: {exc}") from None

    def display(self, key: str) -> object:
        """The value of ``key`` for a person: words for enumerations, SI otherwise."""
        value = self.values.get(key, PARAMETERS[key].default)
        curve = self.curve_in_use() if key == MOTOR_CURVE else None
        if curve is not None:
            return curve.label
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


def builtin_motor_curves() -> list[str]:
    return builtin_names("motors", ".csv")


_TABLES = FileCache()
_SETS = FileCache()


def load_htc_table(ref: str, base_dir: Path) -> HtcTable:
    """Read an HTC table: a built-in name or a CSV path.

    The CSV holds one header row: a first cell naming the units as
    ``F [kN] / n [rpm]`` followed by the slip speeds, then one row per force:
    the force followed by the HTC values in W/m^2K.  Lines starting with '#'
    are comments.
    """
    return _load_csv_table(ref, base_dir, "htc", "HTC table", HtcTable, _read_htc_table)


def _load_csv_table(ref: str, base_dir: Path, folder: str, what: str, kind: type, read):
    """A table named by ``ref``: the built-in CSV of that name in ``cstsim/data/FOLDER``, or
    the file (relative to ``base_dir``), read by ``read(path, ref)`` once while the file is
    unchanged (an HTC table, a motor curve)."""
    path = builtin_path(folder, ref, ".csv")
    if path is None:
        path = Path(ref)
        if not path.is_absolute():
            path = base_dir / path
        if not path.is_file():
            builtins = ", ".join(builtin_names(folder, ".csv"))
            raise ValueError(
                f"no {what} {ref!r}: not a built-in {what.split()[-1]} ({builtins}) and no "
                f"file {path}"
            )
    key = (folder, ref, str(path.resolve()))
    cached = _TABLES.get(key)
    if isinstance(cached, kind):
        return cached
    table = read(path, ref)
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


def load_motor_curve(ref: str, base_dir: Path) -> MotorCurve:
    """Read an induction motor's torque-speed curve: a built-in name
    (``cstsim/data/motors``) or a CSV path (relative to ``base_dir``).

    The CSV's header names each column with its unit in brackets: ``speed [rpm]`` (or
    any rotational speed) or ``slip [-]`` (or ``[%]``) first, then ``torque [N*m]`` (or
    ``[kN*m]``, or ``[p.u.]`` of the rated torque motor.rated_power / motor.speed) and
    optionally ``current [A]`` (or ``[p.u.]`` of motor.rated_current); one row per point,
    the speeds (or slips) increasing. Lines starting with '#' are comments.
    """
    return _load_csv_table(ref, base_dir, "motors", "motor curve", MotorCurve, _read_motor_curve)


CURVE_MAX_ROWS = 10_000


def _curve_header(cells: list[str], path: Path, line: int) -> dict[str, tuple[int, str]]:
    """The curve's columns: name -> (index, unit). Its messages name columns by their
    number, never quoting the file (which may be one named by mistake)."""
    import re

    usage = (
        "the header names each column with its unit: 'speed [rpm]' or 'slip [-]', "
        "'torque [N*m]' or 'torque [p.u.]', and optionally 'current [A]' or "
        "'current [p.u.]' (is this a motor curve?)"
    )
    found: dict[str, tuple[int, str]] = {}
    for j, cell in enumerate(cells):
        m = re.fullmatch(r"\s*([A-Za-z]+)\s*\[([^\]]*)\]\s*", cell)
        if not m or m.group(1).lower() not in CURVE_COLUMNS:
            raise ValueError(f"{path}: line {line}, column {j + 1}: {usage}")
        name = m.group(1).lower()
        if name in found or (name in ("speed", "slip") and ({"speed", "slip"} & set(found))):
            raise ValueError(
                f"{path}: line {line}, column {j + 1}: a second {name} column; {usage}"
            )
        found[name] = (j, m.group(2).strip())
    if not ({"speed", "slip"} & set(found)) or "torque" not in found:
        raise ValueError(f"{path}: line {line}: the header lacks a column; {usage}")
    axis = "speed" if "speed" in found else "slip"
    if found[axis][0] != 0:
        raise ValueError(f"{path}: line {line}: the {axis} column must come first; {usage}")
    return found


def _curve_scale(name: str, unit: str, path: Path, line: int, column: int) -> tuple[float, bool]:
    """(factor to SI, per unit) of a curve column's unit."""
    if name in ("torque", "current") and unit.lower() in PER_UNIT:
        return 1.0, True
    if name == "slip":
        if unit in ("-", "", "1"):
            return 1.0, False
        if unit == "%":
            return 0.01, False
        raise ValueError(
            f"{path}: line {line}, column {column} ({name}): the unit must be {CURVE_COLUMNS[name]}"
        )
    si = {"speed": "rad/s", "torque": "N*m", "current": "A"}[name]
    try:
        a, _ = conversion(unit, si)
    except UnitError:
        raise ValueError(
            f"{path}: line {line}, column {column} ({name}): the unit must be {CURVE_COLUMNS[name]}"
        ) from None
    return a, False


def _read_motor_curve(path: Path, ref: str) -> MotorCurve:
    """The curve of ``path``. Its messages say where a fault is (line, column), never
    what the file holds, as :func:`_read_htc_table`'s."""
    text = decode_text(path.read_bytes(), path, ParameterError)
    numbered = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines())]
    numbered = [(i, ln) for i, ln in numbered if ln and not ln.startswith("#")]
    if len(numbered) < 3:
        raise ValueError(
            f"{path}: a motor curve needs a header row and at least 2 rows of points "
            f"(it has {max(len(numbered) - 1, 0)})"
        )
    if len(numbered) > CURVE_MAX_ROWS + 1:
        raise ValueError(f"{path}: a motor curve has at most {CURVE_MAX_ROWS} rows")
    head_line, head_text = numbered[0]
    cols = _curve_header(head_text.split(","), path, head_line)
    width = len(head_text.split(","))
    rows, lines = [], []
    for line, ln in numbered[1:]:
        cells = ln.split(",")
        if len(cells) != width:
            raise ValueError(f"{path}: line {line}: {len(cells)} columns, the header has {width}")
        row = []
        for j, cell in enumerate(cells):
            name = next(n for n, (k, _) in cols.items() if k == j)
            try:
                v = float(cell)
            except ValueError:
                raise ValueError(
                    f"{path}: line {line}, column {j + 1} ({name}): not a number"
                ) from None
            if not math.isfinite(v):
                raise ValueError(
                    f"{path}: line {line}, column {j + 1} ({name}): must be a finite number"
                )
            row.append(v)
        rows.append(row)
        lines.append(line)
    data = np.array(rows)
    axis = "speed" if "speed" in cols else "slip"
    scaled = {}
    for name, (j, unit) in cols.items():
        factor, pu = _curve_scale(name, unit, path, head_line, j + 1)
        scaled[name] = (data[:, j] * factor, pu)
    x = scaled[axis][0]
    for k in range(1, len(x)):
        if not x[k] > x[k - 1]:
            raise ValueError(
                f"{path}: line {lines[k]}, column 1 ({axis}): the {axis}s must increase "
                "strictly from row to row"
            )
    current = scaled.get("current")
    return MotorCurve(
        axis=axis,
        x=x,
        torque=scaled["torque"][0],
        torque_pu=scaled["torque"][1],
        current=current[0] if current else None,
        current_pu=current[1] if current else False,
        lines=tuple(lines),
        columns=(1, cols["torque"][0] + 1, cols["current"][0] + 1 if "current" in cols else 0),
        label=ref,
        path=path.resolve(),
    )


def _table_units(cell: str, path: Path) -> tuple[str, str]:
    import re

    found = re.findall(r"\[([^\]]+)\]", cell)
    if len(found) != 2:
        raise ValueError(
            f"{path}: the first header cell must name the force and speed units, "
            "like 'F [kN] / n [rpm]' (is this an HTC table?)"
        )
    return found[0], found[1]


def unknown_parameter(key: str) -> str | None:
    """Why ``key`` names no parameter (its section, or its name in a known section, with
    a suggestion), or None if it names one."""
    if key in PARAMETERS:
        return None
    section = key.split(".", 1)[0]
    if section not in {p.section for p in PARAMETERS.values()}:
        return f"unknown section {section!r}{suggest(section, SECTIONS)}"
    return f"unknown parameter{suggest(key, list(PARAMETERS))}"


def _apply(
    pset: ParameterSet, key: str, value: object, origin: str, base_dir: Path, problems: list[str]
) -> None:
    """Parse one value into ``pset``; append a message to ``problems`` if it is bad."""
    where = f"{origin}: {key}"
    info = PARAMETERS.get(key)
    if info is None:
        problems.append(f"{where}: {unknown_parameter(key)}")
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
    if key == MOTOR_CURVE:
        if value == KLOSS:
            pset.motor_curve = None
            return float(ENUMS[MOTOR_CURVE][KLOSS])
        if not isinstance(value, str) or not value.strip():
            raise ValueError(
                f"must be {KLOSS!r} or the name or path of a CSV torque-speed curve "
                f"(built-in: {', '.join(builtin_motor_curves())})"
            )
        pset.motor_curve = load_motor_curve(value, base_dir)
        return float(ENUMS[MOTOR_CURVE]["table"])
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
    if problems:  # with the plain numbers no CST could have among its good values
        raise ParameterError(problems, implausible(pset))
    if pset.htc_table is not None and pset.htc_table.path is not None:
        pset.sources.append(pset.htc_table.path)
    if pset.motor_curve is not None:
        pset.sources.append(pset.motor_curve.path)
    return pset


def value_problems(pset: ParameterSet, default_origin: str) -> list[str]:
    """Range problems of the given values, as checked by the C core."""
    model = CoreModel()
    problems = []
    try:
        pset.apply_to(model, partial=True)
    except ParameterError as exc:  # the curve's, set last: the values are all set
        problems += exc.problems
    return problems + [
        f"{pset.origin.get(key, default_origin)}: {key}: {reason}{curve_note(pset, key, reason)}"
        f"{other_origins(pset, key, reason)}"
        for key, reason in model.validate(values_only=True)
    ]


def curve_note(pset: ParameterSet, key: str, reason: str) -> str:
    """For a problem of motor.curve, or one that names it: the file of the curve."""
    curve = pset.curve_in_use() if key == MOTOR_CURVE or MOTOR_CURVE in reason else None
    return f" (curve {curve.path})" if curve is not None else ""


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
    # a drive pulley's wrap, or the lumped wrap of a tandem of two (420 deg), is at most
    # 720 deg: a plain 180 is degrees, not 29 turns
    "belt.wrap_angle": (0.1, 4.0 * math.pi, "deg", 180.0 / math.pi),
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
        alt = to_unit(f"{text:g} {meant}", unit)
        hint = (
            f"did you mean '{text:g} {meant}'? Write the unit"
            if lo <= alt <= hi
            else f"'{text:g} {meant}' would be beyond it too: check the value, write its unit"
        )
        out.append(
            f"{pset.origin.get(key, '?')}: {key}: the plain number {text:g} is read as "
            f"{v:g} {unit}, beyond any CST (plausible: {lo * factor:.3g} to {hi * factor:.3g} "
            f"{shown}); {hint}, or pass --allow-implausible (allow_implausible=True in "
            "Python)"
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
