"""The induction motor on the line (docs/model.md section 13): its Kloss curve, speed
droop, direct-on-line run-up and current estimate, each against a re-derivation here
from the datasheet (scipy), not from the core's own numbers."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq

import cstsim
from cstsim.core import PARAMETERS, CoreModel
from cstsim.errors import ParameterError

RPM = 2 * math.pi / 60
# the datasheet of the scenario cst-start-dol
W_SYNC, W_N, P_N = 1500 * RPM, 1490 * RPM, 800e3
LAMBDA, MU = 2.6, 1.0
I_N, I_LR_RATIO, I_0_RATIO = 790.0, 6.5, 0.3
T_N = P_N / W_N


def kloss_reference(w_sync=W_SYNC, w_n=W_N, p_n=P_N, lam=LAMBDA, mu=MU):
    """T(w) of the extended Kloss curve through the rated, breakdown and locked-rotor
    points, its constants found by root-finding on the curve itself."""
    t_n = p_n / w_n
    s_n = 1 - w_n / w_sync
    t_b = lam * t_n

    def curve(s, s_b, eps):
        return 2 * t_b * (1 + eps) * s * s_b / (s * s + s_b * s_b + 2 * eps * s_b * abs(s))

    def eps_for(s_b):  # the rated point on the curve of breakdown slip s_b
        return brentq(lambda e: curve(s_n, s_b, e) - t_n, -1 + 1e-12, 1e9, xtol=1e-14)

    if mu is None:
        s_b = brentq(lambda sb: curve(s_n, sb, 0.0) - t_n, s_n * (1 + 1e-12), 1.0, xtol=1e-15)
        eps = 0.0
    else:
        s_b = brentq(lambda sb: curve(1.0, sb, eps_for(sb)) - mu * t_n, s_n * 1.01, 1.0, xtol=1e-15)
        eps = eps_for(s_b)
    return (lambda w: curve((w_sync - w) / w_sync, s_b, eps)), t_n, t_b, s_n, s_b


def current_reference(s_n, i_n=I_N, i_lr=I_LR_RATIO, i_0=I_0_RATIO):
    """I(s) through the no-load, rated and locked-rotor currents, each point imposed as an
    equation and solved numerically (three unknowns I0^2, K^2, s_i^2)."""
    i0sq = (i_0 * i_n) ** 2

    def rated_miss(si2):  # K^2 from the locked-rotor point, then the rated point's miss
        k2 = ((i_lr * i_n) ** 2 - i0sq) * (1 + si2)
        return i0sq + k2 * s_n**2 / (s_n**2 + si2) - i_n**2

    si2 = brentq(rated_miss, 1e-12, 10.0, xtol=1e-18)
    k2 = ((i_lr * i_n) ** 2 - i0sq) * (1 + si2)
    return lambda s: np.sqrt(i0sq + k2 * s**2 / (s**2 + si2))


# the scenario's motor as overrides of cst-start, without the DOL start
DATASHEET = {
    "motor.model": "induction",
    "motor.speed": "1490 rpm",
    "motor.synchronous_speed": "1500 rpm",
    "motor.rated_power": "800 kW",
    "motor.breakdown_torque_ratio": LAMBDA,
    "motor.locked_rotor_torque_ratio": MU,
    "motor.rated_current": f"{I_N} A",
}


@pytest.fixture(scope="module")
def dol():
    return cstsim.simulate("cst-start-dol", output_interval=0.002, duration=120.0)


def test_curve_passes_through_the_datasheet():
    # the test's own reference: the three datasheet points, and the breakdown a maximum
    torque, t_n, t_b, s_n, s_b = kloss_reference()
    assert torque(W_N) == pytest.approx(t_n, rel=1e-12)
    assert torque(0.0) == pytest.approx(MU * t_n, rel=1e-9)
    w_b = W_SYNC * (1 - s_b)
    assert torque(w_b) == pytest.approx(t_b, rel=1e-12)
    assert torque(w_b * 1.001) < t_b and torque(w_b * 0.999) < t_b


def test_motor_torque_follows_the_kloss_curve_at_every_row(dol):
    df = dol.timeseries
    torque, t_n, t_b, s_n, s_b = kloss_reference()
    on = df["time"] > 0.0
    w = df["omega_motor"][on].to_numpy()
    tau = df["tau_motor"][on].to_numpy()
    # the same closed form evaluated twice; the core's s_b comes from a bisection to
    # 1e-15, so the torques agree to about 1e-12 of T_b
    assert np.max(np.abs(tau - torque(w))) <= 1e-9 * t_b
    # the run passes through breakdown on its way up: the largest torque is T_b within
    # the 2 ms grid's resolution of the peak (a flat maximum: within 1e-3)
    assert tau.max() == pytest.approx(t_b, rel=1e-3)
    d = dol.summary["derived"]
    assert d["motor.rated_torque"] == pytest.approx(t_n, rel=1e-12)
    assert d["motor.breakdown_slip"] == pytest.approx(s_b, rel=1e-9)
    assert d["motor.rated_slip"] == pytest.approx(s_n, rel=1e-12)


def test_direct_on_line_run_up_against_its_ode():
    # with the clutch's drag off and the carrier held by the belt's static friction, the
    # motor, sun and free ring run up as one body: J dw/dt = T(w) at the motor, with
    # J = (J_S + J_R alpha^2) / n12^2 + J_motor from the gearbox's constants
    t_on = 0.2
    over = {"clutch.viscous_drag": 0.0, "controller.fill_time": "50 s", "motor.start_time": t_on}
    r = cstsim.simulate("cst-start-dol", overrides=over, output_interval=0.001, duration=3.0)
    d = r.summary["derived"]
    n12, alpha = d["gearbox.input_ratio"], d["gearbox.gear_ratio"]
    p = r.summary["parameters"]
    j_sun = p["gearbox"]["sun_inertia"] + p["gearbox"]["ring_inertia"] * alpha**2
    j_motor = j_sun / n12**2 + p["motor"]["inertia"]
    torque = kloss_reference()[0]
    ref = solve_ivp(
        lambda t, y: [torque(y[0]) / j_motor],
        (t_on, 3.0),
        [0.0],
        rtol=1e-10,
        atol=1e-8,
        dense_output=True,
    )
    df = r.timeseries
    assert (df["carrier_stuck"] == 1).all()
    off = df[df["time"] < t_on]  # at rest and off the line until the switch-on
    assert (off["omega_motor"] == 0).all() and (off["motor_current"] == 0).all()
    on = df[df["time"] >= t_on]
    t = on["time"].to_numpy()
    w = on["omega_motor"].to_numpy()
    # the core integrates at rtol 1e-6: speeds to within 1e-4 of synchronous speed
    assert np.max(np.abs(w - ref.sol(t)[0])) <= 1e-4 * W_SYNC
    # and it runs up: past 99 % of synchronous speed well inside the 3 s
    assert w[-1] > 0.99 * W_SYNC


def test_speed_droops_with_the_load(dol):
    df = dol.timeseries
    torque, t_n, t_b, s_n, s_b = kloss_reference()
    end = df.iloc[-1]
    assert end["locked"] == 1
    # locked and steady: the motor runs where its curve gives the torque the belt takes,
    # below the speed of no load (the curve is found again here by root-finding)
    assert end["tau_motor"] > 0.3 * t_n
    w_ref = brentq(lambda w: torque(w) - end["tau_motor"], W_SYNC * (1 - s_b), W_SYNC)
    assert end["omega_motor"] == pytest.approx(w_ref, rel=1e-10)
    slip = 1 - end["omega_motor"] / W_SYNC
    # before the fill the drive takes only the ring's drag: nearly synchronous
    idle = df[(df["time"] > 0.8) & (df["time"] < 1.0)]
    assert (1 - idle["omega_motor"] / W_SYNC).max() < 0.1 * slip


def test_current_follows_its_curve_and_the_inrush_is_the_locked_rotor_current(dol):
    df = dol.timeseries
    s_n = 1 - W_N / W_SYNC
    current = current_reference(s_n)
    on = df["time"] > 0.0
    s = 1 - df["omega_motor"][on].to_numpy() / W_SYNC
    # (M5) in closed form in the core, root-found here: to 1e-9 of the rated current
    assert np.max(np.abs(df["motor_current"][on].to_numpy() - current(s))) <= 1e-9 * I_N
    # on the line from t = 0 at standstill: the first row is the locked-rotor current
    assert df["motor_current"].iloc[0] == pytest.approx(I_LR_RATIO * I_N, rel=1e-12)
    assert dol.summary["peak_motor_current"] == pytest.approx(I_LR_RATIO * I_N, rel=1e-12)


def test_running_start_is_at_its_operating_point():
    r = cstsim.simulate("cst-start", overrides=DATASHEET, output_interval=0.01, duration=0.9)
    w = r.timeseries["omega_motor"].to_numpy()
    # no run-up and no transient: the speed holds to the solver's tolerance
    assert np.ptp(w) <= 1e-6 * W_SYNC
    assert W_N < w[0] < W_SYNC


def test_simple_kloss_without_locked_rotor_torque():
    over = {k: v for k, v in DATASHEET.items() if k != "motor.locked_rotor_torque_ratio"}
    over.update({"controller.fill_time": "50 s", "motor.start_time": 0.0})
    r = cstsim.simulate("cst-start", overrides=over, output_interval=0.001, duration=0.05)
    torque, t_n, *_ = kloss_reference(mu=None)
    df = r.timeseries[r.timeseries["time"] > 0]
    assert np.max(np.abs(df["tau_motor"] - torque(df["omega_motor"]))) <= 1e-9 * t_n
    assert r.summary["derived"]["motor.kloss_shape"] == 0.0


@pytest.mark.parametrize(
    "over, key",
    [
        ({"motor.breakdown_torque_ratio": 0.9}, "motor.breakdown_torque_ratio"),
        ({"motor.synchronous_speed": "1480 rpm"}, "motor.synchronous_speed"),
        ({"motor.locked_rotor_torque_ratio": 3.0}, "motor.locked_rotor_torque_ratio"),
        ({"motor.locked_rotor_current_ratio": 0.5}, "motor.locked_rotor_current_ratio"),
        # a curve flat at the rated point (a relay): millions of steps, refused
        ({"motor.breakdown_torque_ratio": 1.0000001}, "motor.breakdown_torque_ratio"),
    ],
)
def test_bad_datasheets_are_refused_with_the_parameter_named(over, key):
    with pytest.raises(ParameterError) as e:
        cstsim.simulate("cst-start-dol", overrides=over, duration=1.0)
    assert key in str(e.value)
    assert "\n" not in str(e.value).strip()


def test_a_missing_datasheet_value_is_named():
    over = {k: v for k, v in DATASHEET.items() if k != "motor.rated_power"}
    with pytest.raises(ParameterError) as e:
        cstsim.simulate("cst-start", overrides=over, duration=1.0)
    key = "motor.rated_power"
    assert key in str(e.value)
    assert "\n" not in str(e.value).strip()


def test_a_stalling_load_is_refused():
    # a running start against more than the breakdown torque: the drive would stall
    over = {**DATASHEET, "motor.rated_power": "2 kW"}
    with pytest.raises(cstsim.errors.CstError) as e:
        cstsim.simulate("cst-start", overrides=over, duration=1.0)
    assert "breakdown torque" in str(e.value)


# ---- the curve given as a table (motor.curve) -------------------------------------------
# The built-in curve of cst-start-dol-curve, read here with numpy and interpolated with
# scipy's PchipInterpolator (the monotone cubic of Fritsch and Carlson, docs/model.md
# M6-M8), torques per unit of P_N / W_N and currents per unit of I_N.
CURVE_NAME = "dol-800kw-deep-bar-illustrative"
CURVE_FILE = Path(cstsim.__file__).parent / "data" / "motors" / f"{CURVE_NAME}.csv"
CURVE_DATASHEET = {
    "motor.model": "induction",
    "motor.curve": CURVE_NAME,
    "motor.speed": "1490 rpm",
    "motor.synchronous_speed": "1500 rpm",
    "motor.rated_power": "800 kW",
    "motor.rated_current": f"{I_N} A",
}


def table_reference(path=CURVE_FILE):
    """(slip, torque [N*m], current [A]) of a 'speed [rpm], torque [p.u.], current [p.u.]'
    file, in increasing slip, and their PCHIP interpolants T(s), I(s) on [0, 1]."""
    lines = path.read_text().splitlines()
    head = next(k for k, line in enumerate(lines) if not line.startswith("#"))
    assert lines[head] == "speed [rpm], torque [p.u.], current [p.u.]"
    data = np.loadtxt(path, delimiter=",", comments="#", skiprows=head + 1)
    rpm, t_pu, i_pu = data[::-1].T  # increasing slip
    s = 1.0 - rpm * RPM / W_SYNC
    s[0] = 0.0  # 1500 rpm is synchronous speed, up to the rounding of the rpm factors
    t = t_pu * P_N / W_N
    i = i_pu * I_N
    return s, t, i, PchipInterpolator(s, t), PchipInterpolator(s, i)


@pytest.fixture(scope="module")
def dol_curve():
    return cstsim.simulate("cst-start-dol-curve", output_interval=0.002, duration=120.0)


def test_the_builtin_curve_has_the_shape_its_comment_promises():
    s, t, i, torque, current = table_reference()
    t_n = P_N / W_N
    assert 1.6 * t_n <= t[-1] <= 2.0 * t_n  # locked-rotor torque
    k_b = int(np.argmax(t))
    assert t[k_b] == pytest.approx(2.5 * t_n, rel=1e-12) and 0 < k_b < len(s) - 1
    assert t[1 : k_b + 1].min() > 0 and np.all(np.diff(t[: k_b + 1]) > 0)
    assert t[k_b:].min() < t[-1]  # a pull-up dip between breakdown and standstill
    assert i[-1] == pytest.approx(I_LR_RATIO * I_N, rel=1e-12)


def test_torque_and_current_follow_the_table_at_every_row(dol_curve):
    df = dol_curve.timeseries
    s_ref, t_ref, i_ref, torque, current = table_reference()
    on = df["time"] > 0.0
    s = 1.0 - df["omega_motor"][on].to_numpy() / W_SYNC
    assert s.min() >= 0.0 and s.max() <= 1.0  # the run stays on the table
    t_b = t_ref.max()
    # the same cubic pieces with the same slopes, in Hermite form in the core and in
    # Bernstein form in scipy: they agree to rounding, about 1e-15 of T_b, plus the
    # last bit of the slip (the two W_SYNC may differ in it) times the slope, at most
    # 200 T_n per unit slip at synchronous speed: 1e-12 of T_b is a hundred times that
    assert np.max(np.abs(df["tau_motor"][on].to_numpy() - torque(s))) <= 1e-12 * t_b
    assert np.max(np.abs(df["motor_current"][on].to_numpy() - current(s))) <= 1e-12 * i_ref.max()
    # on the line at t = 0 at standstill: the first row draws the table's locked-rotor
    # current, the start's largest
    assert df["motor_current"].iloc[0] == pytest.approx(i_ref[-1], rel=1e-12)
    assert dol_curve.summary["peak_motor_current"] == pytest.approx(i_ref[-1], rel=1e-12)
    # the derived values are the table's own: its largest torque, where it lies, its
    # torque at standstill and at the rated slip; no Kloss shape factor
    d = dol_curve.summary["derived"]
    s_n = 1.0 - W_N / W_SYNC
    k_b = int(np.argmax(t_ref))
    assert d["motor.breakdown_torque"] == pytest.approx(t_b, rel=1e-12)
    assert d["motor.breakdown_slip"] == pytest.approx(s_ref[k_b], rel=1e-9)
    assert d["motor.locked_rotor_torque"] == pytest.approx(t_ref[-1], rel=1e-12)
    assert d["motor.rated_torque"] == pytest.approx(float(torque(s_n)), rel=1e-12)
    assert d["motor.rated_slip"] == pytest.approx(s_n, rel=1e-12)
    assert d["motor.kloss_shape"] is None
    assert dol_curve.summary["parameters"]["motor"]["curve"] == CURVE_NAME


def test_the_table_at_any_speed_and_beyond_its_ends():
    # the model's outputs at motor speeds set directly (cst_set_state): on the table,
    # above synchronous speed (odd: a generator) and turning backwards beyond the
    # table's last point (its values held)
    from cstsim._core import ffi, lib

    model = _curve_model()
    model.initialize(0.0)
    n12 = model.derived()["gearbox.input_ratio"]
    i_sun = model.state_names().index("omega_sun")
    s_ref, t_ref, i_ref, torque, current = table_reference()
    names = cstsim.core.OUTPUT_NAMES
    slips = np.concatenate((np.linspace(0.0, 1.0, 2001), -np.geomspace(1e-6, 1.0, 50), [1.2, 2.0]))
    for s in slips:
        y = model.state()
        y[i_sun] = -W_SYNC * (1.0 - s) / n12  # the sun turns against the motor, Eq. 3.2
        assert lib.cst_set_state(model._m, ffi.from_buffer("double[]", y)) == 0
        out = model.outputs()
        tau, amps = out[names.index("tau_motor")], out[names.index("motor_current")]
        if s > 1.0:
            want_t, want_i = t_ref[-1], i_ref[-1]
        else:
            want_t = np.sign(s) * torque(abs(s))
            want_i = current(abs(s))
        # as above, plus the round trip of the speed through the sun's (1e-16 of
        # W_SYNC, times a slope of at most 200 T_n per unit slip)
        assert tau == pytest.approx(want_t, abs=1e-12 * t_ref.max())
        assert amps == pytest.approx(want_i, abs=1e-12 * i_ref.max())


def test_direct_on_line_run_up_on_the_table_against_its_ode():
    # as test_direct_on_line_run_up_against_its_ode, on the table's curve
    t_on = 0.2
    over = {"clutch.viscous_drag": 0.0, "controller.fill_time": "50 s", "motor.start_time": t_on}
    r = cstsim.simulate("cst-start-dol-curve", overrides=over, output_interval=0.001, duration=3.0)
    d = r.summary["derived"]
    n12, alpha = d["gearbox.input_ratio"], d["gearbox.gear_ratio"]
    p = r.summary["parameters"]
    j_motor = (p["gearbox"]["sun_inertia"] + p["gearbox"]["ring_inertia"] * alpha**2) / n12**2
    j_motor += p["motor"]["inertia"]
    torque = table_reference()[3]
    ref = solve_ivp(
        lambda t, y: [torque(1.0 - y[0] / W_SYNC) / j_motor],
        (t_on, 3.0),
        [0.0],
        rtol=1e-10,
        atol=1e-8,
        dense_output=True,
    )
    df = r.timeseries
    assert (df["carrier_stuck"] == 1).all()
    on = df[df["time"] >= t_on]
    w = on["omega_motor"].to_numpy()
    # the core integrates at rtol 1e-6: speeds to within 1e-4 of synchronous speed
    assert np.max(np.abs(w - ref.sol(on["time"].to_numpy())[0])) <= 1e-4 * W_SYNC
    # the time to 99 % of synchronous speed, on the output grid of 1 ms, is the ODE's
    grid = np.arange(t_on, 3.0, 1e-5)
    t99_ref = grid[np.argmax(ref.sol(grid)[0] >= 0.99 * W_SYNC)]
    t99 = on["time"].to_numpy()[np.argmax(w >= 0.99 * W_SYNC)]
    assert abs(t99 - t99_ref) <= 1e-3 + 1e-5


def test_running_start_on_the_table_droops_to_its_operating_point():
    # a running start whose clutch drags hard: with the pressure off and the carrier
    # held by the belt's static friction (made large enough) the ring turns at
    # w_R = alpha w / n12 (Eqs. 3.1, 3.2) and its drag beta w_R reaches the motor as
    # alpha beta w_R / n12 (Eq. 3.9 with the sun held): L(w) = alpha^2 beta w / n12^2,
    # from the parameters alone
    beta = 4000.0
    over = {**CURVE_DATASHEET, "clutch.viscous_drag": beta, "load.breakaway_torque": "1 MN*m"}
    r = cstsim.simulate("cst-start", overrides=over, output_interval=0.01, duration=0.9)
    df = r.timeseries
    assert (df["carrier_stuck"] == 1).all() and (df["pressure"] == 0).all()
    d = r.summary["derived"]
    n12, alpha = d["gearbox.input_ratio"], d["gearbox.gear_ratio"]
    s_ref, t_ref, _, torque, _ = table_reference()
    s_b = s_ref[int(np.argmax(t_ref))]

    def load(w):
        return alpha**2 * beta * w / n12**2

    w_ref = brentq(
        lambda w: torque(1.0 - w / W_SYNC) - load(w),
        W_SYNC * (1 - s_b),
        W_SYNC,
        xtol=1e-14,
        rtol=4 * np.finfo(float).eps,
    )
    assert load(w_ref) > 0.5 * T_N  # a droop worth the name
    w = df["omega_motor"].to_numpy()
    # the core's fixed point stops at 1e-13 of W_SYNC
    assert w[0] == pytest.approx(w_ref, rel=1e-12)
    assert np.ptp(w) <= 1e-6 * W_SYNC  # and holds: no run-up, no transient


def _write_curve(path, header, rows):
    path.write_text(header + "\n" + "\n".join(", ".join(repr(float(x)) for x in r) for r in rows))
    return path


def test_a_table_sampled_from_the_kloss_curve_runs_as_the_kloss_curve(dol, tmp_path):
    torque, t_n, t_b, s_n, s_b = kloss_reference()
    current = current_reference(s_n)
    s = np.concatenate(([0.0], np.geomspace(1e-4, 1.0, 400)))
    f = _write_curve(
        tmp_path / "kloss.csv",
        "slip [-], torque [N*m], current [A]",
        zip(s, torque(W_SYNC * (1 - s)), current(s), strict=True),
    )
    r = cstsim.simulate(
        "cst-start-dol", overrides={"motor.curve": str(f)}, output_interval=0.002, duration=120.0
    )
    # the interpolant's own distance from the Kloss curve, on a grid 500 times finer
    fine = np.concatenate((np.linspace(0.0, 1e-4, 1001), np.geomspace(1e-4, 1.0, 200_001)))
    err_t = np.max(
        np.abs(PchipInterpolator(s, torque(W_SYNC * (1 - s)))(fine) - torque(W_SYNC * (1 - fine)))
    )
    assert err_t < 1e-4 * t_b
    df, k = r.timeseries, dol.timeseries
    on = df["time"] > 0.0
    # the run on the table follows the Kloss curve within the interpolant's distance
    # (plus rounding)
    w = df["omega_motor"][on]
    assert np.max(np.abs(df["tau_motor"][on] - torque(w))) <= err_t + 1e-12 * t_b
    # which moves the speed on the stable branch by about err_t / (T_n / s_n), 5e-7 of
    # W_SYNC, and the start's heats by far less than the solver's rtol of 1e-6; the
    # bounds leave a factor of ten for the two runs' different steps
    assert np.max(np.abs(df["omega_motor"] - k["omega_motor"])) <= 1e-5 * W_SYNC
    assert np.max(np.abs(df["motor_current"] - k["motor_current"])) <= 1e-3 * I_N
    a, b = r.summary, dol.summary
    assert a["clutch_heat"] == pytest.approx(b["clutch_heat"], rel=1e-6)
    assert a["peak_disc_temperature"] == pytest.approx(b["peak_disc_temperature"], abs=1e-3)
    assert a["lockup_time"] == pytest.approx(b["lockup_time"], abs=1e-3)
    assert a["peak_motor_current"] == pytest.approx(b["peak_motor_current"], rel=1e-12)


# ---- bad curves -------------------------------------------------------------------------
GOOD = (
    np.array([0.0, 0.005, 0.05, 0.5, 1.0]),
    np.array([0.0, 0.8, 2.5, 1.5, 1.8]) * T_N,
    np.array([0.3, 0.9, 4.0, 6.0, 6.5]) * I_N,
)


def _bad(k, what, value):
    s, t, i = (a.copy() for a in GOOD)
    {"slip": s, "torque": t, "current": i}[what][k] = value
    return s, t, i


@pytest.mark.parametrize(
    "curve, point, quantity",
    [
        (_bad(2, "slip", 0.004), 3, "slip"),  # slips not increasing
        (_bad(0, "slip", -0.01), 1, "slip"),  # above synchronous speed
        (_bad(4, "slip", 0.9), 5, "slip"),  # does not reach standstill
        (_bad(4, "slip", 2.5), 5, "slip"),  # beyond the motor turned backwards
        (_bad(0, "torque", 10.0), 1, "torque"),  # torque at synchronous speed
        (_bad(3, "torque", -1.0), 4, "torque"),  # braking below synchronous speed
        (_bad(4, "torque", 3.0 * T_N), 4, "torque"),  # a dip before the largest torque
        (_bad(2, "torque", math.nan), 3, "torque"),
        (_bad(3, "current", 0.0), 4, "current"),
        (_bad(1, "slip", math.inf), 2, "slip"),
    ],
)
def test_bad_curves_are_refused_by_the_core_naming_the_point(curve, point, quantity):
    model = CoreModel()
    with pytest.raises(ParameterError) as e:
        model.set_motor_curve(*curve)
    text = str(e.value)
    assert text.startswith(f"motor.curve: point {point}, {quantity}: ")
    assert "\n" not in text


def test_curves_refused_as_a_whole():
    model = CoreModel()
    for args, words in [
        ((GOOD[0][:1], GOOD[1][:1], None), "at least 2 points"),
        ((GOOD[0][1:], GOOD[1][1:], GOOD[2][1:]), "point 1, slip: a curve with currents"),
        ((GOOD[0], GOOD[1][:4], None), "as many"),
    ]:
        with pytest.raises(ParameterError, match=words):
            model.set_motor_curve(*args)


def _curve_model():
    """cst-start-dol-curve's CoreModel, set up (build_model) but not initialised."""
    from cstsim.model.simulation import build_model, prepare

    scn, pset = prepare("cst-start-dol-curve", None, {})
    return build_model(scn, pset, 1e-6)


