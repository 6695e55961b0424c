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


# ---- the slow tests ------------------------------------------------------------------
# `make test` runs the suite without them (-m "not slow") in about two minutes; `make
# test-slow` runs only them and `make test-all` everything; CI runs both parts. Slow are
# whole modules that compile C, start servers or fuzz, and the tests that took over about
# 10 s on a busy 2-core machine (pytest --durations=0; about 3 s on an idle one). A name
# without [parameters] marks every parameter of a test.
SLOW_MODULES = {
    "tests/test_c_core.py",  # the C tests under make and the sanitizers
    "tests/test_fmu.py",  # FMU builds, FMPy validation, CVODE runs
    "tests/test_reference_cooling.py",  # the independent cooling reference in scipy
    "tests/test_observe_opcua.py",  # OPC UA servers and the live estimate
    "tests/test_observe_service.py",  # the service in a subprocess, kill -9
    "tests/test_observe_dashboard.py",  # headless Chromium
    "tests/test_observe_postgres.py",  # a PostgreSQL server of its own
    "tests/test_observe_memory.py",  # many starts, memory looked at between them
    "tests/fuzz/test_fuzz_families.py",
    "tests/fuzz/test_named_cases.py",
    "tests/fuzz/test_hangs_and_caps.py",
    "tests/fuzz/test_signals_and_outputs.py",
}
SLOW_TESTS = {
    "tests/test_belt.py::test_against_the_reference",
    "tests/test_belt.py::test_outputs_and_files",
    "tests/test_cooling.py::test_duty_carries_every_state_as_the_reference",
    "tests/test_cooling.py::test_periodic_steady_state_as_the_reference",
    "tests/test_figures.py::test_each_sensitivity_method_writes_figures_that_read_well",
    "tests/test_figures.py::test_optimise_figures_read_well",
    "tests/test_figures.py::test_replay_figures_read_well",
    "tests/test_figures.py::test_run_overview_reads_well[belt-3km-start]",
    "tests/test_figures.py::test_sweep_figures_read_well",
    "tests/test_optimise.py::test_command_writes_a_scenario_that_reproduces_the_best",
    "tests/test_replay.py::test_bad_logs_exit_2_without_outputs",
    "tests/test_replay.py::test_bad_units_and_nan_bursts",
    "tests/test_replay.py::test_cli_column_options_instead_of_a_map",
    "tests/test_replay.py::test_cli_fit_reports_repairs_and_warnings_as_replay_does",
    "tests/test_replay.py::test_cli_missing_log_is_named",
    "tests/test_replay.py::test_cli_replay_and_fit_round_trip",
    "tests/test_replay.py::test_fit_intervals_cover_the_truth_with_noise",
    "tests/test_replay.py::test_summary_json_has_null_for_nan",
    "tests/test_sensitivity.py::test_a_cluster_closed_mid_study_is_one_error_line",
    "tests/test_sensitivity.py::test_cli_sensitivity_bad_study",
    "tests/test_sensitivity.py::test_cli_sensitivity_with_scheduler",
    "tests/test_sensitivity.py::test_dask_gives_the_same_tables",
    "tests/test_sensitivity.py::test_morris_and_monte_carlo_leave_no_figure_open",
    "tests/test_sensitivity.py::test_reports_carry_the_nominal_runs_warnings_and_readable_headers",
    "tests/test_sensitivity.py::test_save_draws_each_figure_once_and_embeds_the_file_written",
    "tests/test_sweep.py::test_two_axes_make_a_grid_and_a_contour",
}


@pytest.hookimpl(tryfirst=True)  # before -m deselects by the marks
def pytest_collection_modifyitems(config, items):
    seen = set()
    for item in items:
        module, _, name = item.nodeid.partition("::")
        base = f"{module}::{name.split('[')[0]}"
        for key in (item.nodeid, base):
            if key in SLOW_TESTS:
                seen.add(key)
        if module in SLOW_MODULES or item.nodeid in SLOW_TESTS or base in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
    # a listed test that no longer exists (renamed, moved) would silently turn fast: on a
    # run of the whole suite, say so
    if not config.args or config.args == [str(ROOT)] or set(config.args) >= {"tests"}:
        stale = sorted(k for k in SLOW_TESTS - seen)
        collected = {i.nodeid.partition("::")[0] for i in items}
        stale = [k for k in stale if k.partition("::")[0] in collected]
        if stale:
            raise pytest.UsageError(
                f"tests/conftest.py lists slow tests that do not exist: {stale}"
            )


# The fuzz harness's counts and times per family (tests/fuzz): gathered from this process
# and from each pytest-xdist worker (which loads tests/fuzz/conftest.py when it collects
# the fuzz tests; the controller does not), printed at the end of the run.
_FUZZ_FROM_WORKERS: list[dict] = []


def pytest_testnodedown(node, error):
    import json

    got = getattr(node, "workeroutput", {}).get("cstsim_fuzz")
    if got:
        _FUZZ_FROM_WORKERS.append(json.loads(got))


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    parts = list(_FUZZ_FROM_WORKERS)
    fuzz_conftest = os.path.join("tests", "fuzz", "conftest.py")
    for mod in list(sys.modules.values()):  # this process ran fuzz tests itself
        if (getattr(mod, "__file__", None) or "").endswith(fuzz_conftest):
            parts.insert(0, mod.own_results())
    lines = [ln for p in parts for ln in p["lines"]]
    extra = [ln for p in parts for ln in p["extra"]]
    if not lines and not extra:
        return
    tr = terminalreporter
    tr.section("cstsim fuzz: counts and time per family")
    for line in lines:
        tr.write_line(line)
    if lines:
        tr.write_line(
            f"{'all':8s} {sum(p['cases'] for p in parts):5d} cases "
            f"{sum(p['cpu'] for p in parts):6.1f} s CPU {sum(p['wall'] for p in parts):6.1f} s wall"
        )
    for line in extra:
        tr.write_line(line)
    try:
        import json

        d = config.cache.mkdir("fuzz")
        (d / "report.json").write_text(
            json.dumps([j for p in parts for j in p["json"]], indent=1, default=str)
        )
        tr.write_line(f"full report: {d / 'report.json'}")
    except Exception:  # noqa: BLE001
        pass
