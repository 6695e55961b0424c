"""The C core's compiler flags, read from ``core/flags.mk``, the one place they are set.

``flags("CST_STD", "CST_WARNINGS", "CST_OPTIMIZE")`` gives the named groups as one
argument list. The file is found beside the C sources: the repository's ``core/`` or
the installed package's ``core_src/``. This module imports nothing of cstsim, so that
the build (setup.py, _build_core.py) can load it by its path before cstsim exists.
"""

from __future__ import annotations

import shlex
from pathlib import Path

FLAGS_FILE = "flags.mk"


def flags_file() -> Path:
    """Path of flags.mk: the repository's core/ or the installed package's core_src/."""
    here = Path(__file__).resolve()
    for core in (here.parents[2] / "core", here.parent / "core_src"):
        if (core / FLAGS_FILE).is_file():
            return core / FLAGS_FILE
    raise FileNotFoundError(
        f"{FLAGS_FILE} of the cstsim C core is not in {here.parents[2] / 'core'} or "
        f"{here.parent / 'core_src'}"
    )


def read_flags(path: str | Path | None = None) -> dict[str, list[str]]:
    """Every ``NAME = value`` of flags.mk, each value split into arguments."""
    groups: dict[str, list[str]] = {}
    text = Path(path or flags_file()).read_text()
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        name, eq, value = line.partition("=")
        if not eq or not name.strip().isidentifier():
            raise ValueError(f"{path or flags_file()}:{n}: not a NAME = value line: {line!r}")
        groups[name.strip()] = shlex.split(value)
    return groups


def flags(*names: str) -> list[str]:
    """The argument lists of the named groups of flags.mk, one after the other."""
    groups = read_flags()
    unknown = [n for n in names if n not in groups]
    if unknown:
        raise KeyError(f"{flags_file()} sets no {', '.join(unknown)}")
    return [arg for n in names for arg in groups[n]]
