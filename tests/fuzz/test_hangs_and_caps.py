"""Hangs and caps of issue 13, each under a timeout: a fixed product refuses these inputs
at once or stops at a step budget with a message; today several run on for ever.

The timeouts leave room for a step budget "that no real run reaches" (the htc_delay
case gets 20 s for that reason); each prints how long it took.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import doors
import fam_logs
import harness
import pytest
from harness import Case

STUDY = """[study]
scenario = "cst-start"
duration = "{duration}"
outputs = ["peak_disc_temperature"]
[oat]
steps = [0.1]
series_points = 11
[mc]
n = 2
series_points = {points}
[[factor]]
name = "clutch.friction_offset"
relative = 0.1
"""


# -- the FMU -----------------------------------------------------------------------------


@pytest.mark.parametrize("h", ["inf", "1e300"])
def test_do_step_with_a_step_of(h, fmu_calls):
    t0 = time.perf_counter()
    proc = fmu_calls("init", "step", "0", h, "free", timeout=5)
    took = time.perf_counter() - t0
    hung = isinstance(proc, subprocess.TimeoutExpired)
    harness.note(f"fmi2DoStep(0, {h}): {'no return after' if hung else 'returned in'} {took:.1f} s")
    assert not hung, f"fmi2DoStep(0, {h}) did not return within 5 s:\n{proc.stdout}"
    assert f"step 0 {float(h):g} -> 3" in proc.stdout, (
        f"fmi2DoStep(0, {h}) should return fmi2Error (3) with a logged message:\n{proc.stdout}"
    )
    assert "log: [3]" in proc.stdout, proc.stdout


def test_a_motor_speed_reference_of_1e20_in_the_fmu(fmu_calls):
    proc = fmu_calls(
        "init", "set", "motor_speed_reference_in", "1e20", "step", "0", "10", "free", timeout=5
    )
    assert not isinstance(proc, subprocess.TimeoutExpired), (
        f"a motor speed reference of 1e20 hangs fmi2DoStep:\n{proc.stdout}"
    )
    refused = "set motor_speed_reference_in 1e+20 -> 3" in proc.stdout
    stopped = "step 0 10 -> 3" in proc.stdout
    assert refused or stopped, f"1e20 rad/s accepted and stepped with fmi2OK:\n{proc.stdout}"


# -- the command line ----------------------------------------------------------------


def _run(argv, files=None, timeout=10.0) -> dict:
    case = Case(
        "caps",
        0,
        argv,
        " ".join(argv),
        kind=" ".join(argv),
        files=files or {},
        plot="fake",
        timeout=timeout,
    )
    t0 = time.perf_counter()
    out = harness.run_one(case, _run.work)
    out["took"] = time.perf_counter() - t0
    harness.note(
        f"{' '.join(a for a in argv if not a.startswith('{d}'))[:90]}: exit "
        f"{out['rc']} after {out['took']:.1f} s"
    )
    return out


@pytest.fixture(autouse=True)
def _work(fuzz_work):
    _run.work = fuzz_work


CAPS = {
    "htc_delay 1e-7 over 120 s": (
        [
            "run",
            "cst-start",
            "--no-plot",
            "--out",
            "{d}/out",
            "--duration",
            "120",
            "--set",
            "thermal.htc_delay=1e-7",
        ],
        None,
        20.0,
    ),
    "--max-step 1e-300": (
        [
            "run",
            "cst-start",
            "--no-plot",
            "--out",
            "{d}/out",
            "--duration",
            "20",
            "--max-step",
            "1e-300",
        ],
        None,
        6.0,
    ),
    "--fixed-step 1e-300": (
        [
            "run",
            "cst-start",
            "--no-plot",
            "--out",
            "{d}/out",
            "--duration",
            "20",
            "--fixed-step",
            "1e-300",
        ],
        None,
        6.0,
    ),
    "a motor speed reference of 1e20": (
        [
            "run",
            "cst-start",
            "--no-plot",
            "--out",
            "{d}/out",
            "--duration",
            "20",
            "--set",
            "scenario.inputs.motor_speed_reference=1e20",
        ],
        None,
        6.0,
    ),
    'study duration "1e12 s"': (
        ["sensitivity", "oat", "{d}/study.toml", "--out", "{d}/out", "--workers", "1"],
        {"study.toml": STUDY.format(duration="1e12 s", points=11).encode()},
        6.0,
    ),
    "[mc] series_points = 100000000": (
        ["sensitivity", "mc", "{d}/study.toml", "--out", "{d}/out", "--workers", "1"],
        {"study.toml": STUDY.format(duration="70 s", points=100_000_000).encode()},
        20.0,
    ),
    "[mc] series_points = 1e8": (
        ["sensitivity", "mc", "{d}/study.toml", "--out", "{d}/out", "--workers", "1"],
        {"study.toml": STUDY.format(duration="70 s", points="1e8").encode()},
        20.0,
    ),
}


@pytest.mark.parametrize("name", list(CAPS))
def test_capped(name):
    argv, files, timeout = CAPS[name]
    out = _run(argv, files, timeout)
    assert not out["failing"], harness.describe(out)
    if out["rc"] == 2:
        lines = out["stderr"].strip().splitlines()
        assert lines and all(ln.startswith("error:") for ln in lines), out["stderr"]


# -- a 1e6-row log ---------------------------------------------------------------------

ROWS = 1_000_000
# the replay keeps the log and a few whole columns (~150 MB of arrays beside ~130 MB of
# numpy and pandas): measured 376-386 MiB; holding the table of signals (+250 MB) or one
# run's rows of all outputs (+400 MB) breaks the limit
RSS_LIMIT = 512 << 20  # bytes
# measured 45-60 s on a shared 2-core machine: the C core's integration of 1.3e6 steps
# ~25 s, derived.csv (25 columns) ~20 s, the reading ~4 s; twice that leaves room
REPLAY_TIMEOUT = 120.0


def big_log(path):
    """The shipped synthetic log (two starts, 1621 rows) repeated to a million rows:
    1234 engagements."""
    src = (doors.data_dir("logs") / "site-log-synthetic.csv").read_text().splitlines()
    comment, header, rows = src[0], src[1], src[2:]
    period = float(rows[-1].split(",")[0]) + 1.0
    reps = ROWS // len(rows) + 1
    with open(path, "w") as fh:
        fh.write(comment + "\n" + header + "\n")
        n = 0
        for k in range(reps):
            off = k * period
            for r in rows:
                if n == ROWS:
                    return
                t, rest = r.split(",", 1)
                fh.write(f"{float(t) + off:g},{rest}\n")
                n += 1


def test_replay_of_a_million_row_log_is_bounded(tmp_path):
    # about a minute, most of it the C core's integration (FINDINGS.md): in the slow tests
    log = tmp_path / "big.csv"
    big_log(log)
    (tmp_path / "big.map.toml").write_bytes(fam_logs.MAP)
    env = dict(os.environ, MPLBACKEND="Agg")
    stdout, stderr = open(tmp_path / "stdout", "wb"), open(tmp_path / "stderr", "wb")
    t0 = time.perf_counter()
    # one engagement figure: they are bounded by --max-figures (default 50), each about a
    # second whatever the log's length, which is what this test is about
    proc = subprocess.Popen(
        doors.cli_command("replay", str(log), "--out", str(tmp_path / "out"), "--max-figures", "1"),
        stdout=stdout,  # files: three lines per engagement would fill a pipe
        stderr=stderr,
        env=env,
    )
    peak, status, usage, killed = 0, None, None, False
    while status is None:
        try:
            with open(f"/proc/{proc.pid}/status") as fh:
                for ln in fh:
                    if ln.startswith("VmHWM:"):
                        peak = max(peak, int(ln.split()[1]) * 1024)
        except OSError:
            pass
        pid, st, ru = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            status, usage = st, ru
            break
        if time.perf_counter() - t0 > REPLAY_TIMEOUT or peak > 4 * RSS_LIMIT:
            proc.send_signal(signal.SIGKILL)
            _, status, usage = os.wait4(proc.pid, 0)
            killed = True
            break
        time.sleep(0.2)
    took = time.perf_counter() - t0
    peak = max(peak, usage.ru_maxrss * 1024)
    stdout.close()
    stderr.close()
    err = (tmp_path / "stderr").read_text(errors="replace")
    found = re.search(r"(\d+) engagement\(s\)", (tmp_path / "stdout").read_text())
    harness.note(
        f"replay of a {ROWS:,}-row log ({found[1] if found else '?'} engagements): "
        f"{'killed after' if killed else 'finished in'} {took:.1f} s, peak RSS "
        f"{peak / 2**20:.0f} MiB, exit {os.waitstatus_to_exitcode(status)}"
    )
    print(f"peak RSS {peak / 2**20:.0f} MiB, {took:.1f} s", file=sys.stderr)
    assert not killed, (
        f"replay of a {ROWS:,}-row log did not finish in {REPLAY_TIMEOUT:g} s "
        f"(peak RSS so far {peak / 2**20:.0f} MiB)"
    )
    assert "Traceback" not in err, err[-2000:]
    assert peak <= RSS_LIMIT, f"peak RSS {peak / 2**20:.0f} MiB > {RSS_LIMIT / 2**20:.0f} MiB"
