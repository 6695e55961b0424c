"""Replay of plant logs (thesis Ch. 7).

From a log of input power P_in, motor speed, output speed and clutch pressure:

1. the speeds of sun, carrier and ring from the kinematics (Eqs. 3.2, 6.1);
2. the ring acceleration, by the forward difference of Eq. 7.8 or a smoothing
   (Savitzky-Golay) differentiator;
3. the engagements, each from the start of its pressure rise to lockup;
4. the input torque tau_in,0 = P_in / omega_in (Eq. 7.4), less the idle bias
   tau_comp - tau_visc,max (Eqs. 7.5-7.7), tau_comp measured in the idle window
   before each engagement (or given);
5. the clutch and load torques of a steadily running gearbox (Eqs. 7.1-7.3),
   and the clutch torque with the ring's acceleration term (Eq. 3.8);
6. the pressure-driven clutch model (Eq. 4.4) with the disc temperature model,
   run by the C core on the measured ring speed and pressure: modelled clutch
   torque, clutch power and disc temperature.

All relations of the model are evaluated in the C core; this module moves the
arrays and finds the engagements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy.integrate import trapezoid as _trapezoid  # noqa: E402

from ..core import CoreModel
from ..errors import CstError, ParameterError
from ..files import RunOutput
from ..io.logs import NEGATIVE_TOLERANCE, Log, LogFormatError, read_log, runs, span
from ..model.gearbox import gear_model, kinematics, static_torques, viscous_input_torque
from ..model.params import ParameterSet, implausible, load_parameter_set
from ..model.scenario import Scenario, Signal
from ..model.simulation import Result, simulate
from ..model.units import RPM_PER_RAD_S as RPM
from ..text import more, number

FREE_RUNNING = 0.9  # ring speed above this fraction of its free speed: clutch open, belt at rest
IDLE_WINDOW_GAP = 2.0  # s between the end of the idle window and the start of the engagement
RELEASE_SETTLE = 10.0  # s after a release before the next idle window may begin


@dataclass
class ReplayOptions:
    idle_window: float = 30.0  # s of idle running before each engagement for tau_comp
    tau_comp: float | None = None  # N m at the motor: the idle torque, instead of measuring it
    derivative: str = "difference"  # Eq. 7.8, or "smooth" (Savitzky-Golay)
    smooth_window: float = 9.0  # s, window of the smoothing differentiator
    pressure_threshold: float = 0.05  # of the pressure range above the idle level
    lock_fraction: float = 0.02  # ring speed below this fraction of its free speed: locked
    lock_samples: int = 3  # ... for this many samples in a row


@dataclass
class ReplayResult:
    log: Log
    params: ParameterSet
    signals: pd.DataFrame
    engagements: list[dict]
    model: Result
    warnings: list[str] = field(default_factory=list)
    tau_visc_max: float = 0.0

    def diagnostics(self) -> dict[str, list[str]]:
        """What the reading and the replay found: the log's repairs and notes, the warnings."""
        return {"repairs": self.log.repairs, "notes": self.log.notes, "warnings": self.warnings}

    def summary(self) -> dict:
        return {
            "log": self.log.source,
            "parameter_set": self.params.name,
            "samples": len(self.signals),
            "sample_interval": self.log.sample_interval,
            "tau_visc_max": self.tau_visc_max,
            "engagements": self.engagements,
            **self.diagnostics(),
            "units": {
                "heat": "J",
                "torque": "N m",
                "power": "W",
                "time": "s",
                "temperature": "degC",
            },
        }


def derivative(t: np.ndarray, y: np.ndarray, how: str, window: float) -> np.ndarray:
    """dy/dt: the forward difference of Eq. 7.8, or a Savitzky-Golay derivative."""
    if how == "difference":
        d = np.empty_like(y)
        d[:-1] = np.diff(y) / np.diff(t)
        d[-1] = d[-2] if len(y) > 1 else 0.0
        return d
    if how == "smooth":
        from scipy.signal import savgol_filter

        dt = float(np.median(np.diff(t)))
        n = max(5, int(round(window / dt)) | 1)
        n = min(n, len(y) - (1 - len(y) % 2))
        if n < 5:
            return derivative(t, y, "difference", window)
        if np.allclose(np.diff(t), dt, rtol=1e-6, atol=0):
            return savgol_filter(y, n, 2, deriv=1, delta=dt)
        grid = np.arange(t[0], t[-1] + 0.5 * dt, dt)
        d = savgol_filter(np.interp(grid, t, y), n, 2, deriv=1, delta=dt)
        return np.interp(t, grid, d)
    raise CstError(f"derivative must be 'difference' or 'smooth' (got {how!r})")


