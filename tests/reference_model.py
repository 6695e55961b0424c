"""Independent reference implementation of the cstsim model in numpy and scipy.

The equations are written again from ``docs/model.md`` and from the thesis it follows
(Martinsson 2015, LiTH-ISY-EX--15/4895--SE); a number in brackets such as (4.13) is the
thesis's equation number. Nothing is taken from the C core: this is a second derivation,
meant to catch mistakes there. Only the data files (parameter sets, scenarios, HTC table)
are shared, and they are read here with a unit table and a CSV reader of our own.

How it is organised
-------------------
* reading parameters and the HTC table;
* the component equations as small plain functions (clutch, disc temperature, HTC,
  planetary stage as the 4x4 system of Eq. 3.9 solved with ``numpy.linalg.solve``);
* ``integrate``: one hybrid driver around ``scipy.integrate.solve_ivp``. It integrates
  segment by segment and stops at located state events (lockup, breakaway, clutch
  engagement, controller limits, HTC rise/fall), at time breakpoints (input steps, ramp
  corners, breakpoint + delay) and at least every ``delay`` seconds, so that the delayed
  HTC input can be read from the dense output of the segments already computed (the
  method of steps for a delay differential equation);
* one model class per scenario whose ``rhs`` is a plain Python right-hand side.

Every scenario integrates the thermal states together with the mechanics. That is the
general form (in cst-start the temperature feeds back through mu(T)); for the other
scenarios it is equivalent to integrating the mechanics first.
"""

from __future__ import annotations

import bisect
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

DATA = Path(__file__).resolve().parents[1] / "src" / "cstsim" / "data"
RPM = 2.0 * math.pi / 60.0  # rad/s per rpm

# ---------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------

# Factor to SI for every unit written in the built-in data files. Temperatures stay in
# degC (the model's temperature unit); speeds are rad/s.
UNITS = {
    "": 1.0,
    "m": 1.0,
    "mm": 1e-3,
    "m^2": 1.0,
    "kg*m^2": 1.0,
    "kg/m^3": 1.0,
    "m^2/s": 1.0,
    "1/K": 1.0,
    "J/kg/K": 1.0,
    "degC": 1.0,
    "s": 1.0,
    "rad/s": 1.0,
    "rpm": RPM,
    "N": 1.0,
    "kN": 1e3,
    "N*m": 1.0,
    "kN*m": 1e3,
    "N*m*s": 1.0,
    "bar": 1e5,
    "bar*s/rad": 1e5,
    "bar/rad": 1e5,
    "L/min": 1e-3 / 60.0,  # the lube flow of the cooling (not used by this reference)
}


def to_si(value):
    """``"0.48 m"`` -> 0.48, ``"69 bar"`` -> 6.9e6; numbers pass; other words stay words."""
    if isinstance(value, bool):
        raise TypeError(value)
    if isinstance(value, (int, float)):
        return float(value)
    number, _, unit = str(value).strip().partition(" ")
    try:
        x = float(number)
    except ValueError:
        return str(value)  # a word: "from-oil", "supply", "stick-slip", ...
    return x * UNITS[unit.strip()]


def _flatten(table, prefix=""):
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def read_scenario(name):
    """The scenario TOML as a dict (``scenario``, ``inputs``, flattened ``overrides``)."""
    with open(DATA / "scenarios" / f"{name}.toml", "rb") as fh:
        data = tomllib.load(fh)
    data["overrides"] = _flatten(data.get("overrides", {}))
    return data


def read_params(set_name, overrides=None):
    """Parameter set ``set_name`` with ``overrides`` applied: dotted name -> SI value."""
    with open(DATA / "params" / f"{set_name}.toml", "rb") as fh:
        data = tomllib.load(fh)
    data.pop("set", None)
    raw = _flatten(data)
    raw.update(overrides or {})
    return {key: to_si(value) for key, value in raw.items()}


# ---------------------------------------------------------------------------------------
# HTC table
# ---------------------------------------------------------------------------------------


class HtcTable:
    """HTC(F, n) of a CSV file: bilinear interpolation, clamped at the edges of the grid.

    The CSV gives forces in kN (rows) and slip speeds in rpm (header); both axes are
    converted to SI here (N, rad/s), so look-ups take SI arguments."""

    def __init__(self, path):
        lines = [ln.strip() for ln in Path(path).read_text().splitlines()]
        lines = [ln for ln in lines if ln and not ln.startswith("#")]
        head = [c.strip() for c in lines[0].split(",")]
        if "[kN]" not in head[0] or "[rpm]" not in head[0]:
            raise ValueError(f"expected 'F [kN] / n [rpm]', got {head[0]!r}")
        rows = np.array([[float(c) for c in ln.split(",")] for ln in lines[1:]])
        self.force = [1e3 * f for f in rows[:, 0]]  # kN -> N
        self.speed = [RPM * float(n) for n in head[1:]]  # rpm -> rad/s
        self.values = rows[:, 1:].tolist()

    @staticmethod
    def _cell(axis, x):
        """Clamped coordinate and left index of the grid cell that holds it."""
        x = min(max(x, axis[0]), axis[-1])
        i = min(max(bisect.bisect_right(axis, x) - 1, 0), len(axis) - 2)
        return i, (x - axis[i]) / (axis[i + 1] - axis[i])

    def __call__(self, force, speed):
        i, u = self._cell(self.force, force)
        j, v = self._cell(self.speed, speed)
        z = self.values
        return (
            (1 - u) * (1 - v) * z[i][j]
            + u * (1 - v) * z[i + 1][j]
            + (1 - u) * v * z[i][j + 1]
            + u * v * z[i + 1][j + 1]
        )


# ---------------------------------------------------------------------------------------
# Component equations
# ---------------------------------------------------------------------------------------


def effective_radius(r_o, r_i):
    """Effective friction radius R_e (4.5)."""
    return 2.0 / 3.0 * (r_o**3 - r_i**3) / (r_o**2 - r_i**2)


def friction_area(r_o, r_i):
    """Friction (and cooled) area of one surface A_clutch (4.18)."""
    return math.pi * (r_o**2 - r_i**2)


