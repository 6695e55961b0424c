"""The C core's cooling (docs/model.md, Cooling; docs/cooling.md C1-C54) against the
independent scipy reference tests/reference_cooling.py and against closed forms and the
hand-worked numbers of docs/cooling.md.

The C model runs with a prescribed drive (``kinematics = "prescribed-slip"``,
``clutch_control = "prescribed-torque"``), so that the reference, which integrates the
thermal model under the same piecewise-linear slip, torque and force, solves the same
equations. Each tolerance says why."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import reference_cooling as rc

import cstsim
from cstsim.analysis.duty import DutyRunner, periodic_steady_state
from cstsim.core import PARAMETERS
from cstsim.model.params import load_parameter_set
from cstsim.model.scenario import Scenario, Signal
from cstsim.model.simulation import build_model, prepare

ROOT = Path(__file__).resolve().parents[1]  # the repository

TIGHT = 1e-10


def example(**extra):
    """The reference's cst-example-cooled: cst-example with docs/cooling.md section 10."""
    return rc.cooling_for_set("cst-example", {**rc.CST_EXAMPLE_COOLING, **extra})


def prescribed(t, slip, torque, force, duration, params="cst-example-cooled", dt=0.5):
    """A scenario that prescribes the clutch's slip speed, torque and force."""
    sig = {
        "slip_speed": Signal(np.asarray(t, float), np.asarray(slip, float) * np.ones(len(t))),
        "clutch_torque": Signal(np.asarray(t, float), np.asarray(torque, float) * np.ones(len(t))),
        "applied_force": Signal(np.asarray(t, float), np.asarray(force, float) * np.ones(len(t))),
    }
    return Scenario(
        name="prescribed-start",
        params=params,
        duration=float(duration),
        output_interval=dt,
        kinematics="prescribed-slip",
        clutch_control="prescribed-torque",
        inputs=sig,
    )


# a start: the slip rises to 12 rad/s in 0.5 s and falls to zero at 40 s under 25 kN m,
# the force rises with the slip and is released at 40.5 s (so that every period of a
# duty begins with the idle drivers, omega = 0 and F = 0, as the reference's idle has)
START_T = [0.0, 0.5, 40.0, 40.5]
START_W = [0.0, 12.0, 0.0, 0.0]
START_TAU = 25e3
START_F = [0.0, 45e3, 45e3, 0.0]


def reference_start():
    return rc.Drive(START_T, START_W, START_F, torque=START_TAU)


def test_cst_example_cooled_is_the_spec():
    """The shipped set carries the values of docs/cooling.md section 10, which the
    reference's CST_EXAMPLE_COOLING writes down independently."""
    pset = load_parameter_set("cst-example-cooled")
    for key, value in rc.CST_EXAMPLE_COOLING.items():
        if key == "thermal.htc":
            assert pset.display(key) == "groove-flow"
        elif isinstance(rc.to_si(value), str):
            assert pset.display(key) == value, key
        else:
            given = pset.values.get(key, PARAMETERS[key].default)  # or the core's default
            assert given == pytest.approx(rc.to_si(value), rel=1e-12), key


CASES = {
    # the set as shipped: groove flow, three-node pack, sump and air cooler, the delay
    # from the feed volume, the lag
    "three-node": {},
    # the lumped pack with a pack-oil node, the effusivity split, the pressure factor and
    # a water counterflow cooler
    "lumped": {
        "thermal.pack_model": "lumped",
        "thermal.pack_oil_volume": "8 L",
        "thermal.separator_heat_fraction": "effusivity",
        "thermal.htc_pressure_reference": "3 MPa",
        "cooler.coolant": "water",
        "cooler.arrangement": "counterflow",
        "cooler.coolant_flow": "1 kg/s",
    },
    # the thesis's HTC (a constant) on both faces with the stream limit and a sump
    "constant-htc": {
        "thermal.htc": 600.0,
        "thermal.pack_model": "lumped",
        "thermal.effectiveness_limit": "true",
        "thermal.htc_delay": "0.5 s",
    },
}


