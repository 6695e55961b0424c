"""cstsim sweep: a grid through the batch engine gives what separate runs give."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import cstsim
from cstsim.analysis.batch import RunSpec
from cstsim.analysis.sweep import parse_axis, run_sweep
from cstsim.cli import main
from cstsim.cli.common import RUNS_FAILED
from cstsim.errors import ParameterError
from cstsim.files import read_table


def test_a_sweep_equals_separate_runs(tmp_path):
    out = tmp_path / "s"
    assert main(["sweep", "cst-start", "--vary", "controller.ramp_time=30s..90s:7",
                 "--out", str(out), "--no-plot"]) == 0  # fmt: skip
    table = read_table(out / "sweep.csv")
    assert list(table["controller.ramp_time"]) == [30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0]
    for _, row in table.iterrows():
        single = cstsim.simulate(
            "cst-start", overrides={"controller.ramp_time": row["controller.ramp_time"]}
        ).summary
        # the batch runs the same C model from the same template: the same numbers
        assert row["peak_disc_temperature"] == single["peak_disc_temperature"]
        assert row["clutch_heat"] == single["clutch_heat"]
        assert row["lockup_time"] == single["lockup_time"]
    assert (out / "sweep.md").read_text().startswith("| controller.ramp_time [s] |")


def test_two_axes_make_a_grid_and_a_contour(tmp_path):
    out = tmp_path / "g"
    args = ["sweep", "cst-start", "--vary", "controller.ramp_time=40s,60s", "--vary",
            "load.scale=0.9..1.1:3", "--out", str(out), "--limit", "disc_temperature<=121degC",
            "--set", "scenario.duration=120"]  # fmt: skip
    code = main(args)
    table = read_table(out / "sweep.csv")
    assert len(table) == 6 and (out / "sweep.png").stat().st_size > 0
    # the parameters load.scale sets are written in their own units, not as numbers
    header = next(ln for ln in (out / "sweep.csv").read_text().splitlines() if ln[0] != "#")
    assert "load.inertia [kg*m^2]" in header and "load.torque [N*m]" in header
    # more load: more heat at the same ramp
    heat = table.pivot(index="load.scale", columns="controller.ramp_time", values="clutch_heat")
    assert np.all(np.diff(heat.to_numpy(), axis=0) > 0)
    summary = json.loads((out / "summary.json").read_text())
    passed = [all(v["passed"] for v in row) for row in summary["limits"]]
    assert code == (0 if all(passed) else 3) and not all(passed) and any(passed)


def test_load_scale_multiplies_every_load_term():
    spec = RunSpec.create("cst-start", duration=20.0)
    res = run_sweep(spec, [parse_axis("load.scale=1,1.2")])
    base = spec.params.resolved()
    for k in ("load.inertia", "load.coulomb_torque", "load.breakaway_torque"):
        assert res.table[k].iloc[1] == pytest.approx(1.2 * base[k], rel=1e-15)


@pytest.mark.parametrize(
    "text, message",
    [
        ("controller.ramptime=30s..90s:7", "did you mean 'controller.ramp_time'"),
        ("controller.ramp_time=30m..90s:7", "expected a time"),
        ("controller.ramp_time", "expected NAME=LOW..HIGH:N"),
        ("clutch.area=1..2:3", "not a parameter (the friction area"),
        ("controller.ramp_time=30s..90s:0", "N must be at least 1"),
    ],
)
def test_bad_axes_are_named(text, message):
    with pytest.raises(ParameterError, match=message.replace("(", r"\(")):
        parse_axis(text)


def test_a_huge_grid_is_refused_before_running():
    spec = RunSpec.create("cst-start", duration=10.0)
    axes = [parse_axis("controller.ramp_time=10..90:1000"), parse_axis("load.scale=0.5..2:1000")]
    with pytest.raises(ParameterError, match="at most 100,000"):
        run_sweep(spec, axes)


def test_a_failed_point_is_named_with_its_reason_on_the_terminal(tmp_path, capsys):
    """A point the core refuses fails alone; the terminal names its values and the
    core's reason, as the table's error column has it, and the exit status says that
    runs failed (4), over a limit the others pass."""
    out = tmp_path / "f"
    args = ["sweep", "gear-ramp", "--vary", "clutch.separator_discs=-1,12", "--out", str(out),
            "--no-plot"]  # fmt: skip
    assert main(args) == RUNS_FAILED
    text = capsys.readouterr().out
    assert "2 runs (1 failed)" in text
    # the failed run's results are empty cells, and the columns carry their units
    assert "NaN" not in text and "peak_disc_temperature [degC]" in text
    assert (
        "failed: clutch.separator_discs = -1: clutch.separator_discs must be a whole number" in text
    )
    table = read_table(out / "sweep.csv")
    assert table["error"].iloc[0].startswith("clutch.separator_discs must be a whole number")
    # the good point alone exits 0; with a limit it passes, the failed run still says 4
    assert main(["sweep", "gear-ramp", "--vary", "clutch.separator_discs=12", "--out",
                 str(out), "--no-plot", "--overwrite"]) == 0  # fmt: skip
    assert main([*args, "--overwrite", "--limit", "clutch_heat<=1TJ"]) == RUNS_FAILED


def test_a_sweeps_point_reruns_with_its_multiplier_in_set(tmp_path):
    """load.scale (and the other multipliers) given to a run sets what it sets in a
    sweep: the run gives the sweep's row to the last bit; a parameter given beside it
    wins; a non-positive one, or one on a belt set, is refused."""
    out = tmp_path / "m"
    assert main(["sweep", "cst-start", "--vary", "load.scale=1.2", "--out", str(out),
                 "--no-plot", "--set", "scenario.duration=120"]) == 0  # fmt: skip
    row = read_table(out / "sweep.csv").iloc[0]
    single = cstsim.simulate("cst-start", overrides={"load.scale": 1.2}, duration=120.0)
    assert single.summary["clutch_heat"] == row["clutch_heat"]
    assert single.summary["peak_disc_temperature"] == row["peak_disc_temperature"]
    both = cstsim.simulate(
        "cst-start", overrides={"load.scale": 1.2, "load.inertia": 62500.0}, duration=120.0
    )
    given = both.params.resolved()
    assert given["load.inertia"] == 62500.0
    # 1.2 x the set's 40 kN m, to the rounding of that product
    assert given["load.coulomb_torque"] == pytest.approx(1.2 * 40e3, rel=1e-12)
    with pytest.raises(ParameterError, match=r"load.scale: must be a multiplier > 0"):
        cstsim.simulate("cst-start", overrides={"load.scale": -1})
    with pytest.raises(ParameterError, match=r"load.scale: parameter set belt-3km takes"):
        cstsim.simulate("belt-3km-start", overrides={"load.scale": 1.2})


def test_a_sweep_refuses_what_its_runs_would_refuse_or_ignore(tmp_path, capsys):
    """A follower's setting swept on a scenario without followers (two equal rows before),
    a follower's distance its entry sets, and --set beside --vary of one name are input
    errors before any run; the grid's values are the ones shown (0.4, not linspace's
    0.39999999999999997), and summary.json keeps the --set values."""
    out = str(tmp_path / "s")
    assert main(["sweep", "cst-start", "--vary", "drive.share=0.4,0.6", "--out", out]) == 2
    assert "has no follower drives" in capsys.readouterr().err
    booster = str(Path(__file__).parents[1] / "examples" / "belt-3km-booster.toml")
    assert main(["sweep", booster, "--vary", "drive.distance=600m,900m", "--out", out]) == 2
    assert "the `distance` of its [[drives]] entry" in capsys.readouterr().err
    args = ["sweep", "gear-ramp", "--vary", "controller.ramp_time=30s..50s:3", "--out", out]
    assert main([*args, "--set", "controller.ramp_time=40s"]) == 2
    assert "also swept by --vary controller.ramp_time" in capsys.readouterr().err
    assert parse_axis("drive.share=0.3..0.7:5").values == (0.3, 0.4, 0.5, 0.6, 0.7)
    wrap = parse_axis("belt.wrap_angle=200deg,240deg")  # shown as given, not 3.491 rad
    assert wrap.label == "belt.wrap_angle [deg]"
    assert wrap.shown() == pytest.approx([200.0, 240.0], rel=1e-12)
    with pytest.raises(ParameterError, match="a scenario setting, which a sweep does not vary"):
        parse_axis("scenario.duration=100s,200s")
    assert main([*args, "--no-plot", "--set", "load.scale=1.1"]) == 0
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["overrides"] == {"load.scale": "1.1"}
