"""Tests of the cooling reference (tests/reference_cooling.py) against closed forms.

These check the reference itself, so that the C core can later be checked against it:
the thesis's separator-disc ODE when every option is off, the worked numbers of
docs/cooling.md, the sump and cooler steady state, the effectiveness cap, energy closure,
the periodic steady state of a duty and the damage indices. Each tolerance says why."""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference_cooling as rc

import cstsim
from cstsim.analysis.validation import thermal_step_closed_form

TIGHT = 1e-10
RPM = rc.RPM
THESIS_POWER = 130.0 * 25.0 * RPM  # thesis Table 4.1: 130 N m at 25 rpm


def thesis_clutch(**extra):
    return rc.cooling_for_set("ivanovic2009", {"thermal.htc": 375.0, **extra})


def example(**extra):
    return rc.cooling_for_set("cst-example", {**rc.CST_EXAMPLE_COOLING, **extra})


def constant_oil(cfg):
    """The same set with temperature-independent oil (closed forms need it)."""
    return rc.with_options(
        cfg,
        oil_viscosity_100=None,
        oil_expansion=0.0,
        oil_heat_capacity_slope=0.0,
        oil_conductivity_slope=0.0,
    )


# ---------------------------------------------------------------------------------------
# 1. Every option off: the thesis model
# ---------------------------------------------------------------------------------------


def test_defaults_are_the_thesis_model():
    cfg = thesis_clutch()
    # N_f / N_sep = 2 / 2 is exactly 1.0 in floating point, so P_removed is Eq. 4.10 bit
    # for bit; phi = 1.0 exactly; no stream, no sump, no cooler, one node
    assert cfg.faces == 1.0 and cfg.heat_fraction == 1.0
    assert not cfg.uses_stream_limit and not cfg.has_sump and not cfg.has_cooler
    # (ivanovic2009 carries a lube flow for the calibration only: with a constant or a
    # table HTC it feeds no stream limit and no sump)
    assert cfg.pack_model == "lumped" and cfg.htc_model == "constant"
    # cst-example: 24 friction surfaces, 12 separators; the shipped set keeps one cooled
    # face (thermal.cooled_faces = 1, its numbers unchanged), so drop it for the default
    values = rc.read_set("cst-example")
    assert values.pop("thermal.cooled_faces") == 1
    assert rc.cooling_from_dotted(values).faces == 2.0
    assert example().faces == 2.0


def test_thesis_step_closed_form():
    """Constant HTC 375 W/m^2K, 130 N m at 25 rpm (thesis 4.3.1): the exponential step."""
    cfg = thesis_clutch()
    run = rc.simulate(cfg, rc.Drive.constant(120.0, 25 * RPM, 12e3, torque=130.0), rtol=TIGHT)
    t = np.array([1.0, 10.0, 30.0, 60.0, 120.0])
    got = np.array([run.state(x)[rc.I_TS] for x in t])
    # rtol 1e-10 on temperatures of ~80 degC: 1e-8 K; the dense output between steps is
    # a little worse, so 1e-7 K
    np.testing.assert_allclose(got, rc.thesis_step(t, THESIS_POWER, 375.0, cfg), atol=1e-7, rtol=0)
    # the project's own closed form (cstsim.validation) uses c_p = 450, as the set does
    np.testing.assert_allclose(got, thermal_step_closed_form(t, 375.0), atol=1e-7, rtol=0)


def test_thesis_thermal_step_matches_cstsim():
    """thermal-step (table HTC, 2 s delay, 1 s / 2.5 s lag) against the C core at rtol
    1e-10: the reference with every option off is the model cstsim solves today."""
    cfg = rc.cooling_for_set("ivanovic2009")
    drive = rc.Drive(
        [0.0, 120.0, 120.0, 240.0], np.array([25, 25, 10, 10]) * RPM, 12e3, torque=130.0
    )
    run = rc.simulate(cfg, drive, rtol=TIGHT)
    df = cstsim.simulate("thermal-step", rtol=TIGHT).timeseries
    times = np.arange(0.0, 240.0, 7.3)
    want = np.interp(times, df["time"], df["disc_temperature"])
    got = np.array([run.state(t)[rc.I_TS] for t in times])
    # both at rtol 1e-10; the C core's lag switches by located events, the reference's
    # lag rate is merely continuous at the switch, which costs accuracy near it: 1e-6 K
    np.testing.assert_allclose(got, want, atol=1e-6, rtol=0)