def viscous_drag_from_oil(n_f, nu, rho_oil, r_o, r_i, h_max):
    """beta_v = N_f mu_dyn pi (R_o^2 - R_i^2) r_m^2 / h_max (4.7), mu_dyn = nu rho (4.8)."""
    mu_dyn = nu * rho_oil
    r_m = 0.5 * (r_o + r_i)
    return n_f * mu_dyn * math.pi * (r_o**2 - r_i**2) * r_m**2 / h_max


def friction_coefficient(temp, c1, c2):
    """mu(T) = C1 T + C2 (4.3), T in degC held at >= 0 (never active in these runs)."""
    return c1 * max(temp, 0.0) + c2


def applied_force_from_pressure(p, area, spring):
    """F_app = A_pist p - F_spring (4.2, 4.6), zero while the spring holds the pack open."""
    return max(area * p - spring, 0.0)


def disc_temperature_rate(temp, clutch_power, h, th):
    """dT_SD/dt from the power balance of one separator disc.

    P_gen = omega_slip tau_clutch / N_sep (4.9); P_removed = HTC A (T_SD - T_amb) (4.10);
    M_SD C_p dT/dt = P_gen - P_removed (4.13) with M_SD = rho_SD A d_SD (4.14, 4.20)."""
    p_gen = clutch_power / th.n_sep
    p_removed = h * th.area * (temp - th.t_amb)
    return (p_gen - p_removed) / th.heat_capacity


def htc_lag_rate(h_in, h, mode, th):
    """First-order lag of G(s) (4.12): tau_1 while rising (mode +1), tau_2 while falling."""
    return (h_in - h) / (th.tau_rise if mode > 0 else th.tau_fall)


# Planetary stage, bodies in the order sun, carrier, ring (3.6)-(3.8):
#     J_i dw_i/dt + K_i F = kappa_i tau_i,  K = [-r_S, r_S + r_R, -r_R] (3.12),
#     kappa = diag(-1, 1, -1) (3.13), plus K^T dw/dt = 0 from (3.1).
KAPPA = (-1.0, 1.0, -1.0)


def planetary(inertia, r_s, r_r, tau, fixed):
    """Solve the 4x4 system of Eq. 3.9 with ``numpy.linalg.solve``.

    ``tau`` = (tau_sun, tau_load, tau_clutch) in the thesis's signs. A body with
    ``fixed[i]`` true has its acceleration imposed as zero (speed source, locked ring,
    stuck belt); its torque becomes the unknown in its column, the reaction. Returns
    (accelerations, F, torques) with the reactions filled in."""
    k = (-r_s, r_s + r_r, -r_r)
    a = np.zeros((4, 4))
    b = np.zeros(4)
    for i in range(3):
        a[i, 3] = k[i]
        if fixed[i]:
            a[i, i] = -KAPPA[i]  # K_i F - kappa_i tau_i = 0, tau_i unknown
        else:
            a[i, i] = inertia[i]  # J_i dw_i/dt + K_i F = kappa_i tau_i
            a[3, i] = k[i]  # constraint row K^T dw/dt = 0 (fixed bodies add 0)
            b[i] = KAPPA[i] * tau[i]
    x = np.linalg.solve(a, b)
    acc = [0.0 if fixed[i] else x[i] for i in range(3)]
    torques = [x[i] if fixed[i] else tau[i] for i in range(3)]
    return acc, x[3], torques


def ramp_reference(t, w_start, t_start, duration):
    """Ring-speed reference: w_start until t_start, linear to 0 over ``duration``."""
    if t <= t_start:
        return w_start
    if t >= t_start + duration:
        return 0.0
    return w_start * (1.0 - (t - t_start) / duration)


def pi_output(u, mode, low, high):
    """Limited PI output: the limit while at it (mode -1 / +1), else the raw output u."""
    if mode > 0:
        return high
    if mode < 0:
        return low
    return u


def pi_integrator_rate(e, u, out, ki, kp):
    """dI/dt with back-calculation anti-windup (docs/model.md section 6).

    dI/dt = K_i e + (out - u)/T_t with T_t = K_p/K_i: the tracking term is zero while the
    output is not limited (out = u), and pulls the integrator back while it is."""
    if out == u or kp == 0.0:
        return ki * e
    return ki * e + (out - u) * ki / kp


# ---------------------------------------------------------------------------------------
# Clutch and thermal data of a parameter set
# ---------------------------------------------------------------------------------------


@dataclass
class Thermal:
    n_sep: float
    area: float  # A_clutch (4.18)
    heat_capacity: float  # M_SD C_p,SD (4.14)
    t_amb: float
    t0: float
    table: HtcTable | None
    htc_const: float | None
    scale: float
    delay: float
    tau_rise: float
    tau_fall: float
    equivalent: bool
    ref_area: float
    ref_radius: float
    r_eff: float

    def table_value(self, force, slip):
        """HTC_table(F_app, |omega_slip|) (4.11) times htc_scale, before delay and lag.

        With ``htc_map_scaling = "equivalent"`` the map is read at the reference clutch's
        contact pressure and sliding speed: F_eq = F A_ref / A, n_eq = |w| R_e / R_e,ref."""
        if self.table is None:
            return self.scale * self.htc_const
        speed = abs(slip)
        if self.equivalent:
            force = force * self.ref_area / self.area
            speed = speed * self.r_eff / self.ref_radius
        return self.scale * self.table(force, speed)


def thermal_data(p):
    r_o, r_i = p["clutch.outer_radius"], p["clutch.inner_radius"]
    area = friction_area(r_o, r_i)
    htc = p["thermal.htc"]
    t_amb = p["thermal.ambient_temperature"]
    th = Thermal(
        n_sep=p["clutch.separator_discs"],
        area=area,
        heat_capacity=(
            p["thermal.separator_density"]
            * area
            * p["thermal.separator_thickness"]
            * p["thermal.separator_heat_capacity"]
        ),
        t_amb=t_amb,
        t0=p.get("thermal.initial_temperature", t_amb),
        table=HtcTable(DATA / "htc" / f"{htc}.csv") if isinstance(htc, str) else None,
        htc_const=None if isinstance(htc, str) else htc,
        scale=p.get("thermal.htc_scale", 1.0),
        delay=p.get("thermal.htc_delay", 0.0),
        tau_rise=p.get("thermal.htc_rise_time", 0.0),
        tau_fall=p.get("thermal.htc_fall_time", 0.0),
        equivalent=p.get("thermal.htc_map_scaling", "raw") == "equivalent",
        ref_area=p.get("thermal.reference_area", friction_area(0.0628, 0.0318)),
        ref_radius=p.get("thermal.reference_radius", 0.049),
        r_eff=effective_radius(r_o, r_i),
    )
    if th.tau_rise <= 0 or th.tau_fall <= 0 or th.delay <= 0:
        raise NotImplementedError("the reference covers a lagged, delayed HTC only")
    return th


