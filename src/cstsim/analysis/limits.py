"""Pass/fail limits on a run's results: ``disc_temperature<=150degC``,
``clutch_heat<=20MJ``, ``lockup_time<80s``.

A limit names a run result (:data:`cstsim.analysis.batch.RESULT_NAMES`, e.g.
``peak_disc_temperature``, ``clutch_heat``, ``lockup_time``) or an output channel of
the time series (``disc_temperature``, ``tau_clutch``, ...). A channel is judged by
its largest value for an upper limit (``<=``, ``<``) and its smallest for a lower one
(``>=``, ``>``); ``disc_temperature`` is judged by the exact peak the solver locates.
The value takes a unit as everywhere in cstsim; a plain number is in the quantity's
own unit (SI, degC for temperatures)."""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..core import OUTPUTS
from ..errors import ParameterError
from ..model.drives import SHARED_RESULTS
from ..model.units import UnitError, display_unit, to_unit
from ..text import suggest
from .batch import RESULT_NAMES, RESULT_UNITS

OPERATORS = {"<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt}
CHANNEL_UNITS = {c.name: c.unit for c in OUTPUTS if c.name != "time"}
# channels whose extreme the solver locates exactly, as a run result
EXACT = {"disc_temperature": "peak_disc_temperature"}

_FORM = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_.]*)\s*(<=|>=|<|>)\s*(.+?)\s*$")


@dataclass(frozen=True)
class Limit:
    """One limit: a result or channel, a comparison, a value in SI."""

    name: str
    op: str
    value: float
    text: str  # as given
    unit: str = ""  # of the value (SI)

    @property
    def upper(self) -> bool:
        return self.op in ("<=", "<")

    @property
    def result(self) -> str | None:
        """The run result that judges it (None: a channel's extreme over the series)."""
        if self.name in RESULT_NAMES:
            return self.name
        return EXACT.get(self.name)

    def judge(self, value: float) -> bool:
        """Whether ``value`` (SI) keeps the limit; a missing value (NaN: a start that
        never locked, say) does not."""
        return bool(math.isfinite(value) and OPERATORS[self.op](value, self.value))

    def shown(self, value: float) -> str:
        """``value`` and the limit for people, in engineering units."""
        unit, f = display_unit(self.unit, "engineering")
        u = f" {unit}" if unit else ""
        got = f"{value * f:.4g}{u}" if math.isfinite(value) else "none"
        return f"{self.name} = {got} ({self.op} {self.value * f:.4g}{u})"


def parse_limits(
    texts: Sequence[str] | None, where: str = "--limit", extra: Mapping[str, str] | None = None
) -> list[Limit]:
    """Limits from ``NAME<=VALUE`` texts; every bad one is reported at once. ``extra``:
    more names a caller judges itself (name -> SI unit)."""
    limits, problems = [], []
    units = {**CHANNEL_UNITS, **RESULT_UNITS, **(extra or {})}
    known = list(units)
    for text in texts or []:
        m = _FORM.match(text)
        if not m:
            problems.append(
                f"{where} {text}: expected NAME<=VALUE (or <, >=, >), e.g. "
                "disc_temperature<=150degC or clutch_heat<=20MJ"
            )
            continue
        name, op, raw = m.groups()
        if name not in units:
            problems.append(
                f"{where} {text}: {name!r} is neither a run result nor an output"
                f"{suggest(name, known)}"
            )
            continue
        unit = units[name]
        try:
            value = to_unit(_spaced(raw), unit)
        except UnitError as exc:
            problems.append(f"{where} {text}: {exc}")
            continue
        if not math.isfinite(value):
            problems.append(f"{where} {text}: the limit must be a finite number")
            continue
        limits.append(Limit(name, op, value, text, unit))
    if problems:
        raise ParameterError(problems)
    return limits


def _spaced(raw: str) -> str:
    """``150degC`` -> ``150 degC``: a unit may follow the number without a space."""
    m = re.match(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*)$", raw.strip())
    return f"{m.group(1)} {m.group(2)}".strip() if m else raw