def test_a_refused_curve_keeps_the_one_before_and_a_late_first_point_gets_zero():
    names = cstsim.core.OUTPUT_NAMES
    model = _curve_model()
    with pytest.raises(ParameterError):
        model.set_motor_curve(*_bad(3, "torque", -1.0))
    model.initialize(0.0)
    rows = model.run(1.0, 0.001)
    s = 1.0 - rows[:, names.index("omega_motor")] / W_SYNC
    torque = table_reference()[3]
    assert np.max(np.abs(rows[:, names.index("tau_motor")] - torque(s))) <= 1e-12 * 2.5 * T_N
    # a table without currents that begins below synchronous speed: the core puts the
    # point (0, 0) first, and the current is the (M4) estimate's
    s_pts, t_pts = GOOD[0][1:], GOOD[1][1:]
    model = _curve_model()
    model.set_motor_curve(s_pts, t_pts)
    model.initialize(0.0)
    rows = model.run(1.0, 0.001)
    s = 1.0 - rows[:, names.index("omega_motor")] / W_SYNC
    ref = PchipInterpolator(np.concatenate(([0.0], s_pts)), np.concatenate(([0.0], t_pts)))
    assert np.max(np.abs(rows[:, names.index("tau_motor")] - ref(s))) <= 1e-12 * 2.5 * T_N
    current = current_reference(1.0 - W_N / W_SYNC)
    assert np.max(np.abs(rows[:, names.index("motor_current")] - current(s))) <= 1e-9 * I_N


