"""Interruptions and output safety (issue 13, "Unsafe outputs" and Ctrl-C).

The signal tests run ``python -m cstsim.cli`` in a child process; the others run
in-process in a forked worker like the fuzz cases.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import doors
import fam_logs
import harness
import pytest
from harness import Case

ENV = dict(os.environ, MPLBACKEND="Agg")
STUDY = """[study]
name = "{name}"
scenario = "cst-start"
duration = "70 s"
[mc]
n = {n}
series_points = 11
[oat]
steps = [0.1]
series_points = 11
[[factor]]
name = "clutch.friction_offset"
relative = 0.1
"""


def _cpu_seconds(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def _start(args, tmp_path) -> subprocess.Popen:
    return subprocess.Popen(
        doors.cli_command(*args),
        cwd=tmp_path,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _interrupt_after(proc, cpu: float, sig=signal.SIGINT, wait=10.0, limit=60.0):
    """Send ``sig`` once the child has used ``cpu`` s of CPU (imports done, work begun);
    returns (exit code or None if it had to be killed, stdout, stderr, seconds to stop)."""
    t0 = time.monotonic()
    while _cpu_seconds(proc.pid) < cpu and proc.poll() is None and time.monotonic() - t0 < limit:
        time.sleep(0.05)
    assert proc.poll() is None, f"the command ended before the signal:\n{proc.communicate()}"
    proc.send_signal(sig)
    t1 = time.monotonic()
    try:
        out, err = proc.communicate(timeout=wait)
        return proc.returncode, out, err, time.monotonic() - t1
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        return None, out, err, time.monotonic() - t1


def test_ctrl_c_while_writing_outputs_prints_interrupted_and_exits_130(tmp_path):
    """The signal lands in Python: a 300 001-row timeseries.csv takes seconds to write."""
    proc = _start(
        ["run", "cst-start", "--no-plot", "--out", "out", "--output-interval", "0.001"], tmp_path
    )
    t0 = time.monotonic()
    # the run writes into a hidden folder beside out/ (.out.*.part) and renames it at the end
    while not list(tmp_path.glob(".out.*.part/timeseries.csv")) and proc.poll() is None:
        assert time.monotonic() - t0 < 120, "the run never began writing"
        time.sleep(0.01)
    rc, out, err, took = _interrupt_after(proc, cpu=0.0)
    harness.note(f"Ctrl-C while writing outputs: exit {rc} after {took:.1f} s")
    assert "Traceback" not in err, err[-2000:]
    assert rc == 130 and "interrupted" in err, f"exit {rc}, stderr:\n{err[-2000:]}"


def test_ctrl_c_during_a_study_stops_it(tmp_path):
    # 100 000 runs: at about 1 ms per cst-start run on one worker the study lasts well
    # over a minute, so it is still running when the signal goes at 12 s of CPU (6000
    # runs once finished before it, on a fast machine)
    (tmp_path / "study.toml").write_text(STUDY.format(name="sigint", n=100_000))
    proc = _start(["sensitivity", "mc", "study.toml", "--out", "out", "--workers", "1"], tmp_path)
    rc, out, err, took = _interrupt_after(proc, cpu=12.0)  # imports take a few s of CPU
    harness.note(f"Ctrl-C during a study: exit {rc} after {took:.1f} s")
    assert rc is not None, f"Ctrl-C did not stop the study within 10 s:\n{err[-2000:]}"
    assert "Traceback" not in err, err[-2000:]
    assert rc == 130 and "interrupted" in err, f"exit {rc}, stderr:\n{err[-2000:]}"


def test_ctrl_c_during_a_long_integration_stops_it(tmp_path):
    """A fixed step of 1e-4 s over 300 s: 3e6 steps, within the step budget (1e7 per
    call), which the C core integrates for half a minute or more."""
    proc = _start(
        ["run", "cst-start", "--no-plot", "--out", "out", "--fixed-step", "1e-4"], tmp_path
    )
    rc, out, err, took = _interrupt_after(proc, cpu=4.0)
    harness.note(f"Ctrl-C during a long integration: exit {rc} after {took:.1f} s")
    assert rc is not None, f"Ctrl-C did not stop the run within 10 s:\n{err[-2000:]}"
    assert rc == 130, f"exit {rc}, stderr:\n{err[-2000:]}"
    assert "Traceback" not in err and "interrupted" in err, err[-2000:]


def _digest(p: Path) -> str | None:
    return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None


def test_sigterm_during_a_large_write_leaves_complete_outputs_or_none(tmp_path):
    out = tmp_path / "out"
    base = [
        "run",
        "cst-start",
        "--no-plot",
        "--out",
        str(out),
        "--duration",
        "200",
        "--output-interval",
        "0.001",
    ]
    first = subprocess.run(
        doors.cli_command(*base), env=ENV, capture_output=True, text=True, timeout=300
    )
    assert first.returncode == 0, first.stderr
    csv, summary = out / "timeseries.csv", out / "summary.json"
    a_csv, a_summary = _digest(csv), _digest(summary)
    rows = sum(1 for _ in open(csv))
    a_stat = csv.stat()
    proc = subprocess.Popen(
        doors.cli_command(*base, "--set", "thermal.htc_scale=1.2"),
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    t0 = time.monotonic()
    writing = False
    while proc.poll() is None and time.monotonic() - t0 < 120:
        try:
            st = csv.stat()
            files = {p.name for p in out.iterdir()}
        except OSError:
            st, files = None, set()
        # the new run has begun writing: the file was replaced or truncated, or a
        # temporary sibling appeared
        if (
            st is None
            or st.st_ino != a_stat.st_ino
            or st.st_size < a_stat.st_size
            or (st.st_mtime_ns != a_stat.st_mtime_ns)
            or files - {"timeseries.csv", "summary.json"}
        ):
            writing = True
            time.sleep(0.05)
            break
        time.sleep(0.005)
    assert writing, "the second run never started writing"
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    b_csv, b_summary = _digest(csv), _digest(summary)
    state = "none"
    if (b_csv, b_summary) == (a_csv, a_summary):
        state = "the earlier run's, complete"
    elif b_csv is not None or b_summary is not None:
        complete = b_csv is not None and sum(1 for _ in open(csv)) == rows
        ours = b_summary is not None and "thermal.htc_scale" in json.loads(summary.read_text()).get(
            "overrides", {}
        )
        state = "the new run's, complete" if complete and ours else "a mixture"
    harness.note(f"SIGTERM during a {rows - 1:,}-row write: the folder holds {state}")
    assert state != "a mixture", (
        f"after SIGTERM: timeseries.csv {'unchanged' if b_csv == a_csv else 'changed'} "
        f"({sum(1 for _ in open(csv)) if b_csv else 0} of {rows} lines), summary.json "
        f"{'unchanged' if b_summary == a_summary else 'changed' if b_summary else 'missing'}"
    )


# -- output folders ---------------------------------------------------------------------


def _case(argv, **kw) -> dict:
    case = Case("outputs", 0, argv, " ".join(argv), plot="fake", timeout=20.0, **kw)
    return harness.run_one(case, _case.work)


@pytest.fixture(autouse=True)
def _work(fuzz_work):
    _case.work = fuzz_work


RUN = ["run", "cst-start", "--no-plot", "--duration", "10", "--output-interval", "1"]


@pytest.mark.parametrize("name", ["summary.json", "timeseries.csv"])
def test_a_symlink_planted_in_out_is_not_followed(name):
    out = _case(
        [*RUN, "--out", "{d}/out"],
        files={"elsewhere.txt": b"ORIGINAL"},
        symlinks={f"out/{name}": "{d}/elsewhere.txt"},
        inspect=("elsewhere.txt", f"out/{name}"),
    )
    target = out["inspect"]["elsewhere.txt"]
    assert target.get("head") == "ORIGINAL", (
        f"cstsim wrote through the symlink out/{name}: elsewhere.txt is now "
        f"{target.get('head', '')[:60]!r} ({harness.describe(out)})"
    )


def test_fmu_export_does_not_follow_a_symlinked_out():
    out = _case(
        ["fmu", "export", "--out", "{d}/link.fmu", "--interface", "cs"],
        files={"elsewhere.bin": b"ORIGINAL"},
        symlinks={"link.fmu": "{d}/elsewhere.bin"},
        inspect=("elsewhere.bin",),
    )
    assert out["inspect"]["elsewhere.bin"].get("head") == "ORIGINAL", (
        "fmu export --out link.fmu overwrote the link's target"
    )


def test_a_no_plot_rerun_does_not_leave_an_old_figure():
    out = _case(
        [*RUN, "--out", "{d}/out"],
        files={"out/overview.png": b"OLD FIGURE", "out/timeseries.csv": b"old"},
        inspect=("out/overview.png",),
    )
    if out["rc"] == 2:  # a non-empty --out refused: fine, if it says so
        assert "error:" in out["stderr"]
        return
    assert out["rc"] == 0, harness.describe(out)
    assert out["inspect"]["out/overview.png"]["type"] == "missing", (
        "the --no-plot rerun left the earlier run's overview.png beside its new outputs"
    )


def test_a_one_engagement_replay_does_not_leave_engagement2():
    out = _case(
        ["replay", "{d}/log.csv", "--map", "{d}/log.map.toml", "--out", "{d}/out"],
        files={
            "log.csv": fam_logs._text(fam_logs.HEADER, fam_logs.ROWS).encode(),
            "log.map.toml": fam_logs.MAP,
            "out/engagement2.png": b"OLD FIGURE",
        },
        inspect=("out/engagement2.png",),
    )
    if out["rc"] == 2:
        assert "error:" in out["stderr"]
        return
    assert out["rc"] == 0, harness.describe(out)
    assert out["inspect"]["out/engagement2.png"]["type"] == "missing", (
        "a one-engagement replay left the earlier run's engagement2.png"
    )


PARAMS = (doors.data_dir("params") / "cst-example.toml").read_text()
SCENARIO = (doors.data_dir("scenarios") / "cst-start.toml").read_text()


@pytest.mark.parametrize("name", ["../../x", "{d}/abs-name", "a/../../../x"])
def test_a_name_from_a_file_stays_inside_out(name):
    """Scenario, study and log names become file or folder names: none may lead out
    of out/ (here the default out/ of the current folder, and --out)."""
    scenario = SCENARIO.replace("[scenario]\n", f'[scenario]\nname = "{name}"\n', 1)
    cases = [
        (
            [
                "run",
                "{d}/cwd/scenario.toml",
                "--no-plot",
                "--duration",
                "10",
                "--output-interval",
                "1",
            ],
            "cwd/out",
        ),
        (["sensitivity", "oat", "{d}/cwd/study.toml", "--workers", "1"], "cwd/out"),
        (["synth-log", "--out", "{d}/cwd/out", "--name", name.replace("{d}", "{d}")], "cwd/out"),
    ]
    failures = []
    for argv, expected in cases:
        out = _case(
            argv,
            files={
                "cwd/scenario.toml": scenario.encode(),
                "cwd/study.toml": STUDY.format(name=name, n=2).encode(),
            },
            cwd="cwd",
            outputs_in=expected,
        )
        strays = [f for f in out["findings"] if f["kind"] == "stray-write"]
        if strays or "exc" in out or out["rc"] not in (0, 2):
            failures.append(f"{argv[0]}: {harness.describe(out)}")
    assert not failures, "\n\n".join(failures)


def test_a_parameter_set_name_stays_inside_out():
    params = PARAMS.replace('name = "cst-example"', 'name = "../../../x"', 1)
    out = _case(
        [
            "run",
            "cst-start",
            "--params",
            "{d}/cwd/p.toml",
            "--no-plot",
            "--duration",
            "10",
            "--output-interval",
            "1",
        ],
        files={"cwd/p.toml": params.encode()},
        cwd="cwd",
        outputs_in="cwd/out",
    )
    strays = [f for f in out["findings"] if f["kind"] == "stray-write"]
    assert not strays, harness.describe(out)


# -- sensitivity, fit and synth-log write through RunOutput too -------------------------

# each writes an output folder: a small one-at-a-time study (three runs), the thesis's
# onset fit of the spring on the shipped log, a synthetic site log
WRITERS = {
    "sensitivity": (
        ["sensitivity", "oat", "{d}/study.toml", "--workers", "1"],
        "report.html",
    ),
    "fit": (["fit", "site-log-synthetic", "--free", "F_spring", "--onset"], "fitted.toml"),
    "synth-log": (["synth-log", "--seed", "1"], "site-log.csv"),
}
WRITER_FILES = {"study.toml": STUDY.format(name="small", n=4).encode()}


@pytest.mark.parametrize("overwrite", [False, True])
@pytest.mark.parametrize("link", ["summary.json", "own"])
@pytest.mark.parametrize("command", list(WRITERS))
def test_a_symlink_planted_in_the_out_of_a_study_fit_or_log_is_not_followed(
    command, link, overwrite
):
    argv, own = WRITERS[command]
    name = own if link == "own" else link
    out = _case(
        [*argv, "--out", "{d}/out", *(["--overwrite"] if overwrite else [])],
        files={**WRITER_FILES, "elsewhere.txt": b"ORIGINAL"},
        symlinks={f"out/{name}": "{d}/elsewhere.txt"},
        inspect=("elsewhere.txt", f"out/{name}"),
    )
    assert out["inspect"]["elsewhere.txt"].get("head") == "ORIGINAL", (
        f"{command} wrote through the symlink out/{name} ({harness.describe(out)})"
    )
    # without --overwrite the folder is not a run's (its manifest is a link, or missing):
    # refused in one line; with it, the folder is replaced, the link with it
    if overwrite:
        assert out["rc"] == 0, harness.describe(out)
        assert out["inspect"][f"out/{name}"]["type"] == "file", out["inspect"]
    else:
        assert out["rc"] == 2 and out["stderr"].startswith("error:"), harness.describe(out)


def _cli(tmp_path, *args):
    proc = subprocess.run(
        doors.cli_command(*args), cwd=tmp_path, env=ENV, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


def _manifest_state(out: Path) -> tuple[str, dict]:
    """("none" | "complete" | "a mixture", manifest): complete if the folder holds the
    files its summary.json names, with their SHA-256, and nothing else."""
    if not out.exists():
        return "none", {}
    manifest = out / "summary.json"
    if not manifest.is_file():
        return "a mixture", {}
    listed = json.loads(manifest.read_text()).get("files", {})
    names = {p.name for p in out.iterdir()} - {"summary.json"}
    ok = names == set(listed) and all(_digest(out / n) == h for n, h in listed.items())
    return ("complete" if ok else "a mixture"), json.loads(manifest.read_text())


# a first run, and a second into the same folder that writes fewer or other files
RERUNS = {
    "sensitivity": (
        ["sensitivity", "mc", "study.toml", "--workers", "1"],
        ["sensitivity", "oat", "study.toml", "--workers", "1"],
    ),
    "fit": (
        ["fit", "site-log-synthetic", "--free", "F_spring"],
        ["fit", "site-log-synthetic", "--free", "F_spring", "--onset"],
    ),
    "synth-log": (["synth-log", "--name", "a"], ["synth-log", "--name", "b"]),
}


@pytest.mark.parametrize("command", list(RERUNS))
def test_a_rerun_of_a_study_fit_or_log_leaves_no_file_of_the_earlier_one(tmp_path, command):
    (tmp_path / "study.toml").write_bytes(WRITER_FILES["study.toml"])
    first, second = RERUNS[command]
    _cli(tmp_path, *first, "--out", "out")
    before = {p.name for p in (tmp_path / "out").iterdir()}
    _cli(tmp_path, *second, "--out", "out")
    state, _ = _manifest_state(tmp_path / "out")
    after = {p.name for p in (tmp_path / "out").iterdir()}
    # the folder holds what the second run's manifest names and nothing else: none of the
    # files only the first wrote (there are some, else this would show nothing)
    assert state == "complete", f"{command}: the folder holds {sorted(after)}"
    assert before - after, f"the second run writes every file of the first: {sorted(before)}"
    assert not list(tmp_path.glob(".out.*")), "a temporary folder stayed beside out/"


# the second run of each writes for a second or more: a study's figures, a fit's
# residuals figure, a synthetic log of 162 000 rows
SLOW_WRITES = {
    "sensitivity": (
        ["sensitivity", "oat", "study.toml", "--workers", "1"],
        ["sensitivity", "mc", "study.toml", "--workers", "1"],
    ),
    "fit": (
        ["fit", "site-log-synthetic", "--free", "F_spring", "--onset"],
        ["fit", "site-log-synthetic", "--free", "F_spring,C2"],
    ),
    "synth-log": (["synth-log"], ["synth-log", "--sample-interval", "0.01"]),
}


@pytest.mark.parametrize("command", list(SLOW_WRITES))
def test_sigterm_while_a_study_fit_or_log_is_written_leaves_the_earlier_outputs_or_none(
    tmp_path, command
):
    (tmp_path / "study.toml").write_bytes(WRITER_FILES["study.toml"])
    first, second = SLOW_WRITES[command]
    out = tmp_path / "out"
    _cli(tmp_path, *first, "--out", "out")
    earlier = {p.name: _digest(p) for p in out.iterdir()}
    proc = _start([*second, "--out", "out"], tmp_path)
    t0 = time.monotonic()
    # the new outputs go into a hidden folder beside out/ (.out.*.part) until all are there
    while not list(tmp_path.glob(".out.*.part/*")) and proc.poll() is None:
        assert time.monotonic() - t0 < 120, "the second run never began writing"
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    state, _ = _manifest_state(out)
    if state == "complete" and {p.name: _digest(p) for p in out.iterdir()} == earlier:
        state = "the earlier run's, complete"
    elif state == "complete":
        state = "the new run's, complete"  # it finished before the signal
    harness.note(f"SIGTERM while {command} writes: exit {proc.returncode}, out/ holds {state}")
    assert state != "a mixture", f"after SIGTERM out/ holds {sorted(p.name for p in out.iterdir())}"
    # and the hidden folder of the stopped run is gone with it
    assert not list(tmp_path.glob(".out.*.part")), "SIGTERM left the run's hidden folder"
    assert proc.returncode in (0, 143), proc.returncode
