"""The belt behind the drive pulley (load.model = belt): the rigid load derived from the
belt data (DIN 22101), the elastic belt's rigid limit, its wave speed, its energy
balance, an independent re-derivation of its equations, its outputs and its rules."""

import math

import numpy as np
import pytest
from belt_reference import Belt, solve

import cstsim
from cstsim.errors import ParameterError
from cstsim.model.params import load_parameter_set
from cstsim.model.simulation import build_model, prepare

G = 9.80665
SET = "belt-3km"


def values(**over):
    pset = load_parameter_set(SET)
    pset, problems = pset.try_overrides(over, "test")
    assert not problems
    return pset.resolved()


def derived(**over):
    scn, pset = prepare("cst-start", SET, over)
    m = build_model(scn, pset, 1e-6)
    m.initialize(0.0)
    return m.derived()


# ---- step 1: belt data -> rigid load ------------------------------------------------


def test_rigid_load_from_din22101():
    # the hand calculation of DIN 22101 on the set's data (docs/model.md section 12)
    v = values()
    L, H, r = v["belt.length"], v["belt.lift"], v["belt.pulley_radius"]
    mB, mG = v["belt.mass_per_metre"], v["belt.load_per_metre"]
    mR = v["belt.carry_idler_mass"] + v["belt.return_idler_mass"]
    cos_d = math.sqrt(1 - (H / L) ** 2)
    F_H = v["belt.friction_factor"] * L * G * (mR + (2 * mB + mG) * cos_d)
    F_run = v["belt.length_coefficient"] * F_H
    F_St = G * H * mG
    mass = L * (2 * mB + mG + mR) + v["belt.tail_pulley_inertia"] / r**2
    n = v["belt.drives"]
    J = (mass * r**2 + v["belt.drive_pulley_inertia"]) / n
    d = derived()
    # same formulas, summed in another order: rounding only
    assert d["belt.running_resistance"] == pytest.approx(F_run, rel=1e-12)
    assert d["belt.lift_resistance"] == pytest.approx(F_St, rel=1e-12)
    assert d["belt.moving_mass"] == pytest.approx(mass, rel=1e-12)
    assert d["belt.inertia_at_carrier"] == pytest.approx(J, rel=1e-12)
    assert d["belt.breakaway_resistance"] == pytest.approx(1.3 * F_run, rel=1e-12)
    assert d["belt.slip_limit"] == pytest.approx(math.exp(0.3 * 420 * math.pi / 180), rel=1e-12)
    assert d["belt.sag_tension_carry"] == pytest.approx((mB + mG) * G * 1.2 / 0.08, rel=1e-12)
    assert d["belt.ea_used"] is None or math.isnan(d["belt.ea_used"])  # rigid: unused


def test_load_factor_is_one_parameter():
    # "20 % more load" is one value, and the same as 20 % more load per metre
    a = derived(**{"belt.load_factor": 1.2})
    b = derived(**{"belt.load_per_metre": "134.4 kg/m"})
    base = derived()
    for key in ("belt.running_resistance", "belt.lift_resistance", "belt.inertia_at_carrier"):
        assert a[key] == pytest.approx(b[key], rel=1e-12)
        assert a[key] > base[key]


def test_rigid_belt_is_the_conveyor_it_derives():
    # the rigid belt runs on load.c's conveyor with the derived constants: entering them by
    # hand as load.model = conveyor gives the same run (to the rounding of J_C's sum)
    d = derived()
    v = values()
    n, r = v["belt.drives"], v["belt.pulley_radius"]
    belt = cstsim.simulate("cst-start", SET, duration=120.0)
    conv = cstsim.simulate(
        "cst-start",
        SET,
        duration=120.0,
        overrides={
            "load.model": "conveyor",
            "load.inertia": d["belt.inertia_at_carrier"],
            "load.coulomb_torque": d["belt.running_resistance"] * r / n,
            "load.gravity_torque": d["belt.lift_resistance"] * r / n,
            "load.breakaway_torque": d["belt.breakaway_resistance"] * r / n,
            "load.viscous_coefficient": 0.0,
        },
    )
    for key in ("clutch_heat", "peak_disc_temperature", "lockup_time"):
        assert belt.summary[key] == pytest.approx(conv.summary[key], rel=1e-9)
    # the rigid belt's tensions: T1 - T2 is the drive force
    b = belt.belt
    assert b is not None and b.n == 0
    np.testing.assert_allclose(b["t1"] - b["t2"], b["drive_force"], rtol=1e-12, atol=1e-6)