def test_a_saved_state_and_a_clone_carry_the_curve():
    names = cstsim.core.OUTPUT_NAMES
    model = _curve_model()
    model.initialize(0.0)
    model.run(0.1, 0.01)
    saved = model.save_state()
    rest = model.run(0.5, 0.01)
    # a model that never had the curve runs on from the saved state as the first did
    other = CoreModel()
    other.restore_state(saved)
    again = other.run(0.5, 0.01)
    assert np.array_equal(rest, again)
    torque = table_reference()[3]
    s = 1.0 - again[:, names.index("omega_motor")] / W_SYNC
    assert np.max(np.abs(again[:, names.index("tau_motor")] - torque(s))) <= 1e-12 * 2.5 * T_N
    # a batch runs clones of the set-up model (cst_clone_setup): the same run
    model = _curve_model()
    model.initialize(0.0)
    one = model.run(0.5, 0.01)
    kinds = cstsim.core.BATCH_RESULTS
    batch = model.batch_run(0.5, [PARAMETERS["motor.inertia"].id], np.array([[20.0]]))
    res = dict(zip((c.name for c in kinds), batch[0][0], strict=True))
    assert batch[1][0] == 0
    assert res["peak_motor_current"] == pytest.approx(
        one[0, names.index("motor_current")], rel=1e-12
    )


