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


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if not harness.REPORTS and not harness.EXTRA_LINES:
        return
    tr = terminalreporter
    tr.section("cstsim fuzz: counts and time per family")
    for rep in harness.REPORTS.values():
        tr.write_line(rep.summary_line())
    total = sum(r.wall for r in harness.REPORTS.values())
    if harness.REPORTS:
        tr.write_line(
            f"{'all':10s} {sum(r.cases for r in harness.REPORTS.values()):6d} cases  "
            f"{total:6.1f} s wall"
        )
    for line in harness.EXTRA_LINES:
        tr.write_line(line)
    try:
        import json

        d = config.cache.mkdir("fuzz")
        (d / "report.json").write_text(
            json.dumps([r.to_json() for r in harness.REPORTS.values()], indent=1, default=str)
        )
        tr.write_line(f"full report: {d / 'report.json'}")
    except Exception:  # noqa: BLE001
        pass
