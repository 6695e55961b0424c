"""Replay of plant logs and identification of parameters (thesis Ch. 7)."""

import json
import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

import cstsim
from cstsim.analysis import fit as F
from cstsim.analysis import replay as R
from cstsim.core import CoreModel
from cstsim.errors import CstError
from cstsim.files import builtin_path
from cstsim.io.logs import LogFormatError, load_map, read_log
from cstsim.io.synthlog import NOMINALS, Plant, write_site_log
from cstsim.model import simulation
from cstsim.model.params import load_parameter_set
from cstsim.model.units import RPM_PER_RAD_S

SHIPPED = builtin_path("logs", "site-log-synthetic", ".csv").parent
FREE = ["clutch.return_spring_force", "clutch.friction_offset", "thermal.htc_scale"]


def truth_vector(truth):
    return np.array(
        [
            truth["return_spring_force_effective"],
            truth["plant"]["clutch.friction_offset"],
            truth["plant"]["thermal.htc_scale"],
        ]
    )


def replay_of(paths, **kw):
    return R.replay(read_log(paths["log"], load_map(paths["map"])), "cst-example", **kw)


OUT_NOMINAL_RPM = NOMINALS["output_speed"] * RPM_PER_RAD_S  # 1.0 in the shipped log's n_out


def shipped_variant(tmp_path, name, edit):
    """The shipped synthetic log, edited, with its map next to it (paths as replay_of takes).

    ``edit(rows)`` changes the rows in place: rows[i] is the sample at t = i s, as
    [time_s, P_in, n_motor, n_out, p_clutch, T_oil] strings (normalised values)."""
    lines = (SHIPPED / "site-log-synthetic.csv").read_text().splitlines()
    rows = [ln.split(",") for ln in lines[2:]]
    edit(rows)
    paths = {"log": tmp_path / f"{name}.csv", "map": tmp_path / f"{name}.map.toml"}
    paths["log"].write_text("\n".join([lines[1]] + [",".join(r) for r in rows]) + "\n")
    paths["map"].write_text((SHIPPED / "site-log-synthetic.map.toml").read_text())
    return paths


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    paths = write_site_log(tmp_path_factory.mktemp("clean"), seed=1, noise=False)
    return paths, json.loads(paths["truth"].read_text()), replay_of(paths)


