"""The small model's analytic Jacobian (core/src/jacobian.c, docs/numerics.md).

The reference is an independent one: central differences of the core's own rates
(``derivatives``), column by column, at states taken along real runs of every
configuration the analytic Jacobian covers, in each run's discrete modes of the
moment (the ring slipping and held, the valve closed, filling and ramping, the PIs
free and at their limits, the belt stuck and moving, the motor off and on the line).
Then the solver with it against the solver with differences.
"""

from __future__ import annotations

import numpy as np
import pytest

import cstsim
from cstsim.model.scenario import Scenario, Signal
from cstsim.model.simulation import build_model, prepare

CASES = [
    ("gear-ramp", {}),  # torque PI, speed source, torque load, table, delay and lag
    ("gear-ramp", {"motor.model": "pi"}),  # the motor's speed PI on the sun
    ("gear-ramp", {"thermal.htc_delay": 0.0}),  # the table at the force behind a torque
    ("cst-start", {}),  # pressure PI, valve, actuator lag, motor PI, conveyor
    ("cst-start", {"clutch.lockup_model": "switch"}),  # tanh friction, no held ring
    ("cst-start", {"thermal.htc": 375.0}),  # a constant HTC
    ("cst-start", {"thermal.htc_delay": 0.0}),  # the table at the current state
    ("cst-start", {"thermal.htc_rise_time": 0.0, "thermal.htc_fall_time": 0.0}),  # no lag
    ("cst-start", {"actuator.time_constant": 0.0}),  # the pressure is the command
    ("cst-start-dol", {}),  # induction motor (Kloss) switched on the line
    ("cst-start-dol-curve", {}),  # induction motor from its datasheet table
    ("belt-3km-start", {"belt.elements": 0}),  # the belt's data as a rigid conveyor
    ("thermal-step", {}),  # clutch rig, prescribed slip and torque
    ("torque-step", {}),  # clutch rig, prescribed force
]


def _pressure_command_case():
    """The replay's configuration: prescribed slip and a pressure command, no lag."""
    t = np.array([0.0, 5.0, 20.0, 40.0, 60.0])
    scn = Scenario(
        name="pressure-command",
        description="prescribed slip and clutch pressure",
        params="cst-example",
        duration=60.0,
        output_interval=0.5,
        kinematics="prescribed-slip",
        clutch_control="pressure-command",
        inputs={
            "slip_speed": Signal(t, np.array([12.0, 12.0, 6.0, 1.0, 0.5])),
            "pressure_command": Signal(t, np.array([0.0, 2e6, 4e6, 6e6, 6e6])),
        },
        overrides={"actuator.time_constant": 0.0},
    )
    return prepare(scn, None, None)


LABELS = [f"{name} {over}" for name, over in CASES] + ["pressure-command"]


def _model(label):
    """The case's scenario and its model, built at rtol 1e-6."""
    if label == "pressure-command":
        scn, pset = _pressure_command_case()
    else:
        name, over = CASES[LABELS.index(label)]
        scn, pset = prepare(name, None, over)
    return scn, build_model(scn, pset, 1e-6)


def _central(model, t, y, nominal):
    """df/dy by central differences, with steps of 1e-6 of each state's size."""
    n = y.size
    jac = np.empty((n, n))
    for j in range(n):
        d = 1e-6 * max(abs(y[j]), nominal[j])
        yp, ym = y.copy(), y.copy()
        yp[j] += d
        ym[j] -= d
        jac[:, j] = (model.derivatives(t, yp) - model.derivatives(t, ym)) / (yp[j] - ym[j])
    return jac


@pytest.mark.parametrize("label", LABELS)
def test_analytic_jacobian_matches_central_differences(label):
    scn, model = _model(label)
    model.initialize(0.0)
    assert model.jacobian_is_analytic(), label
    nominal = np.asarray(model.state_nominals())
    worst = 0.0
    for t in np.linspace(0.37, scn.duration - 0.1, 40):  # off the scenarios' round times
        model.advance(float(t))
        y = model.state()
        ana = model.jacobian(float(t), y)
        ref = _central(model, float(t), y, nominal)
        # compared in the solver's scaled form, d(f_i / s_i) / d(y_j / s_j), against the
        # row's largest entry: differences of 1e-6 steps carry ~1e-9 of that (their
        # truncation and the rates' rounding), a wrong term a whole entry
        ss = ana * nominal[None, :] / nominal[:, None]
        sr = ref * nominal[None, :] / nominal[:, None]
        row = np.maximum(np.abs(sr).max(axis=1, keepdims=True), 1e-300)
        err = np.abs(ss - sr) / row
        i, j = np.unravel_index(np.argmax(err), err.shape)
        assert err[i, j] < 1e-6, (
            f"{label} at t = {t:.3f} s: d f[{model.state_names()[i]}] / "
            f"d {model.state_names()[j]}: analytic {ana[i, j]:.9g}, central {ref[i, j]:.9g}"
        )
        worst = max(worst, float(err.max()))
    print(f"{label}: largest scaled difference {worst:.2e}")


@pytest.mark.parametrize("name", ["gear-ramp", "cst-start", "cst-start-dol", "thermal-step"])
def test_runs_with_the_analytic_jacobian_agree_with_differenced_ones(name):
    """The same start, solved with either Jacobian, to within the solver's tolerance:
    the peak temperature and the clutch heat agree to 1e-5 (rtol 1e-6 per step, and
    the two Jacobians take different steps), and the analytic run needs fewer rates."""
    res = {}
    for how in ("auto", "differences"):
        scn, pset = prepare(name, None, None)
        model = build_model(scn, pset, 1e-6)
        model.set_jacobian(how)
        model.initialize(0.0)
        assert model.jacobian_is_analytic() == (how == "auto")
        model.run(scn.duration, scn.duration)
        res[how] = (model.summary(), model.stats())
    (sa, ka), (sd, kd) = res["auto"], res["differences"]
    for key in ("peak_disc_temperature", "clutch_heat"):
        assert sa[key] == pytest.approx(sd[key], rel=1e-5), key
    assert ka["rhs_evaluations"] < 0.8 * kd["rhs_evaluations"]


def test_configurations_without_it_keep_differences_and_say_so():
    """An elastic belt, the cooling options and the mesh loss have no analytic
    Jacobian: the solver differences, and asking for it is a clear error."""
    for name, over in [
        ("belt-3km-start", {}),
        ("cst-start", {"gearbox.mesh_loss": 0.02}),
    ]:
        scn, pset = prepare(name, None, over)
        model = build_model(scn, pset, 1e-6)
        model.initialize(0.0)
        assert not model.jacobian_is_analytic()
        with pytest.raises(cstsim.errors.SolverError, match="no analytic Jacobian"):
            model.jacobian(0.0, model.state())
    scn, pset = prepare("cst-start", "cst-example-cooled", None)
    model = build_model(scn, pset, 1e-6)
    model.initialize(0.0)
    assert not model.jacobian_is_analytic()


def test_set_jacobian_refuses_an_unknown_choice():
    scn, pset = prepare("gear-ramp", None, None)
    model = build_model(scn, pset, 1e-6)
    with pytest.raises(cstsim.errors.ParameterError, match="'auto' or 'differences'"):
        model.set_jacobian("exact")
