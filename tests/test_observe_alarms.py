"""Alarms (ISA-18.2 / OPC UA Part 9 style): delays, deadband, acknowledge, shelving
with a maximum time, out of service, the drive's alarms and their journal."""

from __future__ import annotations

import asyncio
import math
import shutil
import sqlite3
from importlib import resources
from types import SimpleNamespace

import pytest

from cstsim.observe.alarms import FLOOD_WINDOW, Alarm, AlarmError, DriveAlarms, Flood
from cstsim.observe.config import AlarmLimits, load_config
from cstsim.observe.service import Observer


def alarm(**kw) -> Alarm:
    return Alarm("CV-1", "high", "separator temperature high", "medium", 100.0, **kw)


def feed(a: Alarm, values, dt=1.0, wall=0.0):
    changes = []
    for k, v in enumerate(values):
        changes += a.update(k * dt, v, wall)
    return changes


def test_on_delay_keeps_a_short_excursion_from_alarming():
    a = alarm(on_delay=3.0)
    assert feed(a, [90, 101, 102, 103, 90]) == []  # above for 2 s only
    assert a.state == "normal"
    a = alarm(on_delay=3.0)
    (c,) = feed(a, [90, 101, 102, 103, 104])
    assert (c.state, c.t) == ("unack_active", 4.0)
    assert "101" not in c.message and "104.0 degC >= 100 degC" in c.message


def test_deadband_and_off_delay_hold_it_active_then_it_returns_unacknowledged():
    a = alarm(on_delay=0.0, deadband=3.0, off_delay=2.0)
    feed(a, [101])
    assert a.state == "unack_active"
    changes = []
    for k, v in enumerate([99, 98, 98.5, 96, 96, 96], start=1):  # 98.5 is in the deadband
        changes += a.update(float(k), v, 0.0)
    assert [c.state for c in changes] == ["unack_rtn"]
    assert changes[0].t == 6.0  # below 97 from t = 4, for the 2 s off-delay
    assert a.acknowledge("op1").state == "acknowledged"
    assert a.state == "normal"


def test_acknowledged_while_active_then_back_to_normal():
    a = alarm(on_delay=0.0, off_delay=0.0)
    feed(a, [105])
    c = a.acknowledge("op1")
    assert (c.state, c.user, a.state) == ("acknowledged", "op1", "ack_active")
    assert a.acknowledge("op1") is None  # nothing to acknowledge
    assert [c.state for c in a.update(5.0, 90.0, 0.0)] == ["normal"]


def test_shelving_is_bounded_by_its_maximum_and_ends_by_itself():
    a = alarm(on_delay=0.0, max_shelve=3600.0)
    with pytest.raises(AlarmError, match="the most is 3600 s"):
        a.shelve(0.0, 7200.0, "op1")
    feed(a, [105])
    a.shelve(1000.0, 600.0, "op1")
    assert a.state == "unack_active" and not a.annunciated  # evaluated, not shown
    assert a.update(2.0, 106.0, wall=1500.0) == []
    (c,) = a.update(3.0, 106.0, wall=1600.0)
    assert c.state == "unshelved" and a.annunciated


def test_a_one_shot_shelve_ends_when_the_alarm_returns_to_normal():
    a = alarm(on_delay=0.0, off_delay=0.0)
    feed(a, [105])
    a.acknowledge()
    a.shelve(0.0, None, "op1")
    assert a.as_dict()["one_shot"]
    states = [c.state for c in a.update(2.0, 50.0, 1e9)]
    assert states == ["normal", "unshelved"] and not a.shelved


def test_out_of_service_is_not_annunciated_but_still_evaluated():
    a = alarm(on_delay=0.0)
    a.set_out_of_service(True, "maint")
    feed(a, [105])
    assert a.state == "unack_active" and not a.annunciated
    a.set_out_of_service(False, "maint")
    assert a.annunciated


def test_no_value_no_verdict():
    a = alarm(on_delay=1.0)
    feed(a, [105, None, 105, math.nan, 105])  # never two usable values in a row
    assert a.state == "normal"


def estimate(t, temp, state="idle", forecast=None):
    return SimpleNamespace(time=t, disc_temperature=temp, state=state, forecast=forecast)


def test_a_start_is_blocked_while_the_discs_are_too_warm_for_another():
    limits = AlarmLimits(high=150, high_high=180, on_delay=0, off_delay=0, deadband=1)
    d = DriveAlarms("CV-1", limits)
    # the last start rose 80 K: from 110 degC another would reach 190
    d.evaluate(estimate(0.0, 110.0), oil=45.0, rise=80.0, wall=0.0)
    assert d.blocked and d.alarms["start_blocked"].state == "unack_active"
    d.evaluate(estimate(1.0, 98.0), oil=45.0, rise=80.0, wall=0.0)
    assert not d.blocked
    forecast = SimpleNamespace(peak_disc_temperature=185.0, settled=True)
    d.evaluate(estimate(2.0, 120.0, "slipping", forecast), oil=95.0, rise=80.0, wall=0.0)
    assert d.alarms["forecast"].active and d.alarms["sump_high"].active
    assert not d.alarms["start_blocked"].active  # no verdict during a start
    with pytest.raises(AlarmError, match="known: high, high_high"):
        d.get("hihi")


def test_flood_counts_ten_minutes():
    f = Flood()
    for k in range(11):
        f.add(float(k))
    assert f.flooding(20.0) and not f.flooding(700.0)


def test_the_flood_keeps_only_its_window():
    f = Flood()
    for k in range(10_000):  # an alarm every 6 s for almost 17 hours, no one counting
        f.add(6.0 * k)
    assert len(f.times) == FLOOD_WINDOW / 6.0
    assert f.count(6.0 * 9_999) == 100 and f.flooding(6.0 * 9_999)
    assert f.count(6.0 * 9_999 + FLOOD_WINDOW) == 0


def test_the_service_journals_every_alarm_change(tmp_path):
    data = resources.files("cstsim") / "data" / "logs"
    for suffix in (".csv", ".map.toml"):
        shutil.copy(data / f"site-log-synthetic{suffix}", tmp_path / f"site{suffix}")
    cfg = tmp_path / "observer.toml"
    cfg.write_text(
        """
[service]
history = "history.db"
[alarms]
high = "120 degC"
high_high = "140 degC"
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

    async def go():
        obs = Observer(load_config(cfg), exit_when_done=True)
        obs.setup()
        await obs.run(asyncio.Event())
        return obs

    obs = asyncio.run(go())
    with sqlite3.connect(tmp_path / "history.db") as c:
        rows = c.execute(
            "SELECT name, state, t FROM journal WHERE kind = 'alarm' ORDER BY rowid"
        ).fetchall()
    high = [(s, t) for n, s, t in rows if n == "high"]
    # active in each start (peaks near 127 and 143 degC), back to normal after each
    assert [s for s, _ in high] == ["unack_active", "unack_rtn", "unack_active", "unack_rtn"]
    assert 296.0 < high[0][1] < 330.0
    assert [s for n, s, _ in rows if n == "high_high"] == ["unack_active", "unack_rtn"]
    rt = obs.drives["CV-101"]
    assert rt.act("high", "acknowledge", "op1")["state"] == "normal"