def viscous_drag(p):
    beta = p.get("clutch.viscous_drag", 0.0)
    if beta == "from-oil":
        beta = viscous_drag_from_oil(
            p["clutch.friction_surfaces"],
            p["clutch.oil_viscosity"],
            p["clutch.oil_density"],
            p["clutch.outer_radius"],
            p["clutch.inner_radius"],
            p["clutch.plate_clearance"],
        )
    return beta


# ---------------------------------------------------------------------------------------
# Hybrid integration with a delayed input
# ---------------------------------------------------------------------------------------


@dataclass
class Event:
    """A state event g(t, y) = 0 for solve_ivp (terminal unless said otherwise)."""

    name: str
    fun: object
    direction: float
    terminal: bool = True
    changes_table_input: bool = True  # if so, t_event + delay becomes a breakpoint


def limit_events(sat, u, low, high, names):
    """Events of an output u(t, y) limited to [low, high]: in mode ``sat`` 0 (inside) the
    crossings of either limit, at a limit (``sat`` 1 high, -1 low) the return inside.
    ``names``: (at the high limit, at the low limit, off the limit)."""
    at_high, at_low, off = names
    if sat == 0:
        return [
            Event(at_high, lambda t, y: u(t, y) - high, 1.0),
            Event(at_low, lambda t, y: u(t, y) - low, -1.0),
        ]
    if sat > 0:
        return [Event(off, lambda t, y: u(t, y) - high, -1.0)]
    return [Event(off, lambda t, y: u(t, y) - low, 1.0)]


@dataclass
class Segment:
    t0: float
    t1: float
    sol: object  # solve_ivp dense output on [t0, t1]
    modes: dict
    y0: np.ndarray


class History:
    """Dense output of the segments computed so far, for the delayed HTC input.

    A query is kept inside the window of segments that overlaps the past interval of
    the current chunk, so that at a switching time the value of the correct side is
    used (the chunk after the switch reads the right limit, the one before the left)."""

    def __init__(self):
        self.segments: list[Segment] = []
        self.starts: list[float] = []
        self.lo = self.hi = 0

    def add(self, seg):
        self.segments.append(seg)
        self.starts.append(seg.t0)

    def set_window(self, a, b):
        if not self.segments:
            return
        n = len(self.segments) - 1
        self.lo = min(max(bisect.bisect_right(self.starts, a) - 1, 0), n)
        self.hi = min(max(bisect.bisect_left(self.starts, b) - 1, self.lo), n)

    def __call__(self, t):
        i = bisect.bisect_right(self.starts, t) - 1
        seg = self.segments[min(max(i, self.lo), self.hi)]
        return seg.sol(t), seg.modes


@dataclass
class Run:
    """Outcome of :func:`integrate`."""

    model: object
    segments: list
    events: list  # (time, name)
    peak_temperature: float
    time_of_peak: float
    y_end: np.ndarray
    n_rhs: int = 0
    n_segments: int = 0

    def first(self, name):
        times = [t for t, n in self.events if n == name]
        return times[0] if times else math.nan

    def outputs(self, times):
        """The model's output channels (cstsim's column names) at ``times``, as arrays."""
        rows = []
        for t in times:
            y, modes = self.state(t)
            rows.append(self.model.output_row(t, y, modes))
        return {k: np.array([r[k] for r in rows]) for k in rows[0]}

    def state(self, t):
        """State and modes at time t (right limit at a switching time)."""
        starts = [s.t0 for s in self.segments]
        i = min(max(bisect.bisect_right(starts, t) - 1, 0), len(starts) - 1)
        seg = self.segments[i]
        return seg.sol(min(max(t, seg.t0), seg.t1)), seg.modes


class HybridModel:
    """Common part of the scenario models: the delayed, lagged HTC input and bookkeeping.

    A subclass sets ``self.th``, ``self.y0``, ``self.modes0``, ``self.t_end``,
    ``self.scale`` (typical magnitude of each state, for atol), the index ``self.iT`` of
    the disc temperature and ``self.ih`` of the lagged HTC, and implements ``rhs``,
    ``table_input`` (HTC table value at a state), ``events`` and ``on_event``."""

    # half-width of the dead band of the HTC rise/fall switch, in W/m^2K: far below any
    # tolerance used, it keeps an identically zero h_in - h (while the HTC input is
    # constant) from switching the lag at every step
    htc_band = 1e-9
    breakpoints: list = []  # (time, function(modes) -> modes or None)

    def start(self):
        self.history = History()
        self.h_table0 = self.table_input(0.0, self.y0, self.modes0)
        self.y0[self.ih] = self.h_table0  # h(0) = HTC_table(0)
        self._hin_t = None
        self.n_rhs = 0

    def h_in(self, t):
        """Delayed HTC input h_in(t) = HTC_table(t - tau_delay), HTC_table(0) before."""
        if t == self._hin_t:
            return self._hin
        tq = t - self.th.delay
        if tq <= 0.0:
            value = self.h_table0
        else:
            y, modes = self.history(tq)
            value = self.table_input(tq, y, modes)
        self._hin_t, self._hin = t, value
        return value

    def htc_events(self, modes):
        """Lag switch: rising -> falling when h_in drops below h, and back (4.12)."""
        ih, band = self.ih, self.htc_band
        if modes["lag"] > 0:
            return [
                Event("HTC falling", lambda t, y: self.h_in(t) - y[ih] + band, -1.0, True, False)
            ]
        return [Event("HTC rising", lambda t, y: self.h_in(t) - y[ih] - band, 1.0, True, False)]

    def refresh_lag(self, t, y, modes):
        """Set the lag direction at the start of a chunk (the input may have jumped)."""
        g = self.h_in(t) - y[self.ih]
        if g > self.htc_band and modes["lag"] < 0:
            modes = dict(modes, lag=1)
        elif g < -self.htc_band and modes["lag"] > 0:
            modes = dict(modes, lag=-1)
        return modes

    def on_htc_event(self, name, modes):
        return dict(modes, lag=-1 if name == "HTC falling" else 1)


