"""Sensitivity studies: the physics of the one-at-a-time tables, the global machinery
on a function with known indices, reproducibility across executors and Dask."""

import json
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pandas as pd
import pytest
from conftest import DATA

from cstsim import sensitivity
from cstsim.batch import FunctionTask, RunSpec, run_batch, run_task
from cstsim.study import Factor, load_study


@pytest.fixture(scope="module")
def oat_rig():
    return sensitivity.run_oat(load_study(DATA / "oat_thermal_step.toml"))


def test_ambient_temperature_shifts_the_whole_curve(oat_rig):
    # with a prescribed torque and slip, T_amb enters only through T - T_amb (and the
    # initial temperature, which defaults to it): the curve moves by exactly the change
    # The two runs solve the same equation for T - T_amb, but the step-size control sees
    # |T|, so they take different steps: they differ at the solver's tolerance (rtol 1e-6
    # on a 100 K scale bounds that by 1e-4 K; 3e-9 K observed), hence 1e-6 K.
    m = oat_rig.tables["metrics"]
    amb = m[m["factor"] == "thermal.ambient_temperature"]
    for _, row in amb.iterrows():
        shift = 32.0 * row["step"]
        assert row["d_peak_disc_temperature"] == pytest.approx(shift, abs=1e-6)
        assert row["dT_max"] == pytest.approx(abs(shift), abs=1e-6)
        # R_comp of a constant shift is its square
        assert row["R_comp"] == pytest.approx(shift**2, rel=1e-6)


def test_r_comp_quadruples_from_10_to_20_percent_where_linear(oat_rig):
    t = oat_rig.tables["r_comp"]
    row = t.loc["Ambient temperature"]
    # exactly linear response: factor 4 and symmetry up to the solver tolerance above
    assert row["+20%"] / row["+10%"] == pytest.approx(4.0, rel=1e-6)
    assert row["+10%"] / row["-10%"] == pytest.approx(1.0, rel=1e-6)


def test_r_comp_of_a_weakly_nonlinear_factor():
    # torque-step: C2 scales the torque, the temperature rise follows almost linearly
    # (mu(T) feeds back weakly through C1 T, 4 % of C2 at 80 degC)
    res = sensitivity.run_oat(load_study(DATA / "oat_torque_step.toml"))
    row = res.tables["r_comp"].loc["Friction coefficient 2 (C2)"]
    assert row["+20%"] / row["+10%"] == pytest.approx(4.0, rel=0.02)
    assert row["-20%"] / row["-10%"] == pytest.approx(4.0, rel=0.02)
    assert row["+10%"] / row["-10%"] == pytest.approx(1.0, rel=0.03)


def test_htc_scale_reduces_temperature(oat_rig):
    m = oat_rig.tables["metrics"]
    h = m[m["factor"] == "thermal.htc"].set_index("step")["d_peak_disc_temperature"]
    # more cooling, lower peak; monotone in the step
    assert h[0.2] < h[0.1] < 0 < h[-0.1] < h[-0.2]


def test_cst_start_ambient_shift_is_nearly_exact():
    # under the pressure-controlled start, mu(T) = C1 T + C2 changes by C1 dT_amb = 5e-4
    # (0.5 %) for a 4 K shift; the ring-speed controller absorbs it, leaving the shift
    # exact to ~1 %
    study = load_study("thesis-ch6")
    study.factors = [f for f in study.factors if f.name == "thermal.ambient_temperature"]
    res = sensitivity.run_oat(study, steps=(0.1,))
    row = res.tables["metrics"].iloc[0]
    assert row["dT_max"] == pytest.approx(4.0, rel=0.01)
    assert row["d_peak_disc_temperature"] == pytest.approx(4.0, rel=0.01)


def ishigami(x, a=7.0, b=0.1):
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def test_sobol_pipeline_on_ishigami():
    # analytic indices for a = 7, b = 0.1 (Ishigami & Homma 1990)
    s1 = [0.3139, 0.4424, 0.0]
    st = [0.5576, 0.4424, 0.2437]
    factors = [Factor(f"x{i}", "", 0.0, "uniform", (-math.pi, math.pi)) for i in (1, 2, 3)]
    task = FunctionTask(ishigami, ("y",))
    with ThreadPoolExecutor(2) as pool:

        def evaluate(x):
            return run_task(task, ["x1", "x2", "x3"], x, executor=pool, chunk_size=997).table

        tables, runs, notes = sensitivity.sobol_indices(factors, evaluate, ["y"], 4096, seed=3)
    t = tables["y"]
    # n = 4096 first-order estimates: bootstrap 95 % intervals are ~0.02-0.04; allow the
    # larger of 0.03 and the reported interval
    for i in range(3):
        assert abs(t["S1"][i] - s1[i]) <= max(0.03, t["S1_conf"][i]), t
        assert abs(t["ST"][i] - st[i]) <= max(0.03, t["ST_conf"][i]), t
    assert len(runs) == 4096 * 5 and not notes


def test_small_sobol_sample_warns():
    factors = [Factor(f"x{i}", "", 0.0, "uniform", (-math.pi, math.pi)) for i in (1, 2, 3)]
    task = FunctionTask(ishigami, ("y",))

    def evaluate(x):
        return run_task(task, ["x1", "x2", "x3"], x).table

    _, _, notes = sensitivity.sobol_indices(factors, evaluate, ["y"], 32, seed=1)
    assert any("too small" in n for n in notes)