def test_a_table_that_asks_for_a_missing_curve_is_refused():
    model = CoreModel()
    model.set_param("motor.model", 3.0)
    model.set_param("motor.curve", 1.0)
    assert ("motor.curve", "is a table, but no curve is given (cst_set_motor_curve)") in (
        model.validate()
    )


# a curve over speed, as a datasheet gives it (the rows of GOOD, in N*m and A)
HEADER = "speed [rpm], torque [N*m], current [A]"
PER_UNIT_HEADER = "slip [%], torque [p.u.], current [p.u.]"
ROWS = [
    (1500 * (1 - s), t, i)
    for s, t, i in zip(GOOD[0][::-1], GOOD[1][::-1], GOOD[2][::-1], strict=True)
]


def _refused(tmp_path, text, over=None, scenario="cst-start-dol"):
    f = tmp_path / "curve.csv"
    if isinstance(text, bytes):
        f.write_bytes(text)
    else:
        f.write_text(text)
    with pytest.raises(ParameterError) as e:
        cstsim.simulate(scenario, overrides={"motor.curve": str(f), **(over or {})}, duration=1.0)
    message = str(e.value)
    assert str(f) in message and "motor.curve" in message
    assert "\n" not in message.strip() and "Traceback" not in message
    return message


def _csv(rows, header=HEADER):
    return header + "\n" + "\n".join(", ".join(f"{float(x):.17g}" for x in r) for r in rows) + "\n"


