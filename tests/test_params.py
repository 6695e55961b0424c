"""Parameter sets, units and scenarios: reading, validation and error messages."""

import math
import re

import pytest

import cstsim
from cstsim.errors import ParameterError
from cstsim.files import builtin_path, resolve_builtin
from cstsim.model import simulation
from cstsim.model.params import load_parameter_set
from cstsim.model.units import UnitError, to_unit


@pytest.mark.parametrize(
    ("text", "unit", "value"),
    [
        ("69 bar", "Pa", 69e5),
        ("1490 rpm", "rad/s", 1490 * 2 * math.pi / 60),
        ("450 mm", "m", 0.45),
        ("40 degC", "degC", 40.0),
        ("313.15 K", "degC", 40.0),
        ("-1.35e-4 1/K", "1/K", -1.35e-4),
        ("-1.35e-4 1/degC", "1/K", -1.35e-4),
        ("25 bar*s/rad", "Pa*s", 25e5),
        (12.5, "m", 12.5),
        ("0.12", "", 0.12),
    ],
)
def test_units(text, unit, value):
    assert to_unit(text, unit) == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize(
    ("text", "unit", "message"),
    [
        ("12 kN", "m", "expected a length"),
        ("3 furlongz", "m", "unknown unit"),
        ("fast", "rad/s", "cannot read"),
    ],
)
def test_bad_units(text, unit, message):
    with pytest.raises(UnitError, match=message):
        to_unit(text, unit)


def test_builtin_sets_load_and_carry_their_values():
    iv = load_parameter_set("ivanovic2009")
    assert iv.values["clutch.outer_radius"] == 0.0628
    assert iv.values["thermal.ambient_temperature"] == 32.0
    assert iv.htc_table is not None and iv.htc_table.values.shape == (7, 7)
    cst = load_parameter_set("cst-example")
    assert cst.values["motor.speed"] == pytest.approx(156.0324, rel=1e-6)
    assert math.isnan(cst.values["clutch.viscous_drag"])  # computed from the oil data


def test_htc_table_is_the_documented_stand_in():
    t = load_parameter_set("ivanovic2009").htc_table
    for i, f_kn in enumerate([0, 3, 6, 9, 12, 15, 18]):
        for j, n in enumerate([0, 5, 10, 25, 50, 100, 200]):
            h = 375 * math.sqrt((n + 5) / 30) * (1.3 - 0.025 * f_kn)
            # the CSV is written with 4 decimals
            assert t.values[i, j] == pytest.approx(h, abs=5e-5)
    assert t.force[4] == 12e3 and t.speed[3] == pytest.approx(25 * 2 * math.pi / 60)