# ---- step 2: the elastic belt -------------------------------------------------------


@pytest.fixture(scope="module")
def rigid():
    return cstsim.simulate("cst-start", SET, duration=120.0)


@pytest.mark.parametrize(("elements", "stiffer"), [(1, 1e3), (20, 4e3)])
def test_rigid_limit(rigid, elements, stiffer):
    # a stiff belt is the rigid belt: the 0.1 % in clutch heat and peak
    # temperature. What remains is the nodes' regularised static friction
    # (belt.creep_speed, belt.stribeck_speed) against the rigid model's exact stick and
    # breakaway, and the breakaway itself, which runs along an elastic belt at the wave
    # speed, so that the near nodes pass their static peak before the far ones reach
    # theirs: at N = 20 with EA x 1000 (c = 35 km/s, 0.09 s along the belt) that costs
    # 1.2e-3 of the heat, with EA x 1e4 1.1e-4 (the error falls about as 1/EA); at N = 1
    # with EA x 1000, 5e-5. EA x 4000 keeps the modulus within the core's plausibility
    # bound of 1e12 N
    v = values()
    ea = stiffer * v["belt.cord_rating"] * v["belt.width"] / 7 / 0.002
    stiff = cstsim.simulate(
        "cst-start",
        SET,
        duration=120.0,
        overrides={"belt.elements": elements, "belt.ea": ea},
    )
    for key in ("clutch_heat", "peak_disc_temperature"):
        assert stiff.summary[key] == pytest.approx(rigid.summary[key], rel=1e-3), key
    assert stiff.summary["lockup_time"] == pytest.approx(rigid.summary["lockup_time"], abs=0.05)


FREE_BELT = """
[scenario]
description = "a step of clutch torque on a free belt: the wave's transit"
params = "belt-3km"
duration = "{duration} s"
output_interval = "1 ms"
kinematics = "gearbox"
clutch_control = "prescribed-torque"

[inputs.clutch_torque]
time = ["0 s", "{t_step} s", "{t_step} s", "{duration} s"]
value = ["0 kN*m", "0 kN*m", "20 kN*m", "20 kN*m"]

[overrides.motor]
model = "speed-source"

[overrides.belt]
elements = {n}
friction_factor = 0.0
lift = "0 m"
load_per_metre = "0 kg/m"
carry_idler_mass = "10 kg/m"
return_idler_mass = "10 kg/m"
breakaway_factor = 1.0
takeup = "fixed"
loss_factor = 0.01
drive_pulley_inertia = "0 kg*m^2"
"""


def test_wave_speed(tmp_path):
    # a step of drive force on a free belt (no resistance, the same mass per metre on both
    # strands) reaches the tail at L / c, c = sqrt(EA / m'), within one element's transit
    # time l / c: the front's half-height crosses the tail that much after it left the head
    n, t_step = 50, 0.5
    v = values()
    ea = v["belt.cord_rating"] * v["belt.width"] / 7 / 0.002
    m = v["belt.mass_per_metre"] + 10.0
    c = math.sqrt(ea / m)
    L = v["belt.length"]
    transit = L / c
    path = tmp_path / "free.toml"
    path.write_text(FREE_BELT.format(duration=t_step + 1.5 * transit, t_step=t_step, n=n))
    r = cstsim.simulate(str(path), rtol=1e-7)
    assert r.belt is not None
    t, v_head, v_tail = r.belt.time, r.belt["belt_speed"], r.belt["tail_speed"]
    # the head's plateau F / (2 Z) before anything returns from the tail (2 L / c)
    plateau = float(np.interp(t_step + 0.9 * transit, t, v_head))
    assert plateau > 0
    t_head = t[np.argmax(v_head >= 0.5 * plateau)]
    # at the tail both strands' fronts arrive together, doubling the speed: half of 2 x
    t_tail = t[np.argmax(v_tail >= plateau)]
    assert t_tail - t_head == pytest.approx(transit, abs=transit / n)
    # and the tail stayed at rest until the front came near: the lumped chain spreads a
    # front over a few elements (about N^(1/3) of them), so this checks up to 80 % of the
    # transit, where an instantaneous coupling would already show
    early = t < t_head + 0.8 * transit
    assert np.all(np.abs(v_tail[early]) < 0.01 * plateau)


@pytest.fixture(scope="module")
def elastic():
    return cstsim.simulate(
        "belt-3km-start", duration=120.0, output_interval=0.01, overrides={"belt.elements": 20}
    )


