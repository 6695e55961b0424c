"""Sensitivity studies: the physics of the one-at-a-time tables, the global machinery
on a function with known indices, reproducibility across executors and Dask."""

import base64
import math
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import cstsim
from cstsim.analysis import sensitivity
from cstsim.analysis.batch import FunctionTask, RunSpec, run_batch, run_task
from cstsim.analysis.study import Factor, load_study
from cstsim.errors import ParameterError

DATA = Path(__file__).resolve().parent / "data"  # tests/data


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
    assert row["+20 %"] / row["+10 %"] == pytest.approx(4.0, rel=1e-6)
    assert row["+10 %"] / row["-10 %"] == pytest.approx(1.0, rel=1e-6)


def test_r_comp_of_the_friction_level_under_a_prescribed_force():
    # torque-step: mu(T) = C1 T + C2 at a prescribed force and slip, so the disc
    # temperature obeys an ODE linear in T in which C2 is an additive forcing: the
    # deviation from the nominal curve is exactly linear in the change of C2, although
    # mu(T) feeds back through C1 T. Measured ratios 4.0000000001, 3.99999999996 and
    # 1.00000000002: linear to the solver tolerance, as for the ambient temperature above
    res = sensitivity.run_oat(load_study(DATA / "oat_torque_step.toml"))
    row = res.tables["r_comp"].loc["Friction coefficient 2 (C2)"]
    assert row["+20 %"] / row["+10 %"] == pytest.approx(4.0, rel=1e-6)
    assert row["-20 %"] / row["-10 %"] == pytest.approx(4.0, rel=1e-6)
    assert row["+10 %"] / row["-10 %"] == pytest.approx(1.0, rel=1e-6)


def test_htc_scale_reduces_temperature(oat_rig):
    m = oat_rig.tables["metrics"]
    h = m[m["factor"] == "thermal.htc_scale"].set_index("step")["d_peak_disc_temperature"]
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


def test_monte_carlo_bands_open_from_a_common_start():
    # without the ambient temperature among the factors every run starts at the same
    # disc temperature (the initial temperature defaults to the ambient one): the band
    # has no width at t = 0 and opens with the heating (measured 40 K at the peak)
    study = load_study("cst-start-uncertainty")
    study.factors = [f for f in study.factors if f.name != "thermal.ambient_temperature"]
    study.settings["mc"]["n"] = 60
    res = sensitivity.run_mc(study)
    bands = res.tables["temperature_bands"]
    width = bands["p95"] - bands["p5"]
    assert width.iloc[0] == 0.0
    assert width[bands["p50"].idxmax()] > 10.0
    assert any("fewer than 100 runs" in w for w in res.warnings)
    # the percentiles of the outputs are those of the completed runs
    ok = res.runs[res.runs["status"] == 0]
    out = res.tables["outputs"].set_index("output")
    for o in study.outputs:
        y = ok[o].dropna().to_numpy()
        assert out.loc[o, "p95"] == pytest.approx(np.percentile(y, 95))


def test_morris_ranks_cooling_above_delay():
    study = load_study("cst-start-uncertainty")
    study.settings["morris"]["trajectories"] = 10
    res = sensitivity.run_morris(study)
    t = res.tables["morris_peak_disc_temperature"].set_index("factor")
    col = [c for c in t.columns if c.startswith("mu_star [")][0]
    # the HTC multiplier (lognormal, sigma 0.25) moves the peak by tens of K, the HTC
    # delay (1-3 s against a ~12 s disc time constant) by a fraction of a kelvin
    assert t.loc["thermal.htc_scale", col] > 10 * t.loc["thermal.htc_delay", col]


@pytest.fixture(scope="module")
def dask_cluster():
    import distributed  # a test dependency (pyproject: [test])

    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    )
    yield cluster
    cluster.close()


def test_dask_gives_the_same_tables(dask_cluster):
    from cstsim.analysis.batch import dask_executor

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


VANISHING_STUDY = """[study]
name = "vanishing"
scenario = "cst-start"
duration = "70 s"
[mc]
n = 8000
series_points = 11
[[factor]]
name = "clutch.friction_offset"
relative = 0.1
"""