def test_faces_and_heat_fraction_closed_form():
    """n_c = 2 faces and phi = 0.7: the same exponential with phi P and 2 h A (C5)."""
    cfg = thesis_clutch(**{"thermal.cooled_faces": 2, "thermal.separator_heat_fraction": 0.7})
    run = rc.simulate(cfg, rc.Drive.constant(120.0, 25 * RPM, 12e3, torque=130.0), rtol=TIGHT)
    want = rc.thesis_step(60.0, 0.7 * THESIS_POWER, 375.0, cfg)  # thesis_step uses n_c
    assert abs(run.state(60.0)[rc.I_TS] - want) < 1e-7  # as in the thesis step
    book = rc.energy_book(run)
    # the 30 % into the friction discs goes straight to the (constant-temperature) oil
    assert abs(book["relative_residual"]) < 1e-12  # quadratures at rtol 1e-10 of 4e4 J


def test_effusivity_split():
    cfg = thesis_clutch(**{"thermal.separator_heat_fraction": "effusivity"})
    # docs/cooling.md (C4): e_s = sqrt(50 * 7850 * 450) for this set's c_p = 450 J/kgK,
    # e_f = sqrt(0.2 * 1100 * 1500) = 574.46
    e_s, e_f = math.sqrt(50 * 7850 * 450), math.sqrt(0.2 * 1100 * 1500)
    assert cfg.heat_fraction == pytest.approx(e_s / (e_s + e_f), rel=1e-15)
    # cst-example's steel (c_p = 460): 0.9590 as printed in the spec (4 digits)
    assert example(**{"thermal.separator_heat_fraction": "effusivity"}).heat_fraction == (
        pytest.approx(0.9590, abs=5e-5)
    )


def test_three_node_decoupled_is_lumped():
    """With the lining an insulator and no grooves, the three-node separator is the
    lumped one (its disc node is cut off)."""
    lumped = thesis_clutch()
    three = thesis_clutch(
        **{
            "thermal.pack_model": "three-node",
            "thermal.disc_core_thickness": "2 mm",
            "thermal.lining_conductivity": 1e-300,
        }
    )
    drive = rc.Drive.constant(60.0, 25 * RPM, 12e3, torque=130.0)
    a, b = rc.simulate(lumped, drive, rtol=TIGHT), rc.simulate(three, drive, rtol=TIGHT)
    assert abs(a.state(60.0)[rc.I_TS] - b.state(60.0)[rc.I_TS]) < 1e-8  # two runs at 1e-10


# ---------------------------------------------------------------------------------------
# 2. Oil properties and the groove-flow HTC: the worked numbers of docs/cooling.md
# ---------------------------------------------------------------------------------------


def test_walther_through_its_two_points():
    oil = example().oil
    assert oil.kinematic_viscosity(40.0) == pytest.approx(68e-6, rel=1e-12)
    assert oil.kinematic_viscosity(100.0) == pytest.approx(8.7e-6, rel=1e-12)
    a, b = oil.walther
    # spec (C13): A = 9.30969, B = 3.62440 (printed to 6 significant digits)
    assert a == pytest.approx(9.30969, abs=5e-6) and b == pytest.approx(3.62440, abs=5e-6)
    # printed to 4 significant digits in the spec
    assert oil.kinematic_viscosity(70.0) * 1e6 == pytest.approx(20.12, abs=5e-3)
    assert oil.kinematic_viscosity(140.0) * 1e6 == pytest.approx(4.008, abs=5e-4)