def test_replay_gives_back_a_cstsim_run(tmp_path):
    # a dense (10 Hz), noise-free log of the default start, in SI units
    run = cstsim.simulate("cst-start", output_interval=0.1)
    df = run.timeseries
    log = pd.DataFrame(
        {
            "t": df["time"],
            "P": df["tau_motor"] * df["omega_motor"],
            "n_m": df["omega_motor"],
            "n_o": -df["omega_carrier"],
            "p": df["pressure"],
        }
    )
    log.to_csv(tmp_path / "run.csv", index=False, float_format="%.12g")
    (tmp_path / "run.map.toml").write_text(
        '[log]\ntime = "t"\ninput_power = { column = "P", unit = "W" }\n'
        'motor_speed = { column = "n_m", unit = "rad/s" }\n'
        'output_speed = { column = "n_o", unit = "rad/s" }\n'
        'clutch_pressure = { column = "p", unit = "Pa" }\n'
    )
    pset = load_parameter_set("cst-example")
    # the run has no motor loss: its idle torque is the open clutch's drag alone
    opts = R.ReplayOptions(tau_comp=R.viscous_input_torque(pset))
    rep = R.replay(read_log(tmp_path / "run.csv", load_map(tmp_path / "run.map.toml")), pset, opts)
    heat = rep.signals["model_clutch_heat"].iloc[-1]
    # the tolerances: 0.5 % of the heat, 0.5 K of the peak (observed: see below)
    assert heat == pytest.approx(run.summary["clutch_heat"], rel=5e-3)
    peak = rep.signals["model_disc_temperature"].max()
    assert peak == pytest.approx(run.summary["peak_disc_temperature"], abs=0.5)
    assert len(rep.engagements) == 1
    e = rep.engagements[0]
    # the engagement starts at the fill (1 s), with 1 s of idle running before it in the
    # log; within two samples (0.1 s each) of the valve's step (observed 1.1 s)
    fill = pset.resolved()["controller.fill_time"]
    assert e["start"] == pytest.approx(fill, abs=0.2)
    # lockup as the replay defines it: the ring below 2 % of its free speed, which this
    # run's 60 s ramp reaches ~1.2 s before the clutch sticks; within one sample
    t = df["time"].to_numpy()
    ring = df["omega_ring"].to_numpy()
    below = t[(np.abs(ring) < 0.02 * np.abs(ring[0])) & (t > fill)][0]
    assert below < run.summary["lockup_time"]
    assert e["lockup"] == pytest.approx(below, abs=0.11)
    # the heat of the engagement (start to lockup), by the model and by the input power,
    # against the run's: the same 0.5 % (observed 0.004 % and 0.03 %)
    q = df["clutch_heat"].to_numpy()
    true_heat = np.interp(e["lockup"], t, q) - np.interp(e["start"], t, q)
    assert e["heat_model"] == pytest.approx(true_heat, rel=5e-3)
    assert e["heat_static"] == pytest.approx(true_heat, rel=5e-3)
    # the run's own engagement, from the valve's step to the ring's 2 %: within the sum of
    # the start's and the lockup's tolerances above
    assert e["duration"] == pytest.approx(below - fill, abs=0.31)
    assert e["end"] == e["lockup"]
    assert rep.warnings == []
    # without the idle torque given, the 1 s of idle running before the fill is too short
    # to measure it: refused, with the way out
    with pytest.raises(LogFormatError, match=r"no idle running before it.*tau_comp"):
        R.replay(read_log(tmp_path / "run.csv", load_map(tmp_path / "run.map.toml")), pset)


def test_processing_chain_on_a_clean_site_log(clean):
    paths, truth, rep = clean
    assert len(rep.engagements) == 2
    for e, tr in zip(rep.engagements, truth["engagements"], strict=True):
        # 1 s samples: start and lockup within a sample of the truth
        assert e["start"] == pytest.approx(tr["fill"], abs=1.01)
        assert e["lockup"] == pytest.approx(tr["lockup"], abs=1.01)
        # Eqs. 7.3-7.5 on the input power give back the true heat of the engagement to
        # the trapezoid error of 1 s samples and the neglected accelerations (< 1 %)
        assert e["heat_static"] == pytest.approx(tr["clutch_heat"], rel=1e-2)
        # the idle bias is the motor's idle loss (12 kW) at the motor speed
        assert e["idle_bias"] == pytest.approx(12e3 / (1490 * math.pi / 30), rel=1e-3)
    # with the plant's own values, the model's heat is the true heat too
    plant = {
        k: truth["plant"][k]
        for k in ("clutch.return_spring_force", "clutch.friction_offset", "thermal.htc_scale")
    }
    rep_true = replay_of(paths, overrides=plant)
    for e, tr in zip(rep_true.engagements, truth["engagements"], strict=True):
        assert e["heat_model"] == pytest.approx(tr["clutch_heat"], rel=1e-2)
        assert e["peak_disc_temperature"] == pytest.approx(tr["peak_disc_temperature"], abs=1.0)


def test_smooth_derivative_is_quieter(tmp_path):
    paths = write_site_log(tmp_path, seed=3)
    idle = slice(10, 280)  # before the first start: the true ring acceleration is zero
    a = replay_of(paths).signals["ring_acceleration"][idle]
    smooth = R.ReplayOptions(derivative="smooth")
    b = replay_of(paths, options=smooth).signals["ring_acceleration"][idle]
    # a 9-point quadratic Savitzky-Golay derivative has ~1/8 of the forward difference's
    # noise gain; 1/3 leaves room for the quantisation steps
    assert b.std() < a.std() / 3


def test_fit_recovers_the_plant_without_noise(clean):
    _, truth, rep = clean
    res = F.fit(rep, FREE)
    # the 1 %; observed 0.2 % (F_spring), 0.1 % (C2), 0.3 % (HTC scale), the
    # bias of reading 1 s samples
    np.testing.assert_allclose(res.estimates, truth_vector(truth), rtol=1e-2)
    assert res.correlation.shape == (3, 3)