def integrate(model, method="Radau", rtol=1e-10, atol=None, t_end=None):
    """Integrate a :class:`HybridModel` from t = 0 to ``t_end`` and return a :class:`Run`.

    The run is cut into solve_ivp calls that end at the first of: a terminal state event,
    a time breakpoint, a switching time plus the delay, or the start of the call plus the
    delay (so the delayed input is always read from finished segments). Each call starts
    with the last step size of the one before. ``atol`` defaults to rtol times the
    model's typical state magnitudes."""
    model.start()
    t_end = model.t_end if t_end is None else t_end
    atol = rtol * model.scale if atol is None else atol
    delay = model.th.delay
    t, y, modes = 0.0, model.y0.copy(), dict(model.modes0)
    timed = sorted(model.breakpoints, key=lambda b: b[0])
    pending = list(timed)  # breakpoint actions not applied yet
    stops = sorted({b[0] for b in timed} | {b[0] + delay for b in timed})
    events_log = []
    peak = (y[model.iT], 0.0)
    segments = []
    peak_segment = None
    first_step = None
    tiny = 1e-12 * max(1.0, t_end)

    def peak_event(tt, yy):
        return model.rhs(tt, yy, modes)[model.iT]

    peak_event.terminal = False
    peak_event.direction = -1.0  # dT/dt falling through zero: a local maximum

    while t < t_end - tiny:
        t_stop = min(t + delay, t_end)
        k = bisect.bisect_right(stops, t + tiny)
        if k < len(stops):
            t_stop = min(t_stop, stops[k])
        model.history.set_window(t - delay, t_stop - delay)
        model._hin_t = None  # the window decides which side of a switch is read
        modes = model.refresh_lag(t, y, modes)
        events = model.events(modes)
        funcs = []
        for ev in events:
            f = ev.fun
            f.terminal, f.direction = ev.terminal, ev.direction
            funcs.append(f)
        sol = solve_ivp(
            lambda tt, yy, m=modes: model.rhs(tt, yy, m),
            (t, t_stop),
            y,
            method=method,
            rtol=rtol,
            atol=atol,
            events=funcs + [peak_event],
            dense_output=True,
            first_step=min(first_step, t_stop - t) if first_step else None,
        )
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t = {t}: {sol.message}")
        t1, y1 = float(sol.t[-1]), sol.y[:, -1].copy()
        if len(sol.t) > 2:
            first_step = min(float(sol.t[-1] - sol.t[-2]), delay)
        seg = Segment(t, t1, sol.sol, dict(modes), y.copy())
        segments.append(seg)
        model.history.add(seg)
        for te, ye in zip(sol.t_events[-1], sol.y_events[-1], strict=True):
            if ye[model.iT] > peak[0]:
                peak = (float(ye[model.iT]), float(te))
                peak_segment = len(segments) - 1
        if y1[model.iT] > peak[0]:
            peak = (float(y1[model.iT]), t1)
            peak_segment = None
        if sol.status == 1:  # a terminal event ended the call
            fired = [
                i
                for i, ev in enumerate(events)
                if len(sol.t_events[i]) and sol.t_events[i][-1] == sol.t[-1]
            ]
            ev = events[fired[-1]]
            modes = model.on_event(ev.name, t1, y1, modes)
            events_log.append((t1, ev.name))
            if ev.changes_table_input:
                bisect.insort(stops, t1 + delay)
        # time breakpoints reached (also when an event ended the call a hair before one,
        # since the next call starts beyond it)
        while pending and pending[0][0] <= t1 + tiny:
            _, action = pending.pop(0)
            if action is not None:
                modes = action(modes)
        t, y = t1, y1
    if peak_segment is not None:
        # a maximum inside a segment was located on the dense output, whose error is
        # larger than at the solver's steps: integrate that segment again up to it
        seg = segments[peak_segment]
        model.history.set_window(seg.t0 - delay, seg.t1 - delay)
        model._hin_t = None
        again = solve_ivp(
            lambda tt, yy: model.rhs(tt, yy, seg.modes),
            (seg.t0, peak[1]),
            seg.y0,
            method=method,
            rtol=rtol,
            atol=atol,
        )
        peak = (float(again.y[model.iT, -1]), peak[1])
    return Run(
        model,
        segments,
        events_log,
        peak[0],
        peak[1],
        y,
        n_rhs=model.n_rhs,
        n_segments=len(segments),
    )


# ---------------------------------------------------------------------------------------
# Scenario models
# ---------------------------------------------------------------------------------------