def test_enthalpy_round_trip():
    oil = example().oil
    for t, dh in ((40.0, 5e4), (90.0, -3e4), (60.0, 1e-3)):
        rise = oil.temperature_rise(t, dh)
        # H itself is ~1e5 J/kg, so its difference carries rounding of ~1e-11 J/kg
        assert oil.enthalpy(t + rise) - oil.enthalpy(t) == pytest.approx(dh, rel=1e-12, abs=1e-9)


WORKED = {
    # point: (inputs, expected values printed in docs/cooling.md section 2.8)
    "A": dict(bulk=40.0, wall=40.0, slip=0.0, re=9.726, gz=61.33, nu=6.186, h_g=938.2, h=224.0),
    "B": dict(
        bulk=50.0,
        wall=140.0,
        slip=10.0,
        re=15.53,
        gz=62.81,
        nu=8.757,
        h_g=1320.8,
        h_r=409.4,
        h=516.7,
    ),
}


@pytest.mark.parametrize("point", ["A", "B"])
def test_groove_flow_worked_points(point):
    """cst-example's grooves at 300 L/min (0.18125 kg/s per face), docs/cooling.md 2.8.
    The spec prints 4 significant digits, so rtol = 5e-4."""
    cfg = example()
    w = WORKED[point]
    g = rc.groove_flow(0.18125, 180, 3e-3, 0.5e-3, 0.12, cfg.oil, w["bulk"], w["wall"])
    assert g.reynolds == pytest.approx(w["re"], rel=5e-4)
    assert g.graetz == pytest.approx(w["gz"], rel=5e-4)
    assert g.nusselt == pytest.approx(w["nu"], rel=5e-4)
    assert g.htc == pytest.approx(w["h_g"], rel=5e-4)
    h_r = rc.slip_htc(w["slip"], cfg.oil, 0.5 * (w["bulk"] + w["wall"]))
    if "h_r" in w:
        assert h_r == pytest.approx(w["h_r"], rel=5e-4)
    h = rc.combine_htc(g.htc * cfg.groove_area / cfg.area, h_r)
    assert h == pytest.approx(w["h"], rel=5e-4)


def test_groove_flow_worked_point_c_blend():
    """Point C: a thin constant-property oil at Re = 3000, inside the blend window."""
    oil = rc.Oil(
        viscosity=5e-6,
        density=850.0,
        heat_capacity=2100.0,
        heat_capacity_slope=0.0,
        conductivity=0.13,
        conductivity_slope=0.0,
    )
    flow = 850.0 * 5.0 * 10 * 6e-3 * 2e-3  # u = 5 m/s in 10 grooves of 6 x 2 mm
    g = rc.groove_flow(flow, 10, 6e-3, 2e-3, 0.1, oil, 60.0, 60.0)
    assert g.reynolds == pytest.approx(3000.0, rel=1e-12)
    assert g.weight == pytest.approx(0.36902, abs=5e-6)  # s(7/17), printed to 5 digits
    assert g.nusselt_laminar == pytest.approx(32.187, rel=5e-5)
    assert g.nusselt_turbulent == pytest.approx(53.223, rel=5e-5)
    assert g.nusselt == pytest.approx(39.949, rel=5e-5)
    assert g.htc == pytest.approx(1731.1, rel=5e-5)


def test_blend_is_c1():
    """The weight and its derivative are continuous at both edges (C20)."""
    eps = 1e-6
    for edge in (rc.RE_LAMINAR, rc.RE_TURBULENT):
        left = (rc.turbulent_weight(edge) - rc.turbulent_weight(edge - eps)) / eps
        right = (rc.turbulent_weight(edge + eps) - rc.turbulent_weight(edge)) / eps
        # one-sided differences of a C1 function with a bounded second derivative
        # (6/1700^2 per Re^2) agree to O(eps): 1e-8
        assert abs(left - right) < 1e-8 and abs(left) < 1e-8
        assert abs(rc.turbulent_weight(edge + eps) - rc.turbulent_weight(edge - eps)) < 1e-8


