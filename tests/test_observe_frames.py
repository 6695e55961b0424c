"""Frames from single-signal readings: Bad never used, late and out-of-order samples
counted, frozen and missing signals reported."""

from __future__ import annotations

from cstsim.observe.frames import BAD, UNCERTAIN, FrameAssembler, Reading

SIGS = ("input_power", "motor_speed", "output_speed", "clutch_pressure", "oil_temperature")
REQ = SIGS[:4]


def frame(t: float, **over) -> list[Reading]:
    base = {name: 10.0 * (k + 1) + t for k, name in enumerate(SIGS)}
    return [Reading(n, over.get(n, v), t) for n, v in base.items()]


def feed(fa: FrameAssembler, readings) -> list:
    out = []
    for r in readings:
        out += fa.add(r)
    return out


def test_a_complete_frame_is_emitted_at_once():
    fa = FrameAssembler(SIGS, REQ)
    out = feed(fa, frame(1.0))
    assert len(out) == 1 and out[0].time == 1.0 and out[0].notes == []
    assert out[0].values["clutch_pressure"] == 41.0


def test_a_bad_value_is_never_used_and_the_last_good_one_is_held_with_a_note():
    fa = FrameAssembler(SIGS, REQ)
    feed(fa, frame(1.0))
    bad = [
        Reading(r.signal, -999.0, r.time, BAD, "BadSensorFailure")
        if r.signal == "clutch_pressure"
        else r
        for r in frame(2.0)
    ]
    (f,) = feed(fa, bad)
    assert f.values["clutch_pressure"] == 41.0  # t = 1's value, not -999
    assert any("BadSensorFailure" in n and "held" in n for n in f.notes)
    assert fa.counters.bad == 1 and fa.counters.held == 1
    assert [e.kind for e in fa.events] == ["bad"]
    feed(fa, frame(3.0))
    assert [e.kind for e in fa.events] == ["bad", "recovered"]


def test_a_required_signal_bad_for_longer_than_the_hold_drops_the_frame():
    fa = FrameAssembler(SIGS, REQ, max_hold=1.5)
    feed(fa, frame(1.0))
    out = []
    for t in (2.0, 3.0, 4.0):
        out += feed(
            fa,
            [
                Reading(r.signal, r.value, t, BAD) if r.signal == "motor_speed" else r
                for r in frame(t)
            ],
        )
    assert [f.time for f in out] == [2.0]  # held once (1 s old), then too old
    assert fa.counters.dropped_frames == 2
    assert all(-999.0 not in f.values.values() for f in out)


def test_an_optional_signal_may_be_missing():
    fa = FrameAssembler(SIGS, REQ, max_hold=0.5)
    out = feed(fa, [r for r in frame(1.0) if r.signal != "oil_temperature"])
    assert out == []  # waits for it
    out = feed(fa, [r for r in frame(4.0) if r.signal != "oil_temperature"])
    assert [f.time for f in out] == [1.0]  # a newer frame 3 s later: closed without it
    assert "oil_temperature" not in out[0].values
    assert "left out" in out[0].notes[0]


def test_out_of_order_samples_are_put_back_in_order_and_counted():
    fa = FrameAssembler(SIGS, REQ, max_delay=2.0, reorder_window=1.0)
    a, b = frame(1.0), frame(2.0)
    out = feed(fa, b + a + frame(3.0))  # the newer frame first
    assert [f.time for f in out] == [1.0, 2.0]  # t = 3 waits for a second
    assert fa.counters.reordered == len(a)
    assert all(f.notes == [] for f in out)
    assert [f.time for f in fa.expire(10.0)] == [3.0]


def test_without_a_reorder_window_a_whole_frame_after_a_newer_one_is_late():
    fa = FrameAssembler(SIGS, REQ)
    out = feed(fa, frame(2.0) + frame(1.0))
    assert [f.time for f in out] == [2.0]
    assert fa.counters.late == len(SIGS)


def test_a_late_sample_is_counted_and_dropped():
    fa = FrameAssembler(SIGS, REQ, max_delay=1.0)
    feed(fa, frame(1.0)[:-1])  # oil temperature of t = 1 not yet there
    out = feed(fa, frame(2.0) + frame(3.0))
    assert [f.time for f in out] == [1.0, 2.0, 3.0]
    assert "oil_temperature: no sample" in out[0].notes[0]
    assert out[1].notes == []
    out = feed(fa, [frame(1.0)[-1]])  # it arrives after all
    assert out == [] and fa.counters.late == 1
    assert fa.events[-1].kind == "late"


def test_a_frozen_signal_is_reported():
    fa = FrameAssembler(SIGS, REQ, frozen_after=5.0)
    out = []
    for t in range(10):
        out += feed(fa, frame(float(t), clutch_pressure=3.0))
    assert not any(out[k].notes for k in range(5))
    assert all("clutch_pressure: frozen" in out[k].notes[0] for k in range(5, 10))
    assert [e.kind for e in fa.events] == ["frozen"]
    feed(fa, frame(10.0, clutch_pressure=3.1))
    assert fa.events[-1].kind == "unfrozen"


def test_uncertain_values_are_used_with_a_note():
    fa = FrameAssembler(SIGS, REQ)
    rs = [
        Reading(r.signal, r.value, r.time, UNCERTAIN, "UncertainLastUsableValue")
        if r.signal == "input_power"
        else r
        for r in frame(1.0)
    ]
    (f,) = feed(fa, rs)
    assert f.values["input_power"] == 11.0
    assert "Uncertain" in f.notes[0]


def test_a_link_gone_quiet_closes_its_open_frames():
    fa = FrameAssembler(SIGS, REQ, max_delay=2.0)
    feed(fa, frame(1.0)[:3])
    assert fa.expire(2.5) == []
    out = fa.expire(3.5)
    assert out == [] and fa.counters.dropped_frames == 1  # nothing to hold from yet