def test_fit_intervals_cover_the_truth_with_noise(tmp_path):
    hits = np.zeros(3)
    n = 20
    for seed in range(n):
        paths = write_site_log(tmp_path / str(seed), seed=500 + seed)
        truth = json.loads(paths["truth"].read_text())
        res = F.fit(replay_of(paths), FREE)
        t = truth_vector(truth)
        hits += (res.ci_low <= t) & (t <= res.ci_high)
    coverage = hits / n
    print(
        f"\n95 % interval coverage over {n} seeds: "
        + ", ".join(f"{k.split('.')[-1]} {c:.0%}" for k, c in zip(FREE, coverage, strict=True))
    )
    # a 95 % interval covers 16 or fewer of 20 times with probability 1.6 % (binomial)
    assert np.all(hits >= 16), coverage


def test_onset_fit_of_the_spring(clean):
    _, truth, rep = clean
    est = F.fit_spring_onset(rep)
    # the thesis's method reads the spring from the timing alone, with the nominal C2
    # (4 % off the plant's): observed 1.5 % off the true 18 kN
    assert est["estimate"] == pytest.approx(truth["plant"]["clutch.return_spring_force"], rel=0.03)
    assert est["onset_model"] == pytest.approx(est["onset_measured"], abs=1e-3)


def test_fit_refuses_unidentifiable_parameters(clean):
    _, _, rep = clean
    # the separator heat capacity and density enter only as their product
    with pytest.raises(F.FitError, match="cannot be told apart|not identifiable"):
        F.fit(rep, ["thermal.separator_heat_capacity", "thermal.separator_density"])


def test_fit_refuses_a_parameter_without_effect(clean):
    _, _, rep = clean
    # gamma (slip smoothing) does not enter the pressure-driven clutch torque on a measured
    # slip: its Jacobian column is zero, the condition number infinite
    with pytest.raises(F.FitError) as info:
        F.fit(rep, ["gamma"])
    text = str(info.value)
    assert "condition number inf" in text
    assert "clutch.slip_smoothing has no effect on the residual" in text


def test_fit_bounds_and_start_take_aliases(clean):
    _, _, rep = clean
    # alone, with the nominal C2, the spring comes out near 21 kN: a bound at 16 kN holds it
    res = F.fit(rep, ["F_spring"], bounds={"F_spring": (1e4, 1.6e4)})
    assert res.estimates[0] == pytest.approx(1.6e4, rel=1e-6)
    assert res.at_bound == [True]
    assert "at a bound: clutch.return_spring_force" in res.notes[0]
    dotted = F.fit(rep, ["F_spring"], bounds={"clutch.return_spring_force": (1e4, 1.6e4)})
    assert dotted.estimates[0] == pytest.approx(res.estimates[0], rel=1e-9)
    # every parameter on a bound says so next to its interval in fitted.toml
    line = next(
        ln
        for ln in F.fitted_toml(rep, res.values(), res).splitlines()
        if ln.startswith("return_spring_force")
    )
    assert "95 % interval" in line and "at a bound" in line
    # a start value is where the fit starts: from either side of the optimum (near 21 kN)
    # it ends at the same estimate, and a start outside the bounds is refused
    low = F.fit(rep, ["F_spring"], start={"F_spring": 1.2e4})
    high = F.fit(rep, ["F_spring"], start={"F_spring": 3e4})
    assert low.start[0] == 1.2e4 and high.start[0] == 3e4
    assert low.estimates[0] == pytest.approx(high.estimates[0], rel=1e-4)
    assert low.estimates[0] == pytest.approx(2.1e4, rel=0.05)
    with pytest.raises(CstError, match="start values lie outside the bounds"):
        F.fit(rep, ["F_spring"], bounds={"F_spring": (1e4, 1.6e4)}, start={"F_spring": 2e4})
    with pytest.raises(CstError, match="bounds 'F_sprng': not a parameter or alias"):
        F.fit(rep, ["F_spring"], bounds={"F_sprng": (1e4, 2e4)})
    with pytest.raises(CstError, match="bounds 'C2': not one of the free parameters"):
        F.fit(rep, ["F_spring"], bounds={"C2": (0.1, 0.2)})
    with pytest.raises(CstError, match="start 'htc_scale': not one of the free"):
        F.fit(rep, "F_spring", start={"htc_scale": 1.0})