class PrescribedSlip(HybridModel):
    """Clutch rig (thermal-step, torque-step): prescribed slip, torque or force.

    States: [T_SD, h, Q_clutch, Q_cooling]. The slip schedule is piecewise constant; its
    level is a discrete mode switched at the step times."""

    def __init__(self, scenario="thermal-step"):
        scn = read_scenario(scenario)
        p = read_params(scn["scenario"]["params"], scn["overrides"])
        self.name = scenario
        self.t_end = to_si(scn["scenario"]["duration"])
        self.th = thermal_data(p)
        self.control = scn["scenario"]["clutch_control"]
        inputs = scn.get("inputs", {})
        self.force = to_si(inputs["applied_force"]["value"])  # F_app, 12 kN
        self.torque = to_si(inputs["clutch_torque"]["value"]) if "clutch_torque" in inputs else None
        self.c1, self.c2 = p["clutch.friction_slope"], p["clutch.friction_offset"]
        self.r_eff = effective_radius(p["clutch.outer_radius"], p["clutch.inner_radius"])
        self.n_f = p["clutch.friction_surfaces"]
        self.beta = viscous_drag(p)
        # slip: piecewise-constant table [(t, w)], a repeated time is a step
        sig = inputs["slip_speed"]
        times = [to_si(x) for x in sig["time"]]
        values = [to_si(x) for x in sig["value"]]
        levels = [values[0]]
        self.breakpoints = []
        for k in range(1, len(times)):
            if times[k] == times[k - 1] and values[k] != values[k - 1]:
                w = values[k]
                self.breakpoints.append((times[k], lambda m, w=w: dict(m, slip=w)))
                levels.append(w)
            elif values[k] != values[k - 1]:
                raise NotImplementedError("only piecewise-constant slip schedules")
        self.iT, self.ih = 0, 1
        self.y0 = np.array([self.th.t0, 0.0, 0.0, 0.0])
        self.modes0 = {"slip": levels[0], "lag": 1}
        self.scale = np.array([100.0, 1e3, 1e5, 1e5])

    def clutch_torque(self, temp, slip):
        if self.control == "prescribed-torque":
            return self.torque
        # stick-slip model while slipping: Coulomb, no tanh (4.1, 4.4) plus beta_v w
        mu = friction_coefficient(temp, self.c1, self.c2)
        return math.copysign(mu * self.force * self.r_eff * self.n_f, slip) + self.beta * slip

    def table_input(self, t, y, modes):
        return self.th.table_value(self.force, modes["slip"])

    def rhs(self, t, y, modes):
        self.n_rhs += 1
        temp, h = y[0], y[1]
        w = modes["slip"]
        power = w * self.clutch_torque(temp, w)  # omega_slip tau_clutch
        return np.array(
            [
                disc_temperature_rate(temp, power, h, self.th),
                htc_lag_rate(self.h_in(t), h, modes["lag"], self.th),
                power,
                self.th.n_sep * h * self.th.area * (temp - self.th.t_amb),
            ]
        )

    def events(self, modes):
        return self.htc_events(modes)

    def on_event(self, name, t, y, modes):
        return self.on_htc_event(name, modes)

    def output_row(self, t, y, modes):
        w = modes["slip"]
        tau = self.clutch_torque(y[0], w)
        return {
            "omega_ring": w,
            "tau_clutch": tau,
            "applied_force": self.force,
            "friction_coefficient": friction_coefficient(y[0], self.c1, self.c2),
            "clutch_power": w * tau,
            "disc_temperature": y[0],
            "htc": y[1],
            "htc_table": self.table_input(t, y, modes),
            "clutch_heat": y[2],
            "cooling_heat": y[3],
        }


class Gearbox(HybridModel):
    """Shared data of the gearbox scenarios (cst-example set with scenario overrides)."""

    def __init__(self, scenario):
        scn = read_scenario(scenario)
        p = read_params(scn["scenario"]["params"], scn["overrides"])
        self.name = scenario
        self.p = p
        self.t_end = to_si(scn["scenario"]["duration"])
        self.th = thermal_data(p)
        ns, nr = p["gearbox.sun_teeth"], p["gearbox.ring_teeth"]
        self.n1, self.n2 = p["gearbox.input_gear_teeth"], p["gearbox.secondary_gear_teeth"]
        self.alpha = ns / nr  # (3.3)
        self.r_r = p["gearbox.ring_radius"]
        self.r_s = self.r_r * self.alpha
        # inertias: motor reflected to the sun, conveyor reflected to the carrier
        self.inertia = (
            p["gearbox.sun_inertia"] + (self.n2 / self.n1) ** 2 * p.get("motor.inertia", 0.0),
            p["gearbox.carrier_inertia"] + p.get("load.inertia", 0.0),
            p["gearbox.ring_inertia"],
        )
        self.w_motor = p["motor.speed"]
        self.w_sun0 = -(self.n1 / self.n2) * self.w_motor  # (3.2)
        self.w_c0 = p.get("gearbox.initial_carrier_speed", 0.0)
        self.w_r0 = (1 + self.alpha) * self.w_c0 - self.alpha * self.w_sun0  # (3.1)
        self.w_free = self.alpha * (self.n1 / self.n2) * self.w_motor  # free ring speed
        self.c1, self.c2 = p["clutch.friction_slope"], p["clutch.friction_offset"]
        self.r_eff = effective_radius(p["clutch.outer_radius"], p["clutch.inner_radius"])
        self.n_f = p["clutch.friction_surfaces"]
        self.beta = viscous_drag(p)
        self.ramp_start = p["controller.ramp_start"]
        self.ramp_time = p["controller.ramp_time"]

    def kinetic_energy(self, y):
        j = self.inertia
        return 0.5 * (j[0] * y[0] ** 2 + j[1] * y[1] ** 2 + j[2] * y[2] ** 2)

    def w_ref(self, t):
        return ramp_reference(t, self.w_free, self.ramp_start, self.ramp_time)


