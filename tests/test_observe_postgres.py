"""The history in PostgreSQL: the same schema and behaviour as SQLite, against a real
server that the test starts (Debian's postgresql package) in a folder of its own, on
127.0.0.1, and stops."""

from __future__ import annotations

import asyncio
import glob
import os
import shutil
import socket
import subprocess
import tempfile
from importlib import resources
from pathlib import Path

import pytest

from cstsim.observe.config import load_config
from cstsim.observe.history import History, HistoryError
from cstsim.observe.service import Observer

INSTALL = (
    "the PostgreSQL history test needs Debian's postgresql package: apt-get install "
    "postgresql (.ci/run installs it)"
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pg_bin() -> Path:
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    if not found:
        pytest.fail(INSTALL)
    return Path(found[-1]).parent


@pytest.fixture(scope="module")
def postgres():
    """A throw-away PostgreSQL server; its URL."""
    bindir = pg_bin()
    # not under pytest's folder: the server's user must be able to reach its files
    root = Path(tempfile.mkdtemp(prefix="cstsim-pg-"))
    data, sock = root / "data", root / "sock"
    sock.mkdir()
    as_user: list[str] = []
    if os.geteuid() == 0:  # the server refuses to run as root
        shutil.chown(root, "postgres")
        shutil.chown(sock, "postgres")
        as_user = ["runuser", "-u", "postgres", "--"]
    port = free_port()

    def run(*cmd):
        proc = subprocess.run([*as_user, *cmd], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, f"{cmd[0]}: {proc.stderr or proc.stdout}"

    run(str(bindir / "initdb"), "-D", str(data), "-U", "cstsim", "--auth=trust", "-E", "UTF8")
    opts = f"-p {port} -k {sock} -c listen_addresses=127.0.0.1 -c fsync=off"
    run(
        str(bindir / "pg_ctl"),
        "-D",
        str(data),
        "-o",
        opts,
        "-l",
        str(root / "log"),
        "-w",
        "-t",
        "30",
        "start",
    )
    try:
        yield f"postgresql://cstsim@127.0.0.1:{port}/postgres"
    finally:
        run(str(bindir / "pg_ctl"), "-D", str(data), "-m", "fast", "-w", "stop")
        shutil.rmtree(root, ignore_errors=True)


def write_config(folder: Path, url: str) -> Path:
    data = resources.files("cstsim") / "data" / "logs"
    for suffix in (".csv", ".map.toml"):
        shutil.copy(data / f"site-log-synthetic{suffix}", folder / f"site{suffix}")
    cfg = folder / "observer.toml"
    cfg.write_text(
        f"""
[service]
history = "{url}"
[[drive]]
name = "CV-101"
input = "csv"
[drive.csv]
path = "site.csv"
speed = 0
[drive.overrides]
"clutch.return_spring_force" = "18.4 kN"
"clutch.friction_offset" = 0.115
"thermal.htc_scale" = 0.9
"""
    )
    return cfg


def run_service(cfg: Path) -> Observer:
    async def go():
        obs = Observer(load_config(cfg), exit_when_done=True)
        obs.setup()
        await obs.run(asyncio.Event())
        return obs

    return asyncio.run(go())


def test_the_history_in_postgresql_has_every_sample_once_and_recovers(postgres, tmp_path):
    cfg = write_config(tmp_path, postgres)
    run_service(cfg)
    h = History(postgres).open()
    assert h.query("SELECT COUNT(*), COUNT(DISTINCT t), MIN(t), MAX(t) FROM samples") == [
        (1621, 1621, 0.0, 1620.0)
    ]
    starts = h.query("SELECT idx, start, lockup FROM starts ORDER BY idx")
    assert starts == [(1, 296.0, 359.0), (2, 956.0, 1019.0)]
    cp = h.load_checkpoint("CV-101")
    assert cp is not None and cp.t == 1620.0 and len(cp.model) > 100
    h.close()
    again = run_service(cfg)  # continues from the checkpoint: nothing to add, nothing twice
    assert again.drives["CV-101"].restored
    h = History(postgres).open()
    assert h.query("SELECT COUNT(*) FROM samples") == [(1621,)]
    h.prune(now=0.0)  # retention: 90 days by default, nothing this young goes
    assert h.query("SELECT COUNT(*) FROM samples") == [(1621,)]
    h.close()


def test_an_unreachable_server_is_one_clear_error():
    with pytest.raises(HistoryError, match="cannot connect") as err:
        History(f"postgresql://cstsim:secret@127.0.0.1:{free_port()}/x").open()
    assert "secret" not in str(err.value)
