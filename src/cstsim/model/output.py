"""How a run's outputs are written: units, signs and file format (``[output]`` in a
scenario or in the user's configuration file, or options of the command line)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..errors import ParameterError
from ..files import TABLE_FORMATS
from ..text import suggest
from .units import UNIT_SYSTEMS


@dataclass(frozen=True)
class OutputOptions:
    """How a run's table is written: the unit system, forward speeds positive or not,
    the file format, and a decimal comma for CSV. A scenario's or the user's
    ``[output]`` table gives them (:meth:`from_table`), the command line overrides."""

    units: str = "si"
    forward_positive: bool = False
    format: str = "csv"
    decimal_comma: bool = False
    belt_table: str = "wide"  # belt_tension.csv: a column per element, or a row per element

    KEYS = ("units", "forward_positive", "format", "decimal_comma", "belt_table")

    @classmethod
    def from_table(cls, table: Mapping, where: str, base: OutputOptions | None = None):
        """Options from an ``[output]`` table over ``base``; every bad key is reported."""
        values = dict(vars(base or cls()))
        problems = []
        for key, value in table.items():
            if key not in cls.KEYS:
                problems.append(f"{where}: output.{key}: unknown key{suggest(key, cls.KEYS)}")
            elif key == "units" and value not in UNIT_SYSTEMS:
                problems.append(f"{where}: output.units: must be one of si, engineering")
            elif key == "format" and value not in TABLE_FORMATS:
                problems.append(
                    f"{where}: output.format: must be one of {', '.join(TABLE_FORMATS)}"
                )
            elif key == "belt_table" and value not in ("wide", "long"):
                problems.append(f"{where}: output.belt_table: must be one of wide, long")
            elif key in ("forward_positive", "decimal_comma") and not isinstance(value, bool):
                problems.append(f"{where}: output.{key}: must be true or false")
            else:
                values[key] = value
        if problems:
            raise ParameterError(problems)
        return cls(**values)

    def describe(self) -> dict:
        return dict(vars(self))
