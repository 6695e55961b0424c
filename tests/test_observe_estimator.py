"""The online estimator against the offline replay and against the synthetic log's truth.

The shipped synthetic log (two starts, 1 s samples, noise, a pressure offset) is fed
to the estimator one sample at a time; the replay runs the same C model on the whole
log at once. The estimator steps the model with the inputs at the mid-points of
sub-steps of 0.1 s where the replay interpolates them linearly, so the two agree to
the solver's tolerance and the sub-steps' error, not exactly."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, is_dataclass
from importlib import resources

import numpy as np
import pytest

from cstsim.analysis.replay import replay
from cstsim.core import CoreModel
from cstsim.io.logs import read_log
from cstsim.observe.estimator import DriveEstimator, EstimatorOptions, Sample

LOG = resources.files("cstsim") / "data" / "logs" / "site-log-synthetic.csv"


def plant_overrides(truth: dict) -> dict:
    """The plant's values, as a fit of the log gives them (the effective spring force)."""
    return {
        "clutch.return_spring_force": truth["return_spring_force_effective"],
        "clutch.friction_offset": truth["plant"]["clutch.friction_offset"],
        "thermal.htc_scale": truth["plant"]["thermal.htc_scale"],
    }


def feed(est: DriveEstimator, data) -> list:
    cols = [c for c in data.columns if c != "time"]
    out = []
    for row in data.itertuples(index=False):
        r = row._asdict()
        out += est.push(Sample(r["time"], {c: r[c] for c in cols}))
    return out


@pytest.fixture(scope="module")
def run():
    truth = json.loads(LOG.with_suffix(".truth.json").read_text())
    log = read_log(str(LOG))
    over = plant_overrides(truth)
    rep = replay(log, "cst-example", overrides=over)
    est = DriveEstimator("cst-example", over)
    estimates = feed(est, log.data)
    starts = est.starts + ([est.current] if est.current not in est.starts else [])
    return truth, log, rep, est, estimates, starts


def test_every_sample_gives_one_estimate_in_order(run):
    _, log, _, _, estimates, _ = run
    assert [e.time for e in estimates] == list(log.data["time"])


def test_the_estimate_follows_the_replay_sample_by_sample(run):
    _, _, rep, _, estimates, _ = run
    temp = np.array([e.disc_temperature for e in estimates])
    heat = np.array([e.clutch_heat for e in estimates])
    # mid-point sub-steps of 0.1 s against linear inputs: a few mK, a few 1e-5 of the heat
    assert np.max(np.abs(temp - rep.signals["model_disc_temperature"])) < 0.01
    q = rep.signals["model_clutch_heat"].to_numpy()
    assert np.max(np.abs(heat - q)) < 1e-4 * q[-1]


def test_the_starts_are_the_replays(run):
    _, _, rep, _, _, starts = run
    assert len(starts) == len(rep.engagements) == 2
    for s, e in zip(starts, rep.engagements, strict=True):
        assert (s.start, s.lockup) == (e["start"], e["lockup"])
        assert s.release == e["release"]
        assert s.tau_comp == pytest.approx(e["tau_comp"], rel=1e-12)  # the same median
        assert s.heat_static == pytest.approx(e["heat_static"], rel=1e-9)  # same trapezoid
        assert s.heat_model == pytest.approx(e["heat_model"], rel=1e-4)
        assert s.peak_disc_temperature == pytest.approx(e["peak_disc_temperature"], abs=0.01)


def test_heat_and_peak_against_the_truth(run):
    truth, _, _, _, _, starts = run
    for s, t in zip(starts, truth["engagements"], strict=True):
        assert s.heat_model == pytest.approx(t["clutch_heat"], rel=0.01)
        assert s.peak_disc_temperature == pytest.approx(t["peak_disc_temperature"], abs=2.0)


def forecast_at(estimates, start, fraction):
    t = start.start + fraction * (start.lockup - start.start)
    made = [e.forecast for e in estimates if e.forecast is not None and e.start == start.index]
    return min(made, key=lambda f: abs(f.made_at - t))


@pytest.mark.parametrize("fraction", [0.25, 0.5])
def test_the_forecast_made_during_the_slip_gives_the_final_peak(run, fraction):
    _, _, _, _, estimates, starts = run
    for s in starts:
        f = forecast_at(estimates, s, fraction)
        # a quarter of the way the peak (at ~45 % of the slip) is still ahead
        assert f.settled
        assert f.peak_disc_temperature == pytest.approx(s.peak_disc_temperature, abs=5.0)
        assert f.lockup == pytest.approx(s.lockup, abs=5.0)
        assert f.heat == pytest.approx(s.heat_model, rel=0.02)


