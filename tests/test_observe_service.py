"""The observer service on a replayed log: its configuration errors, its history, and
recovery after kill -9 and SIGTERM (every sample exactly once, the estimate as if
uninterrupted)."""

from __future__ import annotations

import asyncio
import json
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from cstsim.cli import main
from cstsim.observe.config import ConfigError, load_config
from cstsim.observe.service import Observer

DATA = resources.files("cstsim") / "data" / "logs"
PLANT = (
    'overrides = { "clutch.return_spring_force" = "18.4 kN", '
    '"clutch.friction_offset" = 0.115, "thermal.htc_scale" = 0.9 }'
)


def write_config(folder: Path, speed: float, extra: str = "") -> Path:
    for suffix in (".csv", ".map.toml"):
        shutil.copy(DATA / f"site-log-synthetic{suffix}", folder / f"site{suffix}")
    cfg = folder / "observer.toml"
    cfg.write_text(
        f"""
[service]
history = "history.db"
batch_interval = "0.1 s"
checkpoint_interval = "0.3 s"
{extra}
[[drive]]
name = "CV-101"
input = "csv"
{PLANT}
[drive.csv]
path = "site.csv"
speed = {speed}
"""
    )
    return cfg


def samples(db: Path) -> list[tuple]:
    with sqlite3.connect(db) as c:
        return c.execute(
            "SELECT t, disc_temperature, clutch_heat FROM samples ORDER BY t"
        ).fetchall()


def starts(db: Path) -> list[tuple]:
    with sqlite3.connect(db) as c:
        return c.execute(
            "SELECT idx, start, lockup, heat_model, peak_disc_temperature FROM starts ORDER BY idx"
        ).fetchall()


def run_in_process(cfg: Path) -> None:
    async def go():
        await Observer(load_config(cfg), exit_when_done=True).run(asyncio.Event())

    asyncio.run(go())


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run of the whole log."""
    folder = tmp_path_factory.mktemp("reference")
    run_in_process(write_config(folder, speed=0))
    return folder / "history.db"


LOG_TIMES = [float(t) for t in range(1621)]  # the shipped log: 0 .. 1620 s every second


def test_an_uninterrupted_run_writes_every_sample_and_both_starts(reference):
    rows = samples(reference)
    assert [r[0] for r in rows] == LOG_TIMES
    s = starts(reference)
    assert [(i, a, b) for i, a, b, _, _ in s] == [(1, 296.0, 359.0), (2, 956.0, 1019.0)]
    truth = json.loads((DATA / "site-log-synthetic.truth.json").read_text())["engagements"]
    for (_, _, _, heat, peak), t in zip(s, truth, strict=True):
        assert heat == pytest.approx(t["clutch_heat"], rel=0.01)
        assert peak == pytest.approx(t["peak_disc_temperature"], abs=2.0)
    with sqlite3.connect(reference) as c:
        assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def observe(cfg: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "cstsim", "observe", str(cfg), "--exit-when-done"],
        cwd=cfg.parent,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def wait_for_sample(db: Path, t: float, proc: subprocess.Popen, timeout: float = 60.0) -> float:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, proc.stdout.read()
        if db.exists():
            try:
                with sqlite3.connect(db) as c:
                    last = c.execute("SELECT MAX(t) FROM samples").fetchone()[0]
            except sqlite3.OperationalError:  # the schema not there yet
                last = None
            if last is not None and last >= t:
                return last
        time.sleep(0.05)
    raise AssertionError(f"no sample at t >= {t} s within {timeout} s")


def interrupted_run(folder: Path, how: signal.Signals, at: float) -> tuple[float, str]:
    cfg = write_config(folder, speed=100)
    db = folder / "history.db"
    proc = observe(cfg)
    try:
        last = wait_for_sample(db, at, proc)
        proc.send_signal(how)
        out, _ = proc.communicate(timeout=30)
        code = proc.returncode
    finally:
        proc.kill()
    again = subprocess.run(
        [sys.executable, "-m", "cstsim", "observe", str(cfg), "--exit-when-done"],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert again.returncode == 0, again.stderr
    assert "continues from its checkpoint" in again.stderr
    return last, f"{code}\n{out}"


@pytest.mark.slow
def test_kill_9_mid_start_loses_no_sample_and_writes_none_twice(tmp_path, reference):
    # killed in the slip of the first start (296 .. 359 s)
    last, code = interrupted_run(tmp_path, signal.SIGKILL, 320.0)
    assert 320.0 <= last < 359.0, last
    assert code.startswith(str(-signal.SIGKILL))
    rows, ref = samples(tmp_path / "history.db"), samples(reference)
    assert [r[0] for r in rows] == LOG_TIMES  # every sample once, in order
    temp = np.array([r[1] for r in rows])
    diff = np.max(np.abs(temp - [r[1] for r in ref]))
    print(f"kill -9: largest difference from the uninterrupted run {diff:.3g} K")
    assert diff < 0.5
    np.testing.assert_allclose(starts(tmp_path / "history.db"), starts(reference), rtol=1e-9)


@pytest.mark.slow
def test_sigterm_stops_cleanly_and_the_next_run_continues(tmp_path, reference):
    last, code = interrupted_run(tmp_path, signal.SIGTERM, 320.0)
    assert code.startswith("0\n"), code
    rows = samples(tmp_path / "history.db")
    assert [r[0] for r in rows] == LOG_TIMES
    np.testing.assert_allclose(starts(tmp_path / "history.db"), starts(reference), rtol=1e-9)


def test_a_bad_config_is_reported_whole_with_exit_status_2(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(
        """
