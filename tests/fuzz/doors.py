"""The only places where the fuzz harness touches cstsim.

The harness drives the product through its stable doors: the command line
(``cstsim.cli.main(argv) -> int``, called in-process), the public
``cstsim.simulate`` and the FMU file that ``cstsim fmu export`` writes. Paths
that may move (the shipped data files, the FMI headers, the modules imported
ahead of the forked workers) are looked up here and nowhere else.
"""

from __future__ import annotations

import importlib
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

from cstsim import simulate  # noqa: F401  (public API, re-exported for the tests)
from cstsim.cli import main as cli_main  # noqa: F401

ROOT = Path(__file__).resolve().parents[2]

# modules the command line imports lazily: imported once in the pytest process so
# that every forked worker starts with them loaded (a fork is then a few ms)
WARM_MODULES = [
    "cstsim.analysis.replay",
    "cstsim.analysis.fit",
    "cstsim.analysis.sensitivity",
    "cstsim.analysis.study",
    "cstsim.analysis.batch",
    "cstsim.analysis.sweep",
    "cstsim.analysis.validation",
    "cstsim.io.logs",
    "cstsim.io.synthlog",
    "cstsim.model.figures",
    "cstsim.export.fmu",
    "matplotlib",
    "matplotlib.pyplot",
    "pandas",
    "pyarrow",
    "pyarrow.parquet",
]


def warm() -> None:
    """Import :data:`WARM_MODULES`; a cstsim module that does not import (moved or
    renamed) is an error here, not a silent cold start in every worker."""
    for name in WARM_MODULES:
        try:
            importlib.import_module(name)
        except ImportError:
            if name.startswith("cstsim"):
                raise


def data_dir(kind: str) -> Path:
    """The folder of the shipped files of one kind: params, scenarios, studies, logs, htc."""
    return Path(str(resources.files("cstsim") / "data" / kind))


def shipped(kind: str, suffix: str = ".toml") -> list[Path]:
    return sorted(data_dir(kind).glob(f"*{suffix}"))


def fmi_headers() -> Path:
    """The folder holding fmi2Functions.h: core/fmi/ once the headers live there, else
    the copy the fmpy package ships."""
    own = ROOT / "core" / "fmi"
    if (own / "fmi2Functions.h").is_file():
        return own
    import fmpy

    d = Path(fmpy.__file__).parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise FileNotFoundError(f"no fmi2Functions.h in {own} nor in {d}")
    return d


def gcc() -> str:
    path = shutil.which("gcc") or shutil.which("cc")
    if path is None:
        raise FileNotFoundError("the FMU fuzz driver needs gcc on PATH")
    return path


def cli_subprocess(args, **kwargs) -> subprocess.CompletedProcess:
    """``python -m cstsim.cli ARGS`` in a child process (for the signal tests)."""
    return subprocess.run([sys.executable, "-m", "cstsim.cli", *args], **kwargs)


def cli_command(*args) -> list[str]:
    return [sys.executable, "-m", "cstsim.cli", *args]


def cache_cli_parser() -> None:
    """Build the command line's argparse parser once per worker instead of once per
    ``main`` call: it is most of the cost of a refused case, and the fuzz calls ``main``
    thousands of times in one process. ``main`` still parses every argv afresh."""
    import cstsim.cli as cli

    build = getattr(cli, "build_parser", None)
    if build is None or getattr(build, "_fuzz_cached", False):
        return
    parser = build()

    def cached():
        return parser

    cached._fuzz_cached = True
    cli.build_parser = cached