def test_the_good_rows_run(tmp_path):
    # the base of the refusals below: as written, the curve runs
    f = tmp_path / "curve.csv"
    f.write_text("# a comment\n" + _csv(ROWS))
    r = cstsim.simulate("cst-start-dol", overrides={"motor.curve": str(f)}, duration=1.0)
    assert r.summary["peak_motor_current"] == pytest.approx(GOOD[2][-1], rel=1e-12)


@pytest.mark.parametrize(
    "text, where",
    [
        (b"speed [rpm], torque [N*m]\n0, 1\x00\n", "not a text file"),
        ("", "needs a header row and at least 2 rows"),
        ("# only a comment\n" + HEADER + "\n", "needs a header row and at least 2 rows"),
        # a file named by mistake: its first line is not quoted
        ("root:x:0:0:secret\nadm:x:3:4:secret\nlp:x:4:7:secret\n", "line 1, column 1: the header"),
        (_csv(ROWS, "speed, torque, current"), "line 1, column 1: the header"),
        (_csv(ROWS, "speed [rpm], torque [N*m], voltage [V]"), "line 1, column 3: the header"),
        (_csv(ROWS, "torque [N*m], speed [rpm], current [A]"), "the speed column must come first"),
        (_csv(ROWS, "speed [rpm], slip [-], current [A]"), "line 1, column 2: a second slip"),
        (_csv(ROWS, "speed [rpm], current [A]"), "line 1: the header lacks a column"),
        (_csv(ROWS, "speed [rpm], torque [m], current [A]"), "line 1, column 2 (torque): the unit"),
        (_csv(ROWS, "speed [1/min], torque [N*m], current [A]"), "column 1 (speed): the unit"),
        (_csv(ROWS).replace("\n1492.5,", "\n1492.5 ,nan,", 1), "line 5: 4 columns"),
        (
            _csv(ROWS[:3]) + "1492.5, nan, 711\n1500, 0, 237\n",
            "line 5, column 2 (torque): must be a finite",
        ),
        (
            _csv(ROWS[:3]) + "1492.5, 1e5, 7 A\n1500, 0, 237\n",
            "line 5, column 3 (current): not a number",
        ),
        (
            _csv([ROWS[0], ROWS[2], ROWS[1], *ROWS[3:]]),
            "line 4, column 1 (speed): the speeds must increase",
        ),
    ],
)
def test_bad_curve_files_are_refused_naming_file_line_and_column(tmp_path, text, where):
    message = _refused(tmp_path, text)
    assert where in message
    assert "secret" not in message


