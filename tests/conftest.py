import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"


def run_cli(*args, cwd=None):
    """Run the cstsim command line in a subprocess; returns CompletedProcess."""
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run(
        [sys.executable, "-m", "cstsim.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=600,
    )


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture(scope="session")
def asan_options(tmp_path_factory) -> str:
    """ASAN_OPTIONS for the sanitizer runs, probed once (cbuild.probe_asan_options)."""
    from cbuild import probe_asan_options

    return probe_asan_options(tmp_path_factory.mktemp("lsan-probe"))


def pytest_addoption(parser):
    group = parser.getgroup("fuzz", "cstsim fuzz harness (tests/fuzz)")
    group.addoption(
        "--fuzz-long",
        nargs="?",
        type=int,
        const=10,
        default=0,
        metavar="FACTOR",
        help="run FACTOR times the CI number of fuzz cases per family (default 10); "
        "the seeds go on past the CI ones",
    )
    group.addoption(
        "--fuzz-seed",
        type=int,
        action="append",
        default=[],
        metavar="N",
        help="run only case N of each selected fuzz family (repeatable); pick the family "
        "with -k, e.g. -k params --fuzz-seed 17",
    )


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "fuzz: the fuzz harness and its regression tests (tests/fuzz)"
    )