@pytest.mark.parametrize("case", list(CASES))
def test_prescribed_start_matches_the_reference(case):
    """A start of 11 MJ and a 260 s cool-down: every temperature, the lagged HTC, the
    table-equivalent HTC and the cooler duty of the C core against the reference."""
    over = CASES[case]
    t_end = 300.0
    res = cstsim.simulate(
        prescribed(START_T, START_W, START_TAU, START_F, t_end), overrides=over, rtol=TIGHT
    )
    ts = res.timeseries
    run = rc.simulate(example(**over), reference_start(), t_end=t_end, rtol=TIGHT)
    times = np.array([5.0, 20.0, 35.0, 41.0, 60.0, 150.0, 299.5])
    ref = run.outputs(times)
    got = {k: np.interp(times, ts["time"], ts[k]) for k in ts.columns}
    # Both integrate at rtol 1e-10 (absolute 1e-8 K on 100 K scales). The C core reads the
    # delayed slip and force from its history by linear interpolation, which is exact for
    # this piecewise-linear drive between its knots; its lag switches by located events,
    # the reference's lag rate is only continuous there, which costs the reference about
    # 1e-6 K (test_reference_cooling.py). 1e-5 K leaves a margin of ten for both.
    for c_name, r_name in (
        ("disc_temperature", "separator"),
        ("disc_core_temperature", "disc"),
        ("sump_temperature", "sump"),
        ("oil_inlet_temperature", "inlet"),
        ("oil_outlet_temperature", "outlet"),
    ):
        if c_name == "disc_core_temperature" and case != "three-node":
            continue
        np.testing.assert_allclose(got[c_name], ref[r_name], atol=1e-5, rtol=0, err_msg=c_name)
    # HTCs of some 400 W/m^2K to the same relative accuracy, the cooler's ~10 kW likewise
    np.testing.assert_allclose(got["htc"], ref["htc"], rtol=1e-7)
    if case != "three-node":  # the three-node pack's h_eff is its separator side only
        np.testing.assert_allclose(got["htc_effective"], ref["htc_effective"], rtol=1e-7)
    np.testing.assert_allclose(got["cooler_duty"], ref["cooler"], rtol=1e-7, atol=1e-3)
    # the heat of the drive, exactly integrable: 25 kN m times the slip's integral
    assert res.summary["clutch_heat"] == pytest.approx(reference_start().energy(), rel=1e-9)


def test_cst_start_on_the_cooled_set():
    """cst-start on cst-example-cooled: the peak against the reference driven by the
    start's own mechanics (docs/cooling.md section 11: 128.95 degC at 31.65 s, outlet
    70.07 degC, sump 51.35 degC), no table-edge warning, the energy balance closed.

    The reference is driven one way by the clutch power, slip and force of the run (at
    0.1 s); in the C core the temperatures act back on mu(T) and on the drag through the
    oil's viscosity at T_in, which section 11 estimates at about 0.1 % of the heat and
    well under 1 K at the peak. So 0.1 K and 0.1 s."""
    res = cstsim.simulate("cst-start", params="cst-example-cooled")
    s = res.summary
    assert s["peak_disc_temperature"] == pytest.approx(128.95, abs=0.1)
    assert s["time_of_peak"] == pytest.approx(31.65, abs=0.1)
    assert s["cooling"]["peak_outlet_temperature"] == pytest.approx(70.07, abs=0.1)
    assert s["cooling"]["peak_sump_temperature"] == pytest.approx(51.35, abs=0.1)
    assert s["clutch_heat"] == pytest.approx(14.954e6, rel=2e-3)
    assert not any("HTC table" in w for w in s["warnings"])
    # rtol 1e-6 of the solver on quadratures of 1e7-1e8 J
    assert abs(s["energy"]["relative_residual"]) < 1e-6
    assert abs(s["thermal_balance"]["relative_residual"]) < 1e-6


# ---------------------------------------------------------------------------------------
# Closed forms and the worked numbers of docs/cooling.md
# ---------------------------------------------------------------------------------------


def core_model(params="cst-example-cooled", overrides=None):
    scn, pset = prepare(prescribed(START_T, START_W, START_TAU, START_F, 10.0), params, overrides)
    m = build_model(scn, pset, 1e-6)
    m.initialize(0.0)
    return m


@pytest.mark.parametrize(
    "point, w_slip, T_in, T_sd, want",
    [
        # docs/cooling.md 2.8, printed to 4 significant digits: rel 5e-4
        ("A", 0.0, 40.0, 40.0, dict(reynolds=9.726, groove=938.2, htc=224.0, htc_effective=205.7)),
        (
            "B",
            10.0,
            50.0,
            140.0,
            dict(reynolds=15.53, groove=1320.8, slip=409.4, htc=516.7, htc_effective=433.5),
        ),
    ],
)
def test_groove_flow_worked_points(point, w_slip, T_in, T_sd, want):
    """cst-example-cooled's grooves at 300 L/min, 0.18125 kg/s per face (the spec's
    mass flow at 870 kg/m^3), worked by hand in docs/cooling.md 2.8."""
    got = core_model().groove_flow_htc(w_slip, 0.0, T_sd, T_in, 0.18125)
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=5e-4), (point, key)