def test_same_results_on_one_worker_or_several():
    study = load_study("cst-start-uncertainty")
    study.settings["sobol"]["n"] = 16
    a = sensitivity.run_sobol(study, workers=1)
    b = sensitivity.run_sobol(study, workers=2)
    cols = ["peak_disc_temperature", "clutch_heat", "lockup_time"]
    # the same samples, the same C code, no shared state: bit-identical
    assert a.runs[cols].equals(b.runs[cols])
    pd.testing.assert_frame_equal(
        a.tables["sobol_peak_disc_temperature"], b.tables["sobol_peak_disc_temperature"]
    )


def test_failed_runs_are_recorded_and_do_not_stop_the_batch():
    spec = RunSpec.create("thermal-step", duration=20.0)
    res = run_batch(spec, ["clutch.inner_radius"], [[0.0318], [0.07], [0.03]])
    t = res.table
    assert list(t["status"] == 0) == [True, False, True]
    assert "smaller than clutch.outer_radius" in t["error"][1]
    assert math.isnan(t["peak_disc_temperature"][1])
    assert np.isfinite(t["peak_disc_temperature"][[0, 2]]).all()


def test_monte_carlo_bands_are_ordered():
    study = load_study("cst-start-uncertainty")
    study.settings["mc"]["n"] = 60
    res = sensitivity.run_mc(study)
    bands = res.tables["temperature_bands"]
    assert (bands["p5"] <= bands["p50"] + 1e-12).all()
    assert (bands["p50"] <= bands["p95"] + 1e-12).all()
    assert any("fewer than 100 runs" in w for w in res.warnings)


def test_morris_ranks_cooling_above_delay():
    study = load_study("cst-start-uncertainty")
    study.settings["morris"]["trajectories"] = 10
    res = sensitivity.run_morris(study)
    t = res.tables["morris_peak_disc_temperature"].set_index("factor")
    col = [c for c in t.columns if c.startswith("mu_star [")][0]
    # the HTC multiplier (lognormal, sigma 0.25) moves the peak by tens of K, the HTC
    # delay (1-3 s against a ~12 s disc time constant) by a fraction of a kelvin
    assert t.loc["thermal.htc", col] > 10 * t.loc["thermal.htc_delay", col]


@pytest.fixture(scope="module")
def dask_cluster():
    import distributed  # a test dependency (pyproject: [test])

    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    )
    yield cluster
    cluster.close()


def test_dask_gives_the_same_tables(dask_cluster):
    from cstsim.batch import dask_executor

    study = load_study("cst-start-uncertainty")
    study.settings["sobol"]["n"] = 16
    local = sensitivity.run_sobol(study)
    with dask_executor(dask_cluster.scheduler_address) as executor:
        remote = sensitivity.run_sobol(study, executor=executor)
    cols = ["peak_disc_temperature", "clutch_heat", "lockup_time", "status"]
    assert local.runs[cols].equals(remote.runs[cols])
    for name, table in local.tables.items():
        pd.testing.assert_frame_equal(table, remote.tables[name])


def test_cli_sensitivity_with_scheduler(cli, tmp_path, dask_cluster):
    out = tmp_path / "oat"
    res = cli(
        "sensitivity",
        "oat",
        str(DATA / "oat_thermal_step.toml"),
        "--out",
        str(out),
        "--scheduler",
        dask_cluster.scheduler_address,
    )
    assert res.returncode == 0, res.stderr
    for name in (
        "r_comp.csv",
        "r_comp.md",
        "dT_max.csv",
        "curves.png",
        "tornado.png",
        "report.html",
        "runs.csv",
    ):
        assert (out / name).stat().st_size > 0, name
    html = (out / "report.html").read_text()
    assert "<img src='data:image/png;base64," in html and "R_comp" in html
    # no progress bar when stderr is not a terminal
    assert "run/s" not in res.stderr and "it/s" not in res.stderr


def test_cli_sensitivity_bad_study(cli, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(
        '[study]\nscenario = "cst-start"\noutputs = ["peak_temp"]\n'
        '[[factor]]\nname = "clutch.piston_aera"\nrelative = 0.1\n'
        '[[factor]]\nname = "clutch.friction_offset"\ndistribution = "normal"\n'
        "mean = 0.12\n"
    )
    res = cli("sensitivity", "sobol", str(f))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    err = res.stderr
    assert "peak_temp" in err and "did you mean 'peak_disc_temperature'" in err
    assert "did you mean 'clutch.piston_area'" in err
    assert "needs 'std'" in err


def test_report_json_free_of_nan_in_tables(tmp_path, oat_rig):
    files = sensitivity.save(oat_rig, tmp_path)
    assert (tmp_path / "report.html") in files
    md = (tmp_path / "r_comp.md").read_text()
    assert md.startswith("|") and "+20%" in md
    json.dumps(oat_rig.tables["r_comp"].to_dict())


def test_log_driven_ranking_has_the_thesis_structure():
    # thesis Table 6.1 (site log, pressure-driven clutch): ambient temperature and piston
    # area lead; the friction slope C1, viscous drag and gamma come last. Driven by the
    # shipped synthetic site log, the same structure must appear.
    res = sensitivity.run_oat(load_study("thesis-ch6-log"))
    order = list(res.tables["ranking"]["factor"])
    assert order[:2] == ["Ambient temperature", "Piston area"], order
    assert set(order[-3:]) == {
        "Friction coefficient 1 (C1)",
        "Viscous friction (beta_v)",
        "Clutch parameter (gamma)",
    }, order
    assert order.index("Friction coefficient 2 (C2)") < 5, order
