"""Replay of plant logs and identification of parameters (thesis Ch. 7)."""

import json
import math

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT

import cstsim
from cstsim import fit as F
from cstsim import replay as R
from cstsim.logs import load_map, read_log
from cstsim.params import load_parameter_set
from cstsim.synthlog import write_site_log

SHIPPED = ROOT / "src" / "cstsim" / "data" / "logs"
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
    assert rep.engagements[0]["lockup"] == pytest.approx(run.summary["lockup_time"], abs=0.2)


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
        "n_out:nominal=9.875470578 rad/s",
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