def test_groove_flow_worked_point_c_blend():
    """Point C of docs/cooling.md 2.8: a thin constant-property oil at Re = 3000, inside
    the laminar-turbulent blend, where h_g = 1731.1 W/m^2K (5 digits: rel 5e-5)."""
    over = {
        "thermal.htc": "groove-flow",
        "oil.lube_flow": "1 L/min",
        "clutch.oil_viscosity": "5e-6 m^2/s",
        "clutch.oil_density": "850 kg/m^3",
        "oil.expansion_coefficient": 0.0,
        "oil.heat_capacity": 2100.0,
        "oil.heat_capacity_slope": 0.0,
        "oil.conductivity": 0.13,
        "oil.conductivity_slope": 0.0,
        "clutch.groove_count": 10,
        "clutch.groove_width": "6 mm",
        "clutch.groove_depth": "2 mm",
        "clutch.groove_length": "0.1 m",
    }
    # on the validation clutch's set, whose oil has no 100 degC viscosity (constant nu)
    got = core_model("ivanovic2009", over).groove_flow_htc(
        0.0, 0.0, 60.0, 60.0, 850 * 5.0 * 10 * 12e-6
    )
    assert got["reynolds"] == pytest.approx(3000.0, rel=1e-12)
    assert got["groove"] == pytest.approx(1731.1, rel=5e-5)


# the closed form's oil: constant density and heat capacity (the viscosity and the
# conductivity enter only the HTC, which the steady state of the oil path does not see)
CONSTANT_OIL = {
    "oil.expansion_coefficient": 0.0,
    "oil.heat_capacity_slope": 0.0,
    "oil.conductivity_slope": 0.0,
}


@pytest.mark.parametrize("pack", ["lumped", "three-node"])
def test_sump_and_cooler_steady_state(pack):
    """40 kW into cst-example-cooled's oil path (30 kg sump, constant oil properties) for
    40000 s settles on the closed form (C54) of docs/cooling.md 3.5: T_s = 40 + 40000 /
    1485.8 = 66.92 degC, T_in = 62.56, T_out = 67.30 degC, 36.77 kW through the cooler
    (printed to 0.01 K and 10 W), and on the reference's closed form to 1e-6 K."""
    over = {**CONSTANT_OIL, "thermal.pack_model": pack, "sump.oil_mass": "30 kg"}
    t = [0.0, 40000.0]
    # 40 kW at 5 rad/s: 8 kN m
    res = cstsim.simulate(prescribed(t, 5.0, 8e3, 50e3, 40000.0, dt=1000.0), overrides=over)
    last = res.timeseries.iloc[-1]
    assert last["sump_temperature"] == pytest.approx(66.92, abs=5e-3)
    assert last["oil_inlet_temperature"] == pytest.approx(62.56, abs=5e-3)
    assert last["oil_outlet_temperature"] == pytest.approx(67.30, abs=5e-3)
    assert last["cooler_duty"] == pytest.approx(36770.0, abs=5.0)
    ss = rc.sump_steady_state(rc.with_options(example(**over)), 40e3)
    # the slowest node (the separators and discs, a few hundred s) has decayed by e^-100;
    # the solver's rtol 1e-6 on a 67 degC state leaves ~1e-4 K, and at steady state the
    # error does not accumulate: 1e-4 K
    assert last["sump_temperature"] == pytest.approx(ss["sump"], abs=1e-4)
    assert last["cooler_duty"] == pytest.approx(ss["cooler"], rel=1e-5)


