"""Conservation laws, constraints and closed forms that every run must satisfy."""

import math

import numpy as np
import pytest

import cstsim
from cstsim.analysis.validation import thermal_step_closed_form
from cstsim.core import effective_radius

SCENARIOS = ["thermal-step", "torque-step", "gear-ramp", "cst-start"]
GEARBOX = ["gear-ramp", "cst-start"]
RPM = 2 * math.pi / 60


@pytest.fixture(scope="module")
def runs():
    return {name: cstsim.simulate(name, output_interval=0.01) for name in SCENARIOS}


def trapezoid(t, p):
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))


@pytest.mark.parametrize("name", GEARBOX)
def test_energy_balance(runs, name):
    # the requirement at the default tolerance
    e = runs[name].summary["energy"]
    assert abs(e["relative_residual"]) <= 1e-6, e
    # the same balance from the timeseries alone: the powers at the sun, the carrier and
    # the clutch integrated by trapezoid on the 10 ms grid, against the change of the
    # kinetic energy of the speeds (a function of the state, not an integral)
    df = runs[name].timeseries
    t = df["time"].to_numpy()
    w_in = trapezoid(t, -(df["tau_sun"] * df["omega_sun"]).to_numpy())
    w_load = trapezoid(t, -(df["tau_load"] * df["omega_carrier"]).to_numpy())
    q = trapezoid(t, df["clutch_power"].to_numpy())
    dke = float(df["kinetic_energy"].iloc[-1] - df["kinetic_energy"].iloc[0])
    # the trapezoid's O(dt^2) error and O(dt * jump) at the events: below 1e-4 (as for the
    # clutch heat below)
    assert w_in == pytest.approx(e["input_work"], rel=1e-4)
    assert w_load == pytest.approx(e["load_work"], rel=1e-4)
    assert dke == pytest.approx(e["kinetic_energy_change"], rel=1e-9, abs=1e-9 * abs(w_in))
    scale = max(abs(w_in), abs(w_load), abs(q), abs(dke))
    assert abs(w_in - w_load - q - dke) <= 1e-4 * scale


@pytest.mark.parametrize("name", SCENARIOS)
def test_heat_balance(runs, name):
    # generated = stored in the separators + carried away by the oil (Eq. 4.13 summed)
    th = runs[name].summary["thermal_balance"]
    assert abs(th["relative_residual"]) <= 1e-6, th


@pytest.mark.parametrize("name", SCENARIOS)
def test_clutch_heat_is_the_integral_of_clutch_power(runs, name):
    df = runs[name].timeseries
    t, p = df["time"].to_numpy(), df["clutch_power"].to_numpy()
    trapz = trapezoid(t, p)
    # trapezoid on a 10 ms grid: O(dt^2) error plus O(dt * jump) at the few events
    # where clutch_power has a corner or a jump (slip step, breakaway, lockup):
    # below 1e-4 of the total for these runs
    assert trapz == pytest.approx(runs[name].summary["clutch_heat"], rel=1e-4)
    assert df["clutch_heat"].iloc[-1] == pytest.approx(runs[name].summary["clutch_heat"])


@pytest.mark.parametrize("name", GEARBOX)
def test_kinematic_constraint_along_the_run(runs, name):
    df = runs[name].timeseries
    alpha = 24 / 96
    resid = df["omega_carrier"] * (1 + alpha) - alpha * df["omega_sun"] - df["omega_ring"]
    # Eq. 3.1 on every output row, relative to the sun speed (the 1e-9)
    assert np.max(np.abs(resid)) <= 1e-9 * np.max(np.abs(df["omega_sun"]))


@pytest.mark.parametrize(
    ("name", "t"), [("gear-ramp", 10.0), ("gear-ramp", 59.0), ("cst-start", 299.0)]
)
def test_steady_torque_ratios_eqs_318_319(runs, name, t):
    df = runs[name].timeseries
    row = df.iloc[int(np.argmin(np.abs(df["time"] - t)))]
    r_s, r_r = 0.12, 0.48
    # before the ramp and long after lockup all accelerations vanish; what is left
    # is the solver's tolerance on the states (rtol 1e-6)
    assert row["tau_sun"] / row["tau_load"] == pytest.approx(1 / (1 + r_r / r_s), rel=1e-5)
    assert row["tau_clutch"] / row["tau_load"] == pytest.approx(1 / (1 + r_s / r_r), rel=1e-5)