def test_user_file_overrides_a_builtin_set(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(
        '[set]\nbase = "cst-example"\nname = "mine"\n[clutch]\nreturn_spring_force = "18 kN"\n'
    )
    p = load_parameter_set(f)
    assert p.name == "mine"
    assert p.values["clutch.return_spring_force"] == 18e3
    assert p.values["clutch.piston_area"] == 0.02  # inherited
    assert p.origin["clutch.return_spring_force"].endswith("mine.toml")
    r = cstsim.simulate("cst-start", params=f, duration=20)
    assert r.summary["parameter_set"] == "mine"


def test_every_problem_is_reported_at_once(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(
        '[gearbox]\nring_radius = "-1 m"\nsun_teeth = 2.5\n'
        '[clutch]\nlockup_model = "stik-slip"\n[thermo]\nx = 1\n'
    )
    with pytest.raises(ParameterError) as err:
        load_parameter_set(f)
    text = "\n".join(err.value.problems)
    assert len(err.value.problems) == 4, text
    assert "gearbox.ring_radius: must be > 0" in text
    assert "gearbox.sun_teeth: must be a whole number" in text
    assert "did you mean 'stick-slip'" in text
    assert "thermo: unknown section (did you mean 'thermal'?)" in text


def test_missing_values_are_named_with_the_scenario(tmp_path):
    f = tmp_path / "partial.toml"
    f.write_text('[set]\nbase = "ivanovic2009"\n')
    with pytest.raises(ParameterError) as err:
        cstsim.simulate("gear-ramp", params=f)
    text = "\n".join(err.value.problems)
    assert "gearbox.ring_radius: is needed here but not given" in text
    assert "scenario gear-ramp uses it" in text


def test_invalid_toml_is_a_parameter_error(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("[clutch\nouter_radius = 1\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_parameter_set(f)


def test_bad_htc_table_file(tmp_path):
    t = tmp_path / "t.csv"
    t.write_text("F [kN] / n [rpm],0,10\n0,100,200\n5,100\n")
    f = tmp_path / "p.toml"
    f.write_text(f'[set]\nbase = "ivanovic2009"\n[thermal]\nhtc = "{t}"\n')
    with pytest.raises(ParameterError, match="every row needs 3 columns"):
        load_parameter_set(f)


def test_user_htc_table_is_used(tmp_path):
    t = tmp_path / "flat.csv"
    t.write_text("# a flat map\nF [kN] / n [rpm],0,100\n0,500,500\n20,500,500\n")
    r = cstsim.simulate("thermal-step", overrides={"thermal.htc": str(t)})
    # constant through delay and lag; only the rounding of the interpolation remains
    assert r.timeseries["htc"].to_numpy() == pytest.approx(500.0, rel=1e-13)


def test_scenario_settings_and_inputs_can_be_overridden():
    r = cstsim.simulate(
        "thermal-step",
        overrides={"scenario.duration": "60 s", "scenario.inputs.clutch_torque": "100 N*m"},
    )
    assert r.timeseries["time"].iloc[-1] == 60.0
    assert (r.timeseries["tau_clutch"] == 100.0).all()


def test_bad_scenario_settings():
    with pytest.raises(ParameterError, match="did you mean 'duration'"):
        cstsim.simulate("thermal-step", overrides={"scenario.durration": 10})
    with pytest.raises(ParameterError, match="unknown input signal"):
        cstsim.simulate("thermal-step", overrides={"scenario.inputs.slipspeed": 1})
    with pytest.raises(ParameterError, match="must be a time > 0"):
        cstsim.simulate("thermal-step", overrides={"scenario.duration": -5})


def test_problems_of_every_stage_are_reported_together():
    with pytest.raises(ParameterError) as err:
        cstsim.simulate(
            "cst-start",
            overrides={"scenario.duration": -5, "motor.speed": "50 Hz", "clutch.outer": 1},
        )
    text = "\n".join(err.value.problems)
    assert len(err.value.problems) == 3, text
    assert "ambiguous unit 'Hz' for a rotational speed" in text and "did you mean" in text


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"load.coulomb_torque": "60 kN*m"}, "must be at least load.coulomb_torque"),
        ({"gearbox.ring_teeth": 20}, "must be larger than gearbox.sun_teeth"),
        ({"thermal.ambient_temperature": "-300 degC"}, "below absolute zero"),
        ({"clutch.friction_offset": -0.1}, "friction coefficient of"),
        ({"clutch.friction_slope": 1.0}, "must lie in (0, 1]"),
    ],
)
def test_physically_impossible_values_are_refused(overrides, message):
    with pytest.raises(ParameterError, match=re.escape(message)):
        cstsim.simulate("cst-start", overrides=overrides, duration=5)


def test_ramp_time_zero_is_a_step():
    r = cstsim.simulate("cst-start", overrides={"controller.ramp_time": 0}, duration=60)
    df = r.timeseries
    assert (df[df["time"] >= 5.0]["ring_speed_reference"] == 0.0).all()
    assert r.summary["lockup_time"] is not None


def test_start_problems_are_warned_about():
    w = cstsim.simulate("cst-start", overrides={"motor.torque_limit": "100 N*m"}).summary[
        "warnings"
    ]
    assert any("motor slowed" in x for x in w)
    # 69 Pa, written with its unit (a plain 69 would be refused as implausible)
    w = cstsim.simulate(
        "cst-start", overrides={"actuator.supply_pressure": "69 Pa"}, duration=60
    ).summary["warnings"]
    assert any("never broke away" in x for x in w) and any("never locked" in x for x in w)