@dataclass(frozen=True)
class Verdict:
    limit: Limit
    value: float  # SI, NaN if the run has none
    # with several drives (judge_drives): the drive whose value is judged, the worst,
    # and each drive's value (name, SI value), the head first
    drive: str | None = None
    by_drive: tuple[tuple[str, float], ...] = ()

    @property
    def passed(self) -> bool:
        return self.limit.judge(self.value)

    def describe(self) -> dict:
        out = {
            "limit": self.limit.text,
            "name": self.limit.name,
            "operator": self.limit.op,
            "limit_value": self.limit.value,
            "value": self.value,
            "unit": self.limit.unit,
            "passed": self.passed,
        }
        if self.drive is not None:
            out["drive"] = self.drive
            out["drives"] = [
                {"drive": name, "value": v, "passed": self.limit.judge(v)}
                for name, v in self.by_drive
            ]
        return out

    def __str__(self) -> str:
        at = f" at drive {self.drive}" if self.drive is not None else ""
        return f"{'PASS' if self.passed else 'FAIL'}  {self.limit.shown(self.value)}{at}"


def judge(limits: Sequence[Limit], results: Mapping[str, float], series=None) -> list[Verdict]:
    """The verdict of each limit on one run: ``results`` by result name (SI, NaN where
    missing), ``series``: output name -> values over time (for channel limits)."""
    out = []
    for lim in limits:
        if lim.result is not None:
            value = results.get(lim.result, math.nan)
            value = math.nan if value is None else float(value)
        elif series is not None and lim.name in series:
            v = np.asarray(series[lim.name], dtype=float)
            value = float(np.max(v) if lim.upper else np.min(v)) if v.size else math.nan
        else:
            value = math.nan
        out.append(Verdict(lim, value))
    return out


def judge_drives(
    limits: Sequence[Limit], drives: Sequence[tuple[str, Mapping[str, float], object]]
) -> list[Verdict]:
    """The verdict of each limit on a run of several drives: ``drives`` (name, results,
    series) each judged as by :func:`judge` (a result of the whole belt, such as
    ``peak_belt_tension``, by the first's, the head's), the verdict the worst drive's (the largest
    value for an upper limit, the smallest for a lower one, a missing one worst of all),
    which fails if any drive fails, naming that drive and keeping every drive's value."""
    each = [(name, judge(limits, results, series)) for name, results, series in drives]
    out = []
    for k, lim in enumerate(limits):
        # the belt's own tensions (and the solver's counts) are the whole run's: the head's
        mine = each[:1] if lim.result in SHARED_RESULTS else each
        values = tuple((name, v[k].value) for name, v in mine)
        sign = 1.0 if lim.upper else -1.0
        # the first of equals: the head's
        name, value = max(values, key=lambda x: sign * x[1] if math.isfinite(x[1]) else math.inf)
        out.append(Verdict(lim, value, name, values))
    return out


# results a configuration has only with a part it may lack: what it needs
NEEDS = {
    "peak_oil_outlet_temperature": "a lube stream through the pack (the groove-flow cooling)",
    "peak_sump_temperature": "a sump ([sump] in the parameter set)",
    "peak_belt_tension": "a belt (load.model = belt)",
    "min_belt_tension": "a belt (load.model = belt)",
    "min_slip_margin": "a belt (load.model = belt)",
    "peak_motor_current": "a motor current estimate (an induction motor with "
    "motor.rated_current, or a curve with currents)",
}


def unjudged(verdicts: Sequence[Sequence[Verdict]], where: str = "--limit") -> list[str]:
    """The limits on a result no run of ``verdicts`` (per run, one per limit) has because
    the configuration lacks what makes it (:data:`NEEDS`), as input errors: such a limit
    cannot pass."""
    out = []
    for k, lim in enumerate(verdicts[0] if verdicts else []):
        need = NEEDS.get(lim.limit.result or "")
        if need and all(math.isnan(row[k].value) for row in verdicts):
            out.append(
                f"{where} {lim.limit.text}: {lim.limit.name} has no value here: it needs "
                f"{need}, which this configuration does not have"
            )
    return out


def channels(limits: Sequence[Limit]) -> list[str]:
    """The output channels the limits judge over the series."""
    return sorted({lim.name for lim in limits if lim.result is None})
