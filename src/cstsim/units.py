"""Reading values with units.

A value in a parameter file is either a plain number, taken to be in the
parameter's own unit (SI; degC for temperatures; rad/s for rotational
speeds), or a string with a unit that pint understands: ``"69 bar"``,
``"1490 rpm"``, ``"450 mm"``, ``"40 degC"``.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

import pint

ANGLE = re.compile(r"rad|rev|rpm|rps|deg|turn|cycle|°")
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")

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
    "": "a plain number",
}


class UnitError(ValueError):
    """A value whose unit does not fit, or that cannot be read."""


@lru_cache(maxsize=1)
def registry() -> pint.UnitRegistry:
    ureg = pint.UnitRegistry()
    ureg.define("rev = revolution")
    ureg.define("rps = revolution / second")
    return ureg


def describe(unit: str) -> str:
    """A short phrase for the kind of quantity ``unit`` measures."""
    kind = _KIND.get(unit, "a quantity")
    return f"{kind} ({unit})" if unit else kind


def to_unit(value: object, unit: str) -> float:
    """Convert ``value`` (number or string with unit) to a float in ``unit``."""
    if isinstance(value, bool):
        raise UnitError(f"expected {describe(unit)}, got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    if not isinstance(value, str):
        raise UnitError(f"expected {describe(unit)}, got {value!r}")
    match = _NUMBER.match(value)
    if not match:
        raise UnitError(f"cannot read {value!r} as a number with a unit")
    number, text = float(match.group(1)), match.group(2)
    if not text:
        return number
    if unit == "rad/s" and not ANGLE.search(text):
        raise UnitError(
            f"{value!r}: give rotational speeds in rpm, rev/s or rad/s; {text!r} names no angle "
            "and is ambiguous (pint reads 1 Hz or 1/s as 1 rad/s, an engineer means 1 rev/s)"
        )
    try:
        scale, offset = _conversion(text, unit)
    except UnitError as exc:
        raise UnitError(f"{exc} in {value!r}") from None
    return scale * number + offset


@lru_cache(maxsize=1024)
def _conversion(text: str, unit: str) -> tuple[float, float]:
    """(a, b) with value_in_unit = a * value_in_text + b; every unit here is linear."""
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
    ) as exc:
        raise UnitError(f"unknown unit {text!r}") from exc
    target = unit or "dimensionless"
    try:
        b = float(zero.to(target).magnitude)
        a = float(one.to(target).magnitude) - b
    except pint.errors.DimensionalityError:
        got = str(one.dimensionality)
        raise UnitError(f"expected {describe(unit)}, got {got}") from None
    return a, b


def is_finite(x: float) -> bool:
    return math.isfinite(x)
