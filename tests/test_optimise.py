"""Start-profile optimisation: the core's ramp shapes against closed forms, known optima
derived here, the built-in study against the default start, a robust result on a fresh
Monte Carlo sample, and the command's files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cstsim
from cstsim.analysis import optimise, optreport
from cstsim.analysis.batch import RunSpec, run_batch
from cstsim.analysis.limits import parse_limits
from cstsim.errors import ParameterError
from cstsim.files import read_table
from cstsim.model.params import load_parameter_set

ROOT = Path(__file__).resolve().parents[1]

CST = load_parameter_set("cst-example").resolved()
T0 = CST["controller.ramp_start"]  # 5 s


def _reference(t, w_free, start, T, p, tp, shape):
    """The ring reference written out here from its definition (docs/optimise.md): the
    belt's fraction of full speed b rises p*(t-start)/tp over the pre-tension, then from
    p to 1 over T, linearly or as (1 - cos(pi u))/2."""
    t = np.asarray(t, dtype=float)
    b = np.zeros_like(t)
    t1 = start + tp
    pre = (t >= start) & (t < t1)
    b[pre] = p * (t[pre] - start) / tp
    u = np.clip((t - t1) / T, 0.0, 1.0)
    s = u if shape == "linear" else 0.5 * (1.0 - np.cos(np.pi * u))
    main = t >= t1
    b[main] = p + (1.0 - p) * s[main]
    return w_free * (1.0 - b)


@pytest.mark.parametrize("shape", ["linear", "s-curve"])
def test_core_ramp_shapes_follow_their_closed_form(shape):
    over = {
        "controller.ramp_shape": shape,
        "controller.pretension_speed": 0.12,
        "controller.pretension_time": "8 s",
        "controller.ramp_time": "40 s",
    }
    r = cstsim.simulate("cst-start", overrides=over, duration=80.0, output_interval=0.25)
    t, w = r.outputs["time"], r.outputs["ring_speed_reference"]
    w_free = w[0]
    want = _reference(t, w_free, T0, 40.0, 0.12, 8.0, shape)
    # away from the pieces' ends (where the output may sit on either side of the
    # breakpoint) the core evaluates the same expression: agreement to rounding
    ends = np.array([T0, T0 + 8.0, T0 + 48.0])
    away = np.min(np.abs(t[:, None] - ends[None, :]), axis=1) > 1e-9
    np.testing.assert_allclose(w[away], want[away], rtol=0, atol=1e-9 * w_free)
    assert away.sum() > 300


def test_default_ramp_is_the_thesis_ramp():
    """The new options at their defaults, given explicitly, change nothing at all."""
    plain = cstsim.simulate("cst-start", duration=80.0)
    given = cstsim.simulate(
        "cst-start",
        duration=80.0,
        overrides={
            "controller.ramp_shape": "linear",
            "controller.pretension_speed": 0.0,
            "controller.pretension_time": 0.0,
        },
    )
    for name in ("disc_temperature", "clutch_heat", "omega_carrier"):
        np.testing.assert_array_equal(plain.outputs[name], given.outputs[name])


def test_pretension_speed_is_a_fraction():
    with pytest.raises(ParameterError, match="pretension_speed.*below 1"):
        cstsim.simulate("cst-start", overrides={"controller.pretension_speed": 1.0})


def _study(tmp_path: Path, body: str, name="s") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(body, encoding="utf-8")
    return path


KNOWN = """
[optimise]
name = "known"
scenario = "cst-start"
duration = "150 s"
overrides = {{ "thermal.htc" = 375 }}
objectives = ["{objective}"]
constraints = ["{constraint}"]
[single]
starts = 3
[[variable]]
name = "controller.ramp_time"
low = "20 s"
high = "120 s"
"""


def _lockup_lag() -> float:
    """How long after the ramp's end the clutch locks, for a 60 s ramp: measured once
    by a plain run; the known optima below are derived with it."""
    spec = RunSpec.create("cst-start", None, {"thermal.htc": 375.0}, duration=150.0)
    r = run_batch(spec, ["controller.ramp_time"], [[60.0]], progress=False)
    return float(r.table["lockup_time"].iloc[0]) - (T0 + 60.0)


@pytest.mark.parametrize(
    "objective, constraint, t_limit",
    [
        # the clutch heat grows with the ramp time (the slip falls linearly over T while
        # the clutch carries at least the belt's running torque, so Q >= tau_L w_R0 T / 2
        # rises with T): the least heat is the shortest ramp the minimum start time allows
        ("clutch_heat", "lockup_time >= 60 s", 60.0),
        # the acceleration falls as the ramp lengthens: the gentlest start is the
        # longest ramp the maximum start time allows
        ("max_output_acceleration", "lockup_time <= 70 s", 70.0),
    ],
)
def test_known_optimum_of_the_ramp_time(tmp_path, objective, constraint, t_limit):
    prob = optimise.load_problem(
        _study(tmp_path, KNOWN.format(objective=objective, constraint=constraint))
    )
    out = optimise.optimise(prob, progress=False)
    best = out.best_rows.iloc[0]
    # the ring reference reaches zero at ramp_start + T and the clutch locks with it, so
    # the limit binds at T* = t_limit - ramp_start; the PI's lag (a few hundredths of a
    # second, measured by _lockup_lag) is far inside the 1 % asked
    analytic = t_limit - T0
    assert abs(_lockup_lag()) < 0.1
    assert best["controller.ramp_time"] == pytest.approx(analytic, rel=0.01)
    assert bool(best["feasible"])


def _small(prob, population=16, generations=8):
    prob.settings["nsga2"] = {"population": population, "generations": generations}
    return prob


def test_builtin_study_lowers_the_heat_with_every_constraint_kept():
    prob = _small(optimise.load_problem("cst-start-gentle"), 20, 12)
    out = optimise.optimise(prob, progress=False)
    front = out.best_rows
    assert front["feasible"].all()
    for m in optreport.margins(out):
        assert m["margin"] is not None and m["margin"] >= 0, m
    # the default start, run on its own, is cst-start as shipped: its heat is the one a
    # plain run gives
    plain = cstsim.simulate("cst-start", duration=prob.spec.duration)
    assert out.default["clutch_heat"] == pytest.approx(plain.summary["clutch_heat"], rel=1e-6)
    # a creep phase and a shorter ramp start the belt with less slip work: even this small
    # search finds a start at least 5 % cooler in heat (the full study: about 20 %)
    assert front["clutch_heat"].min() < 0.95 * out.default["clutch_heat"]


ROBUST = """
[optimise]
name = "robust"
scenario = "cst-start"
duration = "150 s"
overrides = {{ "thermal.htc" = 375 }}
objectives = ["max_output_acceleration"]
constraints = ["peak_disc_temperature <= 200 degC"]
seed = 4
[single]
starts = 1
[robust]
samples = {samples}
probability = 0.9
[[robust.factor]]
name = "thermal.htc_scale"
distribution = "normal"
mean = 1.0
std = 0.1
[[variable]]
name = "controller.ramp_time"
low = "20 s"
high = "120 s"
"""


def test_robust_constraint_holds_on_a_fresh_monte_carlo_sample(tmp_path):
    prob = optimise.load_problem(_study(tmp_path, ROBUST.format(samples=100)))
    out = optimise.optimise(prob, progress=False)
    best = out.best_rows.iloc[0]
    T = float(best["controller.ramp_time"])
    # the constraint binds (a gentler start would be hotter), so the share is tight
    assert 20.0 < T < 120.0
    # a fresh, plain random sample of 1000 runs at the best: the peak keeps its limit in
    # 90 % of them; the sampling error of a share of 1000 is 0.95 %, and the asked
    # +-2 % leaves room for the optimiser's own 100-point estimate
    rng = np.random.default_rng(20261216)
    scale = rng.normal(1.0, 0.1, 1000)
    fresh = run_batch(
        prob.spec,
        ["controller.ramp_time", "thermal.htc_scale"],
        np.column_stack([np.full(1000, T), scale]),
        progress=False,
    )
    peaks = fresh.table["peak_disc_temperature"].to_numpy()
    assert (fresh.table["status"] == 0).all()
    share = float(np.mean(peaks <= 200.0))
    assert share == pytest.approx(0.9, abs=0.02)


def test_command_writes_a_scenario_that_reproduces_the_best(tmp_path):
    study = _study(
        tmp_path,
        KNOWN.format(objective="max_output_acceleration", constraint="lockup_time <= 70 s"),
    )
    out = tmp_path / "out"
    exe = Path(sys.executable).parent / "cstsim"
    done = subprocess.run(
        [str(exe), "optimise", str(study), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "margin of lockup_time <= 70 s at best.toml:" in done.stdout
    for name in ("candidates.csv", "best.csv", "best.toml", "report.html", "search.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    best = read_table(out / "best.csv")
    heat = [c for c in best.columns if c.startswith("clutch_heat")][0]
    # the scenario file runs as it stands, and gives the best candidate's start
    run = subprocess.run(
        [str(exe), "run", str(out / "best.toml"), "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    got = json.loads((tmp_path / "run" / "summary.json").read_text())
    # same model and tolerance; only the output grid differs (it stops the solver at
    # other times), which moves results by far less than rtol 1e-6 x 1000
    factor = 1e6 if "[MJ]" in heat else 1.0
    assert got["clutch_heat"] == pytest.approx(float(best[heat].iloc[0]) * factor, rel=1e-3)
    assert summary["margins"][0]["margin"] >= 0


def test_study_errors_name_what_to_fix(tmp_path):
    bad = KNOWN.format(objective="clutch_hat", constraint="lockup_tim <= 70 s")
    bad = bad.replace('name = "controller.ramp_time"', 'name = "controller.ramp_shape"')
    with pytest.raises(ParameterError) as err:
        optimise.load_problem(_study(tmp_path, bad))
    text = str(err.value)
    assert "clutch_hat" in text and "clutch_heat" in text  # with the suggestion
    assert "lockup_tim" in text
    assert "controller.ramp_shape" in text


def test_spline_profile_is_the_ring_reference_table(tmp_path):
    body = KNOWN.format(objective="clutch_heat", constraint="lockup_time <= 80 s")
    body = body.replace("[single]\nstarts = 3", "[single]\nstarts = 1\nmax_evaluations = 6")
    body += '[profile]\nshape = "spline"\nknots = 2\n'
    body += "".join(
        f'[[variable]]\nname = "profile.increment_{k}"\nlow = 0.2\nhigh = 5\n' for k in (1, 2, 3)
    )
    prob = optimise.load_problem(_study(tmp_path, body))
    ev = optimise.Evaluator(prob)
    x = np.array([60.0, 1.0, 1.0, 1.0])  # equal increments: the spline is the line u
    spec = ev.spec_of(x)
    table = spec.scenario.inputs["ring_speed_reference"]
    assert len(table.time) > 100 and np.all(np.diff(table.value) <= 0)
    # through equally spaced, equally high knots the monotone cubic is the straight
    # line, so this candidate is the core's own linear ramp, up to the table's
    # interpolation and the lag of its many breakpoints
    m = ev(np.array([x]))[0]
    spec_lin = RunSpec.create("cst-start", None, {"thermal.htc": 375.0}, duration=150.0)
    lin = run_batch(spec_lin, ["controller.ramp_time"], [[60.0]], progress=False)
    assert m["clutch_heat"] == pytest.approx(float(lin.table["clutch_heat"].iloc[0]), rel=1e-3)
    out = optimise.optimise(prob, progress=False)
    assert len(out.table) >= 2 and np.isfinite(out.table["clutch_heat"]).all()


def test_cooling_and_belt_results_are_batch_results_a_study_can_limit():
    """The batch engine gives the cooling's and the belt's results (so an optimisation
    or a sweep can constrain them): the same numbers a single run's summary reports, and
    NaN where the configuration has none of them."""
    plain = run_batch(RunSpec.create("cst-start", None, {}, duration=150.0), [], [[]])
    cooled_spec = RunSpec.create("cst-start", "cst-example-cooled", {}, duration=150.0)
    cooled = run_batch(cooled_spec, [], [[]]).table.iloc[0]
    belt_spec = RunSpec.create("belt-3km-start", None, {}, duration=150.0)
    belt = run_batch(belt_spec, [], [[]]).table.iloc[0]
    new = ["peak_sump_temperature", "peak_oil_outlet_temperature", "peak_belt_tension"]
    assert plain.table[new].isna().all().all()
    c = cstsim.simulate("cst-start", "cst-example-cooled", duration=150.0).summary["cooling"]
    # the oil's peaks are taken at the accepted steps and the output rows, not located:
    # a single run has rows a batch run has not, so they may differ by what the oil
    # changes between two steps (the slow sump: far less; the outlet: 6e-5 here)
    assert cooled["peak_sump_temperature"] == pytest.approx(c["peak_sump_temperature"], rel=1e-5)
    assert cooled["peak_oil_outlet_temperature"] == pytest.approx(
        c["peak_outlet_temperature"], rel=1e-3
    )
    assert cooled["oxidation_index"] == pytest.approx(c["oxidation_index"], rel=1e-6)
    s = cstsim.simulate("belt-3km-start", duration=150.0).summary["belt"]
    # the belt's extremes are taken at the accepted steps (and output rows), so the two
    # runs see them at slightly different instants: a tension to 1e-3
    assert belt["peak_belt_tension"] == pytest.approx(s["peak_tension"], rel=1e-3)
    low = min(s["min_tension_carry"], s["min_tension_return"])
    assert belt["min_belt_tension"] == pytest.approx(low, rel=1e-3)
    assert belt["min_slip_margin"] == pytest.approx(s["min_slip_margin"], rel=1e-2)
    limits = parse_limits(["peak_sump_temperature <= 80 degC", "min_belt_tension >= 20 kN"])
    assert [lim.unit for lim in limits] == ["degC", "N"]


def test_a_motor_current_limit_binds_on_a_motor_on_the_line():
    # the shipped example: the least clutch heat with an induction motor whose current
    # during the start may not pass 560 A
    prob = optimise.load_problem(ROOT / "examples" / "current-limited.toml")
    out = optimise.optimise(prob, progress=False)
    best = out.best_rows.iloc[0]
    assert bool(best["feasible"])
    assert best["peak_motor_current"] <= 560.0 * (1 + 1e-6)  # COBYLA's feasibility
    # the limit is what stops a shorter ramp: without it the least heat within the
    # start time is a shorter ramp, which draws more current
    t = float(best["controller.ramp_time"])
    runs = run_batch(prob.spec, ["controller.ramp_time"], [[t], [0.8 * t]], progress=False).table
    assert runs["peak_motor_current"].iloc[1] > 560.0
    assert runs["clutch_heat"].iloc[1] < runs["clutch_heat"].iloc[0]