def test_the_cores_rules_on_a_file_name_its_line_and_column(tmp_path):
    # the core numbers the points by slip (the file's rows reversed): its message is
    # turned back into the file's line. A torque below zero on the third row of data
    # (line 4), a current of zero on the last (line 6), a dip before the largest torque
    rows = [list(r) for r in ROWS]
    rows[2][1] = -1.0
    assert "line 4, column 2 (torque): must be > 0" in _refused(tmp_path, _csv(rows))
    rows = [list(r) for r in ROWS]
    rows[4][2] = 0.0
    assert "line 6, column 3 (current): must be > 0" in _refused(tmp_path, _csv(rows))
    rows = [list(r) for r in ROWS]
    rows[0][1] = 3.0 * T_N  # standstill above breakdown: the rise falls at s = 0.5
    assert "line 3, column 2 (torque): must rise" in _refused(tmp_path, _csv(rows))
    rows = [list(r) for r in ROWS[1:]]  # ends at 0.5 slip, short of standstill
    assert "line 2, column 1 (speed): the curve must reach standstill" in _refused(
        tmp_path, _csv(rows)
    )


def test_a_curve_that_does_not_fit_the_rated_point_names_the_parameter(tmp_path):
    # steeper at synchronous speed than 20 T_n / s_n: a relay, refused like the Kloss
    # curve's; and a rated speed on the far side of the breakdown torque
    s_n = 1.0 - W_N / W_SYNC
    steep = [(1500.0, 0.0, 237.0), (1500 * (1 - 0.01 * s_n), 0.5 * T_N, 300.0)]
    steep = sorted(ROWS[:-1] + steep)
    message = _refused(tmp_path, _csv(steep))
    assert "motor.curve: is flat at the rated point" in message and "(curve " in message
    message = _refused(tmp_path, _csv(ROWS), over={"motor.speed": "1300 rpm"})
    assert "motor.speed: must lie on motor.curve's stable branch" in message