def test_scenario_file_with_a_table_input(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        '[scenario]\nparams = "ivanovic2009"\nduration = "30 s"\n'
        'kinematics = "prescribed-slip"\nclutch_control = "prescribed-force"\n'
        '[inputs.slip_speed]\ntime = [0, 30]\nvalue = ["20 rpm", "20 rpm"]\n'
        '[inputs.applied_force]\ntime = ["0 s", "10 s", "10 s", "30 s"]\n'
        'value = ["6 kN", "6 kN", "12 kN", "12 kN"]\n'
    )
    r = cstsim.simulate(f)
    df = r.timeseries
    before = df[df["time"] < 10]["applied_force"]
    after = df[df["time"] > 10]["applied_force"]
    assert (before == 6e3).all() and (after == 12e3).all()


def test_builtin_names_and_paths_resolve_alike(tmp_path):
    path, label = resolve_builtin("params", "cst-example", "parameter set", "sets")
    assert path == builtin_path("params", "cst-example") and label == "cst-example.toml"
    own = tmp_path / "my.toml"
    own.write_text("[motor]\nspeed = '1000 rpm'\n")
    assert resolve_builtin("params", own, "parameter set", "sets") == (own, str(own))
    with pytest.raises(ParameterError) as err:
        resolve_builtin("params", "cst-exampel", "parameter set", "sets")
    assert str(err.value) == (
        "cst-exampel: no such parameter set; built-in sets are belt-3km, cst-example, "
        "cst-example-cooled, ivanovic2009 (did you mean 'cst-example'?), or give a path to a "
        ".toml file"
    )
    with pytest.raises(cstsim.ScenarioError, match="no such scenario; built-in scenarios are"):
        cstsim.simulate("cst-strat")
    # a path that is not there is said to be missing, with where it was looked for
    missing = tmp_path / "sets" / "mine.toml"
    with pytest.raises(ParameterError) as err:
        resolve_builtin("params", missing, "parameter set", "sets")
    assert str(err.value).startswith(
        f"{missing}: no such parameter set file: {missing.resolve()} does not exist; "
        "built-in sets are belt-3km"
    )


def test_a_set_records_its_file(tmp_path, monkeypatch):
    builtin = load_parameter_set("cst-example")
    assert builtin.builtin and builtin.ref == "cst-example"
    (tmp_path / "my.toml").write_text('[set]\nbase = "cst-example"\n[motor]\nspeed = 150\n')
    monkeypatch.chdir(tmp_path)
    own = load_parameter_set("my.toml")  # a relative path
    assert not own.builtin and own.ref == str((tmp_path / "my.toml").resolve())
    # a copy with overrides still names the file, and does not share its tables
    changed = own.with_overrides({"motor.speed": 140}, "--set")
    assert changed.ref == own.ref and own.values["motor.speed"] == 150


def test_a_changed_file_is_read_again(tmp_path):
    # parsed sets are kept while their files are unchanged; an edit must be seen at once,
    # also in the HTC table a set names and in a set's base
    table = tmp_path / "map.csv"
    table.write_text("F [kN] / n [rpm], 0, 100\n0, 100, 200\n10, 300, 400\n")
    base = tmp_path / "base.toml"
    base.write_text('[set]\nbase = "cst-example"\n[thermal]\nhtc = "map.csv"\n')
    child = tmp_path / "child.toml"
    child.write_text('[set]\nbase = "base.toml"\n[clutch]\nreturn_spring_force = "10 kN"\n')
    first = load_parameter_set(str(child))
    assert first.values["clutch.return_spring_force"] == 10e3
    assert first.htc_table.values[0, 0] == 100.0
    first.values["clutch.return_spring_force"] = 1.0  # a caller's change stays its own
    assert load_parameter_set(str(child)).values["clutch.return_spring_force"] == 10e3
    child.write_text('[set]\nbase = "base.toml"\n[clutch]\nreturn_spring_force = "12 kN"\n')
    assert load_parameter_set(str(child)).values["clutch.return_spring_force"] == 12e3
    table.write_text("F [kN] / n [rpm], 0, 100\n0, 150, 200\n10, 300, 400\n")
    assert load_parameter_set(str(child)).htc_table.values[0, 0] == 150.0
    base.write_text('[set]\nbase = "cst-example"\n[thermal]\nhtc = 375\n')
    assert load_parameter_set(str(child)).values["thermal.htc"] == 375.0