def test_fit_takes_a_comma_separated_string(clean):
    _, _, rep = clean
    res = F.fit(rep, "F_spring, C2")
    assert res.names == ["clutch.return_spring_force", "clutch.friction_offset"]
    listed = F.fit(rep, ["F_spring", "C2"])
    np.testing.assert_allclose(res.estimates, listed.estimates, rtol=1e-12)
    # errors in the API's words, not the command line's
    with pytest.raises(CstError) as info:
        F.fit(rep, ["F_sprng"])
    assert str(info.value).startswith("free parameter 'F_sprng': not a parameter or alias")
    with pytest.raises(TypeError):
        F.fit(rep, [1, 2])


def test_default_bounds_of_temperatures_are_absolute():
    # a share of the value in degC would give 4..76 degC at 40 degC and -1..1 at 0 degC
    for start in (40.0, 0.0):
        lo, hi = F._bounds(["thermal.ambient_temperature"], np.array([start]), None)
        assert (lo[0], hi[0]) == (start - 50.0, start + 50.0)
    lo, hi = F._bounds(["thermal.initial_temperature"], np.array([-250.0]), None)
    assert lo[0] == -273.15


def test_replay_takes_a_path_and_refuses_other_things():
    rep = R.replay(SHIPPED / "site-log-synthetic.csv")  # its map is next to it
    assert len(rep.engagements) == 2
    with pytest.raises(TypeError, match="takes a Log"):
        R.replay(1621)


def test_output_speed_glitches_are_refused(tmp_path):
    # -30 rpm for 6 samples in the first engagement: a sign glitch
    def negative(rows):
        for r in rows[310:316]:
            r[3] = f"{-30 / OUT_NOMINAL_RPM:.4f}"

    with pytest.raises(LogFormatError, match=r"output_speed \(column 'n_out'\) goes down to"):
        replay_of(shipped_variant(tmp_path, "negative", negative))

    # 940 rpm (10 x the full output speed) for 3 samples: more than the gear ratio allows
    # from the motor speed with the ring held (the ring would turn backwards)
    def spike(rows):
        for r in rows[310:313]:
            r[3] = f"{940 / OUT_NOMINAL_RPM:.4f}"

    with pytest.raises(LogFormatError) as info:
        replay_of(shipped_variant(tmp_path, "spike", spike))
    text = str(info.value)
    assert "faster than the gear allows from the motor speed at 3 sample(s) (t = 310-312 s)" in text
    assert "ring would turn backwards" in text


def test_short_idle_window_and_rises_of_a_locked_clutch_are_warned(tmp_path):
    def late(rows):  # the log starts 16 s before the first fill (t = 295 s)
        del rows[:279]

    rep = replay_of(shipped_variant(tmp_path, "late", late))
    assert rep.engagements[0]["idle_window"] == [279.0, 294.0]
    assert rep.warnings == [
        "engagement 1: the idle torque is measured over 15.0 s (279.0 to 294.0 s), not the "
        "30 s asked: the log starts at 279.0 s"
    ]

    def dip(rows):  # the pressure drops for 3 s while the clutch is locked (t = 360-700 s)
        for r in rows[500:503]:
            r[4] = "0.0030"

    rep = replay_of(shipped_variant(tmp_path, "dip", dip))
    assert [e["index"] for e in rep.engagements] == [1, 2]
    assert rep.engagements[0]["release"] == 500.0
    assert rep.engagements[1]["start"] == pytest.approx(956.0, abs=1.01)
    assert any("left out a pressure rise at t = 503.0 s" in w for w in rep.warnings)
    # the ring stays locked after the dip: no slip, no heat from its measured noise
    sig = rep.signals
    assert sig["locked"][(sig["time"] >= 503) & (sig["time"] < 700)].all()


