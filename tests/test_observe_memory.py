"""The observer's memory over many starts: once warmed up, it must not grow.

The service runs for months, so what it holds after its hundredth start must be what it
held after its tenth. The shipped log's first start (1 s samples, from 46 s of idle
running before it, enough for its idle torque, to 21 s after its lockup) is played again
and again, its times running on, so that every cycle is one start (the jump back to the
idle pressure is its release). The memory is compared between two points at the same phase of the
cycle, after a warm-up and many starts later: the Python objects by type, the memory
tracemalloc traces (every Python allocation, numpy's arrays included), the C models
alive, and where the C library can tell (glibc), the native heap in use.

The estimator keeps its last KEEP_STARTS finished starts; the tests make that 3, so that
the warm-up reaches the cap's plateau in a few starts rather than in twenty.
"""

from __future__ import annotations

import ctypes
import gc
import tracemalloc
import weakref
from collections import Counter
from dataclasses import dataclass
from importlib import resources

import pytest

from cstsim.io.logs import read_log
from cstsim.observe import estimator as estimator_module
from cstsim.observe.config import (
    AlarmLimits,
    DriveConfig,
    Scaling,
    ServiceConfig,
    SignalSource,
)
from cstsim.observe.estimator import DriveEstimator, Sample
from cstsim.observe.frames import Reading
from cstsim.observe.history import History
from cstsim.observe.service import DriveRuntime, Observer

LOG = resources.files("cstsim") / "data" / "logs" / "site-log-synthetic.csv"
PLANT = {
    "clutch.return_spring_force": 18.4e3,
    "clutch.friction_offset": 0.115,
    "thermal.htc_scale": 0.9,
}
FIRST, LAST = 250, 380  # rows of a cycle: idle from 250 s, the start at 296 s, locked at 359 s
WARM_UP = 5  # starts before the first look: buffers full, the starts' cap reached
MORE = 8  # starts between the two looks


@pytest.fixture(scope="module")
def cycle() -> list[dict[str, float]]:
    data = read_log(str(LOG)).data
    names = [c for c in data.columns if c != "time"]
    rows = data[names].iloc[FIRST:LAST]
    return [dict(zip(names, map(float, r), strict=True)) for r in rows.itertuples(index=False)]


@pytest.fixture
def few_starts_kept(monkeypatch):
    monkeypatch.setattr(estimator_module, "KEEP_STARTS", 3)


class _Mallinfo2(ctypes.Structure):
    _fields_ = [
        (name, ctypes.c_size_t)
        for name in (
            "arena",
            "ordblks",
            "smblks",
            "hblks",
            "hblkhd",
            "usmblks",
            "fsmblks",
            "uordblks",
            "fordblks",
            "keepcost",
        )
    ]


def _mallinfo2():
    try:
        f = ctypes.CDLL(None).mallinfo2
    except (OSError, AttributeError):  # not glibc (2.33 or later)
        return None
    f.restype = _Mallinfo2
    return f


MALLINFO2 = _mallinfo2()


def heap_in_use() -> int | None:
    """Bytes the C library's malloc has handed out (glibc), or None where it cannot say."""
    if MALLINFO2 is None:
        return None
    m = MALLINFO2()
    return int(m.uordblks + m.hblkhd)


@dataclass
class Look:
    types: Counter[str]  # live objects (those the garbage collector tracks) by type
    traced: int  # bytes tracemalloc traces
    heap: int | None  # bytes malloc has handed out, where glibc tells
    kept: int  # bytes of this look's own type counts


def look() -> Look:
    """The memory now. The type counts are made last and their own size noted, so that
    a later look can leave out what this one keeps."""
    gc.collect()
    traced, heap = tracemalloc.get_traced_memory()[0], heap_in_use()
    types: Counter[str] = Counter()
    for o in gc.get_objects():
        dead = isinstance(o, weakref.ref) and o() is None
        types["dead weakref" if dead else type(o).__name__] += 1
    return Look(types, traced, heap, tracemalloc.get_traced_memory()[0] - traced)


def grown(a: Look, b: Look) -> dict[str, int]:
    """The types with more live objects at look ``b`` than at ``a`` (``a`` and its
    counter aside)."""
    more = {k: n - a.types[k] for k, n in b.types.items() if n > a.types[k]}
    for own in ("Look", "Counter"):
        more[own] = more.get(own, 0) - 1
    return {k: n for k, n in more.items() if n > 0}