def find_engagements(
    t, pressure, ring, ring_free, opts: ReplayOptions, min_rise: float = 0.0
) -> list[dict]:
    """Each engagement from the start of its pressure rise to lockup.

    The idle level is the 5th percentile of the pressure while the ring runs free
    (above ``FREE_RUNNING`` of ``ring_free``: clutch open, belt at rest), or of the
    whole log if it never does: a log with little idle running in it (one that
    starts at the fill and ends long after lockup) would otherwise take the
    pressure of the slipping clutch as its idle level. A rise counts if it exceeds
    ``pressure_threshold`` of the pressure range and ``min_rise`` [Pa] above the
    idle level (so that sensor noise is not one)."""
    p = np.asarray(pressure)
    free = np.asarray(ring) > FREE_RUNNING * abs(ring_free)
    base = float(np.percentile(p[free] if free.sum() >= 3 else p, 5))
    top = float(np.max(p))
    thr = base + max(opts.pressure_threshold * (top - base), min_rise)
    if not top > thr:
        return []
    on = p > thr
    rises = np.flatnonzero(on & ~np.r_[False, on[:-1]])
    falls = np.flatnonzero(~on & np.r_[False, on[:-1]])
    out = []
    locked = np.abs(ring) < opts.lock_fraction * abs(ring_free)
    half = base + 0.5 * (thr - base)
    for k, i0 in enumerate(rises):
        i_end = falls[falls > i0][0] if np.any(falls > i0) else len(p)
        i = i0  # walk back to where the rise began
        while i > 0 and p[i - 1] > half:
            i -= 1
        j, run, i_lock = i0, 0, None
        while j < i_end:
            run = run + 1 if locked[j] else 0
            if run >= opts.lock_samples:
                i_lock = j - opts.lock_samples + 1
                break
            j += 1
        lockup = float(t[i_lock]) if i_lock is not None else None
        release = float(t[i_end]) if i_end < len(p) else None
        out.append(
            {
                "index": k + 1,
                "start": float(t[i]),
                "lockup": lockup,
                "release": release,
                # the end of the engagement: lockup, or the release of one that never
                # locked, or the end of the log
                "end": next((x for x in (lockup, release) if x is not None), float(t[-1])),
                "i_start": int(i),
                "i_lock": i_lock,
                "i_end": int(i_end),
            }
        )
    return out


def replay(
    log: Log,
    params: str | Path | ParameterSet = "cst-example",
    options: ReplayOptions | None = None,
    *,
    overrides=None,
    rtol: float = 1e-6,
    allow_implausible: bool = False,
) -> ReplayResult:
    """Process a plant log and run the clutch model on it (thesis Ch. 7).

    ``log`` is a :class:`~cstsim.io.logs.Log` from :func:`~cstsim.io.logs.read_log`, or
    the path of a log file with its column map next to it (``LOG.map.toml``).

    The stages: the gear's speeds from the measured ones, the engagements, the idle bias
    before each, the torques of Eqs. 7.1-7.5, the slip the model sees, the model run,
    and the table of signals with each engagement's metrics."""
    if isinstance(log, (str, Path)):
        log = read_log(log)
    elif not isinstance(log, Log):
        raise TypeError(
            f"replay() takes a Log (cstsim.io.logs.read_log) or the path of a log file, "
            f"not {type(log).__name__}"
        )
    opts = options or ReplayOptions()
    pset = load_parameter_set(params)
    if overrides:
        pset = pset.with_overrides(overrides, "override")
    if not allow_implausible and implausible(pset):
        raise ParameterError(implausible(pset))
    d = log.data
    t = d["time"].to_numpy(dtype=float)
    w_motor = d["motor_speed"].to_numpy(dtype=float)
    power = d["input_power"].to_numpy(dtype=float)
    pressure = d["clutch_pressure"].to_numpy(dtype=float)
    warnings: list[str] = []

    gear = gear_model(pset)
    speeds = kinematics(gear, w_motor, d["output_speed"].to_numpy(dtype=float))
    ring_free = _check_speeds(log, pset, gear, speeds)
    engagements, held = _engagements(log, pset, speeds[2], ring_free, opts, warnings)
    for text in log.constant.values():  # the log has engagements: a source or a setpoint
        warnings.append(
            f"{text} for the whole log (an ideal source, or a PLC logging its setpoint?): "
            "the replay takes it as measured"
        )
    tau_visc = viscous_input_torque(gear)
    tau0 = np.where(w_motor > 0, power / np.where(w_motor > 0, w_motor, 1.0), np.nan)
    bias = _idle_bias(log, engagements, tau0, tau_visc, opts, warnings)
    accel = derivative(t, speeds[2], opts.derivative, opts.smooth_window)
    torques = static_torques(gear, power, w_motor, bias, accel)
    slip, locked = _model_slip(speeds[2], engagements, held, warnings)
    model = _run_model(log, pset, slip, np.clip(pressure, 0.0, None), rtol)
    sig = _signal_table(log, model, speeds, accel, tau0, bias, torques, slip, locked)
    for e in engagements:
        e.update(engagement_metrics(t, sig, e))
        for key in ("i_start", "i_lock", "i_end"):
            e.pop(key)
    return ReplayResult(log, pset, sig, engagements, model, warnings, tau_visc)