def test_summary_json_has_null_for_nan(clean, tmp_path):
    _, _, rep = clean
    engagements = [dict(e) for e in rep.engagements]
    engagements[0]["heat_ratio"] = math.nan  # as for an engagement without static heat
    R.save(replace(rep, engagements=engagements), tmp_path)

    def refuse(constant):
        raise ValueError(f"bare {constant} in summary.json")

    summary = json.loads((tmp_path / "summary.json").read_text(), parse_constant=refuse)
    assert summary["engagements"][0]["heat_ratio"] is None


def test_shipped_log_is_reproducible(tmp_path):
    paths = write_site_log(tmp_path, name="site-log-synthetic", seed=2015)
    assert paths["log"].read_text() == (SHIPPED / "site-log-synthetic.csv").read_text()
    assert (SHIPPED / "site-log-synthetic.csv").read_text().startswith("# SYNTHETIC")
    assert json.loads((SHIPPED / "site-log-synthetic.truth.json").read_text())["synthetic"]


def test_cli_replay_and_fit_round_trip(cli, tmp_path):
    res = cli("replay", "site-log-synthetic", "--out", str(tmp_path / "r"))
    assert res.returncode == 0, res.stderr
    assert "engagement 2" in res.stdout
    for name in ("derived.csv", "summary.json", "overview.png", "engagement1.png"):
        assert (tmp_path / "r" / name).stat().st_size > 0
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert {
        "heat_static",
        "heat_model",
        "peak_disc_temperature",
        "duration",
        "power_overshoot",
        "onset_difference",
    } <= set(summary["engagements"][0])
    res = cli(
        "fit", "site-log-synthetic", "--free", "F_spring,C2,htc_scale", "--out", str(tmp_path / "f")
    )
    assert res.returncode == 0, res.stderr
    fitted = tmp_path / "f" / "fitted.toml"
    assert "95 % interval" in fitted.read_text()
    res = cli(
        "run",
        "--params",
        str(fitted),
        "--duration",
        "20",
        "--no-plot",
        "--out",
        str(tmp_path / "run"),
    )
    assert res.returncode == 0, res.stderr