[service]
histroy = "x.db"
batch_interval = "fast"
[alarms]
high = "200 degC"
high_high = "150 degC"
[[drive]]
name = "CV 1"
input = "opcau"
[[drive]]
name = "CV-2"
input = "opcua"
params = "no-such-set"
[drive.opcua]
endpoint = "http://plc"
[drive.signals]
input_power = { node = "ns=2;s=P", unit = "kg" }
motor_sped = { node = "ns=2;s=n" }
"""
    )
    with pytest.raises(ConfigError) as err:
        load_config(cfg)
    problems = err.value.problems
    text = "\n".join(problems)
    for expected in (
        "service.histroy: unknown key (did you mean 'history'?)",
        "service.batch_interval",
        "alarms.high_high: must not be below high",
        "drive[0].name",
        "input: must be one of opcua, modbus, csv (did you mean 'opcua'?)",
        "drive.CV-2.params",
        "drive.CV-2.opcua.endpoint: an opc.tcp:// address is required",
        "drive.CV-2.signals.input_power",
        "drive.CV-2.signals.motor_sped: unknown signal (did you mean 'motor_speed'?)",
        "drive.CV-2.signals.clutch_pressure: missing",
    ):
        assert expected in text, f"{expected!r} not in:\n{text}"
    assert all(p.startswith(f"{cfg}: ") for p in problems)
    assert main(["observe", str(cfg)]) == 2
    err_lines = capsys.readouterr().err.strip().splitlines()
    assert len(err_lines) == len(problems) and all(x.startswith("error: ") for x in err_lines)


def test_check_accepts_a_good_config(tmp_path, capsys):
    assert main(["observe", str(write_config(tmp_path, 0)), "--check"]) == 0
    assert "1 drive(s)" in capsys.readouterr().out


def test_retention_deletes_old_samples_only(tmp_path):
    cfg = write_config(tmp_path, speed=0, extra='retention = "600 s"')
    run_in_process(cfg)
    from cstsim.observe.history import History

    h = History(str(tmp_path / "history.db"), retention=600.0).open()
    h.prune(now=0.0)  # what the run's own pruning (once a minute) left
    assert h.query("SELECT MIN(t), COUNT(*) FROM samples")[0] == (1020.0, 601)
    assert len(h.query("SELECT * FROM starts")) == 2  # starts are kept
    h.close()


def test_history_command_lists_starts_as_table_csv_and_figure(reference, tmp_path, capsys):
    assert main(["history", str(reference)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["drive", "#", "start", "duration", "heat", "heat", "(P_in)", "peak"]
    assert out[2].split()[:4] == ["CV-101", "1", "296.0", "s"] and out[2].split()[4] == "63.0"
    csv = tmp_path / "starts.csv"
    png = tmp_path / "starts.png"
    assert main(["history", str(reference), "--csv", str(csv), "--figure", str(png)]) == 0
    import pandas as pd

    df = pd.read_csv(csv)
    assert list(df["start_no"]) == [1, 2] and df["heat_model"].iloc[0] > 1e7
    assert png.stat().st_size > 10_000
    assert main(["history", str(tmp_path / "none.db")]) == 2


def test_history_drops_a_checkpoint(tmp_path, capsys):
    cfg = write_config(tmp_path, speed=0)
    run_in_process(cfg)
    assert main(["history", str(cfg), "--drop-checkpoint", "CV-101"]) == 0
    assert "deleted" in capsys.readouterr().out
    with sqlite3.connect(tmp_path / "history.db") as c:
        assert c.execute("SELECT COUNT(*) FROM checkpoints").fetchone()[0] == 0


@pytest.mark.parametrize("name", ["plc-sim", "replay"])
def test_the_shipped_configurations_are_valid_and_keep_history_here(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = load_config(name)
    assert Path(cfg.history).parent == tmp_path
    assert len(cfg.drives) == 1 and cfg.drives[0].overrides
