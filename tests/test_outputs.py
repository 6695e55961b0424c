"""How a run's results are written: units in every table, engineering units and
formats that read back exactly, pass/fail limits with an exit status, and an output
folder written all at once (no stale files, no symlinks followed, nothing of someone
else's deleted)."""

from __future__ import annotations

import json

import numpy as np
import openpyxl
import pandas as pd
import pytest

import cstsim
from cstsim.cli import main
from cstsim.core import OUTPUTS
from cstsim.files import RunOutput, read_table
from cstsim.model.result import FORWARD_NEGATIVE
from cstsim.model.units import RPM_PER_RAD_S

# independent of cstsim's table: what an engineer reads the SI columns in
EXPECTED = {"rad/s": RPM_PER_RAD_S, "Pa": 1e-5, "N": 1e-3, "N*m": 1e-3, "W": 1e-3, "J": 1e-6}
RTOL = 1e-12  # the files hold every digit; only the unit factor's rounding remains


@pytest.fixture(scope="module")
def run():
    return cstsim.simulate("cst-start", duration=40.0, output_interval=0.5)


def converted(run, forward_positive: bool) -> pd.DataFrame:
    si = run.timeseries
    out = si.copy()
    for c in OUTPUTS:
        f = EXPECTED.get(c.unit, 1.0)
        if forward_positive and c.name in FORWARD_NEGATIVE:
            f = -f
        out[c.name] = si[c.name] * f
    return out


def plain(columns) -> list[str]:
    return [c.split(" [", 1)[0] for c in columns]


def test_forward_negative_are_the_outputs_the_core_calls_negative():
    # the sign convention is the core's (its output descriptions); the flip must follow it
    negative = {c.name for c in OUTPUTS if "negative in normal operation" in c.description}
    assert set(FORWARD_NEGATIVE) == negative


def test_engineering_csv_reads_back_as_the_si_results_converted(run, tmp_path):
    run.save(tmp_path / "e", plot=False, output=_opts(units="engineering"))
    back = pd.read_csv(tmp_path / "e" / "timeseries.csv")
    assert back.columns[0] == "time [s]" and "omega_ring [rpm]" in back.columns
    assert "tau_clutch [kN*m]" in back.columns and "clutch_heat [MJ]" in back.columns
    back.columns = plain(back.columns)
    np.testing.assert_allclose(back.to_numpy(), converted(run, False).to_numpy(), rtol=RTOL)
    summary = json.loads((tmp_path / "e" / "summary.json").read_text())
    assert summary["units"]["pressure"] == "bar" and summary["output"]["units"] == "engineering"


def test_xlsx_and_parquet_read_back_exactly(run, tmp_path):
    opts = _opts(units="engineering", forward_positive=True, format="xlsx")
    run.save(tmp_path / "x", plot=False, output=opts)
    sheet = openpyxl.load_workbook(tmp_path / "x" / "timeseries.xlsx").active
    rows = list(sheet.iter_rows(values_only=True))
    assert rows[0][0] == "time [s]"
    got = pd.DataFrame(rows[1:], columns=plain(rows[0]))
    want = converted(run, True)
    np.testing.assert_allclose(got.to_numpy(dtype=float), want.to_numpy(), rtol=RTOL)
    assert (got["omega_carrier"].iloc[-1] > 0) and (run.timeseries["omega_carrier"].iloc[-1] < 0)
    run.save(tmp_path / "p", plot=False, output=_opts(format="parquet"))
    back = pd.read_parquet(tmp_path / "p" / "timeseries.parquet")
    np.testing.assert_array_equal(back.to_numpy(), run.timeseries.to_numpy())


def test_decimal_comma_csv(run, tmp_path):
    run.save(tmp_path / "d", plot=False, output=_opts(decimal_comma=True))
    text = (tmp_path / "d" / "timeseries.csv").read_text().splitlines()
    assert text[0].startswith("time [s];") and "," in text[2]
    back = pd.read_csv(tmp_path / "d" / "timeseries.csv", sep=";", decimal=",")
    np.testing.assert_allclose(back.to_numpy(dtype=float), run.timeseries.to_numpy(), rtol=0)
    again = read_table(tmp_path / "d" / "timeseries.csv")  # cstsim's reader tells by itself
    assert list(again.columns) == list(run.timeseries.columns)
    assert again.attrs["units"]["friction_coefficient"] == ""
    np.testing.assert_array_equal(again.to_numpy(dtype=float), run.timeseries.to_numpy())


def _opts(**kw):
    from cstsim.model.output import OutputOptions

    return OutputOptions(**kw)


def test_to_engineering_keeps_the_api_in_si(run):
    e = run.to_engineering()
    assert e.attrs["units"]["omega_ring"] == "rpm"
    assert run.timeseries["omega_ring"].iloc[0] == pytest.approx(
        e["omega_ring"].iloc[0] / RPM_PER_RAD_S, rel=1e-15
    )