def test_effectiveness_cap_binds_at_a_tiny_lube_flow():
    """At 0.01 L/min the stream, not h, sets the cooling: NTU ~ 5000, so every face gives
    its channel mdot_ch c_p (T_SD - T_in) and the oil leaves at the separator's
    temperature (C27, with c_p at the mean temperature so that H(T_out) = H(T_SD))."""
    over = {"thermal.pack_model": "lumped", "oil.lube_flow": "0.01 L/min"}
    res = cstsim.simulate(prescribed([0.0, 20.0], 1.0, 200.0, 10e3, 20.0), overrides=over)
    ts = res.timeseries.iloc[-1]
    t_sd, t_in = ts["disc_temperature"], ts["oil_inlet_temperature"]
    assert ts["channel_effectiveness"] == 1.0  # 1 - exp(-5000) rounds to 1
    # T_out = T_in + 2 dh / (c + sqrt(c^2 + 2 c' dh)) against H(T_SD) - H(T_in): rounding
    assert ts["oil_outlet_temperature"] == pytest.approx(t_sd, abs=1e-9)
    c_mean = 1940.0 + 3.6 * (0.5 * (t_sd + t_in) - 40.0)  # (C11) at the mean temperature
    cap = ts["lube_mass_flow"] * c_mean * (t_sd - t_in)  # over the 24 faces' channels
    assert ts["pack_heat_flow"] == pytest.approx(cap, rel=1e-12)
    # the uncapped h A dT on 24 faces would be hundreds of times more
    assert ts["pack_heat_flow"] < 24 * ts["htc"] * 0.271434 * (t_sd - t_in) / 100


def test_options_at_their_defaults_are_the_thesis_bit_for_bit():
    """Every cooling option given at its default value changes no bit of a thesis run."""
    defaults = {
        "thermal.cooled_faces": 1,
        "thermal.separator_heat_fraction": 1.0,
        "thermal.pack_model": "lumped",
        "thermal.effectiveness_limit": "auto",
        "oil.expansion_coefficient": 0.0,
        "cooler.coolant": "none",
        "thermal.pack_oil_volume": 0.0,
    }
    for scenario in ("thermal-step", "cst-start"):
        a = cstsim.simulate(scenario).outputs.rows
        b = cstsim.simulate(scenario, overrides=defaults).outputs.rows
        assert np.array_equal(a, b), scenario


# ---------------------------------------------------------------------------------------
# Duty
# ---------------------------------------------------------------------------------------


def small_duty_runner():
    over = {"sump.oil_mass": "60 kg"}
    scn, pset = prepare(prescribed(START_T, START_W, START_TAU, START_F, 40.5), None, over)
    return DutyRunner(scn, pset, rtol=1e-9), example(**over)


def test_duty_carries_every_state_as_the_reference():
    """Four starts every 300 s on a 60 kg sump: each start's peaks against the reference's
    one continuous run of the repeated drive (C47). Both at rtol 1e-9; the peaks are
    located on the reference's dense output to 1e-9 s, where T_SD is flat: 1e-4 K."""
    runner, cfg = small_duty_runner()
    duty = runner.duty(4, 300.0)
    _, reports = rc.duty(cfg, reference_start(), 300.0, 4, rtol=1e-9, method="LSODA")
    for got, want in zip(duty.starts, reports, strict=True):
        assert got.peak_separator_temperature == pytest.approx(
            want["peak_separator_temperature"], abs=1e-4
        )
        assert got.peak_sump_temperature == pytest.approx(want["peak_sump_temperature"], abs=1e-4)
        assert got.clutch_heat == pytest.approx(want["clutch_heat"], rel=1e-8)
    # the starts warm up: the fourth peaks above the first
    assert duty.starts[-1].peak_separator_temperature > duty.starts[0].peak_separator_temperature
    assert abs(duty.relative_heat_residual) < 1e-6


def test_periodic_steady_state_as_the_reference():
    """The fixed point of a start every 300 s against the reference's (C49): its peaks to
    the fixed points' tolerances (1e-4 K here, 1e-6 K in the reference) and the rtol 1e-9
    of both integrations."""
    runner, cfg = small_duty_runner()
    ps = periodic_steady_state(runner, 300.0)
    assert ps.residual < 1e-4
    x, run, _ = rc.periodic_steady_state(cfg, reference_start(), 300.0, rtol=1e-9, method="LSODA")
    want = rc.start_report(run, 0.0, 300.0)
    assert ps.report.peak_separator_temperature == pytest.approx(
        want["peak_separator_temperature"], abs=5e-4
    )
    assert ps.report.peak_sump_temperature == pytest.approx(want["peak_sump_temperature"], abs=5e-4)