# Tolerances, for the MORE = 8 starts (1040 samples) between the looks:
# - objects: at most 3 more of any one type. Measured: none. A record kept per start
#   would be 8 more, one kept per sample 1040.
OBJECTS = 3
# - dead weak references: at most 200 more. sqlite3's connection keeps one per cursor it
#   made (the history makes one per transaction) and drops the dead ones every 200th
#   cursor: they come and go, within 200.
DEAD_WEAKREFS = 200
WEAKREF_BYTES = 96  # traced per such weak reference: itself (80 B) and its slot in a list
# - traced: 16 KiB. Measured: below 7 KiB (numpy's reductions and the interpreter's
#   caches still settling; the weak references above left out). One float kept per
#   sample would be 24 KiB, 3 KiB kept per start (a start's record with its notes, a
#   checkpoint's text) 24 KiB.
TRACED = 16 * 1024
# - native heap (the estimator alone): 64 KiB. Measured: below 20 KiB, tracemalloc's
#   own tables among it. A C model not freed per start would be over 100 KiB each (the
#   HTC delay's history), the core's copy of the state made at each forecast (about 60
#   a start) 4 KiB or more each.
HEAP = 64 * 1024


@pytest.fixture
def traced():
    tracemalloc.start()
    yield
    tracemalloc.stop()


def test_the_estimator_memory_levels_off_over_many_starts(cycle, few_starts_kept, traced):
    # models other tests of this process left alive (a cached one, a fixture's) are not
    # this estimator's: count from here
    before = look().types.get("CoreModel", 0)
    est = DriveEstimator("cst-example", PLANT)
    t = 0.0
    looks = []
    for n in range(WARM_UP + MORE):
        for values in cycle:
            est.push(Sample(t, values))
            t += 1.0
        if n + 1 in (WARM_UP, WARM_UP + MORE):
            looks.append(look())
    a, b = looks
    assert est.count == WARM_UP + MORE and len(est.starts) == 3
    # the C models: the drive's, its forecast copy, the gear relations'; one per start
    # or per forecast not freed would be more
    assert a.types["CoreModel"] - before == b.types["CoreModel"] - before == 3
    more = grown(a, b)
    assert all(n <= OBJECTS for n in more.values()), more
    assert b.traced - a.traced - a.kept <= TRACED
    if a.heap is not None and b.heap is not None:
        assert b.heap - a.heap - a.kept <= HEAP


def test_the_service_loop_memory_levels_off_over_many_starts(
    cycle, few_starts_kept, traced, tmp_path
):
    """A drive of the service: frames, estimator, alarms and the history (SQLite) with a
    checkpoint in every batch. No native check here: SQLite's page cache grows with the
    file up to its own cap (2 MiB), and the history's file grows all along."""
    before = look().types.get("CoreModel", 0)  # as above
    names = tuple(cycle[0])
    drive = DriveConfig(
        "CV-101",
        "cst-example",
        dict(PLANT),
        "csv",
        {s: SignalSource(s, s, Scaling()) for s in names},
        alarms=AlarmLimits(high=100.0),  # raised by every start: the journal has its part
    )
    cfg = ServiceConfig("memory", [drive], history=str(tmp_path / "history.db"))
    obs = Observer(cfg)
    obs.history = History(cfg.history).open()
    rt = obs.drives[drive.name] = DriveRuntime(drive, obs.history, names)
    t = 0.0
    looks = []
    try:
        for n in range(WARM_UP + MORE):
            for k, values in enumerate(cycle):
                rt.on_readings([Reading(s, v, t) for s, v in values.items()])
                t += 1.0
                if k % 20 == 19:  # a batch, with the checkpoint
                    obs.write(checkpoint=True)
            obs.write(checkpoint=True)
            if n + 1 in (WARM_UP, WARM_UP + MORE):
                assert obs.history.queued == 0
                looks.append(look())
        n_starts = obs.history.query("SELECT COUNT(*) FROM starts")[0][0]
        n_alarms = obs.history.query("SELECT COUNT(*) FROM journal WHERE kind = 'alarm'")[0][0]
    finally:
        obs.history.close()
    a, b = looks
    assert n_starts == WARM_UP + MORE and len(rt.estimator.starts) == 3
    assert a.types["CoreModel"] - before == b.types["CoreModel"] - before == 3
    more = grown(a, b)
    dead = b.types["dead weakref"] - a.types["dead weakref"]
    more.pop("dead weakref", None)
    assert dead <= DEAD_WEAKREFS
    assert all(n <= OBJECTS for n in more.values()), more
    assert b.traced - a.traced - a.kept - max(dead, 0) * WEAKREF_BYTES <= TRACED
    assert n_alarms >= MORE  # the high alarm of every start journaled
