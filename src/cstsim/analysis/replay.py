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
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..core import CoreModel
from ..errors import CstError, ParameterError
from ..files import RunOutput
from ..io.logs import NEGATIVE_TOLERANCE, Log, LogFormatError, read_log, runs, span
from ..model.gearbox import gear_model, kinematics, static_torques, viscous_input_torque
from ..model.params import ParameterSet, implausible, load_parameter_set
from ..model.scenario import Scenario, Signal
from ..model.simulation import (
    Result,
    build_model,
    check_grid,
    prepare,
    sample_outputs,
    simulate,
)
from ..model.units import RPM_PER_RAD_S as RPM
from ..text import more, number

if TYPE_CHECKING:
    from matplotlib.figure import Figure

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
    """A replayed log: its engagements with their metrics, and its signals.

    ``signals`` is the table of every signal at the log's samples (the time, the measured
    signals, :data:`DERIVED_COLUMNS` and the model's :data:`MODEL_COLUMNS`), made on first
    use; :meth:`column` gives one column, or a part of one, without it,
    and :func:`save` writes the table in chunks, so that the replay of a long log holds
    the log and a few whole columns, not the table. ``model`` is the model's run on the
    measured slip and pressure (:func:`~cstsim.model.simulation.simulate` of
    ``scenario``), also made on first use: the replay samples the same run in pieces."""

    log: Log
    params: ParameterSet
    engagements: list[dict]
    scenario: Scenario  # the model's run: the measured slip and pressure as inputs
    rtol: float
    warnings: list[str] = field(default_factory=list)
    tau_visc_max: float = 0.0
    _signals: _Signals | None = field(default=None, repr=False, compare=False)
    _table: pd.DataFrame | None = field(default=None, repr=False, compare=False)
    _model: Result | None = field(default=None, repr=False, compare=False)

    @property
    def samples(self) -> int:
        return len(self.log.data)

    def column(self, name: str, rows: slice = slice(None)) -> np.ndarray:
        """The column ``name`` of :attr:`signals` (its ``rows``), made from the replay's
        arrays: the same numbers, without the table."""
        assert self._signals is not None
        return self._signals.columns([name], rows)[name]

    @property
    def signals(self) -> pd.DataFrame:
        if self._table is None:
            assert self._signals is not None
            self._table = pd.DataFrame(self._signals.columns(self._signals.names))
        return self._table

    @property
    def model(self) -> Result:
        if self._model is None:
            self._model = simulate(self.scenario, self.params, rtol=self.rtol)
        return self._model

    def diagnostics(self) -> dict[str, list[str]]:
        """What the reading and the replay found: the log's repairs and notes, the warnings."""
        return {"repairs": self.log.repairs, "notes": self.log.notes, "warnings": self.warnings}

    def summary(self) -> dict:
        return {
            "log": self.log.source,
            "parameter_set": self.params.name,
            "samples": self.samples,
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
    before each, the slip the model sees, the model run, and each engagement's metrics;
    the torques of Eqs. 7.1-7.5 and the rest of the table of signals are made from
    these when asked for (:meth:`ReplayResult.column`)."""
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
    ring = kinematics(gear, w_motor, d["output_speed"].to_numpy(dtype=float))[2]
    ring_free = _check_speeds(log, pset, gear, ring)
    engagements, held = _engagements(log, pset, ring, ring_free, opts, warnings)
    for text in log.constant.values():  # the log has engagements: a source or a setpoint
        warnings.append(
            f"{text} for the whole log (an ideal source, or a PLC logging its setpoint?): "
            "the replay takes it as measured"
        )
    tau_visc = viscous_input_torque(gear)
    bias = _idle_bias(log, engagements, power, w_motor, tau_visc, opts, warnings)
    accel = derivative(t, ring, opts.derivative, opts.smooth_window)
    slip, locked = _model_slip(ring, engagements, held, warnings)
    scn, model = _run_model(log, pset, slip, np.clip(pressure, 0.0, None), rtol)
    sig = _Signals(log, gear, ring, accel, bias, slip, locked, model)
    for e in engagements:
        e.update(engagement_metrics(t, sig, e))
        for key in ("i_start", "i_lock", "i_end"):
            e.pop(key)
    return ReplayResult(log, pset, engagements, scn, rtol, warnings, tau_visc, _signals=sig)


def _input_torque(power: np.ndarray, w_motor: np.ndarray) -> np.ndarray:
    """tau_in,0 = P_in / omega_in (Eq. 7.4), NaN where the motor stands."""
    return np.where(w_motor > 0, power / np.where(w_motor > 0, w_motor, 1.0), np.nan)


def _check_speeds(log: Log, pset: ParameterSet, gear: CoreModel, w_ring) -> float:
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
        w_ring,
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


def _idle_bias(
    log: Log, engagements, power, w_motor, tau_visc, opts: ReplayOptions, warnings
) -> np.ndarray:
    """The idle bias tau_comp - tau_visc,max at each sample (Eqs. 7.5-7.7), tau_comp
    measured in the idle window before each engagement (or given): from the start of
    that window (the log's start for the first) on, until the next engagement's."""
    t = log.data["time"].to_numpy(dtype=float)
    bias = np.zeros_like(t)
    prev_end = t[0]
    firsts = []
    for k, e in enumerate(engagements):
        if opts.tau_comp is not None:
            tau_comp = float(opts.tau_comp)
            e["idle_window"] = None
        else:
            tau_comp, e["idle_window"] = _idle_torque(
                log, e, power, w_motor, prev_end, opts, warnings
            )
        e["tau_comp"] = tau_comp
        e["idle_bias"] = tau_comp - tau_visc
        firsts.append(
            0
            if k == 0
            else int(np.searchsorted(t, e["idle_window"][0] if e["idle_window"] else e["start"]))
        )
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
    # each engagement's bias holds from its first sample on until a later engagement's
    # first sample (as if each were written from its first sample to the end in turn)
    until = len(t)
    for first, e in reversed(list(zip(firsts, engagements, strict=True))):
        if first < until:
            bias[first:until] = e["idle_bias"]
            until = first
    return bias


def _idle_torque(log: Log, e: dict, power, w_motor, prev_end: float, opts: ReplayOptions, warnings):
    """tau_comp: the median input torque over the idle window before engagement ``e``."""
    t = log.data["time"].to_numpy(dtype=float)
    w1 = e["start"] - IDLE_WINDOW_GAP
    w0 = max(w1 - opts.idle_window, prev_end)
    # the samples with w0 <= t <= w1 (the times increase)
    i0, i1 = int(np.searchsorted(t, w0, "left")), int(np.searchsorted(t, w1, "right"))
    if i1 - i0 < 3:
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
    tau0 = _input_torque(power[i0:i1], w_motor[i0:i1])
    return float(np.median(tau0)), [float(w0), float(w1)]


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


def _run_model(
    log: Log, pset: ParameterSet, slip, pressure, rtol: float
) -> tuple[Scenario, dict[str, np.ndarray]]:
    """The pressure-driven clutch model (Eq. 4.4) with the disc temperature, on the
    measured slip and pressure: its scenario, and its :data:`MODEL_COLUMNS` at the log's
    samples. The run is ``simulate(scenario, pset, rtol=rtol)``'s, sampled as the
    replay always has (``np.interp`` of its rows), in pieces."""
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
    run_scn, run_pset = prepare(scn, pset, None)
    t_end, dt_out = float(run_scn.duration), float(run_scn.output_interval)
    check_grid(t_end, dt_out)
    model = build_model(run_scn, run_pset, rtol)
    values = sample_outputs(model, t_end, dt_out, t_rel, MODEL_COLUMNS)
    return scn, dict(zip(MODEL_COLUMNS, values, strict=True))


MODEL_COLUMNS = (
    "tau_clutch",
    "clutch_power",
    "applied_force",
    "friction_coefficient",
    "disc_temperature",
    "htc",
    "clutch_heat",
)
# the replay's own columns of the table of signals, after the time and the measured ones
DERIVED_COLUMNS = (
    "omega_sun",
    "omega_carrier",
    "omega_ring",
    "ring_acceleration",
    "tau_in_raw",
    "idle_bias",
    "tau_in",
    "tau_clutch_static",
    "tau_clutch_dynamic",
    "tau_load_static",
    "clutch_power_static",
    "locked",
)


class _Signals:
    """The table of signals of a replay, made column by column and chunk by chunk from
    what the replay keeps: the log, the ring speed and its acceleration, the idle bias,
    the slip the model saw, where the clutch is locked, and the model's columns. The
    speeds and torques are made again where asked for (elementwise, so the same numbers
    for any part of the rows)."""

    def __init__(self, log: Log, gear: CoreModel, ring, accel, bias, slip, locked, model):
        self.log, self.gear = log, gear
        self.ring, self.accel, self.bias, self.slip, self.locked = ring, accel, bias, slip, locked
        self.model = model
        measured = [f"measured_{n}" for n in log.data.columns if n != "time"]
        self.names = ["time", *measured, *DERIVED_COLUMNS, *(f"model_{c}" for c in MODEL_COLUMNS)]

    def __len__(self) -> int:
        return len(self.ring)

    def columns(self, names, rows: slice = slice(None)) -> dict[str, np.ndarray]:
        """The columns ``names`` over ``rows``, in the table's order."""
        unknown = [n for n in names if n not in self.names]
        if unknown:
            raise KeyError(f"no signal {unknown[0]!r} (signals: {', '.join(self.names)})")
        d = self.log.data
        want = set(names)
        out: dict[str, np.ndarray] = {}

        def col(name: str) -> np.ndarray:
            return d[name].to_numpy()[rows]

        if want & {"omega_sun", "omega_carrier"}:
            speeds = kinematics(self.gear, col("motor_speed"), col("output_speed"))
            out["omega_sun"], out["omega_carrier"] = speeds[0], speeds[1]
        torques = {"tau_in", "tau_clutch_static", "tau_clutch_dynamic", "tau_load_static"}
        if want & (torques | {"clutch_power_static"}):
            tau_in, tau_cl, tau_load, tau_dyn = static_torques(
                self.gear,
                col("input_power"),
                col("motor_speed"),
                self.bias[rows],
                self.accel[rows],
            )
            assert tau_dyn is not None  # asked for with the acceleration
            out["tau_in"], out["tau_clutch_static"] = tau_in, tau_cl
            out["tau_load_static"], out["tau_clutch_dynamic"] = tau_load, tau_dyn
            out["clutch_power_static"] = tau_cl * self.slip[rows]
        for name in names:
            if name in out:
                continue
            if name == "time":
                out[name] = col("time")
            elif name.startswith("measured_"):
                out[name] = col(name.removeprefix("measured_"))
            elif name.startswith("model_"):
                out[name] = self.model[name.removeprefix("model_")][rows]
            elif name == "omega_ring":
                out[name] = self.ring[rows]
            elif name == "ring_acceleration":
                out[name] = self.accel[rows]
            elif name == "tau_in_raw":
                out[name] = _input_torque(col("input_power"), col("motor_speed"))
            elif name == "idle_bias":
                out[name] = self.bias[rows]
            elif name == "locked":
                out[name] = self.locked[rows].astype(int)
        return {n: out[n] for n in names}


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


def _trapezoid(y: np.ndarray, x: np.ndarray) -> float:
    """The trapezoidal integral of y over x (as scipy.integrate.trapezoid computes it)."""
    return float(np.sum((x[1:] - x[:-1]) * (y[1:] + y[:-1]) / 2.0))


def engagement_metrics(t, sig: _Signals, e: dict) -> dict:
    """Heat, peak disc temperature, power overshoot and onsets of engagement ``e`` (its
    sample indices ``i_start``, ``i_lock``, ``i_end``)."""
    i0 = e["i_start"]
    i1 = e["i_lock"] if e["i_lock"] is not None else e["i_end"] - 1
    sl = slice(i0, i1 + 1)
    after = slice(i0, min(len(t), e["i_end"] + 1))
    tt = t[sl]
    cols = sig.columns(["clutch_power_static", "model_clutch_power"], sl)
    p_static, p_model = cols["clutch_power_static"], cols["model_clutch_power"]
    q = sig.model["clutch_heat"]
    heat_static = _trapezoid(p_static, tt) if len(tt) > 1 else 0.0
    heat_model = float(q[i1] - q[i0])
    temp = sig.model["disc_temperature"][after]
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


# an overview of more samples than this draws each curve as its envelope, the lowest and
# the highest sample of each of OVERVIEW_BINS spans of time: the figure is 990 pixels
# wide, so the envelope shows every excursion a line through all samples shows, and
# drawing it takes a fraction of a second where a million-sample line took many
OVERVIEW_SAMPLES = 20_000
OVERVIEW_BINS = 4_000
# engagements shaded as one collection per axes above this many (one patch each below)
SHADED_ONE_BY_ONE = 50


def envelope(t: np.ndarray, y: np.ndarray, bins: int = OVERVIEW_BINS):
    """(t, y) of the lowest and the highest sample of each of ``bins`` runs of samples,
    in time order, or ``t, y`` themselves up to :data:`OVERVIEW_SAMPLES` samples."""
    n = len(t)
    if n <= max(OVERVIEW_SAMPLES, 2 * bins):
        return t, y
    keep = np.zeros(n, dtype=bool)
    edges = np.linspace(0, n, bins + 1).astype(int)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        part = y[a:b]
        if len(part) and not np.isnan(part).all():
            keep[a + int(np.nanargmin(part))] = True
            keep[a + int(np.nanargmax(part))] = True
    return t[keep], y[keep]


def _overview_figure(res: ReplayResult, head: str) -> Figure:
    """The measured signals and the modelled disc temperature, engagements shaded; a long
    log's curves drawn as their envelopes (:func:`envelope`)."""
    from ..model.figures import TITLE_SIZE, plt, twin_legend

    s = res._signals
    assert s is not None
    names = [
        "measured_input_power",
        "measured_motor_speed",
        "measured_output_speed",
        "measured_clutch_pressure",
        "model_disc_temperature",
    ]
    t = res.column("time")
    curves = {n: envelope(t, c) for n, c in s.columns(names).items()}

    def curve(name: str, scale: float = 1.0):
        tt, yy = curves[name]
        return tt, yy * scale

    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True, layout="constrained")
    axes[0].plot(*curve("measured_input_power", 1e-3), lw=0.8)
    axes[0].set_ylabel("input power [kW]")
    axes[1].plot(*curve("measured_motor_speed", RPM), lw=0.8, label="motor (left)")
    axes[1].set_ylabel("motor speed [rpm]")
    ax = axes[1].twinx()
    ax.plot(*curve("measured_output_speed", RPM), lw=0.8, color="C1", label="output (right)")
    ax.set_ylabel("output speed [rpm]", color="C1")
    twin_legend(axes[1], ax, loc="lower right", framealpha=0.9)
    axes[2].plot(*curve("measured_clutch_pressure", 1e-5), lw=0.8)
    axes[2].set_ylabel("clutch pressure [bar]")
    axes[3].plot(*curve("model_disc_temperature"), color="C3", lw=1.0)
    axes[3].set_ylabel("disc temperature [°C]\n(model)")
    axes[3].set_xlabel("time [s]")
    spans = [(e["start"], e["end"] - e["start"]) for e in res.engagements]
    for a in axes:
        a.grid(alpha=0.3)
        if len(spans) > SHADED_ONE_BY_ONE:
            a.broken_barh(
                spans, (0, 1), transform=a.get_xaxis_transform(), color="0.85", alpha=0.5, lw=0
            )
        else:
            for start, width in spans:
                a.axvspan(start, start + width, color="0.85", alpha=0.5, lw=0)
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

    t = res.column("time")
    # the samples from 20 s before the engagement to 30 s after it (the times increase)
    sel = slice(
        int(np.searchsorted(t, e["start"] - 20.0, "left")),
        int(np.searchsorted(t, e["end"] + 30.0, "right")),
    )
    s = res._signals
    assert s is not None
    c = s.columns(
        [
            "locked",
            "model_tau_clutch",
            "model_clutch_power",
            "clutch_power_static",
            "tau_clutch_static",
            "tau_clutch_dynamic",
        ],
        sel,
    )
    tt = t[sel]
    locked = c["locked"] == 1
    # the sample on either side of a change belongs to both curves, so that they meet
    edge = np.r_[False, locked[1:] != locked[:-1]]
    edge = edge | np.r_[edge[1:], False]
    model = c["model_tau_clutch"] / 1e3
    slipping_part = np.where(~locked | edge, model, np.nan)
    capacity_part = np.where(locked | edge, model, np.nan)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, layout="constrained")
    a1.plot(tt, c["model_clutch_power"] / 1e3, label="model (pressure, Eq. 4.4)")
    a1.plot(tt, c["clutch_power_static"] / 1e3, label="from input power (Eq. 7.3)")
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
        c["tau_clutch_static"] / 1e3,
        color="C1",
        label="from input power, static (Eq. 7.3): transmitted, also when locked",
    )
    a2.plot(
        tt,
        c["tau_clutch_dynamic"] / 1e3,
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


FLOAT_FORMAT = "%.9g"  # derived.csv: nine digits, as a float32 would not hold them
CSV_CHUNK = 5_000  # rows of derived.csv made and written at a time (their text: ~8 MB)


def _cells(values: np.ndarray, float_format: str) -> list[str]:
    """The CSV cells of a column, as pandas writes them with ``float_format``: missing
    values empty."""
    if values.dtype.kind != "f":
        return [str(x) for x in values.tolist()]
    cells = [float_format % x for x in values.tolist()]
    for i in np.flatnonzero(np.isnan(values)).tolist():
        cells[i] = ""
    return cells


def write_signals(res: ReplayResult, path: Path, chunk: int = CSV_CHUNK) -> None:
    """The table of signals as CSV, the text of ``res.signals.to_csv(path, index=False,
    float_format="%.9g")``, made and written ``chunk`` rows at a time: a million-row
    log's table is never whole in memory, and pandas' writer, which formats each cell
    through several Python calls, took minutes on it. No cell holds a delimiter, a quote
    or a line end (numbers, and the signals' names), so none is quoted."""
    import csv

    sig = res._signals
    assert sig is not None
    with open(path, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerow(sig.names)
        for start in range(0, len(sig), chunk):
            cols = sig.columns(sig.names, slice(start, start + chunk))
            text = [_cells(v, FLOAT_FORMAT) for v in cols.values()]
            fh.write("\n".join(map(",".join, zip(*text, strict=True))))
            fh.write("\n")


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
        write_signals(res, run.path("derived.csv"))
        for name, fig in iter_figures(res, max_figures):
            try:
                fig.savefig(run.path(f"{name}.png"), dpi=110)
            finally:
                plt.close(fig)
        return run.commit(res.summary())