def trapezoid(t, p):
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))


def test_energy_balance(elastic):
    # input work of both drives = their clutch heat and drivetrain kinetic energy + the
    # belt's kinetic, strain and take-up energy + the work of resistances, dampers and
    # take-up friction: closed by the core's quadratures to the 1e-6
    e = elastic.summary["belt"]["energy"]
    assert abs(e["relative_residual"]) <= 1e-6, e
    assert e["strain_energy_change"] != 0 and e["takeup_energy_change"] != 0
    # the belt's side from the time series alone: the drive force's power at the drive
    # pulley, integrated by trapezoid on the 10 ms grid, is what the belt stored and
    # dissipated (the trapezoid's O(dt^2) error: 1e-4 of the work)
    b = elastic.belt
    w_pulley = trapezoid(b.time, b["drive_force"] * b["belt_speed"])
    stored = sum(
        b[k][-1] - b[k][0]
        for k in (
            "belt_kinetic_energy",
            "strain_energy",
            "takeup_energy",
            "resistance_work",
            "damping_work",
            "takeup_friction_work",
        )
    )
    assert w_pulley == pytest.approx(stored, rel=1e-4)
    # the belt's kinetic energy from the node speeds and the test's own node masses
    v = values(**{"belt.elements": 20})
    ref = Belt.from_values(v)
    speeds = b.speed[-1]  # head, return nodes, tail, carry nodes towards the head
    n = ref.n
    ke = (
        0.5
        * ref.le
        * (ref.m_ret * np.sum(speeds[1:n] ** 2) + ref.m_car * np.sum(speeds[n + 1 :] ** 2))
        + 0.5 * ref.m_tail * speeds[n] ** 2
    )
    # the carriage's kinetic energy is the rest (its speed is not a node's)
    assert ke == pytest.approx(b["belt_kinetic_energy"][-1], rel=1e-6)


def test_against_the_reference(elastic):
    # the belt re-derived in tests/belt_reference.py, driven at the drive pulley by the
    # core's belt speed, solved by scipy's BDF: the same tensions and tail speed. The head
    # speed is interpolated linearly between the 10 ms rows; measured: 6e-5 (T1) and 2e-4
    # (T2) of the peak tension, 0.3 mm/s at the tail; a wrong term (a resistance, a mass,
    # the damping) moves them by percent
    b = elastic.belt
    v = values(**{"belt.elements": 20})
    ref = Belt.from_values(v)
    keep = b.time <= 25.0  # fill, breakaway and the first 20 s of the ramp
    t = b.time[keep]
    sol = solve(ref, t, b["belt_speed"][keep], rtol=1e-7)
    assert sol.success
    v_head = b["belt_speed"][keep]
    pairs = [ref.tensions(y, vh)[:2] for y, vh in zip(sol.y.T, v_head, strict=True)]
    t1 = np.array([tc[0] for _, tc in pairs])
    t2 = np.array([tr[0] for tr, _ in pairs])
    scale = float(np.max(b["t1"]))
    np.testing.assert_allclose(t1, b["t1"][keep], atol=2e-3 * scale)
    np.testing.assert_allclose(t2, b["t2"][keep], atol=2e-3 * scale)
    np.testing.assert_allclose(sol.y[4 * ref.n - 2], b["tail_speed"][keep], atol=1e-3)


def test_outputs_and_files(elastic, tmp_path):
    s = elastic.summary["belt"]
    d = elastic.summary["derived"]
    assert s["peak_tension"] >= s["peak_t1"] > d["belt.steady_running_tension"] * 0.5
    assert s["peak_dynamic_ratio"] == pytest.approx(
        s["peak_tension"] / d["belt.steady_running_tension"]
    )
    b = elastic.belt
    assert b.n == 40 and b.tension.shape == (len(b.time), 40)
    # T1 and T2 are the first carry and return elements next to the drive pulley
    np.testing.assert_array_equal(b["t2"], b.tension[:, 0])
    np.testing.assert_array_equal(b["t1"], b.tension[:, -1])
    np.testing.assert_array_equal(b["belt_speed"], b.speed[:, 0])
    np.testing.assert_array_equal(b["tail_speed"], b.speed[:, 20])
    margin = b["t2"] * d["belt.slip_limit"] - b["t1"]
    np.testing.assert_allclose(b["slip_margin"], margin, rtol=1e-12, atol=1e-6)
    wide = b.tension_table("wide")
    long = b.tension_table("long")
    assert wide.shape == (len(b.time), 41)
    assert len(long) == 40 * len(b.time)
    assert set(long["strand"]) == {"return", "carry"}
    short = cstsim.simulate("belt-3km-start", duration=10.0, overrides={"belt.elements": 5})
    short.save(tmp_path / "run")
    for f in ("belt.csv", "belt_tension.csv", "belt.png"):
        assert (tmp_path / "run" / f).exists(), f
    text = (tmp_path / "run" / "belt_tension.csv").read_text().splitlines()
    assert text[0].startswith("time [s],300 m [N],900 m [N]")
    assert len(text) == 1 + len(short.belt.time)