class GearRamp(Gearbox):
    """gear-ramp (thesis 3.2): ideal speed source, constant load, torque PI on ring speed.

    States: [w_S, w_C, w_R, I, T_SD, h, Q_clutch, Q_cooling, W_in, W_load]; modes:
    ``locked`` (ring held), ``sat`` (PI at its lower -1 / upper +1 limit), ``lag``."""

    def __init__(self, scenario="gear-ramp"):
        super().__init__(scenario)
        p = self.p
        self.load = p["load.torque"]
        self.kp, self.ki = p["controller.torque_kp"], p["controller.torque_ki"]
        self.tau_max = p["controller.max_clutch_torque"]
        # the corners of the reference ramp (no mode changes there)
        self.breakpoints = [(self.ramp_start, None), (self.ramp_start + self.ramp_time, None)]
        # bumpless start: integrator at the holding torque of the initial state, i.e. the
        # clutch torque with every acceleration zero (sun and ring held) (3.19)
        _, _, tq = planetary(
            self.inertia, self.r_s, self.r_r, (0.0, self.load, 0.0), (True, False, True)
        )
        self.i0 = tq[2]
        self.iT, self.ih = 4, 5
        self.y0 = np.array(
            [self.w_sun0, self.w_c0, self.w_r0, self.i0, self.th.t0, 0, 0, 0, 0, 0], float
        )
        self.modes0 = {"locked": False, "sat": 0, "lag": 1}
        self.scale = np.array([50.0, 10, 10, 1e3, 100, 1e3, 1e5, 1e5, 1e5, 1e5])

    def algebra(self, t, y, modes):
        w_r, integ = y[2], y[3]
        e = w_r - self.w_ref(t)  # e = w_R - w_R,ref
        u = self.kp * e + integ
        tau_c = pi_output(u, modes["sat"], 0.0, self.tau_max)
        acc, force, tq = planetary(
            self.inertia,
            self.r_s,
            self.r_r,
            (0.0, self.load, tau_c),
            (True, False, modes["locked"]),  # sun: ideal speed source (3.17)
        )
        return e, u, acc, force, tq

    def table_input(self, t, y, modes):
        tq = self.algebra(t, y, modes)[4]
        mu = friction_coefficient(y[4], self.c1, self.c2)
        force = abs(tq[2]) / (mu * self.r_eff * self.n_f)  # F_app implied by the torque
        return self.th.table_value(force, y[2])

    def rhs(self, t, y, modes):
        self.n_rhs += 1
        e, u, acc, force, tq = self.algebra(t, y, modes)
        tau_sun, tau_load, tau_c = tq
        temp, h = y[4], y[5]
        power = tau_c * y[2]
        if modes["locked"]:
            d_integ = 0.0  # the PI is not in the loop while the ring is held
        else:
            tau_out = pi_output(u, modes["sat"], 0.0, self.tau_max)
            d_integ = pi_integrator_rate(e, u, tau_out, self.ki, self.kp)
        return np.array(
            [
                acc[0],
                acc[1],
                acc[2],
                d_integ,
                disc_temperature_rate(temp, power, h, self.th),
                htc_lag_rate(self.h_in(t), h, modes["lag"], self.th),
                power,
                self.th.n_sep * h * self.th.area * (temp - self.th.t_amb),
                -tau_sun * y[0],
                -tau_load * y[1],
            ]
        )

    def output_row(self, t, y, modes):
        e, u, acc, force, tq = self.algebra(t, y, modes)
        mu = friction_coefficient(y[4], self.c1, self.c2)
        return {
            "omega_sun": y[0],
            "omega_carrier": y[1],
            "omega_ring": y[2],
            "omega_motor": -(self.n2 / self.n1) * y[0],
            "tau_sun": tq[0],
            "tau_load": tq[1],
            "tau_clutch": tq[2],
            "mesh_force": force,
            "applied_force": abs(tq[2]) / (mu * self.r_eff * self.n_f),
            "friction_coefficient": mu,
            "clutch_power": tq[2] * y[2],
            "disc_temperature": y[4],
            "htc": y[5],
            "htc_table": self.table_input(t, y, modes),
            "ring_speed_reference": self.w_ref(t),
            "locked": float(modes["locked"]),
            "clutch_heat": y[6],
            "cooling_heat": y[7],
            "input_work": y[8],
            "load_work": y[9],
            "kinetic_energy": self.kinetic_energy(y),
        }

    def events(self, modes):
        ev = self.htc_events(modes)
        if modes["locked"]:
            ev.append(
                Event(
                    "clutch breakaway",
                    lambda t, y: abs(self.algebra(t, y, modes)[4][2]) - self.tau_max,
                    1.0,
                )
            )
        else:
            ev.append(Event("lockup", lambda t, y: y[2], -1.0))
            u = lambda t, y: self.kp * (y[2] - self.w_ref(t)) + y[3]  # noqa: E731
            ev += limit_events(
                modes["sat"],
                u,
                0.0,
                self.tau_max,
                ("PI at upper limit", "PI at lower limit", "PI off limit"),
            )
        return ev

    def on_event(self, name, t, y, modes):
        if name.startswith("HTC"):
            return self.on_htc_event(name, modes)
        if name == "lockup":
            hold = abs(self.algebra(t, y, dict(modes, locked=True))[4][2])
            if hold > self.tau_max:
                raise NotImplementedError("ring would slip backwards at lockup")
            return dict(modes, locked=True, sat=0)
        if name == "clutch breakaway":
            raise NotImplementedError("breakaway after lockup is not expected in gear-ramp")
        if name == "PI at upper limit":
            return dict(modes, sat=1)
        if name == "PI at lower limit":
            return dict(modes, sat=-1)
        return dict(modes, sat=0)