def test_effectiveness_cap():
    """A tiny lube flow caps a face's heat at mdot_ch c_p (T_SD - T_in) (C27)."""
    cfg = example(**{"oil.lube_flow": "0.001 L/min"})
    q, cap = rc.stream_cap(cfg, 140.0, 40.0, 500.0)
    assert q == pytest.approx(cap, rel=1e-12)  # NTU ~ 5e4: exp(-NTU) underflows
    assert q < 500.0 * cfg.area * 100.0 * 1e-4  # far below the uncapped h A dT
    # and inside the model: the outlet reaches the separator temperature
    m = rc.Model(cfg)
    y = rc.initial_state(cfg)
    y[rc.I_TS], y[rc.I_H] = 140.0, 500.0
    out = m.evaluate(0.0, y, 500.0, rc.Drive.constant(1.0, 0.0, 0.0, power=0.0))
    # three-node: the channel sees the separator at 140 and the disc at 40 degC, so it
    # leaves at their conductance-weighted mean (C43); check that bound instead
    assert 40.0 < out["t_out"] < 140.0
    lumped = rc.Model(rc.with_options(cfg, pack_model="lumped"))
    out = lumped.evaluate(0.0, y, 500.0, rc.Drive.constant(1.0, 0.0, 0.0, power=0.0))
    assert out["t_out"] == pytest.approx(140.0, abs=1e-9)  # the stream is saturated


def test_counterflow_and_crossflow_limits():
    for ntu in (0.1, 1.0, 3.0):
        # C_r = 0: both are 1 - exp(-NTU)
        assert rc.counterflow_effectiveness(ntu, 0.0) == pytest.approx(1 - math.exp(-ntu))
        assert rc.crossflow_effectiveness(ntu, 0.0) == pytest.approx(1 - math.exp(-ntu))
        # C_r = 1: NTU / (1 + NTU), and continuous towards it
        assert rc.counterflow_effectiveness(ntu, 1.0) == pytest.approx(ntu / (1 + ntu), rel=1e-12)
        near = rc.counterflow_effectiveness(ntu, 1.0 - 1e-6)
        assert near == pytest.approx(ntu / (1 + ntu), rel=1e-5)
    # a textbook value: counterflow NTU = 2, C_r = 0.5 gives 0.7746 (Incropera Fig. 11.14
    # reads about 0.77; the formula to 4 digits)
    assert rc.counterflow_effectiveness(2.0, 0.5) == pytest.approx(0.7746, abs=5e-5)


# ---------------------------------------------------------------------------------------
# 3. Oil path: sump and cooler steady state, energy closure
# ---------------------------------------------------------------------------------------


def test_sump_cooler_worked_number():
    """docs/cooling.md 3.5: 40 kW into cst-example's oil with constant properties."""
    cfg = constant_oil(example())
    ss = rc.sump_steady_state(cfg, 40e3)
    # printed to 0.01 K and 10 W in the spec
    assert ss["sump"] == pytest.approx(66.92, abs=5e-3)
    assert ss["inlet"] == pytest.approx(62.56, abs=5e-3)
    assert ss["outlet"] == pytest.approx(67.30, abs=5e-3)
    assert ss["cooler"] == pytest.approx(36770, abs=5)


@pytest.mark.parametrize("pack", ["lumped", "three-node"])
@pytest.mark.parametrize("props", ["constant", "variable"])
def test_sump_cooler_steady_state(pack, props):
    """A long constant-power run settles on the closed form (C54)."""
    cfg = example(**{"thermal.pack_model": pack, "sump.oil_mass": "30 kg"})
    if props == "constant":
        cfg = constant_oil(cfg)
    power = 40e3
    drive = rc.Drive.constant(40000.0, 5.0, 50e3, power=power)
    run = rc.simulate(cfg, drive, rtol=1e-10, method="LSODA")
    ss = rc.sump_steady_state(cfg, power)
    y = run.y_end
    # slowest time constant: 30 kg * 2 kJ/kgK / 1.5 kW/K = 40 s, the discs' and
    # separators' a few hundred s, so 40000 s leaves e^-100; the integration error at
    # rtol 1e-10 is ~1e-8 K
    assert y[rc.I_TSUMP] == pytest.approx(ss["sump"], abs=1e-6)
    out = run.outputs([40000.0])
    assert out["inlet"][0] == pytest.approx(ss["inlet"], abs=1e-6)
    assert out["outlet"][0] == pytest.approx(ss["outlet"], abs=1e-6)
    assert out["cooler"][0] == pytest.approx(ss["cooler"], rel=1e-8)


