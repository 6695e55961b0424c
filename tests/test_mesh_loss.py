"""The planetary's mesh and bearing losses (``gearbox.mesh_loss`` zeta, docs/model.md
section 11, C39): the lossy stage against an independent numeric solve, the speed
source's and the replay's torques against the power balance, the energy balances with
the losses on, and the sump's steady state against the closed form of
tests/reference_cooling.py for the meshes' heat alone."""

from __future__ import annotations

import numpy as np
import pytest
import reference_cooling as rc

import cstsim
from cstsim.analysis.duty import DutyRunner
from cstsim.core import ParameterError
from cstsim.model.gearbox import gear_model
from cstsim.model.params import load_parameter_set
from cstsim.model.simulation import prepare

ZETA = 0.025  # 2-3 % is the loss of a planetary stage of this size (docs/cooling.md 3.2)


def lossy_numeric(J, rs, rr, tau, zeta, w_sun):
    """J_i a_i + K'_i F = kappa_i tau_i with K'_S = K_S (1 + zeta) while the sun drives
    the meshes (K_S F w_S > 0), K'_C = K_C, K'_R = K_R, and K^T a = 0, assembled and
    solved with numpy; the case (driving or not) is the one consistent with its own F."""
    K = np.array([-rs, rs + rr, -rr])
    kappa = np.array([-1.0, 1.0, -1.0])
    for drives in (True, False):
        lever = K.copy()
        if drives:
            lever[0] *= 1.0 + zeta
        A = np.zeros((4, 4))
        A[:3, :3] = np.diag(J)
        A[:3, 3] = lever
        A[3, :3] = K
        x = np.linalg.solve(A, np.concatenate([kappa * np.asarray(tau, float), [0.0]]))
        p_sm = K[0] * x[3] * w_sun  # the power the sun gives the meshes
        if drives == (p_sm > 0.0):
            return x, zeta * p_sm if drives else 0.0
    raise AssertionError("neither case is consistent")  # cannot happen: F's sign is fixed