def _check_speeds(log: Log, pset: ParameterSet, gear: CoreModel, speeds) -> float:
    """Refuse output speeds the gear cannot give; the free ring speed (clutch open, belt
    at rest)."""
    values = pset.resolved()
    # the ring speed per motor speed with the output at rest, and per output speed
    per_motor, per_output = kinematics(gear, [1.0, 0.0], [0.0, 1.0])[2]
    ring_free = per_motor * values["motor.speed"]
    ratio = -per_motor / per_output  # output per motor speed with the ring held
    d = log.data
    _check_ring_speed(
        log.source,
        d["time"].to_numpy(dtype=float),
        d["motor_speed"].to_numpy(dtype=float),
        d["output_speed"].to_numpy(dtype=float),
        speeds[2],
        ring_free,
        ratio,
    )
    return ring_free


def _engagements(log: Log, pset, w_ring, ring_free, opts: ReplayOptions, warnings: list[str]):
    """The engagements of the log, and the pressure rises of a clutch already locked."""
    t = log.data["time"].to_numpy(dtype=float)
    pressure = log.data["clutch_pressure"].to_numpy(dtype=float)
    min_rise = 0.02 * pset.resolved()["actuator.supply_pressure"]
    found = find_engagements(t, pressure, w_ring, ring_free, opts, min_rise)
    if not found:
        dead = "".join(
            f"; {text} for the whole log: a disconnected sensor?"
            for text in (log.constant.values())
        )
        raise LogFormatError(
            f"{log.source}: no engagement found: the clutch pressure never rises clearly above "
            f"its idle level (by {min_rise / 1e5:.2g} bar and {opts.pressure_threshold:.0%} of "
            f"its range; see ReplayOptions.pressure_threshold, --pressure-threshold){dead}"
        )
    engagements: list[dict] = []
    held: list[dict] = []
    for e in found:
        i = e["i_start"]
        if abs(w_ring[i]) < opts.lock_fraction * abs(ring_free):
            held.append(e)
            warnings.append(
                f"left out a pressure rise at t = {e['start']:.1f} s: the ring already stands "
                f"still there (clutch locked), so it is not an engagement"
            )
            continue
        e["index"] = len(engagements) + 1
        engagements.append(e)
        if i == 0:
            warnings.append(
                f"engagement {e['index']} is under way at the first sample of the log "
                f"(pressure {pressure[0] / 1e5:.3g} bar): its start, heat and metrics miss "
                "what came before the log"
            )
    if not engagements:
        raise LogFormatError(
            f"{log.source}: no engagement found: every pressure rise in the log happens with "
            "the ring standing still (the clutch already locked)"
        )
    return engagements, held