def test_separator_steady_state_closed_form():
    """Lumped, constant oil, no slip: h is constant, so T_SD = T_in + P / (N_sep n_c eps C_ch)."""
    cfg = constant_oil(example(**{"thermal.pack_model": "lumped", "sump.oil_mass": "30 kg"}))
    power = 40e3
    run = rc.simulate(
        cfg, rc.Drive.constant(40000.0, 0.0, 0.0, power=power), rtol=1e-10, method="LSODA"
    )
    ss = rc.sump_steady_state(cfg, power)
    m = rc.Model(cfg)
    h = m.htc_now(0.0, run.y_end, run.drive)
    mdot = cfg.oil.density * cfg.lube_flow
    c_ch = mdot * cfg.oil.heat_capacity / cfg.friction_surfaces
    eps = rc.effectiveness(h * cfg.area / c_ch)
    want = ss["inlet"] + power / (cfg.separator_discs * cfg.faces * eps * c_ch)
    assert run.y_end[rc.I_TS] == pytest.approx(want, abs=1e-6)  # as the sump test


ALL_ON = {
    "thermal.separator_heat_fraction": "effusivity",
    "thermal.pack_oil_volume": "8 L",
    "sump.mesh_loss_fraction": 0.02,
    "thermal.htc_pressure_reference": "3 MPa",
}


@pytest.mark.parametrize("pack", ["lumped", "three-node"])
def test_energy_closure(pack):
    """heat in = stored + cooler + case (C37), every option on, a ramped start with a
    mesh loss; the quadratures run at rtol 1e-10 on 1e7 J scales."""
    cfg = example(**{**ALL_ON, "thermal.pack_model": pack})
    t = np.linspace(0.0, 60.0, 61)
    drive = rc.Drive(
        t, 12.0 * (1 - t / 60), 40e3 + 1e3 * t, power=4e5 * (1 - t / 60), mesh_power=1.6e4 + 0 * t
    )
    run = rc.simulate(cfg, drive, t_end=600.0, rtol=TIGHT)
    book = rc.energy_book(run)
    assert book["stored_pack_oil"] != 0.0 and book["stored_sump"] > 0.0
    assert abs(book["relative_residual"]) < 1e-8
    assert book["clutch_heat"] == pytest.approx(drive.energy(), rel=1e-9)


# ---------------------------------------------------------------------------------------
# 5. Duty: periodic steady state and allowed starts per hour
# ---------------------------------------------------------------------------------------


def small_duty():
    """cst-example's pack with a 60 kg sump and a short synthetic start (fast tests)."""
    cfg = example(**{"sump.oil_mass": "60 kg"})
    t = np.linspace(0.0, 30.0, 7)
    start = rc.Drive(t, 12.0 * (1 - t / 30), 45e3 + 0 * t, power=3e5 * (1 - t / 30))
    return cfg, start


def test_periodic_steady_state_is_the_long_run_limit():
    cfg, start = small_duty()
    kw = dict(rtol=1e-9, method="LSODA", split_at_knots=False)
    x, run, _ = rc.periodic_steady_state(cfg, start, 300.0, **kw)
    fx, _ = rc.period_map(rc.Model(cfg), start, 300.0, x, **kw)
    assert np.max(np.abs(fx - x)) < 1e-5  # the fixed point to the Newton tolerance
    # starts carried over from rest approach it: the slowest node, the 60 kg sump, has a
    # time constant of 60 * 1950 / 1486 = 79 s, so each 300 s period shrinks the distance
    # by e^-3.8 and 12 periods by 1e-20
    _, reports = rc.duty(cfg, start, 300.0, 12, **kw)
    want = rc.start_report(run, 0.0, 300.0)
    for key in ("peak_separator_temperature", "peak_sump_temperature"):
        assert reports[-1][key] == pytest.approx(want[key], abs=1e-4)
    # the heat of every start is the drive's
    assert reports[3]["clutch_heat"] == pytest.approx(start.energy(), rel=1e-8)


