"""Reading values with units.

A value in a parameter file is either a plain number, taken to be in the
parameter's own unit (SI; degC for temperatures; rad/s for rotational
speeds), or a string with a unit that pint understands: ``"69 bar"``,
``"1490 rpm"``, ``"450 mm"``, ``"40 degC"``.
"""

from __future__ import annotations

import math
import re
import tokenize
from functools import lru_cache

import pint

RAD_S_PER_RPM = math.pi / 30.0  # 1 rpm in rad/s
RPM_PER_RAD_S = 30.0 / math.pi  # 1 rad/s in rpm

QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")

# words for the dimension a parameter expects, keyed by its unit string
_KIND = {
    "m": "a length",
    "m^2": "an area",
    "m^3": "a volume",
    "kg*m^2": "an inertia",
    "kg/m^3": "a density",
    "N": "a force",
    "N*m": "a torque",
    "N*m*s": "a torque per speed",
    "Pa": "a pressure",
    "Pa*s": "a pressure per speed",
    "s": "a time",
    "rad/s": "a rotational speed",
    "degC": "a temperature",
    "1/K": "a per-kelvin coefficient",
    "W/m^2/K": "a heat transfer coefficient",
    "J/kg/K": "a specific heat capacity",
    "m^2/s": "a kinematic viscosity",
    "W": "a power",
    "J": "an energy",
    "A": "a current",
    "m/s": "a speed",
    "kg/m": "a mass per length",
    "N/m": "a force per length",
    "N*s/m": "a force per speed",
    "kg": "a mass",
    "K": "a temperature difference",
    "": "a plain number",
}


# the units an engineer reads off a drive, per SI unit of an output: (unit, factor), the
# value in the engineering unit = factor x the SI value (temperatures stay in degC)
ENGINEERING: dict[str, tuple[str, float]] = {
    "rad/s": ("rpm", RPM_PER_RAD_S),
    "Pa": ("bar", 1e-5),
    "N": ("kN", 1e-3),
    "N*m": ("kN*m", 1e-3),
    "N*m*s": ("kN*m*s", 1e-3),
    "W": ("kW", 1e-3),
    "J": ("MJ", 1e-6),
    "rad": ("deg", 180.0 / math.pi),  # a wrap angle as a pulley's drawing gives it
}
UNIT_SYSTEMS = ("si", "engineering")


def display_unit(unit: str, system: str) -> tuple[str, float]:
    """(unit, factor) of an SI ``unit`` in the unit ``system`` ("si" or "engineering")."""
    if system == "engineering" and unit in ENGINEERING:
        return ENGINEERING[unit]
    return unit, 1.0


class UnitError(ValueError):
    """A value whose unit does not fit, or that cannot be read."""


@lru_cache(maxsize=1)
def registry() -> pint.UnitRegistry:
    ureg: pint.UnitRegistry = pint.UnitRegistry()
    for name, definition in (("rev", "revolution"), ("rps", "revolution / second")):
        if name not in ureg:  # newer pint versions know them
            ureg.define(f"{name} = {definition}")
    return ureg


# a unit longer than this is no unit a person wrote (pint takes seconds over, or
# recurses on, some thousands of terms)
MAX_UNIT_TEXT = 200


def describe(unit: str) -> str:
    """A short phrase for the kind of quantity ``unit`` measures."""
    kind = _KIND.get(unit, "a quantity")
    return f"{kind} ({unit})" if unit else kind


def _kind_of(q: pint.Quantity) -> str:
    """The words for what ``q`` measures ("a pressure"), or its dimensionality."""
    ureg = registry()
    for unit, kind in _KIND.items():
        if unit and unit not in ("rad/s", "degC"):
            if ureg.Quantity(1.0, unit).dimensionality == q.dimensionality:
                return f"{kind} ({q.units:~})"
    return str(q.dimensionality)


def to_unit(value: object, unit: str) -> float:
    """Convert ``value`` (number or string with unit) to a float in ``unit``."""
    if isinstance(value, bool):
        raise UnitError(f"expected {describe(unit)}, got {value!r}")
    if isinstance(value, (int, float)):
        try:
            return float(value)
        except OverflowError:
            raise UnitError(
                f"expected {describe(unit)}, got a whole number of {len(str(value))} digits, "
                "too large for any quantity"
            ) from None
    if not isinstance(value, str):
        raise UnitError(f"expected {describe(unit)}, got {value!r}")
    return text_value(value, unit)


@lru_cache(maxsize=4096)
def text_value(value: str, unit: str) -> float:
    """A number with a unit, as text, in ``unit`` (:func:`to_unit` for strings)."""
    if len(value) > MAX_UNIT_TEXT:
        raise UnitError(
            f"a value of {len(value)} characters is too long to be a number with a unit "
            f"(at most {MAX_UNIT_TEXT}): {value[:40]!r}..."
        )
    match = QUANTITY.match(value)
    if not match:
        raise UnitError(f"cannot read {value!r} as a number with a unit")
    number, text = float(match.group(1)), match.group(2)
    if not text:
        return number
    try:
        scale, offset = conversion(text, unit)
    except UnitError as exc:
        raise UnitError(f"{exc} in {value!r}") from None
    return scale * number + offset


@lru_cache(maxsize=1024)
def conversion(text: str, unit: str) -> tuple[float, float]:
    """(a, b) with value_in_unit = a * value_in_text + b; every unit here is linear.

    A rotational speed (``unit`` "rad/s") must name an angle: pint takes 1/min or Hz
    as radians per time, where an engineer means revolutions."""
    ureg = registry()
    try:
        zero = ureg.Quantity(0.0, text)
        one = ureg.Quantity(1.0, text)
    except (
        pint.errors.UndefinedUnitError,
        pint.errors.DefinitionSyntaxError,
        AttributeError,
        TypeError,
        ValueError,
        AssertionError,
        ArithmeticError,  # "1 kN/0"
        RecursionError,
        tokenize.TokenError,  # unbalanced brackets: "1 m)", "1 (m"
    ) as exc:
        raise UnitError(f"unknown unit {text!r}") from exc
    target = unit or "dimensionless"
    if unit == "rad/s" and _per_time_without_angle(one):
        raise UnitError(
            f"ambiguous unit {text!r} for a rotational speed (pint reads 1/min and Hz as "
            "radians, not revolutions, per time): write 'rpm', 'rev/s' or 'rad/s'"
        )
    try:
        b = float(zero.to(target).magnitude)
        a = float(one.to(target).magnitude) - b
    except pint.errors.DimensionalityError:
        raise UnitError(f"expected {describe(unit)}, got {_kind_of(one)}") from None
    except ArithmeticError as exc:
        raise UnitError(f"unknown unit {text!r}") from exc
    return a, b


def _per_time_without_angle(q: pint.Quantity) -> bool:
    """True for a 1/time unit that names no angle (1/min, Hz); pint's radian is
    dimensionless, so only the root units tell rad/s from 1/s."""
    ureg = registry()
    if q.dimensionality != ureg.Quantity(1.0, "1/s").dimensionality:
        return False
    return "radian" not in str(q.to_root_units().units)