def test_lossy_stage_matches_a_numeric_solve():
    rng = np.random.default_rng(39)
    driving = 0
    for _ in range(400):
        J = rng.uniform(0.01, 1e5, 3)
        rs, rr = rng.uniform(0.01, 0.5), rng.uniform(0.05, 1.5)
        tau = rng.uniform(-1e5, 1e5, 3)
        zeta, w_sun = rng.uniform(0.0, 0.3), rng.uniform(-200.0, 200.0)
        ref, p_ref = lossy_numeric(J, rs, rr, tau, zeta, w_sun)
        got = cstsim.gearbox.lossy_accelerations(J, (rs, rr), tau, zeta, w_sun)
        # the same well-conditioned 4x4 system in double precision (test_gearbox.py)
        np.testing.assert_allclose(got[:4], ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
        assert got[4] == pytest.approx(p_ref, rel=1e-10, abs=1e-12 * abs(ref[3] * w_sun * rs))
        driving += p_ref > 0.0
        # the constraint holds with the losses, too (Eq. 3.1 differentiated)
        assert (rs + rr) * got[1] == pytest.approx(
            rs * got[0] + rr * got[2], rel=1e-9, abs=1e-12 * np.abs(got[:3]).max()
        )
    assert 100 < driving < 300  # both cases were met


def test_no_loss_is_the_lossless_stage_bit_for_bit():
    J, radii, tau = (3.0, 50.0, 10.0), (0.1, 0.4), (100.0, -40.0, 25.0)
    lossless = cstsim.gearbox.accelerations(J, radii, tau)
    assert cstsim.gearbox.lossy_accelerations(J, radii, tau, 0.0, 150.0) == (*lossless, 0.0)
    # a sun that takes power from the meshes loses nothing either
    a = cstsim.gearbox.lossy_accelerations(J, radii, tau, 0.1, 0.0)
    assert a == (*lossless, 0.0)


def run(scenario="cst-start", params="cst-example-cooled", **over):
    return cstsim.simulate(scenario, params=params, overrides={"gearbox.mesh_loss": ZETA, **over})


@pytest.fixture(scope="module")
def cooled_start():
    return run()


def test_speed_source_supplies_the_loss_in_steady_running(cooled_start):
    """Locked and steady at 300 s: the source gives the load's power and zeta of it,
    P_in = (1 + zeta) P_load, and the meshes dissipate zeta P_load; the load torque and
    speed are those of the lossless run (the source holds the speed)."""
    last = cooled_start.timeseries.iloc[-1]
    assert last["locked"] == 1.0
    p_in = -last["tau_sun"] * last["omega_sun"]
    p_load = -last["tau_load"] * last["omega_carrier"]
    # steady to the solver's tolerance: the accelerations left are ~1e-9 of the torques
    assert p_in == pytest.approx((1.0 + ZETA) * p_load, rel=1e-8)
    assert last["mesh_loss_power"] == pytest.approx(ZETA * p_load, rel=1e-8)
    lossless = cstsim.simulate("cst-start", params="cst-example-cooled").timeseries.iloc[-1]
    assert last["tau_load"] == pytest.approx(lossless["tau_load"], rel=1e-8)


@pytest.mark.parametrize(
    "scenario, params, over",
    [
        ("cst-start", "cst-example-cooled", {}),
        ("cst-start", "cst-example", {}),  # no sump: the heat goes to the oil bath
        ("cst-start-dol", "cst-example", {}),  # an induction motor: a free sun
        ("cst-start", "cst-example-cooled", {"clutch.lockup_model": "switch"}),
    ],
)
def test_energy_and_heat_balances_close_with_the_losses(scenario, params, over):
    """Input work = load work + clutch heat + mesh heat + kinetic energy (mechanics), and
    clutch heat + mesh heat = heat stored + heat gone (C37), to <= 1e-6 as asked; the
    quadratures are integrated with the states to the solver's tolerance (1e-6), and a
    DOL start's motor run-up leaves ~2e-8 with or without the losses."""
    res = run(scenario, params, **over)
    e, th = res.summary["energy"], res.summary["thermal_balance"]
    assert e["mesh_heat"] > 1e6  # MJ over 300 s of a few hundred kW
    assert th["mesh_heat"] == e["mesh_heat"]
    assert abs(e["relative_residual"]) <= 1e-6
    assert abs(th["relative_residual"]) <= 1e-6
    # the meshes' heat is the integral of its power output (trapezoid of 0.1 s rows:
    # the power is smooth but for the lockup's kink, 1e-4 is the trapezoid's error)
    ts = res.timeseries
    trap = float(np.trapezoid(ts["mesh_loss_power"], ts["time"]))
    assert ts["mesh_heat"].iloc[-1] == pytest.approx(trap, rel=1e-4)


def test_the_belt_and_all_its_drives_balance_with_the_losses():
    res = run("belt-3km-head-tail", "belt-3km")
    belt = res.summary["belt"]["energy"]
    # two head drives and the tail drive, each losing in its own meshes
    (tail_run,) = res.drives
    heads, tail = res.summary["energy"]["mesh_heat"], tail_run.core_summary["mesh_heat"]
    assert belt["mesh_heat"] == pytest.approx(2 * heads + tail, rel=1e-12)
    assert abs(belt["relative_residual"]) <= 1e-6


def test_a_duty_of_ten_starts_balances_with_the_losses():
    scn, pset = prepare("cst-start", "cst-example-cooled", {"gearbox.mesh_loss": ZETA})
    result = DutyRunner(scn, pset, rtol=1e-8).duty(10, 360.0)
    assert all(s.mesh_heat > 1e6 for s in result.starts)
    assert abs(result.relative_heat_residual) <= 1e-6


def test_sump_settles_on_the_closed_form_for_the_meshes_heat():
    """Steady running for 10000 s after the start (the clutch locked: no slip heat, the
    pack at the oil's temperature): the sump's heat is the meshes' zeta P_load, and all
    of it leaves through the air cooler and the case. The reference's closed form (C54)
    for that heat gives the sump temperature and the cooler duty; P_load is taken from
    the run's own load torque and speed (the rigid conveyor's, which the losses do not
    change)."""
    res = run(**{"scenario.duration": 10000.0, "scenario.output_interval": 100.0})
    last = res.timeseries.iloc[-1]
    p_mesh = ZETA * (-last["tau_load"] * last["omega_carrier"])
    ss = rc.sump_steady_state(
        rc.with_options(rc.cooling_for_set("cst-example", rc.CST_EXAMPLE_COOLING)), p_mesh
    )
    # the sump's time constant M c_p / (eps C_min + UA) is ~600 s, so 9900 s after the
    # lockup the transient has decayed by e^-16; the solver's rtol 1e-6 on a ~50 degC
    # state leaves ~1e-4 K, and at steady state the error does not accumulate
    assert last["sump_temperature"] == pytest.approx(ss["sump"], abs=2e-4)
    assert last["cooler_duty"] == pytest.approx(ss["cooler"], rel=1e-5)
    assert last["sump_temperature"] > 45.0  # ~10 kW of loss heats the sump well above 40


def test_replay_gives_the_meshes_their_share_of_the_input_torque():
    """The replay's input torque reaches the meshes divided by 1 + zeta (the sun supplies
    (1 + zeta) times the meshes' torque), so the clutch and load torques it derives fall by
    that factor; with zeta = 0 they are Eq. 7.1's."""
    power, speed = np.array([4e5, 2e5]), np.array([155.0, 150.0])
    pset = load_parameter_set("cst-example")
    base = gear_model(pset).replay_torques(power, speed)
    lossy = gear_model(pset.with_overrides({"gearbox.mesh_loss": ZETA}, "test")).replay_torques(
        power, speed
    )
    np.testing.assert_array_equal(lossy[0], base[0])  # the input torque itself is measured
    np.testing.assert_allclose(lossy[1], base[1] / (1.0 + ZETA), rtol=1e-14)
    np.testing.assert_allclose(lossy[2], base[2] / (1.0 + ZETA), rtol=1e-14)


@pytest.mark.parametrize("value, why", [(0.6, "at most 0.5"), (-0.01, ">= 0")])
def test_an_implausible_loss_is_refused_by_name(value, why):
    with pytest.raises((ParameterError, ValueError), match="gearbox.mesh_loss"):
        run(**{"gearbox.mesh_loss": value})


def test_no_rate_is_allowed_when_the_running_alone_breaks_the_sump_limit():
    """With the meshes' 11 kW heating the sump through the running between starts, even
    one start in 20 h has its sump at ~58.7 degC in its periodic state, although a first
    start from cold peaks at 52.8 degC: a 56 degC sump limit allows no rate (the search
    used to judge its lowest rate by that first start and allowed 0.05 per hour)."""
    from cstsim.analysis.duty import allowed_starts_per_hour, periodic_steady_state

    scn, pset = prepare("cst-start", "cst-example-cooled", {"gearbox.mesh_loss": ZETA})
    runner = DutyRunner(scn, pset)
    res = allowed_starts_per_hour(runner, 150.0, 56.0, n_tol=0.5)
    assert res.starts_per_hour == 0.0 and res.whole_starts == 0
    assert res.binding.startswith("sump")
    slow = periodic_steady_state(runner, 3600.0 / 0.05).report
    first = runner.duty(1, 360.0).starts[0]
    assert first.peak_sump_temperature < 56.0 < slow.peak_sump_temperature


def test_a_batch_reports_each_runs_mesh_heat():
    """A sweep's table has the meshes' heat of each run, as a single run's summary
    gives it (the same core run, so to the last bit), and 0 without the loss."""
    from cstsim.analysis.batch import RunSpec, run_batch

    spec = RunSpec.create("cst-start", "cst-example-cooled", duration=60.0)
    res = run_batch(spec, ["gearbox.mesh_loss"], [[0.0], [ZETA]], progress=False)
    heat = res.table["mesh_heat"].tolist()
    single = cstsim.simulate(
        "cst-start", "cst-example-cooled", overrides={"gearbox.mesh_loss": ZETA}, duration=60.0
    )
    assert heat[0] == 0.0
    assert heat[1] == single.summary["energy"]["mesh_heat"]