def _idle_bias(log: Log, engagements, tau0, tau_visc, opts: ReplayOptions, warnings) -> np.ndarray:
    """The idle bias tau_comp - tau_visc,max at each sample (Eqs. 7.5-7.7), tau_comp
    measured in the idle window before each engagement (or given)."""
    t = log.data["time"].to_numpy(dtype=float)
    bias = np.zeros_like(t)
    prev_end = t[0]
    for k, e in enumerate(engagements):
        if opts.tau_comp is not None:
            tau_comp = float(opts.tau_comp)
            e["idle_window"] = None
        else:
            tau_comp, e["idle_window"] = _idle_torque(log, e, tau0, prev_end, opts, warnings)
        e["tau_comp"] = tau_comp
        e["idle_bias"] = tau_comp - tau_visc
        first = (
            0
            if k == 0
            else np.searchsorted(t, e["idle_window"][0] if e["idle_window"] else e["start"])
        )
        bias[first:] = e["idle_bias"]
        if e["release"] is not None:
            prev_end = e["release"] + RELEASE_SETTLE
        if e["lockup"] is None:
            warnings.append(f"engagement {e['index']} (t = {e['start']:.1f} s) never locks up")
        for g0, g1 in getattr(log, "gaps", []):
            if g1 > e["start"] and g0 < e["end"]:
                warnings.append(
                    f"engagement {e['index']} has a gap in the log from {g0:.1f} to "
                    f"{g1:.1f} s: its values there are interpolated"
                )
    return bias


def _idle_torque(log: Log, e: dict, tau0, prev_end: float, opts: ReplayOptions, warnings):
    """tau_comp: the median input torque over the idle window before engagement ``e``."""
    t = log.data["time"].to_numpy(dtype=float)
    w1 = e["start"] - IDLE_WINDOW_GAP
    w0 = max(w1 - opts.idle_window, prev_end)
    sel = (t >= w0) & (t <= w1)
    if sel.sum() < 3:
        raise LogFormatError(
            f"{log.source}: engagement {e['index']} at t = {e['start']:.1f} s has no idle "
            f"running before it to measure the idle torque (needs {opts.idle_window:g} s);"
            " give the idle torque (ReplayOptions.tau_comp, --tau-comp)"
        )
    if w1 - opts.idle_window < prev_end:
        why = (
            f"the log starts at {t[0]:.1f} s"
            if prev_end == t[0]
            else f"the previous engagement was released at "
            f"{prev_end - RELEASE_SETTLE:.1f} s (the window begins "
            f"{RELEASE_SETTLE:g} s after a release)"
        )
        warnings.append(
            f"engagement {e['index']}: the idle torque is measured over "
            f"{w1 - w0:.1f} s ({w0:.1f} to {w1:.1f} s), not the {opts.idle_window:g} s "
            f"asked: {why}"
        )
    return float(np.median(tau0[sel])), [float(w0), float(w1)]


def _model_slip(w_ring, engagements, held, warnings) -> tuple[np.ndarray, np.ndarray]:
    """The slip the model sees, and where the clutch is locked: the ring stands still
    while locked (the measured ring speed there is sensor noise), and negative ring
    speeds (noise, offsets) are zero slip."""
    slip = w_ring.copy()
    locked = np.zeros(len(slip), bool)
    for e in engagements:
        if e["i_lock"] is not None:
            locked[e["i_lock"] : e["i_end"]] = True
    for e in held:  # the pressure rises of a locked clutch: it stays locked
        locked[e["i_start"] : e["i_end"]] = True
    slip[locked] = 0.0
    negative = slip < 0
    if negative.any():
        warnings.append(
            f"{int(negative.sum())} samples of negative ring speed (noise or "
            "offsets) were taken as zero slip"
        )
        slip[negative] = 0.0
    return slip, locked


