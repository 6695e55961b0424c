"""Several drives on one elastic belt (docs/model.md section 14): two head drives and a
tail drive sharing the load of belt-3km, checked against the set ratio, the energy
balance of all drives and the belt, and the tail pulley's torque re-derived from the belt's
own tensions."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cstsim
from cstsim.core import CoreModel
from cstsim.errors import CstError, ParameterError, SolverError
from cstsim.model.scenario import load_scenario
from cstsim.model.simulation import build_model, prepare


@pytest.fixture(scope="module")
def head_tail():
    return cstsim.simulate("belt-3km-head-tail")


def test_tail_drive_shares_the_set_ratio_after_the_ramp(head_tail):
    rows = head_tail.summary["drives"]
    assert [r["name"] for r in rows] == ["head", "tail"]
    assert rows[0]["drives"] == 2
    tail = rows[1]
    # the criterion: the set ratio to within 2 % after the ramp (the mean carrier
    # torques over the window drives.py names; the clutch's stick-slip at the share
    # leaves ripples of a few per cent that the mean removes)
    assert tail["share_after_ramp"] == pytest.approx(0.5, rel=0.02)
    # and the share is the model's, not the window's: the carrier torques themselves
    t = head_tail.outputs["time"]
    lo, hi = tail["window"]
    w = (t >= lo) & (t <= hi)
    ratio = np.mean(head_tail.drives[0].outputs["tau_load"][w]) / np.mean(
        head_tail.outputs["tau_load"][w]
    )
    assert ratio == pytest.approx(tail["share_after_ramp"], rel=1e-12)
    # every drive's heat and peak temperature is reported, and the tail drive, at half the
    # torque, heats less
    assert tail["clutch_heat"] > 0 and rows[0]["clutch_heat"] > tail["clutch_heat"]
    assert rows[0]["peak_disc_temperature"] > tail["peak_disc_temperature"] > 40.0
    assert not any("carries" in w for w in head_tail.summary["warnings"])


def test_the_belt_and_all_drives_balance_their_energy(head_tail):
    e = head_tail.summary["belt"]["energy"]
    # the criterion: input work = resistances + kinetic + strain + take-up + heat
    # to 1e-6 of the largest term (the quadratures ride with the states at rtol 1e-6)
    assert abs(e["relative_residual"]) <= 1e-6
    tail = head_tail.drives[0].outputs
    # the tail drive's work and heat are in it: without them the balance is far off
    w_tail = tail["input_work"][-1]
    assert w_tail > 0.1 * e["input_work"]
    assert abs(e["residual"] + w_tail) > 1e3 * abs(e["residual"])


def test_tail_torque_is_the_belt_tensions_at_the_tail_pulley(head_tail):
    """tau_tail = r (T(r_N-1) - T(c_N-1) + R_tail): the return strand arriving, less the
    carry strand leaving, plus the tail node's running and lift resistance, which at speed
    is (F_run + F_lift) / (2N) of the whole belt's (DIN 22101, the node's half element)."""
    belt = head_tail.belt
    n = belt.n // 2
    d = head_tail.summary["derived"]
    r = head_tail.params.resolved()["belt.pulley_radius"]
    t = head_tail.outputs["time"]
    moving = t > 100.0  # at speed: tanh(v / v_creep) = 1 and the static excess gone
    pull = belt.tension[:, n - 1] - belt.tension[:, n]  # r_{N-1} arrives, c_{N-1} leaves
    r_tail = (d["belt.running_resistance"] + d["belt.lift_resistance"]) / (2 * n)
    tau = head_tail.drives[0].outputs["tau_load"]
    expected = r * (pull + r_tail)
    # the same elements' tensions, summed in another order: rounding of ~1e-9 of T
    scale = np.max(np.abs(belt.tension))
    assert np.max(np.abs(tau[moving] - expected[moving])) <= 1e-9 * r * scale


def test_a_tail_drive_turns_the_tail_pulley(head_tail):
    belt = head_tail.belt
    v_tail = belt["tail_speed"]
    v_drive = (
        -head_tail.params.resolved()["belt.pulley_radius"]
        * head_tail.drives[0].outputs["omega_carrier"]
    )
    assert np.max(np.abs(v_tail - v_drive)) <= 1e-12 * np.max(np.abs(v_drive))


def test_drive_results_are_written(head_tail, tmp_path):
    written = {p.name for p in head_tail.save(tmp_path / "run")}
    assert {"drive-tail.csv", "drives.png", "summary.json"} <= written


def _with_follower(overrides=None, follower=None):
    scn, pset = prepare("belt-3km-head-tail", None, overrides, "test", False, several_drives=True)
    master = build_model(scn, pset, 1e-6)
    sub = pset.with_overrides({"drive.position": "tail", **(follower or {})}, "test")
    f = build_model(scn, sub, 1e-6)
    master.add_drive(f)
    return master, f


def test_several_drives_need_the_elastic_belt():
    master, _ = _with_follower({"belt.elements": 0})
    with pytest.raises(SolverError, match="belt.elements"):
        master.initialize(0.0)


def test_a_follower_sits_at_the_tail_and_reads_its_pressure():
    master, _ = _with_follower(follower={"drive.position": "head"})
    with pytest.raises(SolverError, match="drive 2: drive.position"):
        master.initialize(0.0)
    master, _ = _with_follower(follower={"actuator.time_constant": 0.0})
    with pytest.raises(SolverError, match="actuator.time_constant"):
        master.initialize(0.0)


def test_one_drive_per_pulley_and_no_saved_states():
    master, f = _with_follower()
    master.add_drive(_second_tail())
    with pytest.raises(SolverError, match="drives 2 and 3 turn the same pulley"):
        master.initialize(0.0)
    master, f = _with_follower()
    master.initialize(0.0)
    with pytest.raises(SolverError):
        master.save_state()
    with pytest.raises(SolverError, match="model exchange"):
        master.derivatives(0.0, master.state())


def _second_tail() -> CoreModel:
    scn, pset = prepare("belt-3km-head-tail", None, None, "test", False, several_drives=True)
    return build_model(scn, pset.with_overrides({"drive.position": "tail"}, "test"), 1e-6)


def test_bad_drives_tables_are_named(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        '[scenario]\nparams = "belt-3km"\n'
        '[[drives]]\nname = "../x"\nposition = "head"\nshare = -1\ncolour = 2\n'
    )
    with pytest.raises(CstError) as err:
        load_scenario(path)
    text = str(err.value)
    for word in ("drives[0].name", "drives[0].position", "drives[0].share", "drives[0].colour"):
        assert word in text


def test_one_drive_tools_refuse_several_drives(tmp_path):
    with pytest.raises(ParameterError, match="several drives on one belt run with"):
        prepare("belt-3km-head-tail", None, None)
    from cstsim.analysis.batch import RunSpec

    with pytest.raises(ParameterError, match="and `cstsim sweep` only; studies"):
        RunSpec.create("belt-3km-head-tail")  # a study's spec
    from cstsim.cli import main

    rc = main(
        ["fmu", "export", "--scenario", "belt-3km-head-tail", "--out", str(tmp_path / "x.fmu")]
    )
    assert rc == 2 and not (tmp_path / "x.fmu").exists()


def test_a_sweep_of_several_drives_is_their_runs_row_by_row(tmp_path, capsys):
    """Each point of a sweep of a scenario with followers is the run `cstsim run --set`
    gives: the head's results and every follower's (<drive>.<result>) to the last bit;
    the tail's share follows the swept set share; a limit judges every drive, as a run's
    does; a refused point fails alone and makes the exit status 4."""
    import json

    from cstsim.cli import main
    from cstsim.cli.common import LIMIT_FAILED, RUNS_FAILED
    from cstsim.files import read_table

    out = tmp_path / "sweep"
    base = ["sweep", "belt-3km-head-tail", "--set", "scenario.duration=150", "--no-plot"]
    wanted = "clutch_heat,tail.share_after_ramp,tail.clutch_heat,tail.peak_disc_temperature"
    rc = main([*base, "--vary", "drive.share=0.3,0.6", "--output", wanted, "--out", str(out),
               "--limit", "disc_temperature<=110degC"])  # fmt: skip
    text = capsys.readouterr().out
    table = read_table(out / "sweep.csv")
    assert list(table["status"]) == [0, 0]
    for i, share in enumerate([0.3, 0.6]):
        run = cstsim.simulate(
            "belt-3km-head-tail",
            overrides={"scenario.duration": 150, "drive.share": share},
            overrides_origin="batch",  # as the sweep names its values in the warnings
        )
        got = table.iloc[i]
        # the row's warnings are the run's, every one of them
        assert got["warnings"] == " | ".join(run.summary["warnings"])
        assert got["clutch_heat"] == run.results["clutch_heat"]
        assert got["peak_disc_temperature"] == run.summary["peak_disc_temperature"]
        tail = run.summary["drives"][1]
        for key in ("share_after_ramp", "clutch_heat", "peak_disc_temperature", "min_slip_margin"):
            assert got[f"tail.{key}"] == tail[key], key
        assert got["tail.oxidation_index"] == run.drives[0].results["oxidation_index"]
        # the load sharing itself: the set share to 2 % after the ramp (the issue's
        # criterion, here over a shorter run's window)
        assert tail["share_after_ramp"] == pytest.approx(share, rel=0.02)
    # the head runs hotter the less the tail takes; the tail the reverse
    assert table["peak_disc_temperature"][0] > table["peak_disc_temperature"][1]
    assert table["tail.peak_disc_temperature"][0] < table["tail.peak_disc_temperature"][1]
    # the head at 0.3 breaks 110 degC (110.6 measured), at 0.6 it keeps it (102.8)
    assert rc == LIMIT_FAILED and list(table["passed"]) == [False, True], text
    assert "tail.share_after_ramp" in text and "[degC]" in text
    assert json.loads((out / "summary.json").read_text())["drives"] == ["tail"]
    # the terminal names each run's own warnings by its point (both runs set the share
    # over the entry's, which the runs' warnings say)
    assert "warning at drive.share = 0.3: batch drive.share=0.3 sets the share" in text, text
    # a refused point fails alone, named with its reason
    rc = main([*base, "--vary", "clutch.separator_discs=-1", "--out", str(out), "--overwrite"])
    text = capsys.readouterr().out
    assert rc == RUNS_FAILED, text
    assert "failed: clutch.separator_discs = -1: " in text and "whole number" in text
    # a limit on an output channel would need the runs' rows: refused, saying so
    rc = main([*base, "--vary", "drive.share=0.5", "--out", str(out), "--overwrite",
               "--limit", "sump_temperature<=80degC"])  # fmt: skip
    assert rc == 2 and "not sampled output channels" in capsys.readouterr().err


def test_staggered_motor_starts(tmp_path):
    """Each drive carries its own motor.start_time: the head motors on the line at 0 s,
    the tail motor at 3 s, both direct-on-line from rest with the clutch open."""
    from cstsim.files import builtin_path

    text = builtin_path("scenarios", "belt-3km-head-tail").read_text()
    text = text.replace(
        "breakdown_torque_ratio = 2.6\n",
        "breakdown_torque_ratio = 2.6\nlocked_rotor_torque_ratio = 1.0\n"
        'rated_current = "790 A"\nstart_time = "0 s"\n',
        1,
    )
    text += '[drives.overrides.motor]\nstart_time = "3 s"\n'
    path = tmp_path / "staggered.toml"
    path.write_text(text)
    res = cstsim.simulate(path, duration=20.0)
    t = res.outputs["time"]
    head, tail = res.outputs, res.drives[0].outputs
    before = t < 3.0 - 1e-9
    # off the line the motor has no torque: the sun stands still but for the rounding
    # of the gearbox's coupled accelerations (~1e-18 rad/s), and it draws no current
    assert np.max(np.abs(tail["omega_motor"][before])) < 1e-12
    assert np.all(tail["motor_current"][before] == 0.0)
    assert np.max(head["omega_motor"][before]) > 0.95 * 1500 * np.pi / 30
    # on the line the tail motor draws its locked-rotor current, 6.5 I_n, as the head did
    at = np.flatnonzero(t >= 3.0)[0]
    assert tail["motor_current"][at] == pytest.approx(6.5 * 790.0, rel=1e-9)
    rows = res.summary["drives"]
    assert rows[0]["peak_motor_current"] == pytest.approx(rows[1]["peak_motor_current"], rel=1e-12)


def test_the_command_line_wins_over_the_drive_entry():
    res = cstsim.simulate(
        "belt-3km-head-tail",
        overrides={"drive.share": 0.3, "clutch.friction_surfaces": 20},
        duration=10.0,
        output_interval=1.0,
    )
    assert res.drives[0].params.resolved()["drive.share"] == 0.3
    row = res.summary["drives"][1]
    assert row["share_set"] == 0.3
    # the summary says so: the drive's row has what it ran with, and a note names the
    # entry's share it replaced
    assert row["overrides"] == {
        "belt.wrap_angle": "180 deg",  # the entry's own: its tail pulley
        "drive.share": "0.3",
        "clutch.friction_surfaces": "20",
    }
    said = [w for w in res.summary["warnings"] if "drive.share=0.3" in w]
    assert len(said) == 1 and "every follower" in said[0] and "(tail: 0.5)" in said[0]
    with pytest.raises(ParameterError) as err:
        cstsim.simulate("belt-3km-head-tail", overrides={"actuator.time_constant": 0.0})
    assert "head-tail.toml: drives[0] (tail): actuator.time_constant: a follower's" in str(
        err.value
    )
    assert str(err.value).endswith("(actuator.time_constant from override)")


@pytest.fixture(scope="module")
def booster():
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "belt-3km-booster.toml"
    return cstsim.simulate(path)


def test_an_intermediate_drive_shares_and_balances(booster):
    rows = booster.summary["drives"]
    assert [r["position"] for r in rows] == ["head", "carry"]
    # the criterion, as for the tail drive: the set ratio within 2 % after the ramp
    assert rows[1]["share_after_ramp"] == pytest.approx(1.0, rel=0.02)
    assert abs(booster.summary["belt"]["energy"]["relative_residual"]) <= 1e-6


def test_an_intermediate_drive_is_the_carry_strand_tensions_at_its_pulley(booster):
    """tau = r (T(c_k) - T(c_k-1) + R_k): the element arriving from the tail's side less
    the one leaving towards the head, plus the node's running and lift resistance, which
    at speed is (f C g (m'_RO + (m'_B + m'_G) cos d) + (m'_B + m'_G) g sin d) l, the DIN
    22101 terms of a carry strand's metre (re-derived here from the set)."""
    v = booster.params.resolved()
    n, L = int(v["belt.elements"]), v["belt.length"]
    el, k = L / n, round(1500.0 / (L / n))  # element length, the booster's node
    g = 9.80665  # standard gravity
    sin_d = v["belt.lift"] / L
    cos_d = (1 - sin_d**2) ** 0.5
    m_bg = v["belt.mass_per_metre"] + v["belt.load_per_metre"] * v["belt.load_factor"]
    fc = v["belt.friction_factor"] * v["belt.length_coefficient"]
    r_node = (fc * g * (v["belt.carry_idler_mass"] + m_bg * cos_d) + m_bg * g * sin_d) * el
    belt = booster.belt
    # the profile runs return strand r_0..r_N-1, then carry c_N-1..c_0: T(c_j) at 2N-1-j
    t_in, t_out = belt.tension[:, 2 * n - 1 - k], belt.tension[:, 2 * n - k]
    t = booster.outputs["time"]
    moving = t > 100.0
    tau = booster.drives[0].outputs["tau_load"]
    expected = v["belt.pulley_radius"] * (t_in - t_out + r_node)
    # the same sums in another order: rounding, ~1e-12 of the torque's size
    assert np.max(np.abs(tau[moving] - expected[moving])) <= 1e-9 * np.max(np.abs(tau))
    # and its pulley turns the belt's node k: the node's speed in the profile
    node_speed = belt.speed[:, 2 * n - k]
    v_pulley = -v["belt.pulley_radius"] * booster.drives[0].outputs["omega_carrier"]
    assert np.max(np.abs(node_speed - v_pulley)) <= 1e-12 * np.max(np.abs(v_pulley))


def test_an_intermediate_drive_needs_a_node(tmp_path):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "examples" / "belt-3km-booster.toml").read_text()
    off = tmp_path / "off.toml"
    off.write_text(text.replace('distance = "1500 m"', 'distance = "40 m"'))
    with pytest.raises(ParameterError) as err:
        cstsim.simulate(off)
    # in the usual form (file: entry: key: reason), with the belt's length
    assert str(err.value).startswith(
        f"{off}: drives[0] (booster): drive.distance: 40 m from the head is not at a node"
    )
    assert str(err.value).endswith("the belt (belt.length) is 3000 m long")
    none = tmp_path / "none.toml"
    none.write_text(text.replace('distance = "1500 m"\n', ""))
    with pytest.raises(CstError, match="drives\\[0\\].distance: an intermediate drive"):
        cstsim.simulate(none)


def test_a_followers_carrier_carries_its_pulley_and_node_only():
    """A follower's carrier inertia is its own carrier's and the belt's node on its pulley:
    the tail node's half elements of both strands and the tail pulley reduced to the belt,
    m_tail r^2 = (l (m'_carry + m'_return) / 2 + J_tail / r^2) r^2 (DIN masses per metre
    re-derived here), and not the rigid load's load.inertia, which the belt replaces."""
    master, f = _with_follower()
    master.initialize(0.0)
    scn, pset = prepare("belt-3km-head-tail", None, None, "test", False, several_drives=True)
    p = pset.resolved()
    r, n, L = p["belt.pulley_radius"], int(p["belt.elements"]), p["belt.length"]
    m_carry = p["belt.mass_per_metre"] + p["belt.load_per_metre"] * p["belt.load_factor"]
    m_carry += p["belt.carry_idler_mass"]
    m_return = p["belt.mass_per_metre"] + p["belt.return_idler_mass"]
    m_tail = 0.5 * (m_carry + m_return) * L / n + p["belt.tail_pulley_inertia"] / r**2
    expected = p["gearbox.carrier_inertia"] + m_tail * r**2
    got = f.derived()["gearbox.carrier_side_inertia"]
    assert got == pytest.approx(expected, rel=1e-12)
    assert p["load.inertia"] > 1e3 * abs(got - expected)  # the rigid load's is not in it


def test_a_distance_between_nodes_is_taken_at_the_nearest_and_said(tmp_path):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "examples" / "belt-3km-booster.toml").read_text()
    path = tmp_path / "near.toml"
    path.write_text(text.replace('distance = "1500 m"', 'distance = "1450 m"'))
    res = cstsim.simulate(path, duration=10.0, output_interval=1.0)
    assert res.summary["drives"][1]["distance"] == pytest.approx(1500.0, rel=1e-12)
    said = [w for w in res.summary["warnings"] if "drive.distance 1450 m" in w]
    assert said and "node at 1500 m" in said[0]