def test_slip_warning():
    # a take-up too light for the drive force: T1 / T2 passes e^(mu theta)
    r = cstsim.simulate(
        "belt-3km-start",
        duration=40.0,
        overrides={"belt.elements": 10, "belt.takeup_force": "60 kN"},
    )
    assert r.summary["belt"]["min_slip_margin"] < 0
    assert any("slips on the drive pulley" in w for w in r.summary["warnings"])


def test_rules():
    for key, value in (
        ("belt.elements", 600),
        ("belt.elements", 2.5),
        ("belt.length_coefficient", 0.9),
        ("belt.breakaway_factor", 0.8),
        ("belt.lift", "3500 m"),
    ):
        scn, pset = prepare("cst-start", SET, {key: value})
        with pytest.raises(ParameterError, match=key):
            build_model(scn, pset, 1e-6)
    # the elastic belt needs its stiffness: EA, or the cord rating and the width
    scn, pset = prepare("cst-start", SET, {"belt.elements": 5})
    m = build_model(scn, pset, 1e-6)
    m.set_param("belt.cord_rating", math.nan)
    assert [k for k, _ in m.validate()] == ["belt.ea"]


@pytest.mark.parametrize(("elements", "takeup"), [(1, "gravity"), (6, "gravity"), (6, "fixed")])
def test_jacobian_structure(elements, takeup):
    # the bordered band the solver assumes is the model's: every entry of a dense
    # finite-difference Jacobian lies in the border, the coupling or the band
    scn, pset = prepare("cst-start", SET, {"belt.elements": elements, "belt.takeup": takeup})
    m = build_model(scn, pset, 1e-6)
    m.initialize(0.0)
    m.advance(12.0)  # moving, the clutch slipping
    nb, kc, lo, up = m.jacobian_structure()
    assert nb > 0 and kc == 4 and (lo, up) == (5, 5)
    y = m.state()
    names = m.state_names()
    quad = {
        "clutch_heat",
        "cooling_heat",
        "input_work",
        "load_work",
        "resistance_work",
        "damping_work",
        "takeup_friction_work",
        "takeup_position",
    }
    nd = sum(name not in quad for name in names)
    assert all(name in quad for name in names[nd:])  # the quadratures come last
    f0 = m.derivatives(12.0, y)
    seen = 0
    for j in range(nd):
        yp = y.copy()
        yp[j] += 1e-6 * max(abs(y[j]), 1e-3)
        rows = np.flatnonzero(m.derivatives(12.0, yp)[:nd] != f0[:nd])
        seen += len(rows)
        if j < nb:  # a border column reaches the border and the first kc band rows
            assert np.all(rows < nb + kc), (j, rows)
            continue
        jj = j - nb
        border_rows = rows[rows < nb]
        band_rows = rows[rows >= nb] - nb
        assert len(border_rows) == 0 or jj < kc, (j, rows)
        assert np.all(band_rows - jj <= lo) and np.all(jj - band_rows <= up), (j, rows)
    assert seen > 3 * nd  # the check looked at a real Jacobian

    # and the dense state names agree with the layout (the tail's speed after the blocks)
    assert names[nb + 4 * (elements - 1) + 2] == "belt speed at the tail pulley"


def test_an_implausible_pulley_is_refused_not_run():
    """A pulley of 1e9 m (a fuzz case) made a run that never ended: refused at once."""
    from cstsim.errors import ParameterError

    with pytest.raises(ParameterError, match="pulley_radius: must be at most 5 m"):
        cstsim.simulate("belt-3km-start", overrides={"belt.pulley_radius": 1e9}, duration=5.0)