def _run_model(log: Log, pset: ParameterSet, slip, pressure, rtol: float) -> Result:
    """The pressure-driven clutch model (Eq. 4.4) with the disc temperature, on the
    measured slip and pressure."""
    d = log.data
    t = d["time"].to_numpy(dtype=float)
    t_rel = t - t[0]
    dt = float(np.median(np.diff(t_rel)))
    inputs = {"slip_speed": Signal(t_rel, slip), "pressure_command": Signal(t_rel, pressure)}
    if "oil_temperature" in d:
        inputs["ambient_temperature"] = Signal(t_rel, d["oil_temperature"].to_numpy(float))
    scn = Scenario(
        name="replay",
        description=f"replay of {log.source}",
        params=pset.name,
        duration=float(t_rel[-1]),
        output_interval=dt,
        kinematics="prescribed-slip",
        clutch_control="pressure-command",
        inputs=inputs,
        # the measured pressure is the clutch pressure: no valve lag behind it; in the
        # scenario, so that every re-run of it (fit, studies) has it too
        overrides={"actuator.time_constant": 0.0},
        path=log.source,
    )
    return simulate(scn, pset, rtol=rtol)


MODEL_COLUMNS = (
    "tau_clutch",
    "clutch_power",
    "applied_force",
    "friction_coefficient",
    "disc_temperature",
    "htc",
    "clutch_heat",
)


def _signal_table(log, model, speeds, accel, tau0, bias, torques, slip, locked) -> pd.DataFrame:
    """The measured signals, the replay's derived ones and the model's, at the log's times."""
    d = log.data
    t = d["time"].to_numpy(dtype=float)
    t_rel = t - t[0]
    tau_in, tau_cl_static, tau_load, tau_cl_dyn = torques
    m = model.timeseries
    mt = m["time"].to_numpy()
    sig = pd.DataFrame({"time": t})
    for name in d.columns:
        if name != "time":
            sig[f"measured_{name}"] = d[name].to_numpy()
    sig["omega_sun"], sig["omega_carrier"], sig["omega_ring"] = speeds
    sig["ring_acceleration"] = accel
    sig["tau_in_raw"] = tau0
    sig["idle_bias"] = bias
    sig["tau_in"] = tau_in
    sig["tau_clutch_static"] = tau_cl_static
    sig["tau_clutch_dynamic"] = tau_cl_dyn
    sig["tau_load_static"] = tau_load
    sig["clutch_power_static"] = tau_cl_static * slip
    sig["locked"] = locked.astype(int)
    for col in MODEL_COLUMNS:
        sig[f"model_{col}"] = np.interp(t_rel, mt, m[col].to_numpy())
    return sig


def _check_ring_speed(source, t, w_motor, w_out, w_ring, ring_free, ratio) -> None:
    """Refuse output speeds the gear cannot give: a ring turning backwards beyond noise.

    With the ring held, the output turns at ``ratio`` times the motor speed; it can
    turn faster only with the ring running backwards, which a soft start does not do
    and the replay cannot model (its slip would be taken as zero)."""
    floor = -NEGATIVE_TOLERANCE * abs(ring_free)
    bad = w_ring < floor
    if not bad.any():
        return
    k = int(np.argmin(w_ring))
    spans = [span(t, i, j) for i, j in runs(bad)]
    raise LogFormatError(
        f"{source}: the output speed is faster than the gear allows from the motor speed at "
        f"{int(bad.sum())} sample(s) ({more(spans)}): {number(w_out[k] * RPM)} rpm at "
        f"t = {number(t[k])} s, where the motor speed {number(w_motor[k] * RPM)} rpm gives at most "
        f"{number(ratio * w_motor[k] * RPM)} rpm with the ring held (the ring would turn "
        f"backwards at {number(w_ring[k] * RPM)} rpm, beyond -{NEGATIVE_TOLERANCE:.0%} of its free "
        f"speed {number(abs(ring_free) * RPM)} rpm): a glitch in the output speed, a wrong unit or "
        "nominal, or a parameter set with another gear ratio?"
    )


def _onset(t, p, p_idle, frac=0.1):
    top = np.max(p)
    if not top > p_idle:
        return math.nan
    above = np.flatnonzero(p > p_idle + frac * (top - p_idle))
    return float(t[above[0]]) if len(above) else math.nan


