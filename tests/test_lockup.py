"""The thesis's tanh + speed-switch lockup (Eq. 5.1) against the event-based stick-slip.

As the smoothing speed gamma goes to zero (with the switch tolerance at gamma), the
tanh model must approach the stick-slip model. Once locked, the switch model holds the
ring at zero slip: its lockup stops the ring at once (an impact whose heat is in the
clutch heat), so that nothing creeps after it. Measured here (rtol 1e-6):

- gear-ramp (torque PI): lockup time differs by -2.03 gamma s (first order), clutch heat
  by -2.8e-3 gamma^2 (relative; second order);
- cst-start (pressure PI): clutch heat differs by +2.1e-3 gamma, peak temperature by less
  than 1e-5 K; the lockup time converges to a fixed 0.57 s lag instead of to zero:
  below ~2 gamma the smoothed torque falls short of the holding torque and the ring
  crawls until the controller has raised the pressure, which takes the same time
  whatever gamma is. This is a property of the tanh model, documented in docs/model.md.
"""

import numpy as np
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
        # measured -2.03 gamma s and -2.8e-3 gamma^2, with 25 % margin
        assert abs(dt) <= 2.5 * gamma
        assert abs(dq) <= 3.5e-3 * gamma**2
        errs.append((abs(dt), abs(dq)))
    # a tenfold smaller gamma: a tenfold smaller lockup difference (first order), a
    # hundredfold smaller heat difference (second order)
    assert 0.05 < errs[1][0] / errs[0][0] < 0.2
    assert 0.005 < errs[1][1] / errs[0][1] < 0.02


def test_cst_start_heat_and_peak_converge(stick):
    ref = stick["cst-start"]
    for gamma in (1e-2, 1e-3):
        s = cstsim.simulate("cst-start", overrides=switch(gamma)).summary
        # measured 2.1e-3 gamma relative, 25 % margin
        assert abs(s["clutch_heat"] / ref["clutch_heat"] - 1) <= 2.6e-3 * gamma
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


def test_switch_lockup_holds_the_ring_at_zero_slip_and_its_impact_heat_is_counted():
    """With the sun held by a speed source, stopping the ring from omega_tol dissipates
    1/2 J_eff omega_tol^2 in the clutch, J_eff = J_R + J_C / (1 + alpha)^2 the inertia the
    ring carries with the sun held (omega_C = (alpha omega_S + omega_R) / (1 + alpha),
    Eq. 3.1): the clutch heat jumps by that at lockup, and after it the ring stands still,
    omega_C / omega_S stays alpha / (1 + alpha) and the energy balance closes."""
    gamma = 0.05
    over = {**switch(gamma), "motor.model": "speed-source"}
    r = cstsim.simulate("cst-start", overrides=over, duration=72.0, output_interval=5e-4)
    o, s, d = r.outputs, r.summary, r.summary["derived"]
    alpha, J_C = d["gearbox.gear_ratio"], d["gearbox.carrier_side_inertia"]
    J_R = r.params.resolved()["gearbox.ring_inertia"]
    expected = 0.5 * (J_R + J_C / (1 + alpha) ** 2) * gamma**2
    t, i, t_lock = o["time"], int(np.argmax(o["locked"] > 0.5)), s["lockup_time"]
    # the heat between the row before and the lockup, at the clutch power of that row
    # (it changes by ~1e-4 over the 0.5 ms): the rest of the step is the impact's
    jump = (
        o["clutch_heat"][i]
        - o["clutch_heat"][i - 1]
        - o["clutch_power"][i - 1] * (t_lock - t[i - 1])
    )
    assert jump == pytest.approx(expected, rel=1e-3)
    after = t > t_lock
    assert np.all(o["omega_ring"][after] == 0.0)
    ratio = o["omega_carrier"][after] / o["omega_sun"][after]
    # Eq. 3.1 holds to ~1e-12 of the sun speed (docs/numerics.md); the impact's solve
    # adds its rounding: 2.4e-12 measured
    assert np.max(np.abs(ratio - alpha / (1 + alpha))) < 1e-10
    assert abs(s["energy"]["relative_residual"]) < 1e-6
    assert abs(s["thermal_balance"]["relative_residual"]) < 1e-6


def test_switch_does_not_lock_an_open_clutch():
    """A direct-on-line start from rest has the ring at standstill before the fill: the
    switch model locks only once the clutch can hold anything, after the fill, as
    stick-slip does (it used to lock at t = 0 and stay locked with no heat at all)."""
    ref = cstsim.simulate("cst-start-dol").summary
    s = cstsim.simulate("cst-start-dol", overrides={"clutch.lockup_model": "switch"}).summary
    assert s["lockup_time"] > 60.0
    # as on cst-start: heat within 2.1e-3 gamma (gamma = 0.05 rad/s here), a bit of margin
    assert s["clutch_heat"] == pytest.approx(ref["clutch_heat"], rel=2e-4)