def test_allowed_starts_bracket():
    cfg, start = small_duty()
    kw = dict(rtol=1e-8, method="LSODA", split_at_knots=False)
    res = rc.allowed_starts_per_hour(cfg, start, 120.0, 70.0, n_tol=0.2, **kw)
    lo, hi = res["bracket"]
    assert hi - lo <= 0.2 and 0.0 < lo < 3600.0 / start.duration

    def worst(n):
        _, run, _ = rc.periodic_steady_state(cfg, start, 3600.0 / n, **kw)
        rep = rc.start_report(run, 0.0, run.t_end)
        return max(rep["peak_separator_temperature"] - 120.0, rep["peak_sump_temperature"] - 70.0)

    assert worst(lo) <= 0.0 < worst(hi)


# ---------------------------------------------------------------------------------------
# 6. Damage indices
# ---------------------------------------------------------------------------------------


def test_oxidation_index_closed_form():
    """Sump held at T_ref + 10 K (air and coolant at that temperature, no heat): one hour
    counts two equivalent hours (C51)."""
    cfg = example(
        **{
            "thermal.ambient_temperature": "70 degC",
            "sump.air_temperature": "70 degC",
            "cooler.coolant_temperature": "70 degC",
        }
    )
    run = rc.simulate(cfg, rc.Drive.constant(3600.0, 0.0, 0.0, power=0.0), rtol=TIGHT)
    assert run.y_end[rc.I_OX] == pytest.approx(2.0, rel=1e-9)


def test_lining_index_closed_form():
    """No cooling (h = 0): T_SD rises linearly, so the time above the limit and the
    degree-seconds are a length and a triangle (C52)."""
    cfg = thesis_clutch(**{"thermal.separator_limit": "100 degC"})
    cfg = rc.with_options(cfg, htc_value=0.0)
    power = 2000.0
    run = rc.simulate(cfg, rc.Drive.constant(100.0, 1.0, 0.0, power=power), rtol=TIGHT)
    slope = power / cfg.separator_discs / cfg.separator_mass_heat
    t_cross = (100.0 - cfg.ambient_temperature) / slope
    seconds, kelvin_seconds = rc.lining_index(run, 0.0, 100.0)
    assert seconds == pytest.approx(100.0 - t_cross, abs=1e-9)  # brentq xtol 1e-12
    assert kelvin_seconds == pytest.approx(0.5 * slope * (100.0 - t_cross) ** 2, rel=1e-8)


# ---------------------------------------------------------------------------------------
# 2.9 Calibration
# ---------------------------------------------------------------------------------------


def test_fit_round_trip():
    """A map made by the model itself is fitted back to its coefficients."""
    cfg = rc.cooling_for_set("ivanovic2009", rc.IVANOVIC2009_GROOVES)
    table = rc.HtcTable(rc.DATA / "htc" / "ivanovic2009-illustrative.csv")
    truth = dict(groove_coefficient=0.8, slip_coefficient=2.0, pressure_reference=3e6)
    table.values = np.array(
        [
            [rc.map_equivalent_htc(cfg, f, w, 0.8, 2.0, 3e6) for w in table.speed]
            for f in table.force
        ]
    )
    fit = rc.fit_htc_map(cfg, table)
    assert fit["rms"] < 1e-6  # a perfect fit up to the solver's xtol 1e-12
    assert fit["coefficients"]["slip_coefficient"] == pytest.approx(
        truth["slip_coefficient"], rel=1e-6
    )


def test_fit_of_the_shipped_map():
    """The acceptance number of docs/cooling.md 2.9: RMS below 20 W/m^2K over the grid."""
    cfg = rc.cooling_for_set("ivanovic2009", rc.IVANOVIC2009_GROOVES)
    table = rc.HtcTable(rc.DATA / "htc" / "ivanovic2009-illustrative.csv")
    fit = rc.fit_htc_map(cfg, table)
    assert fit["rms"] < 20.0 and fit["rms_relative"] < 0.05
