"""cstsim against the independent scipy reference of ``tests/reference_model.py``.

The reference is integrated with Radau at rtol = 1e-10 and is converged far below every
tolerance used here (its peak temperatures change by < 1e-8 K and its clutch heats by
< 1e-10 relative between rtol = 1e-10 and 1e-12). So a failure means cstsim and the
reference solve different equations, or cstsim misses its own tolerance.
"""

import math

import numpy as np
import pytest
import reference_model as ref

import cstsim

RIG = ["thermal-step", "torque-step"]
DRIVE = ["gear-ramp", "cst-start"]
SCENARIOS = RIG + DRIVE
TIGHT = 1e-10


@pytest.fixture(scope="module")
def reference():
    """Reference runs at rtol = 1e-10: (summary, Run) per scenario."""
    return {name: ref.simulate(name, rtol=TIGHT) for name in SCENARIOS}


@pytest.fixture(scope="module")
def default_runs():
    return {name: cstsim.simulate(name) for name in SCENARIOS}


@pytest.fixture(scope="module")
def tight_runs():
    return {name: cstsim.simulate(name, rtol=TIGHT) for name in SCENARIOS}


def relative(got, expected):
    return abs(got - expected) / abs(expected)


# --- the reference itself -----------------------------------------------------------------


def test_reference_thermal_step_closed_form(reference):
    # The table reads 375 W/m^2K (a grid point: 12 kN, 25 rpm) until the delayed step at
    # 122 s, so the peak at 120 s is the exponential step response of Eq. 4.13.
    model = ref.PrescribedSlip("thermal-step")
    expected = ref.thermal_step_closed_form(120.0, 130.0, 25 * ref.RPM, model.th, 375.0)
    out = reference["thermal-step"][0]
    # 1e-8 K: the reference integrates at rtol 1e-10 on a ~50 K rise
    assert out["peak_disc_temperature"] == pytest.approx(expected, abs=1e-8)
    assert out["time_of_peak"] == 120.0  # the slip step is a breakpoint, stepped to exactly


@pytest.mark.parametrize("name", SCENARIOS)
def test_reference_heat_balance(reference, name):
    out = reference[name][0]
    resid = out["clutch_heat"] - out["stored_heat"] - out["cooling_heat"]
    # 1e-9: generated = stored + cooled holds to the integration tolerance (rtol 1e-10)
    assert abs(resid) <= 1e-9 * out["clutch_heat"]


@pytest.mark.parametrize("name", DRIVE)
def test_reference_energy_balance(reference, name):
    out = reference[name][0]
    resid = out["input_work"] - out["load_work"] - out["clutch_heat"] - out["kinetic_energy_change"]
    # 1e-9 of the input work: the power flows of docs/model.md section 1 integrate at 1e-10
    assert abs(resid) <= 1e-9 * out["input_work"]


def test_reference_htc_table_units():
    # The CSV is tabulated from h(F, n) = 375 sqrt((n + 5)/30) (1.3 - 0.025 F), F in kN and
    # n in rpm; reading it in SI at grid points must give that formula back (4 decimals).
    table = ref.HtcTable(ref.DATA / "htc" / "ivanovic2009-illustrative.csv")
    for f_kn in (0, 3, 9, 18):
        for n_rpm in (0, 10, 50, 200):
            h = 375 * math.sqrt((n_rpm + 5) / 30) * (1.3 - 0.025 * f_kn)
            # 1e-4 W/m^2K: the CSV values are rounded to four decimals
            assert table(1e3 * f_kn, n_rpm * ref.RPM) == pytest.approx(h, abs=1e-4)
    # clamped outside the grid, bilinear inside (halfway between 12 and 15 kN at 25 rpm)
    assert table(1e6, 1e3) == table(18e3, 200 * ref.RPM)
    assert table(13.5e3, 25 * ref.RPM) == pytest.approx(0.5 * (375.0 + 346.875), rel=1e-15)


def test_reference_planetary_against_cstsim():
    rng = np.random.default_rng(3)
    for _ in range(20):
        inertia = tuple(rng.uniform(1, 1e4, 3))
        r_s, r_r = rng.uniform(0.05, 0.2), rng.uniform(0.3, 0.6)
        tau = tuple(rng.uniform(-1e4, 1e4, 3))
        acc, force, _ = ref.planetary(inertia, r_s, r_r, tau, (False, False, False))
        got = cstsim.gearbox.accelerations(inertia, (r_s, r_r), tau)
        # 1e-9 relative: two exact solutions of the same 4x4 system, rounding only
        scale = max(abs(a) for a in acc)
        for a, g in zip(acc, got[:3], strict=True):
            assert abs(a - g) <= 1e-9 * scale
        assert got[3] == pytest.approx(force, rel=1e-9)


