"""The induction motor on the line (docs/model.md section 13): its Kloss curve, speed
droop, direct-on-line run-up and current estimate, each against a re-derivation here
from the datasheet (scipy), not from the core's own numbers."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import cstsim
from cstsim.errors import ParameterError

RPM = 2 * math.pi / 60
# the datasheet of the scenario cst-start-dol
W_SYNC, W_N, P_N = 1500 * RPM, 1490 * RPM, 800e3
LAMBDA, MU = 2.6, 1.0
I_N, I_LR_RATIO, I_0_RATIO = 790.0, 6.5, 0.3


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