def test_a_cluster_closed_mid_study_is_one_error_line(tmp_path):
    """A Dask cluster on 127.0.0.1 (in this process, one worker thread) closed from a
    thread a second after the first of the eight chunks of an 8000-run study is done
    (the second it leaves for the result to reach the client; a chunk takes about 2 s):
    the command line says in one line that the scheduler went away after K of N runs,
    exit 2, within seconds."""
    import logging
    import os
    import subprocess
    import sys
    import threading
    import time

    import distributed

    (tmp_path / "study.toml").write_text(VANISHING_STUDY)
    cluster = distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
    )
    address = cluster.scheduler_address
    closed = {}

    def close_after_a_chunk():
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120:  # until a chunk is done
            if any(ts.state == "memory" for ts in list(cluster.scheduler.tasks.values())):
                break
            time.sleep(0.02)
        time.sleep(1.0)
        closed["at"] = time.monotonic()
        cluster.close()

    proc = subprocess.Popen(
        [sys.executable, "-m", "cstsim.cli", "sensitivity", "mc", "study.toml"]
        + ["--scheduler", address, "--out", "out"],
        cwd=tmp_path,
        env=dict(os.environ, MPLBACKEND="Agg"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    closer = threading.Thread(target=close_after_a_chunk, daemon=True)
    closer.start()
    try:
        _, err = proc.communicate(timeout=180)
    finally:
        proc.kill()
        closer.join(timeout=30)
        cluster.close()
    took = time.monotonic() - closed["at"]
    lines = err.strip().splitlines()
    assert proc.returncode == 2, err[-3000:]
    assert len(lines) == 1 and lines[0].startswith(f"error: --scheduler {address}: "), err
    found = re.search(r"went away after (\d+) of (\d+) runs", lines[0])
    assert found, lines[0]
    done, total = int(found[1]), int(found[2])
    assert 0 < done < total == 8000, lines[0]  # a chunk was back, not all of them
    assert "without --scheduler" in lines[0]
    # the client gives up on a closed scheduler at once (20 s when it cannot tell)
    assert took < 30.0, f"{took:.1f} s from the close to the error"
    assert not (tmp_path / "out").exists()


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
    # a real result is suggested (peak_disc_ and peak_sump_temperature are as close)
    assert "peak_temp" in err
    assert re.search(r"did you mean 'peak_(disc|sump)_temperature'", err)
    assert "did you mean 'clutch.piston_area'" in err
    assert "needs 'std'" in err


def test_save_draws_each_figure_once_and_embeds_the_file_written(tmp_path, oat_rig, monkeypatch):
    from matplotlib.figure import Figure

    calls = []
    savefig = Figure.savefig
    monkeypatch.setattr(
        Figure, "savefig", lambda self, *a, **k: calls.append(a) or savefig(self, *a, **k)
    )
    files = sensitivity.save(oat_rig, tmp_path)
    assert (tmp_path / "report.html") in files
    md = (tmp_path / "r_comp.md").read_text()
    assert md.startswith("|") and "+20 %" in md
    # one rendering per figure: the PNG file, whose bytes the report embeds
    assert len(calls) == len(oat_rig.figures)
    html = (tmp_path / "report.html").read_text()
    shown = re.findall(r"<h2>([^<]*)</h2><img src='data:image/png;base64,([^']*)'>", html)
    assert [name for name, _ in shown] == ["curves", "tornado"]  # not the curves_* panels
    for name, data in shown:
        assert base64.b64decode(data) == (tmp_path / f"{name}.png").read_bytes()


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


# ---- Morris grid on unbounded laws --------------------------------------------------------


def test_morris_grid_spans_the_central_95_percent_of_unbounded_laws():
    # SALib's levels {0, 1/3, 2/3, 1} used to go through the inverse cumulative
    # distribution clipped at 1e-12, i.e. +-7 sigma: C2 from 0.078 to 0.162, an HTC
    # multiplier of 0.17 to 5.8
    study = load_study("cst-start-uncertainty")
    study.settings["morris"]["trajectories"] = 4
    res = sensitivity.run_morris(study)
    z = stats.norm.ppf(0.975)
    # the grid's ends are the 2.5 and 97.5 % quantiles, to rounding
    c2 = res.runs["factor:clutch.friction_offset"]  # normal, mean 0.12, std 0.006
    assert c2.min() == pytest.approx(0.12 - z * 0.006, rel=1e-9)
    assert c2.max() == pytest.approx(0.12 + z * 0.006, rel=1e-9)
    x = res.runs["factor:thermal.htc_scale"]  # lognormal, median 1, sigma 0.25
    assert x.min() == pytest.approx(math.exp(-z * 0.25), rel=1e-9)
    assert x.max() == pytest.approx(math.exp(z * 0.25), rel=1e-9)
    # a bounded law keeps its support
    spring = res.runs["factor:clutch.return_spring_force"]
    assert spring.min() == pytest.approx(12e3) and spring.max() == pytest.approx(27e3)
    f = res.tables["factors"].set_index("factor")
    assert f.loc["thermal.htc_scale", "sampled max"] == pytest.approx(x.max())
    assert any("2.5% to 97.5%" in n for n in res.notes)


def test_morris_quantiles_setting_is_used_and_checked():
    study = load_study("cst-start-uncertainty")
    study.factors = [f for f in study.factors if f.name == "clutch.friction_offset"]
    study.settings["morris"].update(trajectories=2, quantiles=[0.05, 0.95])
    x = sensitivity.run_morris(study).runs["factor:clutch.friction_offset"]
    assert x.max() == pytest.approx(0.12 + stats.norm.ppf(0.95) * 0.006, rel=1e-9)
    study.settings["morris"]["quantiles"] = [0.0, 1.0]
    with pytest.raises(sensitivity.AnalysisError, match="morris.quantiles"):
        sensitivity.run_morris(study)


# ---- names mean one thing everywhere --------------------------------------------------------


def _study_file(tmp_path, factors, overrides="", scenario="cst-start", extra=""):
    f = tmp_path / "s.toml"
    f.write_text(
        f'[study]\nname = "t"\nscenario = "{scenario}"\nduration = "200 s"\n'
        'outputs = ["peak_disc_temperature"]\n'
        + (f"[study.overrides]\n{overrides}\n" if overrides else "")
        + extra
        + factors
    )
    return f


def test_a_parameter_name_in_a_study_is_that_parameter_in_its_unit(tmp_path):
    # thermal.htc is the constant HTC in W/m^2/K (cstsim params list, cstsim run --set);
    # it used to be a multiplier in a study: 300-450 x 375 W/m^2/K, peak 41 degC
    f = _study_file(
        tmp_path,
        '[[factor]]\nname = "thermal.htc"\nlow = 300\nhigh = 450\n',
        overrides='"thermal.htc" = 375',
    )
    study = load_study(f)
    assert study.factors[0].nominal == 375.0
    study.settings["mc"] = {"n": 8}
    res = sensitivity.run_mc(study)
    assert res.runs["thermal.htc"].equals(res.runs["factor:thermal.htc"])
    row = res.runs.iloc[0]
    ref = cstsim.simulate(
        "cst-start", duration=200.0, overrides={"thermal.htc": row["factor:thermal.htc"]}
    )
    # the same C model through the batch engine and through simulate: the peak is a
    # located event, so both agree to the solver tolerance (rtol 1e-6 on ~200 degC)
    assert row["peak_disc_temperature"] == pytest.approx(
        ref.summary["peak_disc_temperature"], rel=1e-5
    )
    assert res.runs["peak_disc_temperature"].min() > 150.0  # not the 41 degC of before


def test_thermal_htc_on_a_table_set_is_refused_with_what_to_use(tmp_path):
    f = _study_file(tmp_path, '[[factor]]\nname = "thermal.htc"\nrelative = 0.1\n')
    with pytest.raises(ParameterError, match="thermal.htc_scale") as exc:
        load_study(f)
    assert "W/m^2/K" in str(exc.value)


@pytest.mark.parametrize(
    ("bare", "use"),
    [
        ("clutch.area", "clutch.area_scale"),
        ("thermal.separator_volume", "thermal.separator_volume_scale"),
    ],
)
def test_bare_derived_names_are_refused_everywhere(tmp_path, bare, use):
    f = _study_file(tmp_path, f'[[factor]]\nname = "{bare}"\nrelative = 0.1\n')
    with pytest.raises(ParameterError, match=use):
        load_study(f)
    f = _study_file(
        tmp_path, '[[factor]]\nname = "clutch.piston_area"\nrelative = 0.1\n', f'"{bare}" = 1.1'
    )
    with pytest.raises(ParameterError, match=use):
        load_study(f)
    with pytest.raises(ParameterError, match=use):
        run_batch(RunSpec.create("thermal-step", duration=20.0), [bare], [[1.0]])


def test_scale_factors_mean_the_same_in_a_batch_a_study_and_an_override(tmp_path):
    spec = RunSpec.create("cst-start", duration=200.0)
    res = run_batch(spec, ["clutch.area_scale", "thermal.separator_volume_scale"], [[1.2, 0.9]])
    t = res.table
    base = spec.params.resolved()
    # the area scales with the square of the radii; the volume through the thickness
    assert t["clutch.outer_radius"][0] == pytest.approx(base["clutch.outer_radius"] * 1.2**0.5)
    assert t["thermal.separator_thickness"][0] == pytest.approx(
        base["thermal.separator_thickness"] * 0.9
    )
    ref = cstsim.simulate(
        "cst-start",
        duration=200.0,
        overrides={
            "clutch.outer_radius": base["clutch.outer_radius"] * 1.2**0.5,
            "clutch.inner_radius": base["clutch.inner_radius"] * 1.2**0.5,
            "thermal.separator_thickness": base["thermal.separator_thickness"] * 0.9,
        },
    )
    peak = ref.summary["peak_disc_temperature"]
    # batch engine against simulate, same C model: solver tolerance (see above)
    assert t["peak_disc_temperature"][0] == pytest.approx(peak, rel=1e-5)
    f = _study_file(
        tmp_path,
        '[[factor]]\nname = "clutch.piston_area"\nrelative = 0.1\n',
        '"clutch.area_scale" = 1.2\n"thermal.separator_volume_scale" = 0.9',
    )
    study = load_study(f)
    nominal = sensitivity.run_oat(study, steps=(0.1,)).tables["nominal"].set_index("output")
    assert nominal.loc["peak_disc_temperature", "value"] == pytest.approx(peak, rel=1e-5)


# ---- the switch model's creep over a study's range ---------------------------------------------


def test_thesis_ch6_lockup_time_is_smooth_in_gamma():
    # with the tolerance at gamma, +10 % and +20 % gamma made the ring creep above the
    # tolerance: the lockup came 4.56 s and 8.59 s late, against -0.19 s at -10 %
    study = load_study("thesis-ch6")
    study.factors = [f for f in study.factors if f.name == "clutch.slip_smoothing"]
    res = sensitivity.run_oat(study)
    d = res.tables["metrics"].set_index("step")["d_lockup_time"]
    # measured +0.062, +0.028, -0.023, -0.040 s: the lag of the tanh torque, first order
    # in gamma; 0.1 s bounds it, twenty times below the creep's seconds
    assert d.abs().max() < 0.1, d
    assert d[0.2] > d[0.1] > 0 > d[-0.1] > d[-0.2]
    assert not any("crept" in w for w in res.warnings), res.warnings


def _oat_of_one_factor(tmp_path, name, relative, overrides, steps):
    """One-at-a-time of the single factor ``name`` on cst-start with ``overrides``."""
    f = _study_file(tmp_path, f'[[factor]]\nname = "{name}"\nrelative = {relative}\n', overrides)
    return sensitivity.run_oat(load_study(f), steps=steps)


def test_a_study_warns_when_its_gamma_range_reaches_the_creep_speed(tmp_path):
    switch = '"clutch.lockup_model" = "switch"\n"clutch.lockup_tolerance" = '
    res = _oat_of_one_factor(
        tmp_path, "clutch.slip_smoothing", 0.2, switch + '"0.05 rad/s"', (0.1, -0.1)
    )
    hits = [w for w in res.warnings if "crept" in w]
    assert len(hits) == 1 and "largest clutch.slip_smoothing" in hits[0], res.warnings
    # the same corner with a tolerance clearly above the creep speed: silent
    res = _oat_of_one_factor(
        tmp_path, "clutch.slip_smoothing", 0.2, switch + '"0.1 rad/s"', (0.1, -0.1)
    )
    assert not any("crept" in w for w in res.warnings), res.warnings


# ---- unfinished starts ---------------------------------------------------------------------------

STALL = (
    '[[factor]]\nname = "clutch.return_spring_force"\nlow = "12 kN"\nhigh = "60 kN"\n'
    '[[factor]]\nname = "clutch.piston_area"\nrelative = 0.5\n'
)


@pytest.mark.parametrize("method", ["mc", "morris"])
def test_unfinished_starts_are_counted_and_warned(tmp_path, method):
    f = _study_file(tmp_path, STALL, extra="[mc]\nn = 100\n[morris]\ntrajectories = 10\n")
    study = load_study(f)
    study.spec = RunSpec.create("cst-start", duration=120.0)
    res = sensitivity.ANALYSES[method](study)
    assert res.n_failed == 0
    stalled = int(res.runs["lockup_time"].isna().sum())
    assert stalled > 0  # a spring above what the piston can overcome at 69 bar
    hits = [w for w in res.warnings if "did not complete the start" in w]
    assert len(hits) == 1 and hits[0].startswith(f"{stalled} of {len(res.runs)} runs"), hits


def test_oat_names_the_runs_that_did_not_complete_the_start(tmp_path):
    res = _oat_of_one_factor(
        tmp_path,
        "clutch.return_spring_force",
        0.1,
        '"clutch.return_spring_force" = "60 kN"\n"clutch.piston_area" = "0.011 m^2"',
        (0.2, -0.2),
    )
    hits = [w for w in res.warnings if "did not complete the start" in w]
    assert len(hits) == 1 and "clutch.return_spring_force +20 %" in hits[0], res.warnings
    # with steps of ±20 % only, the ranking is at ±20 % and says so
    rank = res.tables["ranking"]
    assert list(rank["factor"]) == ["Return spring force"]
    assert list(rank.columns) == ["factor", "mean R_comp at ±20 % [K²]"]
    assert any(n.startswith("The ranking orders the factors by R_comp at ±20 %") for n in res.notes)


# ---- Sobol: the spread behind the indices ----------------------------------------------------


def test_sobol_shows_each_outputs_spread_and_flags_negligible_ones():
    study = load_study("cst-start-uncertainty")
    study.settings["sobol"]["n"] = 32
    res = sensitivity.run_sobol(study)
    v = res.tables["outputs"].set_index("output")
    ok = res.runs[res.runs["status"] == 0]
    lock = ok["lockup_time"]
    assert v.loc["lockup_time", "std"] == pytest.approx(lock.std(ddof=1))
    assert v.loc["lockup_time", "CV [%]"] == pytest.approx(100 * lock.std(ddof=1) / lock.mean())
    # the lockup time moves by hundredths of a second out of 65 s; the peak temperature's
    # rise over ambient by about 18 %
    assert v.loc["lockup_time", "negligible"] and not v.loc["peak_disc_temperature", "negligible"]
    assert any(w.startswith("lockup_time hardly varies") for w in res.warnings)
    assert not any(w.startswith("peak_disc_temperature hardly") for w in res.warnings)
    t = res.tables["sobol_peak_disc_temperature"]
    assert list(t["ST"]) == sorted(t["ST"], reverse=True)


# ---- log-driven studies ------------------------------------------------------------------------


def test_log_driven_study_states_the_oil_temperature_and_whole_log_heat():
    study = load_study("thesis-ch6-log")
    study.factors = study.factors[:1]
    res = sensitivity.run_oat(study, steps=(0.1,))
    text = " ".join(res.notes + res.warnings)
    assert "oil temperature" in text and "cstsim replay" in text
    assert "whole log" in text
    nominal = res.tables["nominal"].set_index("output")
    assert nominal.loc["clutch_heat", "unit"] == "J"
    assert "whole log" in nominal.loc["clutch_heat", "meaning"]
    # the heat split between the engagements and the rest adds up to the nominal total
    note = next(n for n in res.notes if n.startswith("clutch_heat is the heat of the whole"))
    total = nominal.loc["clutch_heat", "value"] / 1e6
    assert f"{total:.4g} MJ" in note
    # a set temperature away from the log's oil temperature is a warning, not a note
    study.spec = RunSpec.create(
        study.spec.scenario,
        study.spec.params,
        {"thermal.ambient_temperature": "53 degC"},
        duration=study.spec.duration,
    )
    res = sensitivity.run_oat(study, steps=(0.1,))
    assert any("oil temperature" in w for w in res.warnings), res.warnings


# ---- reports ----------------------------------------------------------------------------------


def test_reports_carry_the_nominal_runs_warnings_and_readable_headers(tmp_path):
    study = load_study("thesis-ch6")
    study.factors = [f for f in study.factors if f.name == "thermal.htc_scale"]
    res = sensitivity.run_oat(study, steps=(0.2,))
    spec = study.spec
    run = cstsim.simulate(spec.scenario, spec.params, duration=spec.duration)
    assert run.summary["warnings"]  # the stand-in HTC map is read beyond its grid
    for w in run.summary["warnings"]:
        assert f"nominal run: {w}" in res.warnings
    sensitivity.save(res, tmp_path)
    md = (tmp_path / "metrics.md").read_text()
    assert "HTC (scale)" in md and "+20 %" in md and "R_comp [K²]" in md
    assert "change of peak disc temperature [K]" in md


def test_readable_labels():
    from cstsim.analysis.study import label

    assert label("thermal.htc_delay") == "HTC delay"
    assert label("thermal.htc_scale") == "HTC (scale)"
    assert label("thermal.htc") == "HTC (constant)"


def test_mc_probability_of_exceeding_a_temperature_limit():
    study = load_study("cst-start-uncertainty")
    study.settings["mc"].update(n=60, temperature_limit="140 degC")
    res = sensitivity.run_mc(study)
    e = res.tables["exceedance"].iloc[0]
    peaks = res.runs.loc[res.runs["status"] == 0, "peak_disc_temperature"]
    k = int((peaks > 140.0).sum())
    assert 0 < k < len(peaks)  # the law's 5-95 % band of the peak spans about 100-150 degC
    assert e["runs above"] == k and e["P(peak > limit)"] == pytest.approx(k / len(peaks))
    assert e["95 % interval low"] < k / len(peaks) < e["95 % interval high"]


# ---- review fixes -----------------------------------------------------------------------------


def test_series_need_two_samples_at_least(tmp_path):
    # the C core samples a series at t0 + i (t_end - t0) / (n_samples - 1): one sample
    # has no spacing, and the buffer used to be one sample short of what C wrote
    from cstsim.analysis.batch import run_chunk

    spec = RunSpec.create("thermal-step", duration=20.0)
    series = ["disc_temperature"]
    for n in (0, 1):
        with pytest.raises(ValueError, match="n_samples"):
            run_batch(spec, ["thermal.htc_scale"], [[1.0]], series=series, n_samples=n)
        with pytest.raises(ValueError, match="n_samples"):
            run_chunk(spec, ["thermal.htc_scale"], np.array([[1.0]]), series=series, n_samples=n)
    res = run_batch(spec, ["thermal.htc_scale"], [[1.0]], series=series, n_samples=2)
    assert res.series.shape == (1, 2, 1) and list(res.times) == [0.0, 20.0]
    for section, value in (("oat", 1), ("mc", 0), ("oat", 2.5), ("mc", '"601"'), ("oat", "true")):
        f = _study_file(
            tmp_path,
            '[[factor]]\nname = "clutch.piston_area"\nrelative = 0.1\n',
            extra=f"[{section}]\nseries_points = {value}\n",
        )
        with pytest.raises(
            ParameterError, match=rf"{section}\.series_points: must be a whole number from 2"
        ):
            load_study(f)


def test_a_parameter_set_twice_by_the_factors_is_refused(tmp_path):
    # a radius set directly and through the area multiplier: one of the two used to be
    # ignored without a word (which one depended on the code path)
    radius = '[[factor]]\nname = "clutch.outer_radius"\nrelative = 0.05\n'
    area = '[[factor]]\nname = "clutch.area_scale"\nrelative = 0.1\n'
    with pytest.raises(ParameterError, match="clutch.outer_radius") as exc:
        load_study(_study_file(tmp_path, radius + area))
    assert "clutch.area_scale" in str(exc.value) and "factor 2" in str(exc.value)
    with pytest.raises(ParameterError, match="twice"):
        load_study(_study_file(tmp_path, area + area))
    # the multiplier alone: the radii of each run are those run_batch gives
    study = load_study(_study_file(tmp_path, area))
    study.settings["mc"] = {"n": 4}
    runs = sensitivity.run_mc(study).runs
    ref = run_batch(study.spec, ["clutch.area_scale"], runs[["factor:clutch.area_scale"]]).table
    assert runs["factor:clutch.area_scale"].equals(ref["clutch.area_scale"])
    for col in ("clutch.outer_radius", "clutch.inner_radius"):
        assert runs[col].equals(ref[col]), col
    assert runs["peak_disc_temperature"].equals(ref["peak_disc_temperature"])


def test_nominal_values_of_the_nan_rules_are_those_the_model_uses(tmp_path):
    # every parameter whose NaN stands for a rule ("from-oil", "supply", "ambient"):
    # running with the nominal value set explicitly gives the very run of the rule
    from cstsim.analysis.study import model_value
    from cstsim.model.params import SPECIAL_WORDS, load_parameter_set

    # each rule on a set that leaves it to the rule: cst-example, cst-example-cooled (the
    # HTC delay from the flow) or cst-example with the effusivity split
    sets = [
        load_parameter_set("cst-example"),
        load_parameter_set("cst-example-cooled"),
        load_parameter_set("cst-example").with_overrides(
            {"thermal.separator_heat_fraction": "effusivity"}, "test"
        ),
    ]
    pset = sets[0]
    base = pset.resolved()
    for name, word in SPECIAL_WORDS.items():
        ps = next((s for s in sets if math.isnan(s.resolved()[name])), None)
        assert ps is not None, name  # some set leaves it to its rule
        nominal = cstsim.simulate("cst-start", ps, duration=100.0).summary
        value = model_value(name, ps.resolved())
        assert math.isfinite(value), (name, word)
        run = cstsim.simulate("cst-start", ps, duration=100.0, overrides={name: value})
        for key in ("peak_disc_temperature", "clutch_heat", "lockup_time"):
            assert run.summary[key] == nominal[key], (name, key)
    # controller.lockup_pressure = "supply" used to have "no nominal value"
    f = _study_file(tmp_path, '[[factor]]\nname = "controller.lockup_pressure"\nrelative = 0.1\n')
    assert load_study(f).factors[0].nominal == base["actuator.supply_pressure"]


def test_a_temperature_spread_is_read_as_a_difference(tmp_path):
    def factor(std_line):
        body = (
            '[[factor]]\nname = "thermal.ambient_temperature"\ndistribution = "normal"\n'
            f'mean = "40 degC"\n{std_line}'
        )
        return load_study(_study_file(tmp_path, body)).factors[0]

    assert factor('std = "2 K"\n').args == (40.0, 2.0)
    assert factor('std = "1500 mK"\n').args == (40.0, 1.5)
    assert factor("std = 2\n").args == (40.0, 2.0)
    with pytest.raises(ParameterError, match="needs 'std'"):
        factor("")
    with pytest.raises(ParameterError, match=r"std: .*temperature difference.*\"2 K\""):
        factor('std = "2 degC"\n')
    with pytest.raises(ParameterError, match="needs std > 0"):
        factor('std = "0 K"\n')


def test_run_spec_reports_every_problem_of_its_overrides():
    with pytest.raises(ParameterError) as exc:
        RunSpec.create("cst-start", overrides={"scenario.bogus": 1, "clutch.bogus": 2})
    assert "scenario.bogus" in str(exc.value) and "clutch.bogus" in str(exc.value)


def test_morris_and_monte_carlo_leave_no_figure_open():
    import matplotlib.pyplot as plt

    study = load_study("cst-start-uncertainty")
    study.factors = study.factors[:2]
    study.settings["morris"]["trajectories"] = 2
    study.settings["mc"].update(n=6, temperature_limit="140 degC")
    plt.close("all")
    for method in ("morris", "mc"):
        res = sensitivity.ANALYSES[method](study)
        assert plt.get_fignums() == [], method  # drawn when saved, as OAT and Sobol
        assert res.figures and all(callable(f) for f in res.figures.values()), method
        for build in res.figures.values():
            plt.close(build())
    assert "exceedance" in res.tables


def test_a_study_with_failed_runs_writes_its_outputs_and_exits_4(tmp_path, capsys):
    """Runs the core refuses (an inner radius drawn beyond the outer one) are counted and
    their first reason given; the study is written, and the exit status says runs failed
    so that a script running studies notices."""
    from cstsim.cli import main
    from cstsim.cli.common import RUNS_FAILED

    study = tmp_path / "fails.toml"
    study.write_text(
        '[study]\nname = "fails"\nscenario = "thermal-step"\nduration = "20 s"\n'
        "[mc]\nn = 12\nseries_points = 11\n"
        '[[factor]]\nname = "clutch.inner_radius"\nlow = "30 mm"\nhigh = "70 mm"\n'
    )
    out = tmp_path / "out"
    assert main(["sensitivity", "mc", str(study), "--out", str(out), "--workers", "1"]) == (
        RUNS_FAILED
    )
    text = capsys.readouterr().out
    # the outer radius is 62.8 mm: about a fifth of the uniform draws lie beyond it
    assert re.search(r"12 runs \(([1-9]|1[01]) failed\)", text), text
    assert "must be smaller than clutch.outer_radius" in text
    assert (out / "summary.json").is_file()