@pytest.mark.parametrize(("rtol", "tol"), [(1e-6, 1e-3), (1e-9, 1e-6)])
def test_constant_htc_thermal_step_matches_closed_form(rtol, tol):
    r = cstsim.simulate("thermal-step", overrides={"thermal.htc": 375}, rtol=rtol)
    df = r.timeseries[r.timeseries["time"] <= 120.0]
    expected = thermal_step_closed_form(df["time"].to_numpy(), 375.0)
    # local errors are held to rtol on a 100 K scale, i.e. 1e-4 K at rtol 1e-6; the
    # tolerance leaves a factor 10 for accumulation over 120 s (and 1e3 at rtol 1e-9)
    assert np.max(np.abs(df["disc_temperature"].to_numpy() - expected)) <= tol


def test_torque_step_torque_follows_friction_law():
    df = cstsim.simulate("torque-step").timeseries
    re = effective_radius(0.0628, 0.0318)
    mu = -1.35e-4 * df["disc_temperature"] + 0.12
    # Eq. 4.4 with the Coulomb (stick-slip) sign: exact up to rounding
    np.testing.assert_allclose(df["tau_clutch"], mu * 12e3 * re * 2, rtol=1e-12)


def test_fixed_step_mode_agrees_with_adaptive():
    a = cstsim.simulate("gear-ramp").summary
    b = cstsim.simulate("gear-ramp", fixed_step=1e-3).summary
    assert b["solver"]["method"].startswith("fixed-step")
    assert b["solver"]["rejected_steps"] == 0
    # 1 ms steps of an order-4 method on a system with ~0.3 s time constants: the
    # differences are far below the adaptive run's own tolerance
    assert b["lockup_time"] == pytest.approx(a["lockup_time"], abs=1e-4)
    assert b["clutch_heat"] == pytest.approx(a["clutch_heat"], rel=1e-5)
    assert b["peak_disc_temperature"] == pytest.approx(a["peak_disc_temperature"], abs=1e-4)


def test_overflow_stops_with_a_message_naming_time_and_state():
    # a clutch torque of 1e306 N*m used to run until the state overflowed (a message
    # naming the time and the state); it is beyond physical plausibility, and refused
    # before the run starts, naming the input
    with pytest.raises(cstsim.ParameterError, match=r"clutch_torque.*beyond physical plaus"):
        cstsim.simulate("thermal-step", overrides={"scenario.inputs.clutch_torque": 1e306})


def test_overflow_on_the_command_line_exits_2(cli, tmp_path):
    res = cli(
        "run",
        "thermal-step",
        "--set",
        "scenario.inputs.clutch_torque=1e306",
        "--out",
        str(tmp_path / "o"),
    )
    assert res.returncode == 2
    assert "plausibility" in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not (tmp_path / "o").exists()


def test_breakpoint_right_after_an_event_is_not_lost():
    # at rtol 1e-10 the gear-ramp lockup is located within 1e-11 s of the ramp end at
    # 40 s; the ramp's end must still be stepped to, so the reference never goes negative
    r = cstsim.simulate("gear-ramp", rtol=1e-10, output_interval=0.01)
    df = r.timeseries
    assert df["ring_speed_reference"].min() >= 0.0
    assert (df[df["time"] >= 40.0]["ring_speed_reference"] == 0.0).all()


def test_outputs_at_a_switch_time_show_the_state_after_it():
    # thermal-step switches the slip from 25 to 10 rpm at exactly 120 s, an output time
    df = cstsim.simulate("thermal-step").timeseries
    row = df[df["time"] == 120.0].iloc[0]
    assert row["omega_ring"] == pytest.approx(10 * RPM)