@pytest.mark.parametrize(
    "key, plain, meant",
    [
        ("motor.speed", 1490, "'1490 rpm'"),
        ("thermal.ambient_temperature", 313, "'313 K'"),
        ("actuator.supply_pressure", 69, "'69 bar'"),
        ("clutch.outer_radius", 420, "'420 mm'"),
    ],
)
def test_an_implausible_plain_number_names_the_unit_meant(key, plain, meant):
    with pytest.raises(ParameterError, match=meant):
        cstsim.simulate("cst-start", overrides={key: plain}, duration=5.0)
    # the unit written out, or the explicit permission, lets it through
    cstsim.simulate("cst-start", overrides={key: plain}, duration=5.0, allow_implausible=True)


def test_a_plausible_plain_number_and_a_written_unit_pass():
    cstsim.simulate("cst-start", overrides={"motor.speed": 156.0}, duration=5.0)
    cstsim.simulate("cst-start", overrides={"motor.speed": "14228 rpm"}, duration=5.0)


def test_belt_settings_on_a_set_without_a_belt_are_refused():
    """belt-3km-start's own belt.elements = 50 on cst-example-cooled (a rigid conveyor)
    would have been ignored and the run shown as the belt's."""
    with pytest.raises(ParameterError, match="has no belt .*belt-3km"):
        simulation.prepare("belt-3km-start", "cst-example-cooled", {})
    with pytest.raises(ParameterError, match="--set: belt.load_factor"):
        simulation.prepare("cst-start", "cst-example", {"belt.load_factor": 1.2}, "--set")


def test_a_plain_wrap_angle_beyond_any_pulley_names_the_unit():
    """A plain 180 is read as 180 rad (29 turns) and gave slip limits of 1e23; a wrap
    beyond 720 deg (a tandem's lumped 420 deg is the most a set has) names the unit."""
    with pytest.raises(ParameterError, match="did you mean '180 deg'"):
        simulation.prepare("belt-3km-start", None, {"belt.wrap_angle": 180}, "--set")
    simulation.prepare(
        "belt-3km-start", None, {"belt.wrap_angle": "180 deg"}, "--set"
    )  # as written


def test_an_implausible_plain_number_suggests_a_unit_only_where_that_unit_helps():
    """A plain 1490 motor speed is 1490 rpm, plausibly; a plain 2000 degC initial
    temperature is not plausible as 2000 K either, and is not offered as such."""
    with pytest.raises(ParameterError) as err:
        cstsim.simulate(overrides={"motor.speed": 1490})
    assert "did you mean '1490 rpm'?" in str(err.value)
    with pytest.raises(ParameterError) as err:
        cstsim.simulate(overrides={"thermal.initial_temperature": 2000})
    text = str(err.value)
    assert "did you mean" not in text and "'2000 K' would be beyond it too" in text
    assert "allow_implausible=True in Python" in text


def test_a_sets_bad_values_and_its_implausible_plain_numbers_come_in_one_round(tmp_path):
    """A file with a wrong unit and a plain 1490 motor speed: both are said at once (the
    plain number came only once the unit was mended); allowed, the bad value alone."""
    f = tmp_path / "p.toml"
    f.write_text(
        '[set]\nbase = "cst-example"\n[clutch]\npiston_area = "18 bar"\n[motor]\nspeed = 1490\n'
    )
    with pytest.raises(ParameterError) as err:
        cstsim.simulate(params=f)
    problems = err.value.problems
    assert len(problems) == 2, problems
    assert "clutch.piston_area: expected an area" in problems[0]
    assert "motor.speed: the plain number 1490" in problems[1]
    with pytest.raises(ParameterError) as err:
        cstsim.simulate(params=f, allow_implausible=True)
    assert len(err.value.problems) == 1 and "piston_area" in err.value.problems[0]


def test_a_scenario_files_unknown_override_is_said_with_its_other_problems(tmp_path):
    """A misspelt override's name is a problem of the file, said with its scenario
    settings' problems, not only once those are fixed."""
    f = tmp_path / "bad.toml"
    f.write_text(
        '[scenario]\nparams = "belt-3km"\noutput_intervall = "0.1 s"\n'
        '[overrides.belt]\nlenght = "2 km"\n'
    )
    with pytest.raises(cstsim.ScenarioError) as err:
        cstsim.simulate(f)
    text = str(err.value)
    assert "output_intervall: unknown scenario setting" in text
    assert "overrides.belt.lenght: unknown parameter (did you mean 'belt.length'?)" in text
