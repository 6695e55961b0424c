"""The command line as a user meets it."""

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]  # the repository
DATA = ROOT / "tests" / "data"


def test_run_default_writes_outputs(cli, tmp_path):
    res = cli("run", "--out", str(tmp_path / "o"))
    assert res.returncode == 0, res.stderr
    assert "peak disc temperature" in res.stdout
    for name in ("timeseries.csv", "summary.json", "overview.png"):
        assert (tmp_path / "o" / name).stat().st_size > 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["scenario"] == "cst-start"
    for key in ("peak_disc_temperature", "time_of_peak", "clutch_heat", "lockup_time"):
        assert key in summary
    assert {
        "input_work",
        "load_work",
        "clutch_heat",
        "kinetic_energy_change",
        "relative_residual",
    } <= set(summary["energy"])
    assert {
        "steps",
        "rhs_evaluations",
        "jacobian_evaluations",
        "rejected_steps",
        "wall_time",
    } <= set(summary["solver"])
    header = (tmp_path / "o" / "timeseries.csv").read_text().splitlines()[0].split(",")
    header = [h.split(" [")[0] for h in header]  # "name [unit]"
    for col in (
        "time",
        "omega_sun",
        "omega_carrier",
        "omega_ring",
        "tau_sun",
        "tau_load",
        "tau_clutch",
        "mesh_force",
        "pressure",
        "applied_force",
        "friction_coefficient",
        "clutch_power",
        "disc_temperature",
        "htc",
        "locked",
    ):
        assert col in header


def test_bad_parameter_file_lists_every_fault(cli, tmp_path):
    res = cli("run", "--params", str(DATA / "bad_params.toml"), "--out", str(tmp_path / "o"))
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    expected = {
        "gearbox.sun_inertia": "> 0",
        "clutch.inner_radius": "smaller than clutch.outer_radius",
        "clutch.outer_radus": "did you mean 'clutch.outer_radius'",
        "clutch.piston_area": "expected an area",
        "thermal.separator_density": "finite",
    }
    for key, reason in expected.items():
        hits = [ln for ln in lines if key in ln]
        assert len(hits) == 1, (key, lines)
        assert "bad_params.toml" in hits[0] and reason in hits[0], hits[0]
    assert len(lines) == len(expected), lines
    assert not (tmp_path / "o").exists()


def test_params_show_json_resolves_si(cli):
    res = cli("params", "show", "cst-example", "--set", "motor.speed=1000 rpm", "--json")
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert abs(data["motor"]["speed"] - 1000 * 2 * 3.141592653589793 / 60) < 1e-9
    assert data["actuator"]["supply_pressure"] == 69e5
    assert data["clutch"]["lockup_model"] == "stick-slip"


def test_params_show_rejects_wrong_unit(cli):
    res = cli("params", "show", "cst-example", "--set", "clutch.outer_radius=12 kN")
    assert res.returncode == 2
    assert "clutch.outer_radius" in res.stderr and "length" in res.stderr
    assert "Traceback" not in res.stderr


def test_set_selects_constant_htc(cli, tmp_path):
    res = cli(
        "run", "thermal-step", "--set", "thermal.htc=375", "--no-plot", "--out", str(tmp_path)
    )
    assert res.returncode == 0, res.stderr
    from cstsim.files import read_table

    df = read_table(tmp_path / "timeseries.csv")
    # the HTC lag state settles on the constant to within rounding (1 ulp); the file holds
    # every digit
    assert ((df["htc"] - 375.0).abs() <= 1e-12 * 375.0).all()
    assert df.attrs["units"]["htc"] == "W/m^2/K"


def test_unknown_scenario_suggests(cli):
    res = cli("run", "cst-strat")
    assert res.returncode == 2
    assert "did you mean 'cst-start'" in res.stderr


def test_scenarios_and_params_list(cli):
    res = cli("scenarios")
    assert res.returncode == 0
    for name in ("thermal-step", "torque-step", "gear-ramp", "cst-start"):
        assert name in res.stdout
    res = cli("params", "list")
    assert res.returncode == 0
    assert "ivanovic2009" in res.stdout and "gearbox.ring_radius" in res.stdout


def test_validate_passes(cli):
    res = cli("validate")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "FAIL" not in res.stdout


def test_docs_list_every_output_column():

    from cstsim.core import OUTPUTS

    text = (ROOT / "docs" / "outputs.md").read_text()
    missing = [c.name for c in OUTPUTS if f"`{c.name}`" not in text]
    assert not missing, f"docs/outputs.md does not describe {missing}"


def test_docs_list_every_summary_key(tmp_path):

    from cstsim.cli import main

    out = tmp_path / "o"
    assert main(["run", "thermal-step", "--no-plot", "--out", str(out), "--limit", "htc>=0"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    text = (ROOT / "docs" / "outputs.md").read_text()
    missing = [k for k in summary if f"`{k}`" not in text and f"`{k}." not in text]
    assert not missing, f"docs/outputs.md does not describe summary.json keys {missing}"


def test_each_sensitivity_method_has_its_own_help():
    from cstsim.analysis.study import SECTION_KEYS
    from cstsim.cli.sensitivity import METHODS

    assert set(METHODS) == set(SECTION_KEYS)
    for method, (_, text) in METHODS.items():
        # the help names every setting the method reads, and only those
        named = text.split(f"Study settings: [{method}] ", 1)[1].rstrip(".").split(", ")
        assert set(named) == SECTION_KEYS[method], method


def test_run_prints_the_belt_and_the_oil(cli, tmp_path):
    """The numbers of a rating check are on the terminal, not only in summary.json: the
    belt's peak tension and the head pulley's slip margin, the oil's peaks and the mesh
    loss; each line's numbers are the summary's."""
    r = cli(
        *("run", "belt-3km-start", "--duration", "20", "--no-plot", "--out"),
        str(tmp_path / "b"),
    )
    assert r.returncode == 0, r.stderr
    belt = json.loads((tmp_path / "b" / "summary.json").read_text())["belt"]
    assert f"belt peak tension      {belt['peak_tension'] / 1e3:.0f} kN" in r.stdout
    assert f"slip margin {belt['min_slip_margin'] / 1e3:.0f} kN" in r.stdout
    r = cli(
        *("run", "--params", "cst-example-cooled", "--set", "gearbox.mesh_loss=2.5 %"),
        *("--duration", "100", "--no-plot", "--out", str(tmp_path / "c")),
    )
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert f"sump peak {s['cooling']['peak_sump_temperature']:.2f} degC" in r.stdout
    assert f"mesh and bearing loss  {s['energy']['mesh_heat'] / 1e6:.4g} MJ" in r.stdout
