import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import harness  # noqa: E402


def pytest_collection_modifyitems(config, items):
    for item in items:
        if HERE in Path(str(item.fspath)).resolve().parents:
            item.add_marker(pytest.mark.fuzz)


@pytest.fixture(scope="session")
def fuzz_work(tmp_path_factory):
    import doors

    doors.warm()
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(scope="session")
def fuzz_seeds(request):
    """seeds(family_count) -> the seeds a family runs: 0..count-1 in CI, FACTOR times
    as many with --fuzz-long, only the given ones with --fuzz-seed."""
    long = request.config.getoption("--fuzz-long")
    only = request.config.getoption("--fuzz-seed")

    def seeds(count: int) -> list[int]:
        if only:
            return list(only)
        return list(range(count * (long or 1)))

    return seeds


@pytest.fixture(scope="session")
def fmu_target(fuzz_work):
    """The default FMU, exported once per session, and the fuzz driver built for it."""
    import fam_fmu

    work = fuzz_work / "fmu-build"
    return fam_fmu.export(work), fam_fmu.build_driver(work)


@pytest.fixture(scope="session")
def fmu_calls(fmu_target, fuzz_work):
    """run(*calls, timeout) -> CompletedProcess of fmu_calls.c on the session's FMU, or
    None if it had to be killed (a hang)."""
    import subprocess

    import doors

    fmu, _ = fmu_target
    exe = fuzz_work / "fmu-build" / "fmu_calls"
    cmd = [
        doors.gcc(),
        "-std=c11",
        "-O1",
        "-Wall",
        "-Wextra",
        "-Werror",
        f"-I{doors.fmi_headers()}",
        str(HERE / "fmu_calls.c"),
        "-o",
        str(exe),
        "-ldl",
        "-lm",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr

    def run(*calls, timeout=10.0):
        try:
            return subprocess.run(
                [str(exe), str(fmu["so"]), str(fmu["vars"]), fmu["guid"], *calls],
                capture_output=True,
                text=True,
                timeout=timeout,
            )
        except subprocess.TimeoutExpired as exc:
            exc.stdout = exc.stdout.decode() if isinstance(exc.stdout, bytes) else exc.stdout
            return exc

    return run


def own_results() -> dict:
    """This process's fuzz reports and measurements, for the summary (tests/conftest.py)."""
    reps = harness.REPORTS.values()
    return {
        "lines": [r.summary_line() for r in reps],
        "cases": sum(r.cases for r in reps),
        "cpu": sum(r.cpu for r in reps),
        "wall": sum(r.wall for r in reps),
        "extra": list(harness.EXTRA_LINES),
        "json": [r.to_json() for r in reps],
    }


def pytest_sessionfinish(session):
    out = getattr(session.config, "workeroutput", None)
    if out is not None:  # a pytest-xdist worker: hand the results to the controller
        import json

        out["cstsim_fuzz"] = json.dumps(own_results(), default=str)
