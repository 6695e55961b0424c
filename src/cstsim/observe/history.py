"""The observer's history: estimates, starts, alarm and link journals, and the
checkpoints of the estimators, in SQLite (WAL) or PostgreSQL with one schema.

Writes are batched: the service queues rows and :meth:`History.flush` writes them in
one transaction, together with each drive's checkpoint when one is due. A checkpoint
is due less often than a batch, so the history may hold samples newer than the last
checkpoint: after a crash the service restores the checkpoint and reads its input on
from the checkpoint's last input time, estimating those samples again. Samples have
the primary key (drive, time) and a sample already stored is kept as it is, so that
none is lost and none is written twice.
"""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import CstError

SAMPLE_COLUMNS = (
    "drive",
    "t",
    "state",
    "disc_temperature",
    "clutch_power",
    "clutch_heat",
    "ring_speed",
    "pressure",
    "input_power",
    "start_no",
    "start_heat",
    "start_peak",
    "forecast_peak",
    "forecast_lockup",
    "forecast_limit_time",
    "quality",
    "notes",
)
START_COLUMNS = (
    "drive",
    "idx",
    "start",
    "lockup",
    "release",
    "duration",
    "heat_model",
    "heat_static",
    "peak_disc_temperature",
    "time_of_peak",
    "tau_comp",
    "idle_bias",
    "notes",
)

SCHEMA = [
    "CREATE TABLE IF NOT EXISTS samples (drive TEXT NOT NULL, t DOUBLE PRECISION NOT NULL, "
    "state TEXT, disc_temperature DOUBLE PRECISION, clutch_power DOUBLE PRECISION, "
    "clutch_heat DOUBLE PRECISION, ring_speed DOUBLE PRECISION, pressure DOUBLE PRECISION, "
    "input_power DOUBLE PRECISION, start_no INTEGER, start_heat DOUBLE PRECISION, "
    "start_peak DOUBLE PRECISION, forecast_peak DOUBLE PRECISION, "
    "forecast_lockup DOUBLE PRECISION, forecast_limit_time DOUBLE PRECISION, quality TEXT, "
    "notes TEXT, PRIMARY KEY (drive, t))",
    "CREATE TABLE IF NOT EXISTS starts (drive TEXT NOT NULL, idx INTEGER NOT NULL, "
    "start DOUBLE PRECISION, lockup DOUBLE PRECISION, release DOUBLE PRECISION, "
    "duration DOUBLE PRECISION, heat_model DOUBLE PRECISION, heat_static DOUBLE PRECISION, "
    "peak_disc_temperature DOUBLE PRECISION, time_of_peak DOUBLE PRECISION, "
    "tau_comp DOUBLE PRECISION, idle_bias DOUBLE PRECISION, notes TEXT, "
    "PRIMARY KEY (drive, idx))",
    "CREATE TABLE IF NOT EXISTS journal (drive TEXT NOT NULL, t DOUBLE PRECISION, "
    "wall DOUBLE PRECISION NOT NULL, kind TEXT NOT NULL, name TEXT, state TEXT, "
    "message TEXT, by_user TEXT)",
    "CREATE TABLE IF NOT EXISTS checkpoints (drive TEXT PRIMARY KEY, t DOUBLE PRECISION, "
    "wall DOUBLE PRECISION, model BYTEA, meta TEXT, digest TEXT)",
]


class HistoryError(CstError, RuntimeError):
    """The history cannot be opened or written, or a checkpoint is damaged."""


def _num(x):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x


@dataclass
class Checkpoint:
    drive: str
    t: float  # the last input time the estimator had taken
    model: bytes
    meta: dict