# ---- the follower's pulley: its tensions and slip check --------------------------------


def _pulley_sides(result):
    """The test's own pick of the elements either side of the follower's pulley in the belt
    profile (return strand r_0..r_N-1, then carry c_N-1..c_0: T(c_j) at 2N-1-j): arriving,
    leaving."""
    d = result.drives[0]
    n = result.belt.n // 2
    tension = result.belt.tension
    if d.spec.position == "tail":  # r_N-1 arrives at the tail pulley, c_N-1 leaves it
        return tension[:, n - 1], tension[:, n]
    v = d.params.resolved()
    k = round(v["drive.distance"] / (v["belt.length"] / n))
    return tension[:, 2 * n - 1 - k], tension[:, 2 * n - k]  # c_k arrives, c_k-1 leaves


@pytest.mark.parametrize("which", ["head_tail", "booster"])
def test_a_followers_pulley_has_its_tensions_and_slip_margin(which, request):
    """T1 and T2 at a follower's pulley are the elements either side of its node, the tight
    side the arriving one while the pulley drives the belt forward (Euler-Eytelwein as at
    the head: margin T2 e^(mu theta) - T1), and its summary row has their extremes."""
    res = request.getfixturevalue(which)
    d = res.drives[0]
    t_in, t_out = _pulley_sides(res)
    t1, t2 = d.pulley_channel("t1"), d.pulley_channel("t2")
    scale = float(np.max(np.abs(res.belt.tension)))
    # the same elements' tensions, evaluated by two routines of the core: rounding
    np.testing.assert_allclose(t1, np.maximum(t_in, t_out), rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(t2, np.minimum(t_in, t_out), rtol=0, atol=1e-9 * scale)
    moving = res.outputs["time"] > 100.0  # driving at speed: the arriving side is tight
    assert np.all(t_in[moving] > t_out[moving])
    np.testing.assert_allclose(t1[moving], t_in[moving], rtol=0, atol=1e-9 * scale)
    v = d.params.resolved()
    limit = math.exp(v["belt.pulley_friction"] * v["belt.wrap_angle"])
    margin = t2 * limit - t1
    np.testing.assert_allclose(d.pulley_channel("slip_margin"), margin, rtol=0, atol=1e-8 * scale)
    row = res.summary["drives"][1]
    assert row["slip_limit"] == pytest.approx(limit, rel=1e-12)
    # the core's extremes are taken at the solver's accepted steps, the rows every 0.1 s:
    # near an extreme the quantity is flat, so both samplings agree to well within 1e-3
    # (measured: 2e-7 at the tail, 2e-4 at the booster); a wrong element or side is off by
    # tens of per cent. The margin is a difference of tensions, so its sampling error is
    # a fraction of them, not of the margin (4e-3 of the booster's 42 kN, 1e-3 of T1)
    assert row["min_slip_margin"] == pytest.approx(np.min(margin), abs=1e-3 * np.max(t1))
    assert row["peak_t1"] == pytest.approx(np.max(t1), rel=1e-3)
    assert row["max_tension_ratio"] == pytest.approx(np.max(t1 / t2), rel=1e-3)
    assert row["min_t2"] == pytest.approx(np.min(t2), rel=1e-3)
    assert row["slip_duration"] == 0.0 and row["min_slip_margin"] > 0
    # the head row carries the head pulley's, the belt summary's
    head, belt = res.summary["drives"][0], res.summary["belt"]
    for key in ("peak_t1", "min_t2", "max_tension_ratio", "min_slip_margin", "slip_limit"):
        assert head[key] == belt[key], key
    assert not any("slips" in w for w in res.summary["warnings"])


def _head_tail_with(tmp_path, extra: str):
    from cstsim.files import builtin_path

    text = builtin_path("scenarios", "belt-3km-head-tail").read_text()
    # without the scenario's own wrap of the tail pulley, which extra may give anew
    text = text.split("\n[drives.overrides.belt]")[0] + "\n" + extra
    path = tmp_path / "head-tail.toml"
    path.write_text(text)
    return path


def test_a_followers_pulley_slips_with_its_own_wrap(tmp_path):
    """A tail pulley with 60 degrees of wrap (its own belt.wrap_angle, in the drive's
    overrides): e^(0.3 pi/3) = 1.37, below the T1/T2 of about 1.6 the tail drive reaches
    during the ramp, so the run warns, naming the drive; the head pulley keeps its 420
    degrees."""
    path = _head_tail_with(tmp_path, '[drives.overrides.belt]\nwrap_angle = "60 deg"\n')
    res = cstsim.simulate(path, duration=20.0, output_interval=0.5)
    head, tail = res.summary["drives"]
    assert tail["slip_limit"] == pytest.approx(math.exp(0.3 * math.pi / 3), rel=1e-12)
    assert head["slip_limit"] == pytest.approx(math.exp(0.3 * 420 * math.pi / 180), rel=1e-12)
    assert tail["min_slip_margin"] < 0 < tail["slip_duration"]
    assert tail["max_tension_ratio"] > tail["slip_limit"]
    said = [w for w in res.summary["warnings"] if "slips on its pulley" in w]
    assert len(said) == 1 and said[0].startswith("drive tail:")
    assert not any("slips on the drive pulley" in w for w in res.summary["warnings"])


def test_a_followers_belt_overrides_other_than_its_pulleys_are_refused(tmp_path):
    """The belt is the master's: a drive's override of belt.takeup_force would be ignored,
    so it is refused, naming the drive and the parameter."""
    path = _head_tail_with(tmp_path, '[drives.overrides.belt]\ntakeup_force = "150 kN"\n')
    with pytest.raises(ParameterError, match=r"drives\[0\] \(tail\): belt.takeup_force: is the"):
        cstsim.simulate(path, duration=1.0)


# ---- the steady running tension of the drive arrangement ------------------------------


def _steady_by_hand(v: dict, followers: list[tuple[str, float, float]]) -> float:
    """The largest tension of steady running, the belt as a continuum (DIN 22101's
    resistances spread along the strands), the drives sharing the whole resistance in the
    ratio of their set shares (each head drive 1), the take-up holding the tail tensions'
    sum at 2 T0. followers: (position, distance from the head, share)."""
    g = 9.80665
    L, H = v["belt.length"], v["belt.lift"]
    sin_d = H / L
    cos_d = math.sqrt(1 - sin_d**2)
    mB = v["belt.mass_per_metre"]
    mG = v["belt.load_per_metre"] * v["belt.load_factor"]
    cf = v["belt.length_coefficient"] * v["belt.friction_factor"]
    assert v["belt.speed_resistance"] == 0.0  # the sets here: no speed term
    q_carry = cf * g * (v["belt.carry_idler_mass"] + (mB + mG) * cos_d) + (mB + mG) * g * sin_d
    q_return = cf * g * (v["belt.return_idler_mass"] + mB * cos_d) - mB * g * sin_d
    total = L * (q_carry + q_return)
    unit = total / (v["belt.drives"] + sum(s for _, _, s in followers))
    t0 = v["belt.takeup_force"] / 2
    f_tail = sum(s * unit for p, _, s in followers if p == "tail")
    candidates = [t0 + f_tail / 2, t0 + f_tail / 2 - L * q_return]  # return strand's ends
    t, x = t0 - f_tail / 2, L  # the carry strand leaves the tail
    candidates.append(t)
    for _, at, s in sorted((f for f in followers if f[0] == "carry"), key=lambda f: -f[1]):
        t += (x - at) * q_carry
        candidates += [t, t - s * unit]
        t, x = t - s * unit, at
    candidates.append(t + x * q_carry)  # T1 at the head
    return max(candidates)


@pytest.mark.parametrize("which", ["head_tail", "booster"])
def test_steady_running_tension_is_the_drive_arrangements(which, request):
    """belt.steady_running_tension (and peak_dynamic_ratio) for the drives as they are
    arranged: the tail drive takes 0.5 / 2.5 of the resistance at the tail pulley, the
    booster half of it 1500 m from the head. Against the hand computation, and against
    the belt's own tensions at the end of the run (300 s, steady running)."""
    res = request.getfixturevalue(which)
    v = res.params.resolved()
    row = res.summary["drives"][1]
    follower = (row["position"], row.get("distance", v["belt.length"]), row["share_set"])
    expected = _steady_by_hand(v, [follower])
    steady = res.summary["derived"]["belt.steady_running_tension"]
    # the same continuum sums in another order: rounding
    assert steady == pytest.approx(expected, rel=1e-12)
    belt = res.summary["belt"]
    assert belt["steady_running_tension"] == steady
    assert belt["peak_dynamic_ratio"] == pytest.approx(belt["peak_tension"] / steady, rel=1e-12)
    # the head drives alone would give T0 + L q_carry (section 12.1): the arrangement's is
    # several per cent below it, so the test tells the two apart
    alone = _steady_by_hand(v, [])
    assert steady < 0.95 * alone
    # the lumped belt puts each element's resistance at its nodes, so its tensions near a
    # pulley differ from the continuum's by up to one carry element's resistance l q_carry
    # (the tail node's and the booster's node's resistance are its pulley's force); the
    # share after the ramp is within 1e-4 of the set one
    g = 9.80665
    n = int(v["belt.elements"])
    m_bg = v["belt.mass_per_metre"] + v["belt.load_per_metre"] * v["belt.load_factor"]
    sin_d = v["belt.lift"] / v["belt.length"]
    q_carry = (
        v["belt.length_coefficient"]
        * v["belt.friction_factor"]
        * g
        * (v["belt.carry_idler_mass"] + m_bg * math.sqrt(1 - sin_d**2))
        + m_bg * g * sin_d
    )
    assert abs(np.max(res.belt.tension[-1]) - steady) <= v["belt.length"] / n * q_carry


def test_steady_running_tension_of_the_head_drives_alone_is_unchanged():
    """Without followers it is still T1 = T0 + L (R'_c + G'_c) of section 12.1."""
    scn, pset = prepare("belt-3km-start", None, None)
    m = build_model(scn, pset, 1e-6)
    m.initialize(0.0)
    v = pset.resolved()
    assert m.derived()["belt.steady_running_tension"] == pytest.approx(
        _steady_by_hand(v, []), rel=1e-12
    )


# ---- every drive judged: limits, warnings, plausibility --------------------------------

# the tail drive at the head's share with half the friction surfaces (12 of 24): it takes
# about the head's heat in half the steel, so its separators run far hotter than the head's
HOT_TAIL = "[drives.overrides.clutch]\nfriction_surfaces = 12\nseparator_discs = 6\n"


def _hot_tail(tmp_path, extra: str = ""):
    path = _head_tail_with(tmp_path, HOT_TAIL + extra)
    path.write_text(path.read_text().replace("share = 0.5\n", "share = 1.0\n"))
    return path


def test_a_limit_judges_every_drive_and_names_the_one_that_fails(tmp_path, capsys):
    import json

    import pandas as pd

    from cstsim.cli import main

    path, out = _hot_tail(tmp_path), tmp_path / "run"
    args = ["run", str(path), "--duration", "30", "--output-interval", "0.5", "--no-plot"]
    rc = main([*args, "--out", str(out), "--limit", "disc_temperature<=120degC"])
    text = capsys.readouterr().out
    head = pd.read_csv(out / "timeseries.csv")["disc_temperature [degC]"].max()
    tail = pd.read_csv(out / "drive-tail.csv")["disc_temperature [degC]"].max()
    assert head < 120.0 < tail  # the head alone would pass
    assert rc == 3
    line = next(x for x in text.splitlines() if "disc_temperature =" in x)
    assert line.strip().startswith("FAIL") and line.endswith("at drive tail")
    limit = json.loads((out / "summary.json").read_text())["limits"][0]
    assert limit["drive"] == "tail" and not limit["passed"]
    # judged by the tail's located peak, at or above the peak of its rows
    assert tail <= limit["value"] < tail + 1.0
    assert [d["drive"] for d in limit["drives"]] == ["head", "tail"]
    assert [d["passed"] for d in limit["drives"]] == [True, False]
    # a limit every drive keeps passes, naming the drive nearest to it
    rc = main([*args, "--out", str(out), "--overwrite", "--limit", "disc_temperature<=200degC"])
    assert rc == 0
    assert "PASS  disc_temperature" in capsys.readouterr().out


def test_a_limit_on_the_belts_tension_is_the_belts_not_each_drives(tmp_path, capsys):
    """peak_belt_tension is the whole belt's: judged once (a follower has none of its own,
    which had failed every run with followers); a drive's own result is every drive's."""
    import json

    from cstsim.cli import main

    args = ["run", "belt-3km-head-tail", "--duration", "40", "--no-plot", "--out"]
    assert main([*args, str(tmp_path / "a"), "--limit", "peak_belt_tension<=1000kN"]) == 0
    limit = json.loads((tmp_path / "a" / "summary.json").read_text())["limits"][0]
    assert [d["drive"] for d in limit["drives"]] == ["head"] and limit["passed"]
    assert main([*args, str(tmp_path / "b"), "--limit", "peak_belt_tension<=10kN"]) == 3
    assert "FAIL  peak_belt_tension" in capsys.readouterr().out


def test_a_multiplier_scales_each_drives_own_values_once(tmp_path):
    """clutch.area_scale with followers (refused as an unknown parameter of the follower
    before): a follower's values from the set are the master's, scaled once; those of its
    own entry are scaled by the same rule."""
    own = tmp_path / "own.toml"
    from cstsim.files import builtin_path

    text = builtin_path("scenarios", "belt-3km-head-tail").read_text()
    own.write_text(text + '\n[drives.overrides.clutch]\nouter_radius = "400 mm"\n')
    for scenario, radius in [("belt-3km-head-tail", None), (own, 0.4)]:
        base = cstsim.simulate(scenario, duration=5.0)
        big = cstsim.simulate(scenario, duration=5.0, overrides={"clutch.area_scale": 1.2})
        r0 = base.params.resolved()["clutch.outer_radius"]
        ratio = big.params.resolved()["clutch.outer_radius"] / r0
        assert ratio > 1.05  # the master's radius grew
        f0 = base.drives[0].params.resolved()["clutch.outer_radius"]
        f1 = big.drives[0].params.resolved()["clutch.outer_radius"]
        assert f0 == (r0 if radius is None else radius)
        # the same factor on the follower, once (1e-12: the product's rounding)
        assert f1 / f0 == pytest.approx(ratio, rel=1e-12)


def test_a_followers_separator_warnings_are_its_own(tmp_path):
    """thermal.separator_limit at 130 degC: the head's separators (below 100 degC) stay
    under it, the hot tail's go above it, and the run says so, naming the drive."""
    res = cstsim.simulate(
        _hot_tail(tmp_path),
        overrides={"thermal.separator_limit": "130 degC"},
        duration=30.0,
        output_interval=0.5,
    )
    assert np.max(res.outputs["disc_temperature"]) < 130.0
    tail = res.drives[0].outputs
    above = tail["disc_temperature"] > 130.0
    assert above.any()
    said = [w for w in res.summary["warnings"] if "thermal.separator_limit" in w]
    assert len(said) == 1 and said[0].startswith("drive tail: the separators were above")
    # the time it names is the tail's own, about that of its rows above the limit
    seconds = float(said[0].split(" for ")[1].split(" s ")[0])
    assert seconds == pytest.approx(above.sum() * 0.5, abs=1.0)


def test_a_followers_plain_numbers_are_checked_as_the_main_ones(tmp_path):
    """motor.speed = 1490 (rad/s) in a drive's overrides is refused as --set
    motor.speed=1490 is, naming the file and the drive, unless --allow-implausible."""
    path = _head_tail_with(tmp_path, "[drives.overrides.motor]\nspeed = 1490\n")
    with pytest.raises(ParameterError) as err:
        cstsim.simulate(path, duration=1.0)
    text = str(err.value)
    assert "head-tail.toml: drives[0] (tail): motor.speed: the plain number 1490" in text
    assert "did you mean '1490 rpm'?" in text and "--allow-implausible" in text
    assert text.count("drive") == text.count("drives[0]")  # named once
    # let through, it runs into the induction motor's own rule instead
    with pytest.raises(ParameterError, match="motor.synchronous_speed: must be above"):
        cstsim.simulate(path, duration=1.0, allow_implausible=True)


def test_drive_settings_that_would_do_nothing_are_refused(tmp_path):
    """drive.position, drive.distance and drive.share are a [[drives]] entry's: given on a
    scenario without followers, in its [overrides] or a drive's overrides, or --set
    drive.position with followers, they would be ignored, so they are refused, saying
    where they go."""
    for key, value in (("drive.share", 0.3), ("drive.position", "tail")):
        with pytest.raises(ParameterError, match=f"--set: {key}: .* has no follower drives"):
            cstsim.simulate("belt-3km-start", overrides={key: value}, overrides_origin="--set")
    with pytest.raises(ParameterError, match="position is the `position` of its"):
        cstsim.simulate("belt-3km-head-tail", overrides={"drive.position": "carry"})
    path = _head_tail_with(tmp_path, "[drives.overrides.drive]\nshare = 0.3\n")
    with pytest.raises(CstError, match=r"drives\[0\]\.overrides\.drive\.share: .*give share"):
        cstsim.simulate(path, duration=1.0)
    path.write_text(path.read_text().replace("[drives.overrides.drive]", "[overrides.drive]"))
    with pytest.raises(ParameterError, match="head-tail.toml: drive.share: each follower's"):
        cstsim.simulate(path, duration=1.0)
    # a drive's own share-controller settings are its to give
    path.write_text(path.read_text().replace("share = 0.3", "share_gain = 0.4"))
    res = cstsim.simulate(path, duration=1.0, output_interval=0.5)
    assert res.drives[0].params.resolved()["drive.share_gain"] == 0.4


def _pi_motors(tmp_path, extra: str = ""):
    """belt-3km-head-tail with PI speed-controlled motors limited to 20 kN m, far above the
    torque of a start (under 4 kN m at the motor shaft)."""
    path = _head_tail_with(tmp_path, extra)
    text = path.read_text().replace(
        'model = "induction"\n', 'model = "pi"\ntorque_limit = "20 kN*m"\n', 1
    )
    path.write_text(text)
    return path


def _share_warning(res) -> str:
    said = [w for w in res.summary["warnings"] if "of the master's torque after the ramp" in w]
    assert len(said) == 1 and said[0].startswith("drive tail:")
    return said[0]


def test_a_share_frozen_by_speed_held_motors_is_explained_as_such(tmp_path):
    """PI motors hold their speeds far below their limit: the share stays what it was at
    lockup (D6), which the warning says, without blaming the motor's torque."""
    res = cstsim.simulate(_pi_motors(tmp_path), duration=150.0, output_interval=0.5)
    tail = res.drives[0].outputs
    assert np.max(np.abs(tail["tau_motor"])) < 0.5 * 20e3  # far from its limit
    assert abs(res.summary["drives"][1]["share_after_ramp"] - 0.5) > 0.05 * 0.5
    said = _share_warning(res)
    assert "motor.model = pi" in said and "(D6)" in said and "at lockup" in said
    assert "check drive.share against the motors" not in said


def test_a_share_short_for_the_motors_torque_limit_says_so(tmp_path):
    """The tail's motor limited to 800 N m: it runs into its limit and the tail falls short
    of its share; the warning names the limit."""
    extra = '[drives.overrides.motor]\ntorque_limit = "800 N*m"\n'
    res = cstsim.simulate(_pi_motors(tmp_path, extra), duration=150.0, output_interval=0.5)
    tail = res.drives[0].outputs
    assert np.max(np.abs(tail["tau_motor"])) == pytest.approx(800.0, rel=1e-6)
    assert res.summary["drives"][1]["share_after_ramp"] < 0.95 * 0.5
    said = _share_warning(res)
    assert "reached its largest torque (motor.torque_limit, 0.8 kN m)" in said
    assert "check drive.share against the motors" in said and "(D6)" not in said


def test_a_share_beyond_what_a_held_clutch_passes_says_so():
    """A set share of 2 with the head's own induction motor on the tail: its clutch holds
    (ring at rest) and passes its motor's torque, the head's at the same speed, so the
    share stays 1; the warning says why, not that the share controller needs tuning."""
    res = cstsim.simulate("belt-3km-head-tail", overrides={"drive.share": 2})
    assert res.summary["drives"][1]["share_after_ramp"] == pytest.approx(1.0, abs=0.01)
    said = _share_warning(res)
    assert "its clutch held through the window" in said and "share_gain" not in said


def test_drive_rule_messages_name_the_file_and_the_entry(tmp_path):
    """The core's rules of several drives in the usual form, file: drives[i] (name): key:
    reason; the count of followers as the file has them; two entries on one pulley by the
    file's names."""
    path = _head_tail_with(tmp_path, '[drives.overrides.load]\nmodel = "conveyor"\n')
    with pytest.raises(ParameterError) as err:
        cstsim.simulate(path, duration=1.0)
    assert str(err.value).startswith(f"{path}: drives[0] (tail): load.model: a follower")
    base = _head_tail_with(tmp_path, "").read_text()
    four = "".join(
        f'[[drives]]\nname = "c{k}"\nposition = "carry"\ndistance = "{600 * k} m"\n'
        for k in (1, 2, 3)
    )
    path.write_text(base + four)
    with pytest.raises(ParameterError, match=r"at most 3 follower drives .* \(got 4 \[\[drives"):
        cstsim.simulate(path, duration=1.0)
    path.write_text(base + '[[drives]]\nname = "t2"\nposition = "tail"\n')
    with pytest.raises(ParameterError) as err:
        cstsim.simulate(path, duration=1.0)
    assert str(err.value).startswith(
        f"{path}: drives[1] (t2): position: drives[0] (tail) turns the same pulley "
        "(the tail pulley)"
    )
    path.write_text(
        base.replace('position = "tail"', 'position = "carry"\ndistance = "1500 m"')
        + '[[drives]]\nname = "b2"\nposition = "carry"\ndistance = "1460 m"\n'
    )
    with pytest.raises(
        ParameterError, match=r"drives\[0\] \(tail\) turns the same pulley \(the carry"
    ):
        cstsim.simulate(path, duration=1.0)
    # the scenario's own drive is in the same form: its rules with followers
    with pytest.raises(ParameterError, match="--set: belt.elements: several drives need the"):
        cstsim.simulate(path, overrides={"belt.elements": 0}, overrides_origin="--set")


def test_a_follower_whose_motor_comes_after_its_engagement_is_warned_about(tmp_path):
    """A staggered start with the tail motor on the line at 10 s, after the ramp has begun
    (5 s): the tail clutch takes force on a motor at standstill, which the start sequence
    (motor, then fill) is meant to avoid; the shipped stagger-free run says nothing."""
    path = _head_tail_with(tmp_path, '[drives.overrides.motor]\nstart_time = "10 s"\n')
    res = cstsim.simulate(path, duration=15.0, output_interval=0.05)
    said = [w for w in res.summary["warnings"] if "took force" in w]
    assert len(said) == 1 and said[0].startswith("drive tail:"), res.summary["warnings"]
    ts = res.drives[0].outputs
    first = int(np.flatnonzero(np.asarray(ts["applied_force"]) > 0.0)[0])
    assert abs(ts["omega_motor"][first]) < 0.95 * res.drives[0].params.resolved()["motor.speed"]
    base = cstsim.simulate(_head_tail_with(tmp_path, ""), duration=15.0, output_interval=0.5)
    assert not any("took force" in w for w in base.summary["warnings"])


def test_a_followers_file_carries_its_pulley_tensions(tmp_path):
    """drive-NAME.csv has the tensions at the follower's pulley beside its time series,
    the API's pulley channels, converted with the file's units (kN in engineering)."""
    from cstsim.files import read_table
    from cstsim.model.output import OutputOptions

    res = cstsim.simulate("belt-3km-head-tail", duration=10.0, output_interval=0.5)
    res.save(tmp_path / "si", plot=False)
    res.save(tmp_path / "eng", output=OutputOptions(units="engineering"), plot=False)
    d = res.drives[0]
    si = read_table(tmp_path / "si" / "drive-tail.csv")
    eng = read_table(tmp_path / "eng" / "drive-tail.csv")
    for channel in ("t1", "t2", "slip_margin"):
        # the file's decimal text of a double: to its printed digits
        np.testing.assert_allclose(si[f"pulley_{channel}"], d.pulley_channel(channel), rtol=1e-12)
        np.testing.assert_allclose(
            eng[f"pulley_{channel}"] * 1e3, si[f"pulley_{channel}"], rtol=1e-12
        )
    assert eng.attrs["units"]["pulley_t1"] == "kN"


def test_a_set_value_over_a_followers_own_override_is_said(tmp_path):
    """--set belt.wrap_angle is every drive's and replaces the tail entry's own 180 deg:
    the run says so, naming both, and does not blame the set's head wrap for it."""
    res = cstsim.simulate(
        "belt-3km-head-tail",
        overrides={"belt.wrap_angle": "300 deg"},
        overrides_origin="--set",
        duration=5.0,
        output_interval=0.5,
    )
    said = [w for w in res.summary["warnings"] if "replaces its entry's own" in w]
    assert len(said) == 1 and said[0].startswith("drive tail: --set belt.wrap_angle=300 deg")
    assert "180 deg" in said[0]
    assert not any("(the head's)" in w for w in res.summary["warnings"])
    assert res.summary["drives"][1]["slip_limit"] == pytest.approx(
        math.exp(0.3 * math.radians(300.0)), rel=1e-12
    )