def test_a_curve_per_unit_needs_the_rated_values_it_is_per_unit_of(tmp_path):
    over = {**CURVE_DATASHEET}
    del over["motor.rated_power"], over["motor.curve"]
    text = _csv([(0, 0, 0.3), (0.667, 1, 1), (7, 2.5, 4), (100, 1.8, 6.5)], PER_UNIT_HEADER)
    message = _refused(tmp_path, text, over=over, scenario="cst-start")
    assert "a torque per unit needs motor.rated_power" in message
    del over["motor.rated_current"]
    over["motor.rated_power"] = "800 kW"
    message = _refused(tmp_path, text, over=over, scenario="cst-start")
    assert "a current per unit needs motor.rated_current" in message
    # a motor that is no induction motor does not use the curve, nor need its values
    over = {"motor.curve": str(tmp_path / "curve.csv")}
    r = cstsim.simulate("cst-start", overrides=over, duration=0.5)
    assert r.summary["peak_motor_current"] is None


def test_a_curve_named_in_a_parameter_file_is_found_beside_it(tmp_path):
    (tmp_path / "motors").mkdir()
    (tmp_path / "motors" / "mine.csv").write_text(_csv(ROWS))
    (tmp_path / "set.toml").write_text(
        '[set]\nbase = "cst-example"\n[motor]\nmodel = "induction"\ncurve = "motors/mine.csv"\n'
        'synchronous_speed = "1500 rpm"\nstart_time = 0.0\n'
    )
    r = cstsim.simulate("cst-start", params=str(tmp_path / "set.toml"), duration=0.5)
    assert r.summary["parameters"]["motor"]["curve"] == "motors/mine.csv"
    assert r.summary["peak_motor_current"] == pytest.approx(GOOD[2][-1], rel=1e-12)
    # without rated power or current: the curve is in N*m and A
    assert r.summary["parameters"]["motor"]["rated_power"] is None
    with pytest.raises(ParameterError, match="no motor curve 'nowhere.csv'"):
        cstsim.simulate("cst-start-dol", overrides={"motor.curve": "nowhere.csv"}, duration=1.0)
    # and "kloss" goes back to the Kloss curve of cst-start-dol's ratios
    r = cstsim.simulate(
        "cst-start-dol-curve",
        overrides={"motor.curve": "kloss", "motor.breakdown_torque_ratio": 2.6},
        duration=0.5,
    )
    assert r.summary["derived"]["motor.kloss_shape"] == pytest.approx(0.0)