@dataclass
class History:
    """One store; ``url`` is a file path, ``sqlite:///PATH`` or ``postgresql://...``."""

    url: str
    retention: float = 90 * 86400.0  # s of samples kept, by sample time
    _db: object = None
    _pg: bool = False
    _samples: list[tuple] = field(default_factory=list)
    _starts: dict[tuple, tuple] = field(default_factory=dict)
    _journal: list[tuple] = field(default_factory=list)
    # per drive: (drive, t, model, meta as JSON, digest), encoded when queued
    _checkpoints: dict[str, tuple] = field(default_factory=dict)
    _pruned_at: float = 0.0
    written: int = 0  # samples written since opened

    def open(self) -> History:
        if self.url.startswith(("postgresql://", "postgres://")):
            self._db, self._pg = _connect_pg(self.url), True
        else:
            path = self.url.removeprefix("sqlite:///")
            try:
                Path(path).parent.mkdir(parents=True, exist_ok=True)
                db = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
                db.execute("PRAGMA journal_mode=WAL")
                db.execute("PRAGMA synchronous=NORMAL")  # WAL: durable at each checkpoint
                db.execute("PRAGMA busy_timeout=5000")
            except (sqlite3.Error, OSError) as exc:
                raise HistoryError(f"{path}: cannot open the history: {exc}") from None
            self._db = db
        with self._transaction() as cur:
            for stmt in SCHEMA:
                cur.execute(stmt if self._pg else stmt.replace("BYTEA", "BLOB"))
        return self

    def close(self) -> None:
        if self._db is not None:
            self.flush()
            self._db.close()  # type: ignore[attr-defined]
            self._db = None

    # -- queueing -------------------------------------------------------------------------
    def add_sample(self, drive: str, est) -> None:
        f = est.forecast
        self._samples.append(
            (
                drive,
                est.time,
                est.state,
                _num(est.disc_temperature),
                _num(est.clutch_power),
                _num(est.clutch_heat),
                _num(est.ring_speed),
                _num(est.pressure),
                _num(est.input_power),
                est.start,
                _num(est.start_heat),
                _num(est.start_peak),
                _num(f.peak_disc_temperature) if f else None,
                _num(f.lockup) if f else None,
                _num(f.limit_time) if f else None,
                "good" if est.good else "uncertain",
                json.dumps(est.notes) if est.notes else None,
            )
        )

    def put_start(self, drive: str, start: dict) -> None:
        row = tuple(
            json.dumps(start.get("notes", [])) if c == "notes" else _num(start.get(c))
            for c in START_COLUMNS[2:]
        )
        self._starts[(drive, start["index"])] = (drive, start["index"], *row)

    def journal(self, drive, t, kind, name="", state="", message="", by_user="") -> None:
        self._journal.append((drive, _num(t), time.time(), kind, name, state, message, by_user))

    def checkpoint(self, cp: Checkpoint) -> None:
        """Queue a drive's checkpoint, encoded at once: the batch holds its text, not
        the estimator's snapshot, so that a batch with the checkpoints of every drive
        holds one string per drive rather than every drive's snapshot at the same time."""
        meta = json.dumps(cp.meta)
        digest = hashlib.sha256(cp.model + meta.encode()).hexdigest()
        self._checkpoints[cp.drive] = (cp.drive, cp.t, cp.model, meta, digest)

    @property
    def queued(self) -> int:
        return len(self._samples)

    # -- writing --------------------------------------------------------------------------
    def flush(self) -> int:
        """Write everything queued in one transaction; the number of samples written."""
        if not (self._samples or self._starts or self._journal or self._checkpoints):
            return 0
        samples, starts = self._samples, list(self._starts.values())
        journal, cps = self._journal, list(self._checkpoints.values())
        with self._transaction() as cur:
            if samples:
                # after a restart from a checkpoint older than the last batch, the
                # samples since the checkpoint are estimated again: those already
                # stored stay as they are (every sample once)
                cur.executemany(
                    self._sql(
                        _insert("samples", SAMPLE_COLUMNS) + " ON CONFLICT (drive, t) DO NOTHING"
                    ),
                    samples,
                )
            if starts:
                cur.executemany(self._sql(_upsert("starts", START_COLUMNS, 2)), starts)
            if journal:
                cols = ("drive", "t", "wall", "kind", "name", "state", "message", "by_user")
                cur.executemany(self._sql(_insert("journal", cols)), journal)
            for drive, t, model, meta, digest in cps:
                cur.execute(
                    self._sql(
                        _upsert("checkpoints", ("drive", "t", "wall", "model", "meta", "digest"), 1)
                    ),
                    (drive, t, time.time(), model, meta, digest),
                )
        self._samples, self._starts, self._journal, self._checkpoints = [], {}, [], {}
        self.written += len(samples)
        return len(samples)

    def prune(self, now: float | None = None) -> int:
        """Delete the samples older than the retention, per drive by its newest sample
        (at most once a minute); the number deleted."""
        wall = time.time()
        if wall - self._pruned_at < 60.0 and now is None:
            return 0
        self._pruned_at = wall
        with self._transaction() as cur:
            cur.execute(
                self._sql(
                    "DELETE FROM samples WHERE t < (SELECT MAX(t) FROM samples AS s "
                    "WHERE s.drive = samples.drive) - ?"
                ),
                (self.retention,),
            )
            return int(cur.rowcount or 0)

    # -- reading --------------------------------------------------------------------------
    def load_checkpoint(self, drive: str) -> Checkpoint | None:
        rows = self.query(
            "SELECT t, model, meta, digest FROM checkpoints WHERE drive = ?", (drive,)
        )
        if not rows:
            return None
        t, model, meta, digest = rows[0]
        model = bytes(model)
        if hashlib.sha256(model + meta.encode()).hexdigest() != digest:
            raise HistoryError(f"{self.url}: the checkpoint of drive {drive} is damaged")
        return Checkpoint(drive, float(t), model, json.loads(meta))

    def query(self, sql: str, args: tuple = ()) -> list[tuple]:
        with self._transaction() as cur:
            cur.execute(self._sql(sql), args)
            return list(cur.fetchall())

    def _sql(self, sql: str) -> str:
        return sql.replace("?", "%s") if self._pg else sql

    def _transaction(self):
        if self._db is None:
            raise HistoryError("the history is not open")
        return _Tx(self._db, self._pg, self.url)