def test_limits_pass_fail_and_exit_status(tmp_path, capsys):
    args = ["run", "cst-start", "--no-plot", "--set", "scenario.duration=80"]
    ok = main([*args, "--out", str(tmp_path / "a"), "--limit", "disc_temperature<=150degC"])
    assert ok == 0
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["limits_passed"] is True
    assert summary["limits"][0]["value"] == pytest.approx(summary["peak_disc_temperature"])
    bad = main([*args, "--out", str(tmp_path / "b"), "--limit", "clutch_heat<=10MJ"])
    assert bad == 3
    assert "FAIL  clutch_heat" in capsys.readouterr().out
    # a channel's extreme over the run, and a lower limit
    ok = main([*args, "--out", str(tmp_path / "c"), "--limit", "omega_motor>=1400rpm"])
    assert ok == 0
    v = json.loads((tmp_path / "c" / "summary.json").read_text())["limits"][0]["value"]
    # the smallest motor speed of the run: the PI motor droops a little under the load
    assert v == pytest.approx(1490 / RPM_PER_RAD_S, rel=0.01) and v < 1490 / RPM_PER_RAD_S
    # every batch result can be a run's limit, judged by the run's own value: the belt's
    # slip margin and the oxidation index were missing (NaN) and so always failed
    for name, text in [
        ("min_slip_margin", "min_slip_margin>=0N"),
        ("oxidation_index", "oxidation_index>=0h"),
    ]:
        folder = tmp_path / name
        rc = main(["run", "belt-3km-start", "--no-plot", "--set", "scenario.duration=40",
                   "--out", str(folder), "--limit", text])  # fmt: skip
        summary = json.loads((folder / "summary.json").read_text())
        assert rc == 0, summary["limits"]
        if name == "min_slip_margin":
            assert summary["limits"][0]["value"] == summary["belt"]["min_slip_margin"]
    # a limit on a result this configuration cannot have (no lube stream, no belt) is an
    # input error, not a FAIL of "none", and writes nothing
    capsys.readouterr()
    folder = tmp_path / "none"
    assert (
        main([*args, "--out", str(folder), "--limit", "peak_oil_outlet_temperature<=90degC"]) == 2
    )
    assert "it needs a lube stream through the pack" in capsys.readouterr().err
    assert not folder.exists()
    sweep = ["sweep", "cst-start", "--vary", "load.scale=1,1.1", "--limit", "min_slip_margin>=0N"]
    assert main([*sweep, "--out", str(folder), "--set", "scenario.duration=80"]) == 2
    assert "it needs a belt (load.model = belt)" in capsys.readouterr().err


@pytest.mark.parametrize(
    "text, message",
    [
        ("disc_temp<=150degC", "did you mean 'disc_temperature'"),
        ("clutch_heat<=20 m", "expected an energy"),
        ("clutch_heat=20MJ", "expected NAME<=VALUE"),
        ("clutch_heat<=nan", "cannot read 'nan'"),
    ],
)
def test_bad_limits_are_one_line_errors(tmp_path, capsys, text, message):
    assert main(["run", "--no-plot", "--out", str(tmp_path / "o"), "--limit", text]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


# ---- the output folder --------------------------------------------------------------


def test_a_rerun_leaves_no_stale_file(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "thermal-step", "--out", str(out)]) == 0
    assert (out / "overview.png").is_file()
    assert main(["run", "thermal-step", "--out", str(out), "--no-plot"]) == 0
    assert not (out / "overview.png").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["files"]) == {"timeseries.csv"} and len(summary["run_id"]) == 16


def test_a_folder_of_other_files_is_refused_without_overwrite(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert main(["run", "thermal-step", "--out", str(out), "--no-plot"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "keep me"
    assert main(["run", "thermal-step", "--out", str(out), "--no-plot", "--overwrite"]) == 0
    assert not (out / "notes.txt").exists()


def test_symlinks_are_not_followed(tmp_path, capsys):
    target = tmp_path / "elsewhere.json"
    target.write_text("precious")
    out = tmp_path / "o"
    assert main(["run", "thermal-step", "--out", str(out), "--no-plot"]) == 0
    (out / "summary.json").unlink()
    (out / "summary.json").symlink_to(target)  # planted in the output folder
    main(["run", "thermal-step", "--out", str(out), "--no-plot", "--overwrite"])
    assert target.read_text() == "precious"
    assert not (out / "summary.json").is_symlink()
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "real", target_is_directory=True)
    assert main(["run", "thermal-step", "--out", str(link), "--no-plot"]) == 2
    assert "symbolic link" in capsys.readouterr().err


def test_a_failed_run_leaves_the_earlier_outputs_whole(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "thermal-step", "--out", str(out), "--no-plot"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(RuntimeError), RunOutput(out) as run:
        run.write_text("timeseries.csv", "half a file")
        raise RuntimeError("stopped mid-write")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["o"]  # no partial folder left


def test_output_to_a_file_or_dev_null_is_one_line(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    for target in (f, "/dev/null"):
        assert main(["run", "thermal-step", "--out", str(target), "--no-plot"]) == 2
        err = capsys.readouterr().err
        assert "not a folder" in err and "Traceback" not in err


def test_the_user_configuration_and_the_scenario_set_the_output(tmp_path, monkeypatch):
    cfg = tmp_path / "config.toml"
    cfg.write_text('[output]\nunits = "engineering"\n')
    monkeypatch.setenv("CSTSIM_CONFIG", str(cfg))
    out = tmp_path / "o"
    assert main(["run", "thermal-step", "--out", str(out), "--no-plot"]) == 0
    assert "omega_ring [rpm]" in (out / "timeseries.csv").read_text().splitlines()[0]
    assert main(["run", "thermal-step", "--out", str(out), "--no-plot", "--units", "si"]) == 0
    assert "omega_ring [rad/s]" in (out / "timeseries.csv").read_text().splitlines()[0]
    cfg.write_text('[output]\nunit = "engineering"\n')
    assert main(["run", "thermal-step", "--out", str(out), "--no-plot"]) == 2