def test_a_saved_state_carries_the_belt_summary():
    """An FMU's saved state (cst_state_save) restored into another model continues the
    belt's extremes from where they were: the peak tension of the start (at ~14 s) is
    still the restored run's after a save at 30 s, as in the run that never stopped."""
    from cstsim.core import CoreModel

    scn, pset = prepare("belt-3km-start", None, {"belt.elements": 6})
    whole = build_model(scn, pset, 1e-6)
    whole.initialize(0.0)
    whole.advance(30.0)
    saved = whole.save_state()
    whole.advance(80.0)
    again = CoreModel()
    again.restore_state(saved)
    again.advance(80.0)
    a, b = whole.belt_summary(), again.belt_summary()
    assert a["peak_tension_time"] < 30.0  # the peak was before the save
    for key, value in a.items():
        if math.isnan(value):
            assert math.isnan(b[key]), key
        else:
            # the restored model takes the same steps from the same state: bit for bit
            assert b[key] == value, key


def test_a_drive_holding_the_belt_back_has_the_leaving_strand_as_its_tight_side():
    """On a 60 m decline the stuck drive holds the belt at rest: the return strand
    leaving the head is then the tight side (D7, as on a follower's pulley), so that
    T1 >= T2 throughout and the margin is T2 e^(mu theta) - T1 of those (at rest 80 kN
    against 18 kN: 81 kN of margin, where the arriving side taken as tight gave 708)."""
    over = {"belt.elements": 10, "belt.lift": "-60 m"}
    r = cstsim.simulate("belt-3km-start", duration=20.0, overrides=over)
    b, lim = r.belt, r.summary["derived"]["belt.slip_limit"]
    arriving, leaving = b.tension[:, -1], b.tension[:, 0]
    hold = b["drive_force"] < 0
    assert hold[0] and not hold.all()  # held back at rest, driving once it starts
    np.testing.assert_array_equal(b["t1"], np.maximum(arriving, leaving))
    np.testing.assert_array_equal(b["t1"][hold], leaving[hold])
    np.testing.assert_array_equal(b["t2"], np.minimum(arriving, leaving))
    np.testing.assert_allclose(b["slip_margin"], b["t2"] * lim - b["t1"], rtol=1e-12, atol=1e-6)
    assert b["slip_margin"][0] < 0.2 * (leaving[0] * lim - arriving[0])


def test_the_rigid_loads_settings_on_a_belt_set_are_refused_not_ignored():
    """A belt set derives the rigid load from the belt's data: load.inertia given to it,
    or a sweep of load.scale, would change nothing, so they are refused with the belt's
    own settings to use instead."""
    from cstsim.analysis.batch import RunSpec, run_batch

    with pytest.raises(ParameterError, match=r"load.inertia: parameter set belt-3km takes"):
        cstsim.simulate("belt-3km-start", overrides={"load.inertia": 1e5}, duration=5.0)
    spec = RunSpec.create("belt-3km-start", duration=5.0)
    with pytest.raises(ParameterError, match=r"load.scale: .*belt.load_factor"):
        run_batch(spec, ["load.scale"], [[0.8], [1.2]], progress=False)


def test_the_steady_running_tension_of_a_decline_is_its_largest_not_its_t1():
    """On a 250 m decline the drive brakes in steady running and T1 = T0 + L q_c is
    negative (-167 kN): the steady running tension is the largest of the strands' ends,
    here the take-up's T0, and the peak's ratio to it is positive."""
    r = cstsim.simulate("belt-3km-start", duration=5.0, overrides={"belt.lift": "-250 m"})
    d = r.summary["derived"]
    t0 = d["belt.takeup_tension"]
    assert d["belt.steady_running_tension"] == t0
    assert r.summary["belt"]["peak_dynamic_ratio"] > 0
    # an uphill belt keeps T1, above the take-up
    up = cstsim.simulate("belt-3km-start", duration=5.0).summary["derived"]
    assert up["belt.steady_running_tension"] > up["belt.takeup_tension"]


def test_a_pulley_whose_slack_side_never_pulls_is_said_so_not_a_crash(tmp_path, capsys):
    """A million-fold load pushes the slack side into compression from the start: no
    T1/T2 exists (its largest was None in the summary and its warning's format raised
    TypeError); the run says so on the head pulley and on the tail drive's."""
    from cstsim.cli import main

    rc = main(["run", "belt-3km-head-tail", "--set", "belt.load_factor=1e6", "--no-plot",
               "--duration", "10", "--out", str(tmp_path / "o")])  # fmt: skip
    text = capsys.readouterr().out
    assert rc == 0
    assert text.count("no T1/T2 (the slack side was never in tension; limit") >= 3, text