class CstStart(Gearbox):
    """cst-start: the full conveyor start.

    Motor PI speed controller (torque limit, motor inertia on the sun), conveyor with
    static friction and Coulomb + viscous running resistance, pressure PI on ring speed
    with the fill phases and the lockup pressure, first-order actuator, stick-slip clutch
    with oil drag (4.7), mu(T) feeding back, and the scaled HTC table with delay and lag.

    States: [w_S, w_C, w_R, I_motor, I_pressure, p, T_SD, h, Q_clutch, Q_cooling, W_in,
    W_load]. Modes: ``phase`` of the valve sequence (0 closed, 1 fill, 2 PI), ``engaged``
    (A p > F_spring), ``locked`` and ``slip`` direction, ``stuck`` and ``dir`` of the
    belt, ``msat`` and ``psat`` (PI limits), ``lag``.

    Agreement with cstsim, both at rtol 1e-10: lockup 4e-8 s, conveyor breakaway 2e-10 s,
    clutch heat 2e-10 relative, speeds and torques ~1e-9 relative, peak temperature
    8e-7 K. What limits it is cstsim's delayed HTC input: a linear interpolation of
    table samples >= tau_delay/64 apart, which rounds off the kinks of the table input
    (grid lines, the clamp edge, lockup) by ~1e-2 W/m^2K in h whatever the tolerance. This
    reference reads HTC_table at the past state from the dense output instead."""

    def __init__(self, scenario="cst-start"):
        super().__init__(scenario)
        p = self.p
        self.kp_m, self.ki_m = p["motor.speed_kp"], p["motor.speed_ki"]
        self.tau_m_max = p["motor.torque_limit"]
        self.kp_p, self.ki_p = p["controller.pressure_kp"], p["controller.pressure_ki"]
        self.p_supply = p.get("actuator.supply_pressure", 69e5)
        lock_p = p.get("controller.lockup_pressure", "supply")
        self.p_lock = self.p_supply if lock_p == "supply" else lock_p
        self.p_fill = p["controller.fill_pressure"]
        self.t_fill = p["controller.fill_time"]
        self.tau_p = p["actuator.time_constant"]
        self.a_pist = p["clutch.piston_area"]
        self.f_spring = p["clutch.return_spring_force"]
        self.t_coul = p["load.coulomb_torque"]
        self.b_load = p["load.viscous_coefficient"]
        self.t_grav = p["load.gravity_torque"]
        self.t_break = p["load.breakaway_torque"]
        self.breakpoints = [
            (self.t_fill, lambda m: dict(m, phase=1)),
            (self.ramp_start, lambda m: dict(m, phase=2)),
            (self.ramp_start + self.ramp_time, None),
        ]
        self.iT, self.ih = 6, 7
        p0 = p.get("actuator.initial_pressure", 0.0)
        self.modes0 = {
            "phase": 0,
            "engaged": self.a_pist * p0 > self.f_spring,
            "locked": False,
            "slip": 1.0 if self.w_r0 >= 0 else -1.0,
            "stuck": self.w_c0 == 0.0,
            "dir": -1.0,
            "msat": 0,
            "psat": 0,
            "lag": 1,
        }
        y = np.array([self.w_sun0, self.w_c0, self.w_r0, 0, 0, p0, self.th.t0] + [0.0] * 5)
        # motor integrator at the torque of the initial state: the torque that keeps the
        # sun at speed (sun held, the 4x4 solve gives its reaction)
        y[3] = self.algebra(0.0, y, self.modes0, hold_sun=True)["tau_motor"]
        self.y0 = y
        self.scale = np.array([50.0, 10, 10, 1e4, 1e6, 1e6, 100, 1e3, 1e7, 1e7, 1e8, 1e8])

    def clutch_force(self, pr, modes):
        return self.a_pist * pr - self.f_spring if modes["engaged"] else 0.0  # (4.2)

    def algebra(self, t, y, modes, hold_sun=False):
        """Every algebraic quantity at (t, y) in the given modes, as a dict.

        ``hold_sun`` imposes dw_S/dt = 0 and returns the motor torque that does it as
        ``tau_motor`` (the initial equilibrium of the motor PI)."""
        w_s, w_c, w_r, i_m, i_p, pr, temp = y[:7]
        w_in = -(self.n2 / self.n1) * w_s  # (3.2)
        u_m = self.kp_m * (self.w_motor - w_in) + i_m
        tau_m = pi_output(u_m, modes["msat"], -self.tau_m_max, self.tau_m_max)
        tau_sun = (self.n2 / self.n1) * tau_m  # (3.5)
        e = w_r - self.w_ref(t)
        u_p = self.p_fill + self.kp_p * e + i_p
        if modes["locked"]:
            cmd = self.p_lock
        elif modes["phase"] == 0:
            cmd = 0.0
        elif modes["phase"] == 1:
            cmd = self.p_fill
        else:
            cmd = pi_output(u_p, modes["psat"], 0.0, self.p_supply)
        cmd = min(max(cmd, 0.0), self.p_supply)
        mu = friction_coefficient(temp, self.c1, self.c2)
        f_app = self.clutch_force(pr, modes)
        capacity = mu * f_app * self.r_eff * self.n_f  # (4.1)
        tau_c = modes["slip"] * capacity + self.beta * w_r  # stick-slip: Coulomb (4.4, 4.7)
        if modes["stuck"]:
            tau_l = 0.0  # reaction, solved below
        else:  # running resistance of the belt
            tau_l = self.t_grav - modes["dir"] * self.t_coul + self.b_load * (-w_c)
        fixed = (hold_sun, modes["stuck"], modes["locked"])
        acc, force, tq = planetary(self.inertia, self.r_s, self.r_r, (tau_sun, tau_l, tau_c), fixed)
        if fixed[0]:
            tau_m = tq[0] * self.n1 / self.n2
        return {
            "acc": acc,
            "mesh_force": force,
            "tau_sun": tq[0],
            "tau_load": tq[1],
            "tau_clutch": tq[2],
            "tau_motor": tau_m,
            "u_m": u_m,
            "e": e,
            "u_p": u_p,
            "p_cmd": cmd,
            "f_app": f_app,
            "capacity": capacity,
            "w_in": w_in,
        }

    def table_input(self, t, y, modes):
        return self.th.table_value(max(self.clutch_force(y[5], modes), 0.0), y[2])

    def rhs(self, t, y, modes):
        self.n_rhs += 1
        a = self.algebra(t, y, modes)
        acc = a["acc"]
        temp, h = y[6], y[7]
        power = a["tau_clutch"] * y[2]
        d_im = pi_integrator_rate(
            self.w_motor - a["w_in"], a["u_m"], a["tau_motor"], self.ki_m, self.kp_m
        )
        if modes["phase"] == 2 and not modes["locked"]:
            p_out = pi_output(a["u_p"], modes["psat"], 0.0, self.p_supply)
            # the valve PI's own output is p_out - p_fill; its raw output u_p - p_fill
            d_ip = pi_integrator_rate(a["e"], a["u_p"], p_out, self.ki_p, self.kp_p)
        else:
            d_ip = 0.0  # before the ramp and while locked the PI is not in the loop
        return np.array(
            [
                acc[0],
                acc[1],
                acc[2],
                d_im,
                d_ip,
                (a["p_cmd"] - y[5]) / self.tau_p,  # valve and piston (thesis 2.4)
                disc_temperature_rate(temp, power, h, self.th),
                htc_lag_rate(self.h_in(t), h, modes["lag"], self.th),
                power,
                self.th.n_sep * h * self.th.area * (temp - self.th.t_amb),
                -a["tau_sun"] * y[0],
                -a["tau_load"] * y[1],
            ]
        )

    def output_row(self, t, y, modes):
        a = self.algebra(t, y, modes)
        return {
            "omega_sun": y[0],
            "omega_carrier": y[1],
            "omega_ring": y[2],
            "omega_motor": a["w_in"],
            "tau_sun": a["tau_sun"],
            "tau_load": a["tau_load"],
            "tau_clutch": a["tau_clutch"],
            "tau_motor": a["tau_motor"],
            "mesh_force": a["mesh_force"],
            "pressure_command": a["p_cmd"],
            "pressure": y[5],
            "applied_force": a["f_app"],
            "friction_coefficient": friction_coefficient(y[6], self.c1, self.c2),
            "clutch_capacity": a["capacity"],
            "clutch_power": a["tau_clutch"] * y[2],
            "disc_temperature": y[6],
            "htc": y[7],
            "htc_table": self.table_input(t, y, modes),
            "ring_speed_reference": self.w_ref(t),
            "locked": float(modes["locked"]),
            "carrier_stuck": float(modes["stuck"]),
            "clutch_heat": y[8],
            "cooling_heat": y[9],
            "input_work": y[10],
            "load_work": y[11],
            "kinetic_energy": self.kinetic_energy(y),
        }

    def events(self, modes):
        ev = self.htc_events(modes)

        def alg(t, y):
            return self.algebra(t, y, modes)

        # belt: breakaway from static friction, or coming to rest
        if modes["stuck"]:
            ev.append(
                Event(
                    "conveyor breakaway",
                    lambda t, y: abs(alg(t, y)["tau_load"] - self.t_grav) - self.t_break,
                    1.0,
                )
            )
        else:
            ev.append(Event("conveyor stop", lambda t, y: y[1], -modes["dir"]))
        # clutch: lockup at w_R = 0, breakaway when the hold exceeds the capacity
        if modes["locked"]:
            ev.append(
                Event(
                    "clutch breakaway",
                    lambda t, y: abs(alg(t, y)["tau_clutch"]) - alg(t, y)["capacity"],
                    1.0,
                )
            )
        else:
            ev.append(Event("lockup", lambda t, y: y[2], -modes["slip"]))
        # piston passes the return spring
        ap = self.a_pist
        g_eng = lambda t, y: ap * y[5] - self.f_spring  # noqa: E731
        ev.append(
            Event(
                "clutch engages" if not modes["engaged"] else "clutch disengages",
                g_eng,
                -1.0 if modes["engaged"] else 1.0,
            )
        )
        # motor PI torque limit (a mode, so the solver never steps across the corner)
        lim = self.tau_m_max
        um = lambda t, y: alg(t, y)["u_m"]  # noqa: E731
        ev += limit_events(
            modes["msat"], um, -lim, lim, ("motor at limit+", "motor at limit-", "motor off limit")
        )
        # pressure PI command limits [0, p_supply], only while the PI acts
        if modes["phase"] == 2 and not modes["locked"]:
            up = lambda t, y: alg(t, y)["u_p"]  # noqa: E731
            ev += limit_events(
                modes["psat"],
                up,
                0.0,
                self.p_supply,
                ("valve at limit+", "valve at limit-", "valve off limit"),
            )
        return ev

    def on_event(self, name, t, y, modes):
        if name.startswith("HTC"):
            return self.on_htc_event(name, modes)
        if name == "conveyor breakaway":
            excess = self.algebra(t, y, modes)["tau_load"] - self.t_grav
            return dict(modes, stuck=False, dir=-1.0 if excess > 0 else 1.0)  # forward: w_C < 0
        if name == "conveyor stop":
            return dict(modes, stuck=True)
        if name == "lockup":
            locked = dict(modes, locked=True, psat=0)
            a = self.algebra(t, y, locked)
            if abs(a["tau_clutch"]) > a["capacity"]:
                raise NotImplementedError("the ring would pass through zero: not modelled")
            return locked
        if name == "clutch breakaway":
            hold = self.algebra(t, y, modes)["tau_clutch"]
            return dict(modes, locked=False, slip=1.0 if hold > 0 else -1.0)
        if name == "clutch engages":
            return dict(modes, engaged=True)
        if name == "clutch disengages":
            return dict(modes, engaged=False)
        if name == "motor at limit+":
            return dict(modes, msat=1)
        if name == "motor at limit-":
            return dict(modes, msat=-1)
        if name == "motor off limit":
            return dict(modes, msat=0)
        if name == "valve at limit+":
            return dict(modes, psat=1)
        if name == "valve at limit-":
            return dict(modes, psat=-1)
        if name == "valve off limit":
            return dict(modes, psat=0)
        raise ValueError(name)