def test_params_show_names_the_curve(cli):
    r = cli(
        "params",
        "show",
        "cst-example",
        "--set",
        "motor.model=induction",
        "--set",
        f"motor.curve={CURVE_NAME}",
    )
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stdout.splitlines() if ln.strip().startswith("curve "))
    assert CURVE_NAME in line and "# --set" in line
    r = cli("params", "list")
    assert f"[kloss | a CSV file | {CURVE_NAME}]" in r.stdout


def test_the_fmu_carries_the_curve(tmp_path):
    from cstsim.export import fmu

    desc = fmu.describe(tmp_path / "dol.fmu", scenario="cst-start-dol-curve")
    s_ref, t_ref, i_ref, *_ = table_reference()
    assert f"#define CST_FMU_MOTOR_CURVE_N {len(s_ref)}" in desc.config
    assert "#define CST_FMU_MOTOR_CURVE_HAS_CURRENT 1" in desc.config
    line = next(ln for ln in desc.config.splitlines() if "CST_FMU_MOTOR_CURVE_TORQUE[]" in ln)
    values = np.array([float(x) for x in line.split("{")[1].split("}")[0].split(",")])
    assert values == pytest.approx(t_ref, rel=1e-15)
    desc = fmu.describe(tmp_path / "dol.fmu", scenario="cst-start-dol")
    assert "#define CST_FMU_MOTOR_CURVE_N 0" in desc.config