def test_reference_steady_torque_ratios():
    # all accelerations zero (sun and ring held): Eqs. 3.18 and 3.19
    r_s, r_r, load = 0.12, 0.48, 400.0
    _, _, tq = ref.planetary((6.0, 80.0, 60.0), r_s, r_r, (0.0, load, 0.0), (True, False, True))
    # 1e-14: one linear solve, rounding only
    assert tq[0] == pytest.approx(load / (1 + r_r / r_s), rel=1e-14)
    assert tq[2] == pytest.approx(load / (1 + r_s / r_r), rel=1e-14)


# --- cstsim against the reference: the required agreement ---------------------------------


@pytest.mark.parametrize("name", RIG + ["gear-ramp"])
def test_peak_temperature(default_runs, reference, name):
    got = default_runs[name].summary["peak_disc_temperature"]
    # 0.01 K: the required agreement at cstsim's default rtol 1e-6
    assert got == pytest.approx(reference[name][0]["peak_disc_temperature"], abs=0.01)


@pytest.mark.parametrize("name", RIG + ["gear-ramp"])
def test_clutch_heat(default_runs, reference, name):
    got = default_runs[name].summary["clutch_heat"]
    # 1e-5 relative: the required agreement at cstsim's default rtol 1e-6
    assert relative(got, reference[name][0]["clutch_heat"]) <= 1e-5


def test_gear_ramp_lockup(default_runs, reference):
    got = default_runs["gear-ramp"].summary["lockup_time"]
    expected = reference["gear-ramp"][0]["lockup_time"]
    # 1 ms: the required agreement; the ring tracks the ramp, so lockup is at ~40 s
    assert abs(got - expected) <= 1e-3
    assert abs(expected - 40.0) <= 1e-6  # the reference itself: the ramp ends at 40 s


@pytest.mark.parametrize("name", RIG)
def test_time_of_peak_at_slip_step(default_runs, reference, name):
    # the peak is at the slip step (120 s), a breakpoint both codes step to exactly;
    # 1e-9 s allows for the rounding of that time only
    got = default_runs[name].summary["time_of_peak"]
    assert got == pytest.approx(reference[name][0]["time_of_peak"], abs=1e-9)


# --- cst-start: the full model ------------------------------------------------------------

# At cstsim's default rtol 1e-6 the observed differences are 6e-7 s (lockup), 1.5e-6 s
# (breakaway), 3e-6 K (peak) and 1e-7 (heat). The tolerances below are the same engineering
# requirements as for the rig scenarios, met with two to three orders of margin.
CST_START_DEFAULT = {
    "lockup_time": ("abs", 1e-3),  # 1 ms, as for gear-ramp
    "conveyor_breakaway_time": ("abs", 1e-3),  # 1 ms, a located event like lockup
    "peak_disc_temperature": ("abs", 0.01),  # 0.01 K, as for the rig scenarios
    "clutch_heat": ("rel", 1e-5),  # 1e-5, as for the rig scenarios
}

# At rtol 1e-10 both codes should converge to the same solution. Observed: lockup 4e-8 s,
# breakaway 2e-10 s, heat 2e-10, peak 8e-7 K. The peak is the loosest: cstsim reads the
# delayed HTC input from a history sampled >= tau_delay/64 apart and interpolated
# linearly (docs/numerics.md), an error that does not shrink with rtol (see
# test_timeseries_tight); the 1e-5 K below covers it with margin.
CST_START_TIGHT = {
    "lockup_time": ("abs", 1e-6),  # 1 us: event located to ~rtol on a 0.2 rad/s^2 slope
    "conveyor_breakaway_time": ("abs", 1e-7),  # 0.1 us: located on a steep torque rise
    "peak_disc_temperature": ("abs", 1e-5),  # see above: HTC history interpolation
    "clutch_heat": ("rel", 1e-8),  # a quadrature of mechanical states, ~100 rtol
}


