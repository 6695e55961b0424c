"""What every command of the command line shares: writing results, options that
several commands take, and how times are printed."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from ..errors import CstError

T = TypeVar("T")


def write(out: Path, save: Callable[[], T]) -> T:
    """Run ``save()``; a file system error becomes a one-line error naming ``out``."""
    try:
        return save()
    except OSError as exc:
        raise CstError(f"cannot write the results to {out}: {exc.strerror or exc}") from None


# option values beyond this magnitude are no physical quantity (the core's limit of
# physical plausibility, CST_PLAUSIBLE_MAX in cstsim.h)
PLAUSIBLE_MAX = 1e12


def finite_float(text: str) -> float:
    """An option's number: finite and within physical plausibility (argparse type)."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text[:40]!r}") from None
    if not math.isfinite(x) or abs(x) > PLAUSIBLE_MAX:
        raise argparse.ArgumentTypeError(
            f"must be a finite number of magnitude up to {PLAUSIBLE_MAX:g} (got {text[:40]})"
        )
    return x


def positive_int(text: str) -> int:
    """A count of at least 1 (argparse type)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text[:40]!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1 (got {n})")
    return n


def seed_int(text: str) -> int:
    """A random seed, 0 to 2**32 - 1 (argparse type)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text[:40]!r}") from None
    if not 0 <= n < 2**32:
        raise argparse.ArgumentTypeError(f"must be a whole number from 0 to 2**32 - 1 (got {n})")
    return n


def int_list(text: str) -> list[int]:
    """Comma-separated whole numbers >= 1, such as engagement numbers (argparse type)."""
    try:
        out = [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be whole numbers >= 1 separated by commas, like 1,3 (got {text[:40]!r})"
        ) from None
    if any(n < 1 for n in out):
        raise argparse.ArgumentTypeError(f"engagement numbers start at 1 (got {text[:40]!r})")
    return out


def safe_name(text: str) -> str:
    """A name that becomes a file name: letters, digits, '.', '_', '+', '-' (argparse type)."""
    if (
        not (0 < len(text) <= 100)
        or text.startswith(".")
        or not all(c.isascii() and (c.isalnum() or c in "._+-") for c in text)
    ):
        raise argparse.ArgumentTypeError(
            "must be 1 to 100 letters, digits, '.', '_', '+' or '-', not starting with '.' "
            f"(got {text[:40]!r})"
        )
    return text


def fmt_time(t: float | None) -> str:
    return "none" if t is None else f"{t:.3f} s"


def add_params_option(p: argparse.ArgumentParser, default: str | None = None) -> None:
    if default is None:
        text = "parameter set: built-in name or TOML file (default: the scenario's)"
    else:
        text = f"parameter set of the drive (default {default})"
    p.add_argument("--params", default=default, help=text)


def add_set_option(p: argparse.ArgumentParser, example: str = "") -> None:
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help=f"override a parameter{example}; repeatable",
    )


def add_output_options(p: argparse.ArgumentParser, table: bool = True) -> None:
    """Where and how a command writes its results."""
    if table:
        p.add_argument(
            "--units",
            choices=["si", "engineering"],
            help="units of the table: si (rad/s, Pa, N m, W, J; the default) or "
            "engineering (rpm, bar, kN, kN m, kW, MJ); temperatures are in degC in both",
        )
        p.add_argument(
            "--forward-positive",
            action="store_true",
            default=None,
            help="write the sun and carrier speeds positive when the drive runs forward "
            "(the thesis's signs make them negative)",
        )
        p.add_argument(
            "--format", choices=["csv", "xlsx", "parquet"], help="table format (default csv)"
        )
        p.add_argument(
            "--decimal-comma",
            action="store_true",
            default=None,
            help="CSV with decimal commas and ';' between fields, for a spreadsheet in a "
            "European locale",
        )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an output folder that holds files other than an earlier run's",
    )


def add_implausible_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--allow-implausible",
        action="store_true",
        help="run even with plain numbers no CST could have (a motor speed of 1490 read as "
        "rad/s), which are otherwise refused with the unit they likely meant",
    )


def add_limit_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--limit",
        action="append",
        metavar="NAME<=VALUE",
        help="a pass/fail limit on a result or output, e.g. disc_temperature<=150degC or "
        "clutch_heat<=20MJ (also <, >=, >); repeatable; exit status 3 if one fails",
    )


LIMIT_FAILED = 3  # exit status when a run breaks a --limit
# exit status of a sweep or study that wrote its outputs but has runs that failed (the
# solver could not finish them: their rows say why), so that a script sees them
RUNS_FAILED = 4


def batch_status(n_failed: int, limits_failed: bool = False) -> int:
    """A batch command's exit status: RUNS_FAILED when runs failed (their results are
    missing, which outweighs a limit), LIMIT_FAILED when a run broke a --limit, else 0."""
    return RUNS_FAILED if n_failed else LIMIT_FAILED if limits_failed else 0


def user_config_path():
    """The user's configuration file: $CSTSIM_CONFIG, or ~/.config/cstsim/config.toml."""
    import os
    from pathlib import Path

    given = os.environ.get("CSTSIM_CONFIG")
    if given:
        return Path(given)
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "cstsim" / "config.toml"


def output_options(args, scenario_output=None):
    """How to write a table: the user's configuration, then the scenario's ``[output]``,
    then the command line, each over the one before."""
    from ..files import read_toml
    from ..model.output import OutputOptions

    opts = OutputOptions()
    path = user_config_path()
    if path.is_file():
        data = read_toml(path)
        unknown = [k for k in data if k != "output"]
        if unknown:
            raise CstError(f"{path}: unknown table(s) {', '.join(unknown)}; known: output")
        opts = OutputOptions.from_table(data.get("output", {}), str(path), opts)
    if scenario_output is not None:
        opts = OutputOptions.from_table(scenario_output.describe(), "scenario", opts)
    given = {
        "units": getattr(args, "units", None),
        "forward_positive": getattr(args, "forward_positive", None),
        "format": getattr(args, "format", None),
        "decimal_comma": getattr(args, "decimal_comma", None),
    }
    return OutputOptions.from_table({k: v for k, v in given.items() if v is not None}, "", opts)
