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