def engagement_metrics(t, sig: pd.DataFrame, e: dict) -> dict:
    i0 = e["i_start"]
    i1 = e["i_lock"] if e["i_lock"] is not None else e["i_end"] - 1
    sl = slice(i0, i1 + 1)
    tt = t[sl]
    p_static = sig["clutch_power_static"].to_numpy()[sl]
    p_model = sig["model_clutch_power"].to_numpy()[sl]
    q = sig["model_clutch_heat"].to_numpy()
    heat_static = float(_trapezoid(p_static, tt)) if len(tt) > 1 else 0.0
    heat_model = float(q[i1] - q[i0])
    after = slice(i0, min(len(t), e["i_end"] + 1))
    temp = sig["model_disc_temperature"].to_numpy()[after]
    k = int(np.argmax(temp))
    peak_static = float(np.max(p_static)) if len(p_static) else math.nan
    onset_static = _onset(tt, p_static, p_static[0])
    onset_model = _onset(tt, p_model, p_model[0])
    return {
        "duration": float(t[i1] - t[i0]),
        "heat_static": heat_static,
        "heat_model": heat_model,
        "heat_ratio": heat_model / heat_static if heat_static else math.nan,
        "peak_disc_temperature": float(temp[k]),
        "time_of_peak": float(t[after][k]),
        "peak_power_static": peak_static,
        "peak_power_model": float(np.max(p_model)) if len(p_model) else math.nan,
        "power_overshoot": (float(np.max(p_model)) - peak_static) / peak_static
        if peak_static
        else math.nan,
        "onset_static": onset_static,
        "onset_model": onset_model,
        "onset_difference": onset_model - onset_static,
    }


# ---- figures and files -------------------------------------------------------------------


def figures(res: ReplayResult) -> dict[str, Figure]:
    """The log's overview (thesis Fig. 7.4) and one figure per engagement (Figs. 7.5-7.8)."""
    return dict(iter_figures(res))


def iter_figures(res: ReplayResult, max_engagements: int | None = None):
    """(name, figure) of :func:`figures`, each drawn when asked for, so that a caller
    that saves and closes each before the next holds one figure at a time; engagement
    figures of the first ``max_engagements`` engagements only, if given."""
    from ..model.figures import provenance, set_overrides

    head = provenance(
        f"replay of {Path(res.log.source).name}", res.params, set_overrides(res.params)
    )
    yield "overview", _overview_figure(res, head)
    for e in res.engagements[:max_engagements]:
        yield f"engagement{e['index']}", _engagement_figure(res, e, head)


def _overview_figure(res: ReplayResult, head: str) -> Figure:
    """The measured signals and the modelled disc temperature, engagements shaded."""
    from ..model.figures import TITLE_SIZE, plt, twin_legend

    s = res.signals
    t = s["time"]
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True, layout="constrained")
    axes[0].plot(t, s["measured_input_power"] / 1e3, lw=0.8)
    axes[0].set_ylabel("input power [kW]")
    axes[1].plot(t, s["measured_motor_speed"] * RPM, lw=0.8, label="motor (left)")
    axes[1].set_ylabel("motor speed [rpm]")
    ax = axes[1].twinx()
    ax.plot(t, s["measured_output_speed"] * RPM, lw=0.8, color="C1", label="output (right)")
    ax.set_ylabel("output speed [rpm]", color="C1")
    twin_legend(axes[1], ax, loc="lower right", framealpha=0.9)
    axes[2].plot(t, s["measured_clutch_pressure"] / 1e5, lw=0.8)
    axes[2].set_ylabel("clutch pressure [bar]")
    axes[3].plot(t, s["model_disc_temperature"], color="C3", lw=1.0)
    axes[3].set_ylabel("disc temperature [°C]\n(model)")
    axes[3].set_xlabel("time [s]")
    for a in axes:
        a.grid(alpha=0.3)
        for e in res.engagements:
            a.axvspan(e["start"], e["end"], color="0.85", alpha=0.5, lw=0)
    fig.suptitle(
        f"{head}\nmeasurements, engagements shaded (pressure rise to lockup; thesis Fig. 7.4)",
        fontsize=TITLE_SIZE,
    )
    return fig