BAD = {
    "missing column": ("time_s,P_in,n_motor,n_out\n0,0.03,1,0\n1,0.03,1,0\n", "p_clutch"),
    "empty": ("", "empty"),
    "backwards time": (
        "time_s,P_in,n_motor,n_out,p_clutch,T_oil\n0,0.03,1,0,0,40\n"
        "2,0.03,1,0,0,40\n1,0.03,1,0,0,40\n",
        "backwards",
    ),
    "no engagement": (
        "time_s,P_in,n_motor,n_out,p_clutch,T_oil\n"
        + "".join(
            f"{i},{0.03 + 0.001 * (i % 3)},{1 + 0.0005 * (i % 2)},{0.0003 * (i % 4)},"
            f"{0.001 * (i % 2)},40\n"
            for i in range(50)
        ),
        "no engagement",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_logs_exit_2_without_outputs(cli, tmp_path, case):
    text, message = BAD[case]
    (tmp_path / "bad.csv").write_text(text)
    (tmp_path / "bad.map.toml").write_text((SHIPPED / "site-log-synthetic.map.toml").read_text())
    res = cli("replay", str(tmp_path / "bad.csv"), "--out", str(tmp_path / "out"))
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr
    assert message in res.stderr.lower()
    assert not (tmp_path / "out").exists()


def test_cli_fit_reports_repairs_and_warnings_as_replay_does(cli, tmp_path):
    def late_and_repeated(rows):
        del rows[:279]  # 16 s of idle before the first fill: a warning
        rows.insert(100, list(rows[100]))  # t = 379 s twice: a repair

    log = shipped_variant(tmp_path, "plc", late_and_repeated)["log"]
    rep = cli("replay", str(log), "--out", str(tmp_path / "r"))
    fit = cli("fit", str(log), "--free", "F_spring", "--out", str(tmp_path / "f"))
    assert rep.returncode == 0 and fit.returncode == 0, rep.stderr + fit.stderr
    replay_summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    fit_summary = json.loads((tmp_path / "f" / "summary.json").read_text())
    for key, label in (("repairs", "repaired"), ("notes", "note"), ("warnings", "warning")):
        assert fit_summary[key] == replay_summary[key], key
        for line in replay_summary[key]:
            assert f"  {label}: {line}\n" in rep.stdout
            assert f"  {label}: {line}\n" in fit.stdout
    assert any("repeating the time" in r for r in fit_summary["repairs"])
    assert any("idle torque is measured over" in w for w in fit_summary["warnings"])
    assert fit_summary["fit_notes"] == []


def test_cli_missing_log_is_named(cli, tmp_path):
    res = cli("replay", str(tmp_path / "nonexist.csv"), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "nonexist.csv: no such file" in res.stderr
    assert "no column map" not in res.stderr


def test_bad_units_and_nan_bursts(cli, tmp_path):
    lines = (SHIPPED / "site-log-synthetic.csv").read_text().splitlines()
    rows = [ln.split(",") for ln in lines[2:]]
    for r in rows[400:460]:  # a minute of lost pressure readings inside an engagement
        r[4] = "nan"
    (tmp_path / "nan.csv").write_text("\n".join([lines[1]] + [",".join(r) for r in rows]) + "\n")
    (tmp_path / "nan.map.toml").write_text((SHIPPED / "site-log-synthetic.map.toml").read_text())
    res = cli("replay", str(tmp_path / "nan.csv"), "--out", str(tmp_path / "o1"))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "p_clutch" in res.stderr
    bad_map = (
        (SHIPPED / "site-log-synthetic.map.toml")
        .read_text()
        .replace('nominal = "6900000 Pa"', 'unit = "rpm"')
    )
    (tmp_path / "units.map.toml").write_text(bad_map)
    res = cli(
        "replay",
        str(SHIPPED / "site-log-synthetic.csv"),
        "--map",
        str(tmp_path / "units.map.toml"),
        "--out",
        str(tmp_path / "o2"),
    )
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "clutch_pressure" in res.stderr
    assert not (tmp_path / "o1").exists() and not (tmp_path / "o2").exists()


def test_cli_column_options_instead_of_a_map(cli, tmp_path):
    res = cli(
        "replay",
        str(SHIPPED / "site-log-synthetic.csv"),
        "--time",
        "time_s:s",
        "--input-power",
        "P_in:nominal=800 kW",
        "--motor-speed",
        "n_motor:nominal=1490 rpm",
        "--output-speed",
        f"n_out:nominal={NOMINALS['output_speed']:.10g} rad/s",
        "--clutch-pressure",
        "p_clutch:nominal=69 bar",
        "--out",
        str(tmp_path / "r"),
    )
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert len(summary["engagements"]) == 2
    res = cli(
        "replay",
        str(SHIPPED / "site-log-synthetic.csv"),
        "--time",
        "time_s:s",
        "--out",
        str(tmp_path / "r2"),
    )
    assert res.returncode == 2 and "Traceback" not in res.stderr


def test_fitted_toml_names_its_base_from_anywhere(tmp_path, monkeypatch):
    log = read_log(SHIPPED / "site-log-synthetic.csv")
    # a built-in set by name
    text = F.fitted_toml(R.replay(log, "cst-example"), {"clutch.return_spring_force": 2e4}, None)
    assert 'base = "cst-example"' in text
    # a set of one's own, given by a relative path: by its absolute path, so that the
    # fitted file loads from another directory (it used to say base = "my")
    (tmp_path / "my.toml").write_text('[set]\nbase = "cst-example"\n[thermal]\nhtc_scale = 0.9\n')
    monkeypatch.chdir(tmp_path)
    rep = R.replay(log, "my.toml")
    fitted = tmp_path / "out" / "fitted.toml"
    fitted.parent.mkdir()
    fitted.write_text(F.fitted_toml(rep, {"clutch.return_spring_force": 2e4}, None))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    pset = load_parameter_set(fitted)
    assert pset.values["thermal.htc_scale"] == 0.9
    assert pset.values["clutch.return_spring_force"] == 2e4


def test_the_replay_scenario_runs_again_as_the_replay_ran_it(clean):
    _, _, rep = clean
    # the measured pressure drives the clutch without a valve lag: the scenario says so,
    # so a plain re-run of it (as the fit, batches and studies make) is the replay's run
    again = cstsim.simulate(rep.model.scenario, rep.params, rtol=1e-6)
    np.testing.assert_array_equal(
        again.timeseries["tau_clutch"].to_numpy(), rep.model.timeseries["tau_clutch"].to_numpy()
    )
    # and the fit's model, built once and re-run, gives back the replay's columns at the
    # replay's values (the same solver tolerance)
    runs = F.ModelRuns(rep)
    np.testing.assert_array_equal(
        F.model_torque(rep, {}, runs), rep.signals["model_tau_clutch"].to_numpy()
    )
    f = rep.params.resolved()["clutch.return_spring_force"]
    np.testing.assert_array_equal(
        F.model_torque(rep, {"clutch.return_spring_force": f}, runs),
        rep.signals["model_tau_clutch"].to_numpy(),
    )


def test_the_replay_samples_one_run_in_pieces_bit_for_bit(monkeypatch):
    # the replay and the fit sample the model's run in pieces of PIECE_ROWS rows (a long
    # log's run then holds a piece of its rows at a time); pieces of 7 rows on the
    # shipped log (1621 samples: some 230 pieces) give np.interp of one run's rows
    monkeypatch.setattr(simulation, "PIECE_ROWS", 7)
    rep = R.replay(SHIPPED / "site-log-synthetic.csv")
    whole = rep.model.timeseries  # simulate(): one cst_run
    t = rep.column("time")
    for c in R.MODEL_COLUMNS:
        np.testing.assert_array_equal(
            rep.column(f"model_{c}"), np.interp(t - t[0], whole["time"], whole[c])
        )
    # the table, made whole, and its columns made one by one are the same numbers
    assert rep.signals.shape == (len(t), 25)
    for name in rep.signals.columns:
        np.testing.assert_array_equal(rep.signals[name].to_numpy(), rep.column(name))


def test_a_fit_of_the_first_engagement_runs_the_model_only_that_far(monkeypatch):
    # the fit's model runs stop with the first piece past the last sample fitted: the
    # same numbers there as a run to the end, NaN after it, and the same estimates
    rep = R.replay(SHIPPED / "site-log-synthetic.csv")
    whole = F.fit(rep, ["F_spring"], engagements=[1])  # 1621 rows: one piece, to the end
    monkeypatch.setattr(simulation, "PIECE_ROWS", 7)
    end = rep.engagements[0]["end"]
    cut = F.ModelRuns(rep, until=end).run({}, "tau_clutch")[0]
    full = rep.column("model_tau_clutch")
    t = rep.column("time")
    reached = ~np.isnan(cut)
    assert reached[t <= end].all() and not reached[-1]
    np.testing.assert_array_equal(cut[reached], full[reached])
    part = F.fit(rep, ["F_spring"], engagements=[1])  # in pieces of 7 rows, stopped early
    np.testing.assert_array_equal(part.estimates, whole.estimates)
    np.testing.assert_array_equal(part.stderr, whole.stderr)


def test_the_residuals_figure_shows_the_first_engagements_only(clean, monkeypatch):
    # one column per engagement fitted: a long log's hundreds took the figure most of an
    # hour; it shows the first RESIDUAL_COLUMNS (here 1 of the 2) and says so
    from cstsim.model.figures import plt

    _, _, rep = clean
    fitted = F.fit(rep, ["F_spring"])
    monkeypatch.setattr(F, "RESIDUAL_COLUMNS", 1)
    fig = F.residuals_figure(rep, fitted)
    try:
        assert len(fig.axes) == 2  # the model and the residuals of engagement 1
        assert "first 1 of the 2 engagements fitted" in fig._suptitle.get_text()
    finally:
        plt.close(fig)


def test_a_piece_that_one_run_would_not_end_runs_again_in_one_piece(monkeypatch):
    # two input times closer than the core's rounding of breakpoints (5e-12 s before the
    # sample at 10 s): one run lands on the first and skips the second, so a piece may
    # not end there (CST_E_PIECE); the run starts again in one piece, the same values
    scn = R.replay(SHIPPED / "site-log-synthetic.csv").scenario
    scn, pset = simulation.prepare(scn, "cst-example", None)
    slip = scn.inputs["slip_speed"]
    assert slip.time[10] == 10.0
    t = np.insert(slip.time, 10, 10.0 - 5e-12)
    w = np.insert(slip.value, 10, slip.value[10])
    samples = np.linspace(0.0, scn.duration, 3001)

    def sampled(piece_rows):
        monkeypatch.setattr(simulation, "PIECE_ROWS", piece_rows)
        model = simulation.build_model(scn, pset, 1e-6)
        model.set_signal("slip_speed", t, w)
        return simulation.sample_outputs(
            model, scn.duration, scn.output_interval, samples, ["tau_clutch", "clutch_heat"]
        )

    calls = []
    real = CoreModel.run

    def run(self, *args, **kw):
        calls.append(args)
        return real(self, *args, **kw)

    monkeypatch.setattr(CoreModel, "run", run)
    # pieces of 10 rows (1 s apart): the first piece would end at the sample at 10 s
    in_pieces = sampled(10)
    assert len(calls) == 1  # the run in one piece after CST_E_PIECE
    one = sampled(10**9)
    assert len(calls) == 1
    for a, b in zip(in_pieces, one, strict=True):
        np.testing.assert_array_equal(a, b)


def test_an_engagement_ends_at_lockup_else_release_else_the_log():
    t = np.arange(100.0)
    pressure = np.where((t >= 20) & (t < 60), 50e5, 0.0) + np.where(t >= 80, 50e5, 0.0)
    ring = np.full_like(t, 100.0)
    ring[(t >= 40) & (t < 60)] = 0.0  # the first locks at 40 s; the second never locks
    found = R.find_engagements(t, pressure, ring, 100.0, R.ReplayOptions())
    assert [(e["lockup"], e["release"], e["end"]) for e in found] == [
        (40.0, 60.0, 40.0),
        (None, None, 99.0),
    ]
    ring[(t >= 40) & (t < 60)] = 50.0  # now the first never locks, released at 60 s
    found = R.find_engagements(t, pressure, ring, 100.0, R.ReplayOptions())
    assert found[0]["end"] == 60.0


def test_truth_json_has_null_for_a_start_that_never_locks(tmp_path):
    # a return spring stronger than the piston at full supply pressure: the clutch
    # never closes, neither start locks up, its lockup time is NaN
    paths = write_site_log(tmp_path, noise=False, plant=Plant(return_spring_force=2e6))

    def refuse(constant):
        raise ValueError(f"bare {constant} in the truth file")

    truth = json.loads(paths["truth"].read_text(), parse_constant=refuse)
    assert [e["lockup"] for e in truth["engagements"]] == [None, None]
    assert truth["sensors"]["sample_interval"] == 1.0


def test_a_constant_motor_speed_is_a_setpoint_not_an_error(tmp_path):
    # a PLC that logs the speed setpoint, or an ideal speed source: the log still has its
    # engagements, so the replay runs and says what it took the signal for
    def setpoint(rows):
        for r in rows:
            r[2] = "1"

    res = replay_of(shipped_variant(tmp_path, "setpoint", setpoint))
    assert len(res.engagements) == 2
    assert any("motor_speed" in w and "setpoint" in w for w in res.warnings)


def test_a_constant_pressure_names_the_dead_sensor(tmp_path):
    def dead(rows):
        for r in rows:
            r[4] = "0.5"

    with pytest.raises(LogFormatError, match="clutch_pressure.*constant.*disconnected sensor"):
        replay_of(shipped_variant(tmp_path, "dead", dead))