def test_duty_of_ten_cst_starts_closes_its_energy():
    """Ten cst-starts on cst-example-cooled, a start every 360 s: the heat book of every
    start closes (C37) to the solver's 1e-6, and the starts warm up towards the periodic
    state (docs/cooling.md section 11: 128.95 degC first, 147.42 degC tenth in the
    one-way reference; the drag at the hotter oil takes some 60 kJ less heat per start
    here, hence 0.5 K)."""
    scn, pset = prepare("cst-start", "cst-example-cooled", None)
    duty = DutyRunner(scn, pset).duty(10, 360.0)
    assert abs(duty.relative_heat_residual) < 1e-6
    assert all(abs(s.heat_residual) < 1e-6 * s.clutch_heat for s in duty.starts)
    peaks = [s.peak_separator_temperature for s in duty.starts]
    assert all(b > a for a, b in zip(peaks, peaks[1:], strict=False))
    assert peaks[0] == pytest.approx(128.95, abs=0.1)
    assert peaks[-1] == pytest.approx(147.42, abs=0.5)


# ---------------------------------------------------------------------------------------
# Calibration and the command line
# ---------------------------------------------------------------------------------------


def test_fit_of_the_shipped_map():
    """docs/cooling.md 2.9: the shipped illustrative map with ivanovic2009's grooves is
    reproduced to RMS < 20 W/m^2K and < 5 %; the coefficients are the reference's fit
    (C_g = 0.721, C_r = 2.04, p_ref = 3.56 MPa) to the least-squares tolerances of both
    (xtol 1e-12 on the log-coefficients; 1e-5 allows for the two h_eff's rounding)."""
    from cstsim.analysis.htcfit import fit_htc_map

    fit = fit_htc_map("ivanovic2009-illustrative", "ivanovic2009")
    assert fit.rms < 20.0 and fit.rms_relative < 0.05
    cfg = rc.cooling_for_set("ivanovic2009", rc.IVANOVIC2009_GROOVES)
    table = rc.HtcTable(rc.DATA / "htc" / "ivanovic2009-illustrative.csv")
    ref = rc.fit_htc_map(cfg, table)
    for key, value in ref["coefficients"].items():
        assert fit.coefficients[key] == pytest.approx(value, rel=1e-5), key
    assert fit.rms == pytest.approx(ref["rms"], rel=1e-5)