def _engagement_figure(res: ReplayResult, e: dict, head: str) -> Figure:
    """Clutch power and torque of one engagement, modelled and from the input power.

    While the clutch is locked the model's clutch torque is its capacity (what it could
    carry), not the torque it transmits: that is the torque from the input power
    (Eq. 7.3); the model's curve is drawn solid while slipping, dotted as the capacity
    while locked, and the locked time shaded."""
    from ..model.figures import SMALL, TITLE_SIZE, plt

    s = res.signals
    t = s["time"].to_numpy()
    sel = (t >= e["start"] - 20.0) & (t <= e["end"] + 30.0)
    tt = t[sel]
    locked = s["locked"].to_numpy()[sel] == 1
    # the sample on either side of a change belongs to both curves, so that they meet
    edge = np.r_[False, locked[1:] != locked[:-1]]
    edge = edge | np.r_[edge[1:], False]
    model = s["model_tau_clutch"].to_numpy()[sel] / 1e3
    slipping_part = np.where(~locked | edge, model, np.nan)
    capacity_part = np.where(locked | edge, model, np.nan)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, layout="constrained")
    a1.plot(tt, s["model_clutch_power"].to_numpy()[sel] / 1e3, label="model (pressure, Eq. 4.4)")
    a1.plot(tt, s["clutch_power_static"].to_numpy()[sel] / 1e3, label="from input power (Eq. 7.3)")
    a1.set_ylabel("clutch power [kW]")
    a2.plot(tt, slipping_part, color="C0", label="model, slipping (pressure, Eq. 4.4)")
    if locked.any():
        a2.plot(
            tt,
            capacity_part,
            ":",
            color="C0",
            lw=1.2,
            label="model: the clutch's capacity while locked (not transmitted)",
        )
    a2.plot(
        tt,
        s["tau_clutch_static"].to_numpy()[sel] / 1e3,
        color="C1",
        label="from input power, static (Eq. 7.3): transmitted, also when locked",
    )
    a2.plot(
        tt,
        s["tau_clutch_dynamic"].to_numpy()[sel] / 1e3,
        "--",
        color="C2",
        label="from input power with -J_R dω_R/dt (Eq. 7.8)",
    )
    a2.set_ylabel("clutch torque [kN m]")
    a2.set_xlabel("time [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        if locked.any():
            a.axvspan(tt[locked][0], tt[locked][-1], color="0.9", lw=0, zorder=0, label="locked")
        a.legend(fontsize=SMALL, loc="best", framealpha=0.9)
    fig.suptitle(
        f"{head}\nengagement {e['index']}: heat {e['heat_model'] / 1e6:.2f} MJ (model), "
        f"{e['heat_static'] / 1e6:.2f} MJ (input power); peak "
        f"{e['peak_disc_temperature']:.1f} °C (thesis Figs. 7.5-7.8)",
        fontsize=TITLE_SIZE,
    )
    return fig


def _write_csv(frame, path: Path, float_format: str = "%.9g", chunk: int = 20_000) -> None:
    """``frame.to_csv(path, index=False, float_format=float_format)``, the same text,
    written ``chunk`` rows at a time: pandas formats every float cell through several
    Python calls (a million-row log's derived.csv took minutes), and the rows of a chunk
    are all the text held at once. Missing values are empty cells, as pandas writes them."""
    import csv

    def cells(values: np.ndarray) -> list[str]:
        if values.dtype.kind == "f":
            return ["" if x != x else float_format % x for x in values.tolist()]
        return [
            "" if x is None or (isinstance(x, float) and x != x) else str(x)
            for x in values.tolist()
        ]

    with open(path, "w", newline="") as fh:
        out = csv.writer(fh, lineterminator="\n")
        out.writerow([str(c) for c in frame.columns])
        columns = [frame[c].to_numpy() for c in frame.columns]
        for start in range(0, len(frame), chunk):
            out.writerows(zip(*(cells(v[start : start + chunk]) for v in columns), strict=True))


def save(
    res: ReplayResult,
    directory: str | Path,
    *,
    max_figures: int | None = None,
    overwrite: bool = False,
) -> list[Path]:
    """``derived.csv``, the figures and ``summary.json`` in ``directory``, all or nothing
    (:class:`~cstsim.files.RunOutput`: an earlier run's files there, such as the
    figure of an engagement this log does not have, are replaced). Each figure is
    saved and closed as it is drawn; ``max_figures`` bounds the engagement figures."""
    from ..model.figures import plt

    with RunOutput(directory, overwrite=overwrite) as run:
        _write_csv(res.signals, run.path("derived.csv"))
        for name, fig in iter_figures(res, max_figures):
            try:
                fig.savefig(run.path(f"{name}.png"), dpi=110)
            finally:
                plt.close(fig)
        return run.commit(res.summary())
