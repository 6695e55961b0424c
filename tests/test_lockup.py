"""The thesis's tanh + speed-switch lockup (Eq. 5.1) against the event-based stick-slip.

As the smoothing speed gamma goes to zero (with the switch tolerance at gamma), the
tanh model must approach the stick-slip model. Measured here (rtol 1e-6):

- gear-ramp (torque PI): lockup time differs by -2.03 gamma s, clutch heat by
  +0.055 gamma (relative), i.e. both converge linearly;
- cst-start (pressure PI): clutch heat differs by +0.57 gamma, peak temperature by less
  than 1e-5 K; the lockup time converges to a fixed 0.57 s lag instead of to zero:
  below ~2 gamma the smoothed torque falls short of the holding torque and the ring
  crawls until the controller has raised the pressure, which takes the same time
  whatever gamma is. This is a property of the tanh model, documented in docs/model.md.
"""

import pytest

import cstsim


def switch(gamma):
    return {
        "clutch.lockup_model": "switch",
        "clutch.slip_smoothing": gamma,
        "clutch.lockup_tolerance": gamma,
    }


@pytest.fixture(scope="module")
def stick():
    return {n: cstsim.simulate(n).summary for n in ("gear-ramp", "cst-start")}


def test_gear_ramp_converges_linearly(stick):
    ref = stick["gear-ramp"]
    errs = []
    for gamma in (1e-2, 1e-3):
        s = cstsim.simulate("gear-ramp", overrides=switch(gamma)).summary
        dt = s["lockup_time"] - ref["lockup_time"]
        dq = s["clutch_heat"] / ref["clutch_heat"] - 1
        # measured slopes -2.03 gamma s and 0.055 gamma, with 25 % margin
        assert abs(dt) <= 2.5 * gamma
        assert abs(dq) <= 0.07 * gamma
        errs.append((abs(dt), abs(dq)))
    # a tenfold smaller gamma gives a tenfold smaller difference (first order)
    for k in range(2):
        assert 0.05 < errs[1][k] / errs[0][k] < 0.2


def test_cst_start_heat_and_peak_converge(stick):
    ref = stick["cst-start"]
    for gamma in (1e-2, 1e-3):
        s = cstsim.simulate("cst-start", overrides=switch(gamma)).summary
        # measured 0.566 gamma relative, 25 % margin
        assert abs(s["clutch_heat"] / ref["clutch_heat"] - 1) <= 0.71 * gamma
        # the peak comes at 27 s, long before lockup: identical within the tolerance
        assert s["peak_disc_temperature"] == pytest.approx(ref["peak_disc_temperature"], abs=1e-3)
        # the documented lag of the tanh model under the pressure PI (0.52-0.57 s)
        assert 0.4 < s["lockup_time"] - ref["lockup_time"] < 0.7


def test_switch_below_creep_speed_never_locks():
    # with the tolerance below the creep speed (about 0.3 gamma at full pressure) the
    # tanh model never reaches it: the ring creeps and keeps heating the clutch
    s = cstsim.simulate("cst-start", overrides={**switch(0.1), "clutch.lockup_tolerance": 1e-3})
    assert s.summary["lockup_time"] is None
    assert s.timeseries["omega_ring"].iloc[-1] > 0.01


def test_switch_warns_when_the_ring_creeps_before_it_locks():
    # tolerance 0.05 rad/s under gamma = 0.06: once the reference is at zero the ring
    # creeps at about gamma atanh(holding torque / capacity), just above the tolerance,
    # and locks only when the integrator has raised the pressure (73.9 s instead of 64.6)
    s = cstsim.simulate(
        "cst-start",
        overrides={**switch(0.06), "clutch.lockup_tolerance": 0.05},
        duration=120.0,
    ).summary
    assert s["lockup_time"] > 70.0
    crept = [w for w in s["warnings"] if "crept" in w]
    assert len(crept) == 1 and "clutch.lockup_tolerance (0.05 rad/s)" in crept[0], s["warnings"]
    # the same gamma with the tolerance well above the creep speed, and the tolerance at
    # gamma (a lockup that crosses the band in 0.1-0.3 s): no warning
    for over in ({**switch(0.06), "clutch.lockup_tolerance": 0.1}, switch(0.05), switch(1e-3)):
        s = cstsim.simulate("cst-start", overrides=over, duration=120.0).summary
        assert not any("crept" in w for w in s["warnings"]), (over, s["warnings"])