def test_duty_and_fit_commands(tmp_path, capsys):
    from cstsim.cli import main

    out = tmp_path / "duty"
    example_file = str(ROOT / "examples" / "cst-duty.toml")
    assert main(["duty", example_file, "--starts", "2", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [s["index"] for s in summary["per_start"]] == [1, 2]
    assert summary["interval"] == 360.0  # the [duty] table's "6 min"
    assert (out / "duty.png").is_file() and (out / "duty_timeseries.csv").is_file()
    first = summary["per_start"][0]["peak_separator_temperature"]
    assert first == pytest.approx(128.95, abs=0.1)  # as test_cst_start_on_the_cooled_set
    toml = tmp_path / "fit.toml"
    assert main(["htc", "fit", "ivanovic2009-illustrative", "--out", str(toml)]) == 0
    text = toml.read_text()
    assert "groove_coefficient = 0.72" in text and "[thermal]" in text


def test_duty_limits_judge_each_start_and_exit_3(tmp_path, capsys):
    """--limit on a duty: every start judged on its own (its peak, and a channel's extreme
    over its own rows); a failing start makes the exit status 3."""
    from cstsim.cli import main
    from cstsim.files import read_table

    example_file = str(ROOT / "examples" / "cst-duty.toml")
    args = ["duty", example_file, "--starts", "2", "--no-plot"]
    # the first start peaks at 128.95 degC, the second hotter (the carried heat)
    keep = [*args, "--limit", "disc_temperature<=200degC", "--limit", "sump_temperature<=80degC"]
    assert main([*keep, "--out", str(tmp_path / "a")]) == 0
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["limits_passed"] is True
    assert [v["start"] for v in summary["limits"]] == [1, 1, 2, 2]
    sump = [v["value"] for v in summary["limits"] if v["name"] == "sump_temperature"]
    peaks = [s["peak_sump_temperature"] for s in summary["per_start"]]
    assert sump == pytest.approx(peaks, abs=0.5)  # the rows' 1 s grid against the peak
    assert main([*args, "--limit", "disc_temperature<=130degC", "--out", str(tmp_path / "b")]) == 3
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert [v["passed"] for v in summary["limits"]] == [True, False]
    assert "start 2: FAIL" in capsys.readouterr().out
    # the duty's time series names its units, as every table cstsim writes
    table = read_table(tmp_path / "b" / "duty_timeseries.csv")
    assert table.attrs["units"]["disc_temperature"] == "degC"


def test_allowed_starts_per_hour_as_the_reference():
    """docs/cooling.md section 11: 10.98 starts per hour for a 150 degC separator and an
    80 degC sump, the separator binding (sump 73.9 degC there). The reference is one-way:
    its drive, cst-start's mechanics with the oil at 40 degC, does not feel the hotter oil
    of a duty, whose lower viscosity lowers the open clutch's drag heat before the
    engagement (11.09 per hour in the core as shipped). With the drag held at its 40 degC
    value (Eq. 4.7: 83.245 N m s) the core's duty is the reference's. The reference
    bisects to 0.01 per hour, this search to 0.05: 0.06 apart at most."""
    from cstsim.analysis.duty import allowed_starts_per_hour

    scn, pset = prepare("cst-start", "cst-example-cooled", {"clutch.viscous_drag": 83.2447347})
    res = allowed_starts_per_hour(DutyRunner(scn, pset), 150.0, 80.0, n_tol=0.05)
    assert res.starts_per_hour == pytest.approx(10.98, abs=0.06)
    assert res.whole_starts == 10 and res.binding == "separator"
    assert res.state is not None and res.state.report.peak_sump_temperature is not None
    assert res.state.report.peak_sump_temperature == pytest.approx(73.9, abs=0.2)
    assert res.state.report.peak_separator_temperature <= 150.0


def test_cooling_on_an_elastic_belt_closes_its_balances():
    """cst-example-cooled's cooling on belt-3km's elastic belt (50 elements per strand): the
    pack's and the sump's temperatures are states of the drive, in the border of the
    belt's banded Jacobian. Laid out after the band they had no Jacobian rows (the
    iteration matrix was wrong for them) and the heat balance was off by 2.4e-4; both
    balances must close to the 1e-6 asked."""
    own = load_parameter_set("cst-example-cooled")
    # the values the cooled set gives itself, beyond its base cst-example, as written
    cooled = {k: own.text[k] for k, f in own.origin.items() if f == "cst-example-cooled.toml"}
    assert "sump.oil_mass" in cooled and "thermal.pack_model" in cooled
    res = cstsim.simulate(
        "belt-3km-start",
        params="belt-3km",
        overrides={**cooled, "belt.elements": 50},
    )
    assert abs(res.summary["thermal_balance"]["relative_residual"]) <= 1e-6
    assert abs(res.summary["energy"]["relative_residual"]) <= 1e-6
    assert abs(res.summary["belt"]["energy"]["relative_residual"]) <= 1e-6
    assert res.summary["cooling"]["peak_sump_temperature"] > 45.0  # the sump did heat


def test_duty_options_take_units_and_the_lining_line_names_its_limit(cli, tmp_path):
    """--interval and the limits take units as the [duty] table does; the lining line
    counts the time above thermal.separator_limit (150 degC), not the --separator-limit
    of the allowed-rate search, and says so."""
    from cstsim.cli.duty import quantity

    assert quantity("s")("6 min") == pytest.approx(360.0, rel=1e-15)
    assert quantity("degC")("300 K") == pytest.approx(26.85, rel=1e-12)
    assert quantity("degC")("150") == 150.0
    r = cli(
        *("duty", "--params", "cst-example-cooled", "--starts", "1", "--interval", "6 min"),
        *("--separator-limit", "125 degC", "--no-plot", "--out", str(tmp_path / "d")),
    )
    assert r.returncode == 0, r.stderr
    assert "every 360 s" in r.stdout
    # the start peaks at 128.96 degC: above 125, never above 150
    assert "0.0 s above thermal.separator_limit = 150 degC" in r.stdout
    bad = cli("duty", "--interval", "6 apples", "--starts", "1")
    assert bad.returncode != 0 and "6 apples" in bad.stderr


@pytest.mark.parametrize(
    "option, said",
    [
        ("--interval=-300", "--interval: must be a time > 0"),
        ("--interval=0", "--interval: must be a time > 0"),
        ("--interval=1e9", "rows; the limit is"),
        ("--separator-limit=-300", "above absolute zero"),
        ("--starts=0", "--starts: must be a whole number >= 1 (got 0)"),
    ],
)
def test_duty_options_out_of_range_are_refused_not_crashed(cli, tmp_path, option, said):
    """A negative interval had ended in numpy's 'negative dimensions' traceback, a huge
    one in a 395 GiB allocation; both are refused as the [duty] table's are, and so is
    no start at all (which had been said as a zero duration)."""
    r = cli("duty", "--starts", "2", option, "--no-plot", "--out", str(tmp_path / "d"))
    assert r.returncode == 2 and said in r.stderr and "Traceback" not in r.stderr, r.stderr