class _Tx:
    def __init__(self, db, pg: bool, url: str):
        self.db, self.pg, self.url = db, pg, url

    def __enter__(self):
        self.cur = self.db.cursor()
        if not self.pg:
            self.cur.execute("BEGIN IMMEDIATE")
        return self.cur

    def __exit__(self, kind, exc, tb):
        try:
            if kind is None:
                self.db.commit() if self.pg else self.cur.execute("COMMIT")
            else:
                self.db.rollback() if self.pg else self.cur.execute("ROLLBACK")
        finally:
            self.cur.close()
        if exc is not None and _is_db_error(exc):
            raise HistoryError(f"{_safe(self.url)}: {exc}") from exc
        return False


def _is_db_error(exc: BaseException) -> bool:
    return isinstance(exc, sqlite3.Error) or type(exc).__module__.startswith("psycopg")


def _safe(url: str) -> str:
    """The URL without a password."""
    if "://" in url and "@" in url:
        scheme, rest = url.split("://", 1)
        cred, host = rest.rsplit("@", 1)
        return f"{scheme}://{cred.split(':')[0]}@{host}"
    return url


def _insert(table: str, cols: tuple) -> str:
    return f"INSERT INTO {table} ({', '.join(cols)}) VALUES ({', '.join('?' for _ in cols)})"


def _upsert(table: str, cols: tuple, keys: int) -> str:
    sets = ", ".join(f"{c} = excluded.{c}" for c in cols[keys:])
    return f"{_insert(table, cols)} ON CONFLICT ({', '.join(cols[:keys])}) DO UPDATE SET {sets}"


def _connect_pg(url: str):
    try:
        import psycopg
    except ImportError:
        raise HistoryError(
            "a postgresql:// history needs psycopg: pip install 'cstsim[observe]'"
        ) from None
    try:
        return psycopg.connect(url, connect_timeout=10)
    except psycopg.Error as exc:
        raise HistoryError(f"{_safe(url)}: cannot connect: {exc}".strip()) from None


def open_history(ref: str) -> History:
    """The history named by ``ref``: an observer config file (its [service] history), a
    SQLite file or a postgresql:// URL."""
    if ref.endswith(".toml"):
        from .config import load_config

        return History(load_config(ref).history).open()
    if "://" not in ref and not Path(ref).is_file():
        raise HistoryError(
            f"{ref}: no such history file (give the observer's config, a "
            "SQLite file or a postgresql:// URL)"
        )
    return History(ref).open()


def starts_frame(h: History, drive: str | None = None):
    """The past starts as a table: one row per start, SI units (J, degC, s)."""
    import pandas as pd

    cols = tuple(c for c in START_COLUMNS if c != "idle_bias")
    where, args = (" WHERE drive = ?", (drive,)) if drive else ("", ())
    rows = h.query(f"SELECT {', '.join(cols)} FROM starts{where} ORDER BY drive, idx", args)
    df = pd.DataFrame(rows, columns=list(cols)).rename(columns={"idx": "start_no"})
    df["notes"] = [("; ".join(json.loads(n)) if n else "") for n in df["notes"]]
    return df


def journal_frame(h: History, drive: str | None = None, limit: int = 200):
    import pandas as pd

    cols = ("wall", "drive", "t", "kind", "name", "state", "message", "by_user")
    where, args = (" WHERE drive = ?", (drive,)) if drive else ("", ())
    rows = h.query(
        f"SELECT {', '.join(cols)} FROM journal{where} ORDER BY wall DESC LIMIT {int(limit)}", args
    )
    return pd.DataFrame(rows[::-1], columns=list(cols))


def drop_checkpoint(h: History, drive: str) -> bool:
    with h._transaction() as cur:
        cur.execute(h._sql("DELETE FROM checkpoints WHERE drive = ?"), (drive,))
        return bool(cur.rowcount)