def test_a_forecast_during_the_fill_is_marked_unsettled(run):
    _, _, _, _, estimates, starts = run
    first = [e.forecast for e in estimates if e.forecast and e.start == 1][0]
    assert not first.settled
    assert first.peak_disc_temperature < starts[0].peak_disc_temperature


def test_the_time_to_a_limit_is_forecast():
    truth = json.loads(LOG.with_suffix(".truth.json").read_text())
    log = read_log(str(LOG))
    data = log.data[log.data["time"] <= 315.0]
    est = DriveEstimator("cst-example", plant_overrides(truth), EstimatorOptions(limit=120.0))
    f = feed(est, data)[-1].forecast
    assert f is not None and f.settled
    assert 315.0 < f.limit_time < f.time_of_peak  # 120 degC is passed before the peak of 127
    est = DriveEstimator("cst-example", plant_overrides(truth), EstimatorOptions(limit=200.0))
    assert feed(est, data)[-1].forecast.limit_time is None


def test_samples_must_come_in_time_order():
    est = DriveEstimator()
    v = {"input_power": 1e4, "motor_speed": 156.0, "output_speed": 0.0, "clutch_pressure": 0.0}
    est.push(Sample(1.0, v))
    with pytest.raises(ValueError, match="not after"):
        est.push(Sample(1.0, v))


def test_a_saved_model_state_continues_exactly():
    from cstsim.model.simulation import build_model, prepare

    scn, pset = prepare("cst-start", None, None)
    a = build_model(scn, pset, 1e-6)
    a.initialize(0.0)
    a.advance(20.0)
    saved = a.save_state()
    a.advance(40.0)
    b = CoreModel()
    b.restore_state(saved)
    assert b.time() == 20.0
    b.advance(40.0)
    assert np.array_equal(a.outputs(), b.outputs())
    with pytest.raises(Exception, match="saved state"):
        b.restore_state(saved[:-40] if len(saved) > 80 else b"")


def leaves(x):
    """The values of a nested estimate (dataclasses, dicts, lists), in order."""
    if is_dataclass(x):
        x = asdict(x)
    if isinstance(x, dict):
        for v in x.values():
            yield from leaves(v)
    elif isinstance(x, list | tuple):
        for v in x:
            yield from leaves(v)
    else:
        yield x


def same(a, b) -> bool:
    """Equal, the numbers to 1e-9 relative: a forecast run from a restored model's state
    differs from the uninterrupted one's in the last digits (1e-14 relative seen)."""
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-9)
    return a == b


@pytest.mark.parametrize("version", [2, 1])
def test_a_checkpoint_continues_and_one_of_version_1_still_loads(version):
    """Restored mid-start (its checkpoint through JSON, as the history keeps it), the
    estimator goes on as the one that was not stopped. Version 1 wrote the idle level's
    pressures as a (time, value) pair each; a service updated over such a checkpoint
    continues from it."""
    truth = json.loads(LOG.with_suffix(".truth.json").read_text())
    data = read_log(str(LOG)).data
    before, after = data[data["time"] <= 330.0], data[data["time"] > 330.0]
    a = DriveEstimator("cst-example", plant_overrides(truth))
    feed(a, before)
    model, meta = a.snapshot()
    assert meta["version"] == 2 and isinstance(meta["free_p"]["t"], str)
    if version == 1:
        meta = dict(meta, version=1, free_p=a.free_p.items())
    b = DriveEstimator("cst-example", plant_overrides(truth))
    b.restore(model, json.loads(json.dumps(meta)))
    assert np.array_equal(np.sort(b.free_p.values()), np.sort(a.free_p.values()))
    went_on, kept_on = feed(b, after), feed(a, after)
    assert len(went_on) == len(kept_on) == len(after)
    for x, y in zip(went_on, kept_on, strict=True):
        assert all(same(u, v) for u, v in zip(leaves(x), leaves(y), strict=True)), (x, y)
    assert len(b.starts) == len(a.starts) == 1 and b.current.index == a.current.index == 2
    for x, y in zip([*b.starts, b.current], [*a.starts, a.current], strict=True):
        assert all(same(u, v) for u, v in zip(leaves(x), leaves(y), strict=True)), (x, y)
