"""The belt behind the drive pulley (load.model = belt): the rigid load derived from the
belt data (DIN 22101) and its rules."""

import math

import pytest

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


def test_rigid_load_from_din22101():
    # the hand calculation of DIN 22101 on the set's data (docs/model.md section 11)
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


def test_rules():
    for key, value in (
        ("belt.length_coefficient", 0.9),
        ("belt.breakaway_factor", 0.8),
        ("belt.lift", "3500 m"),
    ):
        scn, pset = prepare("cst-start", SET, {key: value})
        with pytest.raises(ParameterError, match=key):
            build_model(scn, pset, 1e-6)