MODELS = {
    "thermal-step": PrescribedSlip,
    "torque-step": PrescribedSlip,
    "gear-ramp": GearRamp,
    "cst-start": CstStart,
}


def simulate(scenario, method="Radau", rtol=1e-10, t_end=None):
    """Run ``scenario`` with the reference; returns a summary dict and the :class:`Run`."""
    model = MODELS[scenario](scenario)
    run = integrate(model, method=method, rtol=rtol, t_end=t_end)
    y = run.y_end
    iq = model.iT + 2  # Q_clutch follows T_SD and h in every model
    out = {
        "peak_disc_temperature": run.peak_temperature,
        "time_of_peak": run.time_of_peak,
        "clutch_heat": float(y[iq]),
        "cooling_heat": float(y[iq + 1]),
        "stored_heat": float(model.th.n_sep * model.th.heat_capacity * (y[model.iT] - model.th.t0)),
        "final_temperature": float(y[model.iT]),
        "lockup_time": run.first("lockup"),
        "conveyor_breakaway_time": run.first("conveyor breakaway"),
        "events": run.events,
        "rhs_evaluations": run.n_rhs,
        "segments": run.n_segments,
    }
    if isinstance(model, Gearbox):
        out["input_work"] = float(y[iq + 2])
        out["load_work"] = float(y[iq + 3])
        out["kinetic_energy_change"] = model.kinetic_energy(y) - model.kinetic_energy(model.y0)
    return out, run


def thermal_step_closed_form(t, torque, slip, th, htc):
    """T_SD(t) for constant heat input and constant HTC from T_amb at t = 0 (4.13)."""
    gain = torque * slip / th.n_sep / (htc * th.area)
    return th.t_amb + gain * (1.0 - math.exp(-t * htc * th.area / th.heat_capacity))