@pytest.mark.parametrize("key", list(CST_START_DEFAULT))
def test_cst_start_default(default_runs, reference, key):
    kind, tol = CST_START_DEFAULT[key]
    got, expected = default_runs["cst-start"].summary[key], reference["cst-start"][0][key]
    err = relative(got, expected) if kind == "rel" else abs(got - expected)
    assert err <= tol, (key, got, expected)


@pytest.mark.parametrize("key", list(CST_START_TIGHT))
def test_cst_start_tight(tight_runs, reference, key):
    kind, tol = CST_START_TIGHT[key]
    got, expected = tight_runs["cst-start"].summary[key], reference["cst-start"][0][key]
    err = relative(got, expected) if kind == "rel" else abs(got - expected)
    assert err <= tol, (key, got, expected)


def test_cst_start_event_sequence(default_runs, reference):
    # the same discrete story: engagement, breakaway, lockup (HTC rise/fall switches are
    # ill-conditioned where h_in ~ h and are not compared), no controller saturation
    keep = {"clutch engages", "conveyor breakaway", "lockup"}
    got = [(t, k) for t, k in default_runs["cst-start"].events if not k.startswith("HTC")]
    want = [(t, k) for t, k in reference["cst-start"][0]["events"] if not k.startswith("HTC")]
    assert [k for _, k in got] == [k for _, k in want]
    assert {k for _, k in want} == keep
    for (tg, _), (tw, _) in zip(got, want, strict=True):
        assert abs(tg - tw) <= 1e-3  # 1 ms, as for the other located events


# --- tighter: both codes converge to the same solution ------------------------------------


@pytest.mark.parametrize("name", RIG + ["gear-ramp"])
def test_converged_scalars(tight_runs, reference, name):
    s, out = tight_runs[name].summary, reference[name][0]
    # 1e-7 K and 1e-9 relative: both codes at rtol 1e-10 (observed <= 3e-9 K, <= 3e-11)
    assert s["peak_disc_temperature"] == pytest.approx(out["peak_disc_temperature"], abs=1e-7)
    assert relative(s["clutch_heat"], out["clutch_heat"]) <= 1e-9
    if name == "gear-ramp":
        # 1 us: the ramp end at 40 s, located to the tolerance of the tracking error
        assert abs(s["lockup_time"] - out["lockup_time"]) <= 1e-6


# --- whole time series --------------------------------------------------------------------


def switching_times(out, run):
    """Times at which outputs jump: events and time breakpoints (the value reported at
    exactly such a time is a convention, left or right limit, so those rows are left out)."""
    times = [t for t, _ in out["events"]]
    times += [tb for tb, _ in run.model.breakpoints]
    return np.array(times)


def compare_series(result, out, run):
    """max |cstsim - reference| / max |reference| per channel, away from switching times."""
    df = result.timeseries
    t = df["time"].to_numpy()
    sw = switching_times(out, run)
    keep = np.ones(len(t), bool)
    if len(sw):
        keep = np.all(np.abs(t[:, None] - sw[None, :]) > 1e-6, axis=1)
    expected = run.outputs(t[keep])
    errors = {}
    for key, want in expected.items():
        got = df[key].to_numpy()[keep]
        scale = max(np.max(np.abs(want)), 1e-300)
        errors[key] = (
            float(np.max(np.abs(got - want)) / scale),
            float(t[keep][np.argmax(np.abs(got - want))]),
        )
    return errors


# per run: the largest error allowed, as a share of each channel's range
#  - default (rtol 1e-6): 2e-4; the local error is controlled to rtol on (nominal + |y|);
#    the largest observed (htc, 5e-5; torques at breakaway, 3e-5) leave a factor four
#  - tight (rtol 1e-10): 1e-6 (observed <= 1.5e-8, applied force in cst-start; the
#    delayed HTC, whose table kinks are located as events, 4e-9)
SERIES_TOLERANCE = {"default_runs": 2e-4, "tight_runs": 1e-6}


@pytest.mark.parametrize("runs", sorted(SERIES_TOLERANCE))
@pytest.mark.parametrize("name", SCENARIOS)
def test_timeseries(request, reference, runs, name):
    out, run = reference[name]
    errors = compare_series(request.getfixturevalue(runs)[name], out, run)
    bad = {k: v for k, v in errors.items() if v[0] > SERIES_TOLERANCE[runs]}
    assert not bad, bad
