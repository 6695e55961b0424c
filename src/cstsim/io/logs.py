"""Reading PLC logs of real conveyor starts.

A log is a table with one row per sample: a time column and one column per
measured signal.  A *log map* says which column holds which signal and in
which unit; :func:`read_log` reads the file, converts every mapped column to
the SI unit cstsim uses (see :data:`SIGNALS`; temperatures in degC) and checks
the data.

Files
-----
* CSV: the delimiter (``,``, ``;``, tab or ``|``) is found from the header and
  the first rows.  Lines starting with ``#`` and blank lines are skipped.  The
  first remaining line is the header.  In a file separated by ``;``, tab or
  ``|``, decimal commas (``"1,25"``) are recognised and reported in
  ``Log.notes``; such a file must then use them throughout (a cell like
  ``"1.250"`` is ambiguous there and is an error).  UTF-8 is expected; a file
  that is not valid UTF-8 is read as Windows-1252 with a note.
* Parquet (``.parquet``/``.pq`` or a file starting with ``PAR1``), read with
  pyarrow.

Time: numbers in the unit of the time column (seconds by default; ``"min"``,
``"ms"``... allowed), kept as they are (a log may start at any time), or ISO
8601 timestamps (``2024-03-01T10:15:02.125`` or ``2024-03-01 10:15:02,125``,
with or without a UTC offset), converted to seconds from the first row.
Parquet datetime and duration columns are accepted too.  Dates in other forms
(``01.03.2024 06:00:00``, ``3/1/2024``) and bare clock times are refused with
one error: day-first and month-first dates cannot be told apart.

Bad data
--------
Every problem is either an error (:class:`LogFormatError`, a
:class:`~cstsim.errors.ParameterError`, so the command line prints it and exits
with status 2; ``problems`` holds one line per problem, each starting with the
file name) or a repair written to ``Log.repairs``.  Nothing is repaired
silently.  Problems that do not stop the reading are collected and reported
together.

====================================  ==============================================
case                                  policy
====================================  ==============================================
empty file / only comments            error
header but no data rows               error
missing columns                       error listing the file's columns, one line per
                                      missing column with a did-you-mean suggestion
unit of the wrong dimension,          error (reported together with the missing
unknown unit, bad nominal value       columns)
"1/min", "Hz" for a speed             error: ambiguous, write "rpm" or "rad/s"
row with too few fields               error; on the last line only: the line is
                                      dropped (a log cut off while being written),
                                      repair
row with too many non-empty fields    error (extra empty fields, as left by a
                                      trailing delimiter, are ignored)
line with empty fields only           skipped, with a note
quoted field over a line end          error
non-numeric cell                      error naming column and line (CSV) or row
                                      (Parquet); NaN markers (see ``NAN_MARKERS``)
                                      are missing values, not errors
infinite value                        error, as a non-numeric cell
missing time value                    error
time going backwards                  error naming both rows and both times
duplicate time                        repair: the first row of each time is kept,
                                      the count and the places are reported
irregular sampling                    accepted; note with min / median / max
gap (interval > ``max_gap``)          kept (no rows are invented; users of the log
                                      interpolate linearly between samples): repair
                                      line "gap of ... at t = ...", and ``Log.gaps``
NaN run inside the log                repair: linear interpolation, when the span
                                      without data (from the last value before the
                                      run to the first after it) is at most
                                      ``max_nan_run``; longer: error
NaN run at the start or the end       repair: held at the nearest value, when the
                                      span without data is at most
                                      ``max_nan_run``; longer: error
signal without any value              error
constant required signal              error ("a disconnected sensor?"); a constant
                                      optional signal gets a note
negative motor speed, output speed    below -5 % of the signal's maximum: error;
or pressure                           smaller negative values are kept, with a note
====================================  ==============================================

``max_gap`` defaults to 5 and ``max_nan_run`` to 10 median sample intervals.

Map files (TOML)
----------------
::

    [log]
    time = { column = "t", unit = "s" }
    input_power = { column = "P_in", unit = "kW" }
    motor_speed = { column = "n_motor", nominal = "1490 rpm" }  # 1.0 = 1490 rpm
    output_speed = { column = "n_out", unit = "rpm" }
    clutch_pressure = { column = "p", unit = "bar" }
    oil_temperature = "T_oil"        # plain column name: values in SI (degC)

    [repair]                         # optional
    max_gap = "5 s"
    max_nan_run = "3 s"

A column table takes ``column`` (required), ``unit``, ``nominal`` and
``offset``.  ``nominal`` marks a normalised column: the SI value that 1.0 in
the column stands for (the unit of such a column may be ``""`` or ``"%"``).
``offset`` (a number in the signal's SI unit or a string with a unit, converted
as a difference: ``"2 K"`` adds 2 degC) is added after scaling.  Column names are
compared after stripping surrounding blanks.

Options syntax (:func:`map_from_options`)
-----------------------------------------
``COLUMN[:ITEM[:ITEM...]]`` where an ITEM is a unit (``kW``), ``unit=UNIT``,
``nominal=VALUE`` or ``offset=VALUE``; for example ``"P_in:kW"``,
``"n:nominal=1490 rpm"``, ``"n_pct:%:nominal=1490 rpm"``,
``"p:bar:offset=-0.2 bar"``.  Column names containing ``:`` need a map file.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ParameterError
from ..files import read_toml
from ..model.units import QUANTITY, UnitError, conversion, describe, to_unit
from ..text import SHOWN, more, number, suggest
from .signals import REQUIRED, SIGNALS

# cell texts (compared in lower case, after stripping blanks) that mean "no value"
NAN_MARKERS = frozenset({"", "nan", "-", "na", "n/a", "#n/a", "null", "none"})

NONNEGATIVE = ("motor_speed", "output_speed", "clutch_pressure")
NEGATIVE_TOLERANCE = 0.05  # fraction of the signal's maximum
GAP_FACTOR = 5.0  # default max_gap, in median intervals
NAN_RUN_FACTOR = 10.0  # default max_nan_run, in median intervals
IRREGULAR_TOLERANCE = 0.01  # relative deviation from the median interval

_CELLS_SHOWN = 3  # unreadable cells quoted per column
_DELIMITERS = (";", "\t", ",", "|")
_SNIFF_ROWS = 50
_COLUMN_KEYS = ("column", "unit", "nominal", "offset")
_REPAIR_KEYS = ("max_gap", "max_nan_run")
_COMMA_NUMBER = r"[-+]?\d*,\d+(?:[eE][-+]?\d+)?"
_ISO_DATE = re.compile(r"^\d{4}-\d{2}-\d{2}")
# dates or clock times in other forms: 01.03.2024 06:00:00, 3/1/2024, 2024/03/01, 06:00:00
_OTHER_DATE = re.compile(r"^(?:\d{1,4}[./-]\d{1,2}[./-]\d{1,4}(?!\d)|\d{1,2}:\d{2}(?!\d))")


class LogFormatError(ParameterError):
    """A log file or log map that cannot be used; ``problems`` lists each problem."""


@dataclass(frozen=True)
class ColumnSpec:
    column: str  # column name in the file
    unit: str = ""  # pint unit of the column values; "" = the signal's SI unit
    nominal: float | None = None  # normalised column: SI value that 1.0 stands for
    offset: float = 0.0  # SI value added after scaling


@dataclass
class LogMap:
    time: ColumnSpec | None  # None: not given (an error the reading reports)
    signals: dict[str, ColumnSpec]  # keys from SIGNALS
    source: str = ""  # where the map came from (file path or "options")
    max_gap: float | None = None  # s; default GAP_FACTOR x median interval
    max_nan_run: float | None = None  # s; default NAN_RUN_FACTOR x median interval


@dataclass
class Log:
    data: pd.DataFrame  # "time" [s] and every mapped signal in SI (degC), float64
    repairs: list[str]  # every repair made
    notes: list[str]  # other observations
    source: str
    sample_interval: float  # median time step [s]
    gaps: list[tuple[float, float]] = field(default_factory=list)  # (start, end) [s]
    # required signals exactly constant over the whole log: an ideal source, a logged
    # setpoint, or a disconnected sensor; the replay judges which (signal -> text)
    constant: dict[str, str] = field(default_factory=dict)


# ---------------------------------------------------------------------------
# units


def _linear(unit: str, target: str) -> tuple[float, float]:
    """(a, b) with value_in_target = a * value_in_unit + b (speeds must name an angle)."""
    unit = unit.strip()
    if not unit:
        return 1.0, 0.0
    return conversion(unit, target)


def _quantity(value: object, target: str) -> float:
    """A number (already in ``target``) or a string with a unit, as a float in ``target``."""
    x = to_unit(value, target)
    if not math.isfinite(x):
        raise UnitError(f"{value!r} is not a finite value")
    return x


def _difference(value: object, target: str) -> float:
    """Like ``_quantity`` but converted as a difference: "2 K" is 2 degC, not -271.15."""
    match = QUANTITY.match(value) if isinstance(value, str) else None
    if not match or not match.group(2):
        return _quantity(value, target)
    try:
        a, _ = _linear(match.group(2), target)
    except UnitError as exc:
        raise UnitError(f"{exc} in {value!r}") from None
    return a * float(match.group(1))


@dataclass(frozen=True)
class _Conv:
    """SI value = scale * column value + shift; ``show`` prints a column value."""

    scale: float
    shift: float
    unit: str  # of the column values
    si: str  # of the signal
    normalised: bool  # normalised values are shown with their SI value

    def show(self, raw: float) -> str:
        text = f"{number(raw)} {self.unit}".rstrip()
        if not self.normalised:
            return text
        return f"{text} (= {number(self.scale * raw + self.shift)} {self.si})"


def _compile(spec: ColumnSpec, si: str, is_time: bool = False) -> _Conv:
    """The conversion of one column; raises UnitError with a reason."""
    if not isinstance(spec.unit, str):
        raise UnitError(f"unit must be a string, got {spec.unit!r}")
    if not isinstance(spec.offset, (int, float)) or not abs(spec.offset) <= CELL_MAX:
        raise UnitError(
            f"offset must be a finite number of magnitude up to {CELL_MAX:g}, got {spec.offset!r}"
        )
    if spec.nominal is None:
        a, b = _linear(spec.unit, si)
        return _Conv(a, b + spec.offset, spec.unit.strip() or si, si, False)
    if is_time:
        raise UnitError("a time column cannot be normalised (no nominal)")
    nominal = spec.nominal
    if isinstance(nominal, bool) or not isinstance(nominal, (int, float)):
        raise UnitError(f"nominal must be a number in {si}, got {nominal!r}")
    if not abs(nominal) <= CELL_MAX or nominal == 0:
        # beyond CELL_MAX in SI units a nominal is no measurement (1e308 made tau_comp 2e304)
        raise UnitError(
            f"nominal must be non-zero and of magnitude up to {CELL_MAX:g} {si}, got {nominal!r}"
        )
    try:
        a, b = _linear(spec.unit, "")
    except UnitError:
        raise UnitError(
            f"a normalised column (nominal given) takes unit '' or '%', not {spec.unit!r}"
        ) from None
    return _Conv(a * nominal, b * nominal + spec.offset, spec.unit.strip(), si, True)


def _check_map(log_map: LogMap, skip=frozenset()) -> tuple[list[str], dict[str, _Conv]]:
    """Problems of a map (each prefixed with its source) and the column conversions.

    Names in ``skip`` were given but already reported as unreadable.
    """
    src = log_map.source or "log map"
    problems: list[str] = []
    convs: dict[str, _Conv] = {}
    entries: list[tuple[str, ColumnSpec]] = []
    if log_map.time is None:
        if "time" not in skip:
            problems.append(f"{src}: time: the time column is required")
    elif not isinstance(log_map.time, ColumnSpec):
        problems.append(f"{src}: time: expected a column spec, got {log_map.time!r}")
    else:
        entries.append(("time", log_map.time))
    for name, spec in log_map.signals.items():
        if name not in SIGNALS:
            problems.append(
                f"{src}: unknown signal {name!r}{suggest(name, SIGNALS)}; "
                f"known: {', '.join(SIGNALS)}"
            )
        elif not isinstance(spec, ColumnSpec):
            problems.append(f"{src}: {name}: expected a column spec, got {spec!r}")
        else:
            entries.append((name, spec))
    for name in REQUIRED:
        if name not in log_map.signals and name not in skip:
            problems.append(
                f"{src}: missing required signal {name!r} ({describe(SIGNALS[name][0])})"
            )
    used: dict[str, str] = {}
    for name, spec in entries:
        si = "s" if name == "time" else SIGNALS[name][0]
        if not isinstance(spec.column, str) or not spec.column.strip():
            problems.append(f"{src}: {name}: the column name must be a non-empty string")
            continue
        column = spec.column.strip()
        if column in used:
            problems.append(f"{src}: column {column!r} is mapped to both {used[column]} and {name}")
        used[column] = name
        try:
            convs[name] = _compile(spec, si, is_time=name == "time")
        except UnitError as exc:
            problems.append(f"{src}: {name} (column {spec.column!r}): {exc}")
    for key in _REPAIR_KEYS:
        value = getattr(log_map, key)
        if value is not None and not (
            isinstance(value, (int, float)) and math.isfinite(value) and value > 0
        ):
            problems.append(f"{src}: {key} must be a positive time in s, got {value!r}")
    return problems, convs


# ---------------------------------------------------------------------------
# maps


def _spec_from_toml(value: object, where: str, si: str, problems: list[str]) -> ColumnSpec | None:
    if isinstance(value, str):
        return ColumnSpec(column=value)
    if not isinstance(value, Mapping):
        problems.append(
            f"{where}: expected a column name or a table {{ column = ..., unit = ... }}, "
            f"got {value!r}"
        )
        return None
    ok = True
    for key in value:
        if key not in _COLUMN_KEYS:
            problems.append(
                f"{where}: unknown key {key!r}{suggest(key, _COLUMN_KEYS)}; "
                f"known: {', '.join(_COLUMN_KEYS)}"
            )
            ok = False
    column = value.get("column")
    if not isinstance(column, str) or not column.strip():
        problems.append(f"{where}: 'column' (the column name) is required and must be a string")
        ok = False
    unit = value.get("unit", "")
    if not isinstance(unit, str):
        problems.append(f"{where}: unit must be a string such as 'kW', got {unit!r}")
        ok = False
    nominal = offset = None
    for key in ("nominal", "offset"):
        if key not in value:
            continue
        try:
            number = (_quantity if key == "nominal" else _difference)(value[key], si)
        except UnitError as exc:
            problems.append(f"{where}: {key}: {exc}")
            ok = False
            continue
        if key == "nominal":
            nominal = number
        else:
            offset = number
    if not ok or not isinstance(column, str):
        return None
    return ColumnSpec(column=column, unit=unit, nominal=nominal, offset=offset or 0.0)


def load_map(ref: str | Path | Mapping) -> LogMap:
    """Read a log map from a TOML file or an already parsed mapping (see the module doc)."""
    if isinstance(ref, Mapping):
        doc, src = ref, "mapping"
    else:
        src = str(ref)
        doc = read_toml(ref, error=LogFormatError)
    problems: list[str] = []
    for key in doc:
        if key not in ("log", "repair"):
            problems.append(f"{src}: unknown table [{key}]{suggest(key, ('log', 'repair'))}")
    table = doc.get("log")
    if not isinstance(table, Mapping):
        problems.append(f"{src}: a [log] table mapping columns to signals is required")
        raise LogFormatError(problems)
    time_spec = None
    signals: dict[str, ColumnSpec] = {}
    failed: set[str] = set()
    for key, value in table.items():
        if key != "time" and key not in SIGNALS:
            problems.append(
                f"{src}: [log] {key}: unknown signal{suggest(key, ['time', *SIGNALS])}; "
                f"known: time, {', '.join(SIGNALS)}"
            )
            continue
        si = "s" if key == "time" else SIGNALS[key][0]
        spec = _spec_from_toml(value, f"{src}: [log] {key}", si, problems)
        if spec is None:
            failed.add(key)
        elif key == "time":
            time_spec = spec
        else:
            signals[key] = spec
    repair = doc.get("repair", {})
    limits: dict[str, float | None] = {"max_gap": None, "max_nan_run": None}
    if not isinstance(repair, Mapping):
        problems.append(f"{src}: [repair] must be a table")
        repair = {}
    for key, value in repair.items():
        if key not in _REPAIR_KEYS:
            problems.append(f"{src}: [repair] unknown key {key!r}{suggest(key, _REPAIR_KEYS)}")
            continue
        try:
            limits[key] = _quantity(value, "s")
        except UnitError as exc:
            problems.append(f"{src}: [repair] {key}: {exc}")
    log_map = LogMap(time=time_spec, signals=signals, source=src, **limits)
    problems += _check_map(log_map, skip=failed)[0]
    if problems:
        raise LogFormatError(problems)
    return log_map


def _spec_from_option(text: str, where: str, si: str, problems: list[str]) -> ColumnSpec | None:
    if not isinstance(text, str) or not text.split(":")[0].strip():
        problems.append(f"{where}: expected 'COLUMN[:UNIT][:nominal=VALUE][:offset=VALUE]'")
        return None
    column, *items = (part.strip() for part in text.split(":"))
    fields: dict[str, str] = {}
    ok = True
    for item in items:
        if "=" in item:
            key, value = (s.strip() for s in item.split("=", 1))
        else:
            key, value = "unit", item
        if key not in ("unit", "nominal", "offset"):
            problems.append(
                f"{where}: unknown item {key!r}{suggest(key, ('unit', 'nominal', 'offset'))}"
            )
            ok = False
        elif key in fields:
            problems.append(f"{where}: {key} given twice")
            ok = False
        elif not value:
            problems.append(f"{where}: empty {key}")
            ok = False
        else:
            fields[key] = value
    numbers: dict[str, float] = {}
    for key in ("nominal", "offset"):
        if key in fields:
            try:
                numbers[key] = (_quantity if key == "nominal" else _difference)(fields[key], si)
            except UnitError as exc:
                problems.append(f"{where}: {key}: {exc}")
                ok = False
    if not ok:
        return None
    return ColumnSpec(
        column=column,
        unit=fields.get("unit", ""),
        nominal=numbers.get("nominal"),
        offset=numbers.get("offset", 0.0),
    )


def map_from_options(
    time: str | None = None,
    input_power: str | None = None,
    motor_speed: str | None = None,
    output_speed: str | None = None,
    clutch_pressure: str | None = None,
    oil_temperature: str | None = None,
    *,
    max_gap: str | float | None = None,
    max_nan_run: str | float | None = None,
) -> LogMap:
    """A log map from command-line style strings ``COLUMN[:UNIT][:nominal=V][:offset=V]``.

    Every required signal (and ``time``) must be given; ``max_gap`` and
    ``max_nan_run`` are numbers in s or strings with a time unit.
    """
    given = {
        "time": time,
        "input_power": input_power,
        "motor_speed": motor_speed,
        "output_speed": output_speed,
        "clutch_pressure": clutch_pressure,
        "oil_temperature": oil_temperature,
    }
    src = "options"
    problems: list[str] = []
    specs: dict[str, ColumnSpec] = {}
    failed: set[str] = set()
    for name, text in given.items():
        if text is None:
            continue
        si = "s" if name == "time" else SIGNALS[name][0]
        spec = _spec_from_option(text, f"{src}: {name}={text!r}", si, problems)
        if spec is None:
            failed.add(name)
        else:
            specs[name] = spec
    limits: dict[str, float | None] = {}
    for key, value in (("max_gap", max_gap), ("max_nan_run", max_nan_run)):
        try:
            limits[key] = None if value is None else _quantity(value, "s")
        except UnitError as exc:
            problems.append(f"{src}: {key}: {exc}")
            limits[key] = None
    time_spec = specs.pop("time", None)
    log_map = LogMap(time=time_spec, signals=specs, source=src, **limits)
    problems += _check_map(log_map, skip=failed)[0]
    if problems:
        raise LogFormatError(problems)
    return log_map


# ---------------------------------------------------------------------------
# reading tables


@dataclass
class _Table:
    """The cells of a file: ``column(name)`` gives a Series (str for CSV)."""

    header: list[str]
    frame: pd.DataFrame | None = None  # Parquet; a plain numeric CSV's mapped columns
    rows: list[list[str]] | None = None  # CSV
    lines: list[int] | None = None  # CSV: file line number of each row
    sep: str = ""
    notes: list[str] = field(default_factory=list)
    repairs: list[str] = field(default_factory=list)
    first_line: int | None = None  # a plain numeric CSV: the file line of its first row

    def __len__(self) -> int:
        if self.rows is not None:
            return len(self.rows)
        return 0 if self.frame is None else len(self.frame)

    def release(self) -> None:
        """Let go of the cells once they are read (where() still names their places)."""
        self.frame = None
        self.rows = None

    def column(self, name: str) -> pd.Series:
        if self.rows is None:
            if self.frame is None:
                raise LogFormatError(f"no column {name!r}: the table is empty")
            return self.frame[name].reset_index(drop=True)
        j = self.header.index(name)
        return pd.Series([row[j] for row in self.rows], dtype=object)

    def where(self, i: int) -> str:
        if self.lines is not None:
            return f"line {self.lines[i]}"
        if self.first_line is not None:
            return f"line {self.first_line + i}"
        return f"row {i + 1}"


def _split(line: str, sep: str) -> list[str]:
    return next(csv.reader([line], delimiter=sep))


def _pick_delimiter(lines: list[str]) -> str:
    """The delimiter giving the most columns, preferring one consistent over the sample."""
    best, best_score = ",", (False, 1)
    for sep in _DELIMITERS:
        counts = [len(_split(ln, sep)) for ln in lines[:_SNIFF_ROWS]]
        if counts[0] < 2:
            continue
        score = (all(c == counts[0] for c in counts[1:]), counts[0])
        if score > best_score:
            best, best_score = sep, score
    return best


def _decode(data: bytes, name: str, notes: list[str]) -> tuple[str, str]:
    """The text of a log file and the encoding it was read in."""
    try:
        return data.decode("utf-8-sig"), "utf-8-sig"
    except UnicodeDecodeError:
        notes.append(f"{name} is not valid UTF-8: read as Windows-1252")
        return data.decode("cp1252", errors="replace"), "cp1252"


def _read_csv(path: Path, name: str, columns: tuple[str, ...] = ()) -> _Table:
    try:
        return _read_csv_cells(path, name, columns)
    except csv.Error as exc:  # a field over csv's limit of 131 072 characters, a NUL
        raise LogFormatError(f"{name}: not a log table CSV can read ({exc})") from None


def _read_csv_cells(path: Path, name: str, columns: tuple[str, ...] = ()) -> _Table:
    notes: list[str] = []
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise LogFormatError(f"{name}: cannot read: {exc.strerror or exc}") from None
    text, encoding = _decode(raw, name, notes)
    if columns and NUMERIC_FAST_PATH:
        table = _plain_numeric_csv(raw, text, encoding, columns, notes)
        if table is not None:
            return table
    del raw
    return _csv_cells(text, name, notes)


def _csv_cells(text: str, name: str, notes: list[str]) -> _Table:
    """The cells of a CSV log's text, line by line, with its repairs and problems."""
    content = [
        (lineno, line)
        for lineno, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not content:
        raise LogFormatError(f"{name}: the file is empty (no header, no data)")
    sep = _pick_delimiter([line for _, line in content])
    header = [cell.strip() for cell in _split(content[0][1], sep)]
    width = len(header)
    rows: list[list[str]] = []
    lines: list[int] = []
    problems: list[str] = []
    repairs: list[str] = []
    blank = 0
    split = csv.reader((line for _, line in content[1:]), delimiter=sep)
    for k, ((lineno, line), cells) in enumerate(zip(content[1:], split, strict=False), start=1):
        if split.line_num != k:
            raise LogFormatError(f"{name}: line {lineno}: a quoted field runs over the line end")
        if len(cells) == width and cells[0].strip():  # the common case
            rows.append(cells)
            lines.append(lineno)
            continue
        if not line.replace(sep, "").replace('"', "").strip():
            blank += 1
            continue
        if len(cells) > width:
            if any(cell.strip() for cell in cells[width:]):
                problems.append(
                    f"{name}: line {lineno} has {len(cells)} fields, the header has {width}"
                )
                continue
            cells = cells[:width]
        elif len(cells) < width:
            if k == len(content) - 1:
                repairs.append(
                    f"dropped the incomplete last line {lineno} ({len(cells)} of {width} "
                    "fields): the log was probably cut off while being written"
                )
                continue
            problems.append(
                f"{name}: line {lineno} has {len(cells)} fields, the header has {width}"
            )
            continue
        rows.append(cells)
        lines.append(lineno)
    if problems:
        shown = problems[:SHOWN]
        if len(problems) > SHOWN:
            shown.append(f"{name}: and {len(problems) - SHOWN} more lines with a wrong field count")
        raise LogFormatError(shown)
    if blank:
        notes.append(f"skipped {blank} line(s) with empty fields only")
    if not rows:
        raise LogFormatError(f"{name}: the file has a header (line {content[0][0]}) but no data")
    return _Table(header, rows=rows, lines=lines, sep=sep, notes=notes, repairs=repairs)


# a CSV log that is plain (one header, then rows of numbers, every row with the header's
# fields; no comment, blank or quoted lines, no cell the number parser refuses in the mapped
# columns) is read by pandas' C parser at once into float columns: what the reading cell by
# cell below makes of it, bit for bit (the same parser turns the cells into numbers), in a
# fraction of its time and memory (a million-row log: seconds and 100 MB, not 20 s and
# 800 MB); anything else is read cell by cell, with its repairs and messages
NUMERIC_FAST_PATH = True
# NaN markers (NAN_MARKERS) as pandas' parser is told them: it compares cells as they are
_NA_TEXTS = sorted(
    {v for m in NAN_MARKERS for v in (m, m.upper(), m.capitalize(), m.title())} | {"NaN"}
)
# what str.splitlines takes as a line end besides \n and \r\n (pandas does not), and NUL
_OTHER_BREAKS = re.compile("[\x00\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029]|\r(?!\n)")


def _plain_numeric_csv(
    raw: bytes, text: str, encoding: str, columns, notes: list[str]
) -> _Table | None:
    """The table of a plain numeric CSV (see NUMERIC_FAST_PATH) with the mapped
    ``columns`` as float columns, or None if the file is not plain."""
    if _OTHER_BREAKS.search(text):
        return None
    pos, lineno = 0, 0
    while True:  # the header: the first line neither blank nor a comment
        end = text.find("\n", pos)
        line = text[pos : end if end >= 0 else len(text)].removesuffix("\r")
        lineno += 1
        if line.strip() and not line.lstrip().startswith("#"):
            break
        if end < 0:
            return None
        pos = end + 1
    start = end + 1
    stop = len(text) - 1 if text.endswith("\n") else len(text)  # the data lines' text
    if end < 0 or start >= stop or text.find("#", start) >= 0 or text.find('"', start) >= 0:
        return None
    head = [line]
    at = start
    while len(head) < _SNIFF_ROWS and at < stop:
        nl = text.find("\n", at, stop)
        nl = stop if nl < 0 else nl
        head.append(text[at:nl].removesuffix("\r"))
        at = nl + 1
    sep = _pick_delimiter(head)
    header = [cell.strip() for cell in _split(line, sep)]
    width, n_rows = len(header), text.count("\n", start, stop) + 1
    first_stop = text.find("\n", start, stop)
    first_stop = stop if first_stop < 0 else first_stop
    blank = re.compile(f"(?m)^[ \t{re.escape(sep)}]*\r?$")
    if (
        text.count(sep, start, first_stop) != width - 1
        or text.count(sep, start, stop) != n_rows * (width - 1)
        or blank.search(text, start, stop)
    ):
        return None
    wanted = [c for c in dict.fromkeys(columns) if header.count(c) == 1]
    if not wanted:
        return None
    try:
        frame = pd.read_csv(
            io.BytesIO(raw),
            sep=sep,
            header=None,
            skiprows=lineno,
            usecols=[header.index(c) for c in wanted],
            dtype=np.float64,
            engine="c",
            na_values=_NA_TEXTS,
            keep_default_na=False,
            skip_blank_lines=False,
            quoting=csv.QUOTE_NONE,
            index_col=False,
            encoding=encoding,
            encoding_errors="replace",
        )
    except (ValueError, OverflowError, pd.errors.ParserError):
        return None  # a cell the parser refuses, a row with more fields: cell by cell
    if len(frame) != n_rows:
        return None
    values = {}
    for c in wanted:
        v = frame[header.index(c)].to_numpy(dtype=np.float64)
        if not (np.abs(v[~np.isnan(v)]) <= CELL_MAX).all():
            return None  # infinite or implausible cells: named cell by cell
        values[c] = v
    return _Table(header, frame=pd.DataFrame(values), sep=sep, notes=notes, first_line=lineno + 1)


def _read_parquet(path: Path, name: str) -> _Table:
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise LogFormatError(
            f"{name}: reading Parquet files needs pyarrow (pip install pyarrow)"
        ) from None
    try:
        frame = pq.read_table(path).to_pandas()
    except Exception as exc:  # pyarrow raises many kinds
        raise LogFormatError(f"{name}: cannot read as Parquet: {exc}") from None
    frame.columns = [str(c) for c in frame.columns]
    if frame.shape[1] == 0:
        raise LogFormatError(f"{name}: the file is empty (no columns)")
    if len(frame) == 0:
        raise LogFormatError(f"{name}: the file has columns but no data rows")
    return _Table(list(frame.columns), frame=frame)


def _read_table(path: Path, name: str, columns: tuple[str, ...] = ()) -> _Table:
    """The cells of a log file; ``columns``, the mapped ones, as numbers where the file
    is a plain numeric CSV."""
    if not path.is_file():
        raise LogFormatError(f"{name}: no such file")
    with open(path, "rb") as fh:
        magic = fh.read(4)
    if path.suffix.lower() in (".parquet", ".pq") or magic == b"PAR1":
        return _read_parquet(path, name)
    return _read_csv(path, name, columns)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _missing_columns(table: _Table, log_map: LogMap, name: str) -> list[str]:
    names = [c for c in table.header if c]
    problems = []
    entries = [("time", log_map.time), *log_map.signals.items()]
    for signal, spec in entries:
        if not isinstance(spec, ColumnSpec) or not isinstance(spec.column, str):
            continue
        column = spec.column.strip()
        if column not in names:
            problems.append(
                f"{name}: no column {spec.column!r} for {signal}{suggest(column, names)}"
            )
        elif table.header.count(column) > 1:
            problems.append(
                f"{name}: column {spec.column!r} ({signal}) appears twice in the header"
            )
    if problems:
        problems.append(f"{name}: the file's columns are: {', '.join(map(repr, names))}")
        if names and all(_is_number(c) for c in names):
            problems.append(f"{name}: the first line looks like data: the file needs a header row")
    return problems


# ---------------------------------------------------------------------------
# cells to numbers


# a cell beyond this magnitude, in any unit a log is written in (kW, bar, rpm, s), is
# no measurement: it is read as unreadable, as inf is
CELL_MAX = 1e12


def _numbers(cells: pd.Series, decimal_comma: bool) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Column values as floats, the mask of unreadable cells and a hint per bad cell."""
    if pd.api.types.is_numeric_dtype(cells) and not pd.api.types.is_bool_dtype(cells):
        values = cells.to_numpy(dtype=float, na_value=np.nan, copy=True)
        bad = ~(np.abs(values) <= CELL_MAX) & ~np.isnan(values)
        values[bad] = np.nan
        return values, bad, [" (beyond physical plausibility)"] * _CELLS_SHOWN
    text = cells.astype(str).str.strip()
    marker = text.str.lower().isin(NAN_MARKERS) | cells.isna()
    dotted = np.zeros(len(text), dtype=bool)
    if decimal_comma:
        dotted = (text.str.contains(".", regex=False) & ~marker).to_numpy()
        text = text.str.replace(",", ".", regex=False)
    values = pd.to_numeric(text.where(~marker), errors="coerce").to_numpy(dtype=float, copy=True)
    huge = ~(np.abs(values) <= CELL_MAX) & ~np.isnan(values)
    bad = (np.isnan(values) & ~marker.to_numpy()) | huge | dotted
    hints = []
    for i in np.flatnonzero(bad)[:_CELLS_SHOWN]:
        if huge[i]:
            hints.append(f" (beyond physical plausibility: more than {CELL_MAX:g} in magnitude)")
        elif dotted[i]:
            hints.append(" (a decimal point in a file with decimal commas: a thousands separator?)")
        elif re.fullmatch(_COMMA_NUMBER, str(cells.iloc[i]).strip()):
            hints.append(" (decimal commas are read only in files separated by ';' or tabs)")
        else:
            hints.append("")
    values[bad] = np.nan
    return values, bad, hints


def _timestamps(cells: pd.Series) -> tuple[np.ndarray, np.ndarray, str] | None:
    """Seconds from the first row, mask of unreadable cells, first time; None if not dates."""
    if pd.api.types.is_datetime64_any_dtype(cells):
        stamps = cells if cells.dt.tz is not None else cells.dt.tz_localize("UTC")
        bad = np.zeros(len(cells), dtype=bool)
    elif pd.api.types.is_timedelta64_dtype(cells):
        seconds = cells.dt.total_seconds().to_numpy(dtype=float)
        return seconds, np.zeros(len(cells), dtype=bool), ""
    elif pd.api.types.is_numeric_dtype(cells):
        return None
    else:
        text = cells.astype(str).str.strip()
        marker = text.str.lower().isin(NAN_MARKERS) | cells.isna()
        first = text[~marker]
        if first.empty or not _ISO_DATE.match(first.iloc[0]):
            return None
        text = text.str.replace(r"(\d{2}:\d{2}:\d{2}),(\d)", r"\1.\2", regex=True)
        stamps = pd.to_datetime(text.where(~marker), format="ISO8601", utc=True, errors="coerce")
        bad = (stamps.isna() & ~marker).to_numpy()
    valid = stamps.dropna()
    if valid.empty:
        return None
    zero = valid.iloc[0]
    seconds = (stamps - zero).dt.total_seconds().to_numpy(dtype=float)
    return seconds, bad, zero.isoformat()


def _other_dates(cells: pd.Series) -> int | None:
    """Row of the first cell holding a date or clock time that is not ISO 8601, or None."""
    if pd.api.types.is_numeric_dtype(cells) or pd.api.types.is_datetime64_any_dtype(cells):
        return None
    text = cells.astype(str).str.strip()
    valid = np.flatnonzero(~(text.str.lower().isin(NAN_MARKERS) | cells.isna()).to_numpy())
    if not valid.size or not _OTHER_DATE.match(text.iloc[valid[0]]):
        return None
    return int(valid[0])


# ---------------------------------------------------------------------------
# checks and repairs


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the runs of True in ``mask``."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def span(t: np.ndarray, i: int, j: int) -> str:
    return f"t = {number(t[i])} s" if j - i == 1 else f"t = {number(t[i])}-{number(t[j - 1])} s"


def _fill_nan(
    label: str,
    name: str,
    t: np.ndarray,
    v: np.ndarray,
    max_run: float,
    repairs: list[str],
    problems: list[str],
) -> None:
    """Interpolate (inside) or hold (at the ends) short NaN runs of ``v`` in place."""
    nan = np.isnan(v)
    if not nan.any():
        return
    n = len(v)
    inside: list[str] = []
    inside_count = 0
    for i, j in runs(nan):
        lead, trail = i == 0, j == n
        if lead:
            hole = t[j] - t[0]
        elif trail:
            hole = t[-1] - t[i - 1]
        else:
            hole = t[j] - t[i - 1]
        if hole > max_run:
            where = (
                " at the start of the log" if lead else " at the end of the log" if trail else ""
            )
            problems.append(
                f"{name}: {label}: {j - i} missing value(s){where} ({span(t, i, j)}) "
                f"leave {number(hole)} s without data, more than max_nan_run = {number(max_run)} s"
                + (": cannot extrapolate" if lead or trail else "")
            )
        elif lead or trail:
            held = v[j] if lead else v[i - 1]
            repairs.append(
                f"{label}: {j - i} missing value(s) at the {'start' if lead else 'end'} of the "
                f"log ({span(t, i, j)}) held at the {'first' if lead else 'last'} value "
                f"{number(held)}"
            )
        else:
            inside.append(span(t, i, j))
            inside_count += j - i
    if inside:
        repairs.append(
            f"{label}: {inside_count} missing value(s) in {len(inside)} run(s) interpolated "
            f"linearly: {more(inside)}"
        )
    good = ~nan
    v[nan] = np.interp(t[nan], t[good], v[good])


def default_map_path(path: str | Path) -> Path:
    """Where a log's own column map is looked for: ``LOG.map.toml`` next to ``LOG.csv``."""
    path = Path(path)
    return path.with_name(path.stem + ".map.toml")


def find_map(path: str | Path) -> Path | None:
    """The log's own column map (:func:`default_map_path`) if it exists, else None."""
    guess = default_map_path(path)
    return guess if guess.is_file() else None


def read_log(path: str | Path, log_map: LogMap | str | Path | Mapping | None = None) -> Log:
    """Read a CSV or Parquet log, convert it to SI and check it (see the module doc).

    ``log_map`` is a :class:`LogMap`, a map file or a parsed mapping (read with
    :func:`load_map`), or None for the log's own map file (:func:`default_map_path`).

    The stages: find the map, read the table, read its cells as numbers, make the time
    axis, look at the sampling, convert and repair the signals; each stage reports every
    problem it finds before the reading stops."""
    path = Path(path)
    log_map = _resolve_map(path, log_map)
    r = _open(path, log_map)
    _read_cells(r)
    r.table.release()
    t, rows = _time_axis(r)
    median, gaps = _sampling(r, t)
    frame = _signals(r, t, rows, median)
    return Log(
        data=frame,
        repairs=r.repairs,
        notes=r.notes,
        source=r.name,
        sample_interval=median,
        gaps=gaps,
        constant=r.constant,
    )


@dataclass
class _Reading:
    """A log being read: what each stage found, and what the next one needs."""

    name: str
    log_map: LogMap
    table: _Table
    convs: dict[str, _Conv]
    entries: list[tuple[str, ColumnSpec]]
    notes: list[str]
    repairs: list[str]
    raw: dict[str, np.ndarray] = field(default_factory=dict)
    timestamps: bool = False  # the time column holds ISO 8601 timestamps
    constant: dict[str, str] = field(default_factory=dict)


def _resolve_map(path: Path, log_map) -> LogMap:
    if isinstance(log_map, LogMap):
        return log_map
    name = str(path)
    if not path.is_file():
        raise LogFormatError(f"{name}: no such file")
    if log_map is None:
        log_map = find_map(path)
        if log_map is None:
            raise LogFormatError(
                f"{name}: no column map: pass log_map (a LogMap, a map file or a mapping) "
                f"or put {default_map_path(path).name} next to the log"
            )
    if not isinstance(log_map, (str, Path, Mapping)):
        raise TypeError(
            f"log_map must be a LogMap, a map file or a mapping, not {type(log_map).__name__}"
        )
    return load_map(log_map)


def _open(path: Path, log_map: LogMap) -> _Reading:
    """Check the map, read the table, and find the mapped columns in it."""
    name = str(path)
    problems, convs = _check_map(log_map)
    mapped = [spec for spec in (log_map.time, *log_map.signals.values())]
    columns = tuple(
        spec.column.strip()
        for spec in mapped
        if isinstance(spec, ColumnSpec) and isinstance(spec.column, str)
    )
    try:
        table = _read_table(path, name, columns)
    except LogFormatError as exc:
        raise LogFormatError(problems + exc.problems) from None
    problems += _missing_columns(table, log_map, name)
    if problems:
        raise LogFormatError(problems)
    time_spec = log_map.time
    if time_spec is None:  # reported by _check_map
        raise LogFormatError(f"{name}: no time column in the map")
    entries = [("time", time_spec)] + [
        (s, log_map.signals[s]) for s in SIGNALS if s in log_map.signals
    ]
    return _Reading(name, log_map, table, convs, entries, list(table.notes), list(table.repairs))


def _read_cells(r: _Reading) -> None:
    """Every mapped column as numbers (timestamps as seconds) into ``r.raw``."""
    name, table = r.name, r.table
    cells = {s: table.column(spec.column.strip()) for s, spec in r.entries}
    decimal_comma = False
    if table.rows is not None and table.sep != ",":
        decimal_comma = any(
            c.astype(str).str.strip().str.fullmatch(_COMMA_NUMBER).any() for c in cells.values()
        )
        if decimal_comma:
            r.notes.append(f"{name} uses decimal commas: read as decimal points")
    problems: list[str] = []
    bad_any = np.zeros(len(table), dtype=bool)
    stamps = _timestamps(cells["time"])
    r.timestamps = stamps is not None
    other_dates = _other_dates(cells["time"]) if stamps is None else None
    for signal, spec in r.entries:
        if signal == "time" and other_dates is not None:
            problems.append(
                f"{name}: time (column {spec.column!r}) holds "
                f"{str(cells['time'].iloc[other_dates]).strip()!r} at "
                f"{table.where(other_dates)}: dates and clock times are read only in ISO 8601 "
                "form (YYYY-MM-DD hh:mm:ss[.fff], e.g. '2024-03-01 06:00:00'); day-first or "
                "month-first dates are ambiguous: convert the column to ISO 8601 or to seconds"
            )
            r.raw[signal] = np.full(len(table), np.nan)
            continue
        if signal == "time" and stamps is not None:
            values, bad, zero = stamps
            hints = [" (not an ISO 8601 timestamp)"] * _CELLS_SHOWN
            if spec.unit.strip() not in ("", "s"):
                problems.append(
                    f"{name}: time (column {spec.column!r}) holds timestamps: "
                    f"its unit {spec.unit!r} does not apply, leave it out"
                )
            if zero:
                r.notes.append(
                    f"time (column {spec.column!r}) holds timestamps: converted to seconds "
                    f"from the first row ({zero})"
                )
            r.raw[signal] = values
        else:
            r.raw[signal], bad, hints = _numbers(cells[signal], decimal_comma)
        bad_rows = np.flatnonzero(bad)
        bad_any |= bad
        for i, hint in zip(bad_rows[:_CELLS_SHOWN], hints, strict=False):
            problems.append(
                f"{name}: column {spec.column!r} ({signal}), {table.where(i)}: cannot read "
                f"{str(cells[signal].iloc[i]).strip()!r} as a number{hint}"
            )
        if len(bad_rows) > _CELLS_SHOWN:
            problems.append(
                f"{name}: column {spec.column!r} ({signal}): {len(bad_rows) - _CELLS_SHOWN} more "
                "unreadable cells"
            )
    if problems:
        first_unreadable = all(np.isnan(r.raw[s][0]) for s, _ in r.entries)
        if bad_any[0] and first_unreadable:
            problems.append(
                f"{name}: {table.where(0)} holds no numbers: a unit row below the header? "
                "Mark it as a comment with '#'"
            )
        raise LogFormatError(problems)


def _time_axis(r: _Reading) -> tuple[np.ndarray, np.ndarray | slice]:
    """The time in s, present and increasing; rows repeating a time are dropped (a
    repair). Returns the times and the indices of the rows kept (all: a slice)."""
    name, table, time_spec = r.name, r.table, r.entries[0][1]
    if r.timestamps:
        t = r.raw["time"] + time_spec.offset
    else:
        t = r.raw["time"] * r.convs["time"].scale + r.convs["time"].shift
    missing = np.flatnonzero(np.isnan(t))
    if missing.size:
        places = [table.where(int(i)) for i in missing]
        raise LogFormatError(
            f"{name}: time (column {time_spec.column!r}) is missing at {more(places)}"
        )
    step = np.diff(t)
    back = np.flatnonzero(step < 0)
    if back.size:
        messages = [
            f"{name}: time goes backwards: t = {number(t[i + 1])} s at {table.where(i + 1)} "
            f"follows t = {number(t[i])} s at {table.where(i)}"
            for i in back[:SHOWN]
        ]
        if back.size > SHOWN:
            messages.append(f"{name}: time goes backwards at {back.size - SHOWN} more rows")
        raise LogFormatError(messages)
    keep = np.concatenate(([True], step > 0))
    if not keep.all():
        dropped = np.flatnonzero(~keep)
        kept_for = np.maximum.accumulate(np.where(keep, np.arange(len(t)), 0))[dropped]
        differ = np.zeros(dropped.size, dtype=bool)
        for s, _ in r.entries[1:]:
            a, b = r.raw[s][dropped], r.raw[s][kept_for]
            differ |= ~((a == b) | (np.isnan(a) & np.isnan(b)))
        places = [f"t = {number(t[i])} s ({table.where(int(i))})" for i in dropped]
        text = (
            f"dropped {dropped.size} row(s) repeating the time of the row before "
            f"(the first row of each time is kept): {more(places)}"
        )
        if differ.any():
            text += f"; {int(differ.sum())} of them had other values than the kept row"
        r.repairs.append(text)
    rows = np.flatnonzero(keep) if not keep.all() else slice(None)
    t = t[rows]
    if len(t) < 2:
        raise LogFormatError(f"{name}: only one time sample; a log needs at least two")
    return t, rows


GAPS_LISTED = 20  # gaps named one by one in the repairs before "and N more"


def _sampling(r: _Reading, t: np.ndarray) -> tuple[float, list[tuple[float, float]]]:
    """The median sample interval, a note on irregular sampling, and the gaps."""
    step = np.diff(t)
    median = float(np.median(step))
    lo, hi = float(step.min()), float(step.max())
    if hi - lo > IRREGULAR_TOLERANCE * median:
        off = int(np.sum(np.abs(step - median) > IRREGULAR_TOLERANCE * median))
        r.notes.append(
            f"irregular sampling: interval min {number(lo)} s, median {number(median)} s, "
            f"max {number(hi)} s ({off} of {step.size} intervals differ from the median by "
            f"more than {IRREGULAR_TOLERANCE:.0%})"
        )
    max_gap = r.log_map.max_gap if r.log_map.max_gap is not None else GAP_FACTOR * median
    gaps = [(float(t[i]), float(t[i + 1])) for i in np.flatnonzero(step > max_gap)]
    for a, b in gaps[:GAPS_LISTED]:
        r.repairs.append(
            f"gap of {number(b - a)} s at t = {number(a)} s (next sample at t = {number(b)} s, "
            f"max_gap {number(max_gap)} s): values are interpolated linearly across it"
        )
    if len(gaps) > GAPS_LISTED:
        r.repairs.append(
            f"and {len(gaps) - GAPS_LISTED} more gaps above {number(max_gap)} s (see gaps)"
        )
    return median, gaps


def _signals(r: _Reading, t: np.ndarray, rows, median: float) -> pd.DataFrame:
    """Each signal in SI, checked for plausibility, its missing values repaired: the
    log's table ("time" and the signals), its columns in one float64 block (rows of
    ``block``, as pandas keeps them) written in place, not copied into a frame."""
    name = r.name
    max_run = r.log_map.max_nan_run
    if max_run is None:
        max_run = NAN_RUN_FACTOR * median
    problems: list[str] = []
    names = [s for s, _ in r.entries]
    block = np.empty((len(names), len(t)))
    block[0] = t
    for k, (signal, spec) in enumerate(r.entries[1:], start=1):
        si = SIGNALS[signal][0]
        conv = r.convs[signal]
        col = r.raw.pop(signal)[rows]
        v = block[k]
        np.add(col * conv.scale, conv.shift, out=v)
        label = f"signal {signal} (column {spec.column!r})"
        valid = ~np.isnan(v)
        if not valid.any():
            problems.append(f"{name}: {label} has no values")
            continue
        if np.nanmin(col) == np.nanmax(col):
            text = f"{label} is constant at {conv.show(col[valid][0])}"
            r.notes.append(text)
            if SIGNALS[signal][1]:
                r.constant[signal] = text
        if signal in NONNEGATIVE:
            lowest = int(np.nanargmin(v))
            top = float(np.nanmax(v))
            floor = -NEGATIVE_TOLERANCE * max(top, 0.0)
            if v[lowest] < floor:
                problems.append(
                    f"{name}: {label} goes down to {conv.show(col[lowest])} at "
                    f"t = {number(t[lowest])} s, below -{NEGATIVE_TOLERANCE:.0%} of its maximum "
                    f"({number(top)} {si}): a sign error or a wrong offset?"
                )
            elif v[lowest] < 0:
                r.notes.append(
                    f"{label} has small negative values down to {conv.show(col[lowest])} "
                    "(sensor offset or noise): kept as they are"
                )
        _fill_nan(label, name, t, v, max_run, r.repairs, problems)
    if problems:
        raise LogFormatError(problems)
    return pd.DataFrame(block.T, columns=names, copy=False)
