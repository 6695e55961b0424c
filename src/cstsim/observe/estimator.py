"""The online estimator: the replay's clutch model stepped on each sample as it arrives.

The offline replay (:mod:`cstsim.analysis.replay`, thesis Ch. 7) runs the pressure-driven
clutch model (Eq. 4.4) with the disc temperature model on the measured ring speed and
clutch pressure of a whole log. The estimator runs the same C model, set up the same way,
one sample at a time:

1. the ring speed from the measured motor and output speeds (Eqs. 3.2, 6.1), by the C
   core (:func:`cstsim.model.gearbox.kinematics`);
2. the engagements with the replay's thresholds and lockup rule
   (:class:`~cstsim.analysis.replay.ReplayOptions`): a rise of the clutch pressure above
   the idle level, from where it began, to lockup (the ring below ``lock_fraction`` of its
   free speed for ``lock_samples`` samples), the ring standing still from lockup until
   the pressure falls. A sample whose ring speed could be the start of a lockup waits
   until that is decided (at most ``lock_samples - 1`` samples), so that the model sees
   the slip the replay gives it;
3. the idle bias tau_comp - tau_visc,max of Eqs. 7.5-7.7, tau_comp the median input
   torque in the idle window before the start, and with it the clutch power from the
   input power (Eqs. 7.1-7.3), a second estimate of the start's heat;
4. the model advanced from sample to sample, in sub-steps no longer than
   ``max_substep`` with the inputs at their mid-points, so that the model sees the
   replay's linear interpolation between samples;
5. the start's heat and peak, and a forecast: a copy of the model's state run ahead
   with the ring speed falling as the controller commands (its ramp) and the pressure
   held, giving the peak temperature, the time of lockup and the time a limit is reached.

Where the replay takes the pressure range from the whole log, the estimator cannot see
ahead: the top of its range is the supply pressure of the parameter set, or the highest
pressure seen if that is higher. A log whose starts end at the lockup (supply) pressure,
as a CST's do, gets the replay's threshold.
"""

from __future__ import annotations

import base64
import json
import math
from collections import deque
from dataclasses import asdict, dataclass, field

import numpy as np

from ..analysis.replay import FREE_RUNNING, IDLE_WINDOW_GAP, RELEASE_SETTLE, ReplayOptions
from ..core import OUTPUT_NAMES, CoreModel
from ..errors import ParameterError
from ..io.logs import NEGATIVE_TOLERANCE
from ..model.gearbox import gear_model, kinematics, static_torques, viscous_input_torque
from ..model.params import ParameterSet, implausible, load_parameter_set
from ..model.scenario import Scenario, Signal
from ..model.simulation import build_model

OUT = {name: i for i, name in enumerate(OUTPUT_NAMES)}
SETTLED = 0.95  # a forecast holds the pressure once the ring has slowed below this share
IDLE_LEVEL_PERCENTILE = 5.0  # the replay's idle level: 5th percentile of free-running pressure
KEEP_STARTS = 20  # finished starts kept in memory (the history has them all)
# 2: the free-running pressures of the idle level packed as two arrays (1: a pair per
# value, up to 6000 of them per drive at 10 Hz); version 1 is still read
SNAPSHOT_VERSION = 2


@dataclass
class EstimatorOptions:
    """How the estimator steps the model and what it forecasts."""

    replay: ReplayOptions = field(default_factory=ReplayOptions)
    rtol: float = 1e-6  # the replay's tolerance
    max_substep: float = 0.1  # s, longest step between input changes
    idle_level_window: float = 600.0  # s of free running whose pressures give the idle level
    idle_level_refresh: float = 5.0  # s between recomputations of the idle level
    memory: float = 60.0  # s of recent samples kept: the idle window, its gap, the walk-back
    forecast_interval: float = 1.0  # s between forecasts while the clutch slips
    forecast_step: float = 0.5  # s, step of the forecast run
    forecast_horizon: float = 600.0  # s, longest forecast
    limit: float = math.inf  # degC, the forecast's limit (time to reach it)


@dataclass
class Sample:
    """One frame of a drive's signals at one time, in SI (temperatures in degC)."""

    time: float  # s
    values: dict[str, float]
    notes: list[str] = field(default_factory=list)  # why the frame is uncertain (stale, ...)


class Row:
    """A sample as the estimator keeps it: measured, derived and modelled values."""

    __slots__ = (
        "t",
        "p",
        "ring",
        "w_motor",
        "power",
        "tau0",
        "oil",
        "slip",
        "locked",
        "q",
        "temp",
        "p_model",
        "p_static",
        "notes",
    )

    def __init__(self, t, p, ring, w_motor, power, oil, notes):
        self.t, self.p, self.ring, self.w_motor, self.power = t, p, ring, w_motor, power
        self.tau0 = power / w_motor if w_motor > 0 else math.nan
        self.oil = oil
        self.slip = max(ring, 0.0)  # negative ring speeds (noise, offsets) are zero slip
        self.locked = False
        self.q = self.temp = self.p_model = self.p_static = math.nan
        self.notes = notes


@dataclass
class Start:
    """One engagement: from the start of its pressure rise to lockup (the replay's)."""

    index: int
    start: float
    crossing: float
    threshold: float  # Pa
    held: bool = False  # a pressure rise with the ring already still: not an engagement
    lockup: float | None = None
    release: float | None = None
    heat_model: float = 0.0  # J, start to lockup (so far, while slipping)
    heat_static: float | None = None  # J, from the input power
    peak_disc_temperature: float = -math.inf
    time_of_peak: float | None = None
    tau_comp: float | None = None
    idle_bias: float | None = None
    idle_window: list[float] | None = None
    q_start: float = math.nan
    start_temperature: float = math.nan  # degC, the discs' at the start
    notes: list[str] = field(default_factory=list)

    @property
    def rise(self) -> float:
        """The disc temperature's rise from the start to the peak. [K]"""
        return self.peak_disc_temperature - self.start_temperature

    @property
    def end(self) -> float | None:
        return self.lockup if self.lockup is not None else self.release

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("q_start")
        d["duration"] = None if self.end is None else self.end - self.start
        return d


@dataclass
class Forecast:
    made_at: float  # s, the sample time
    peak_disc_temperature: float  # degC
    time_of_peak: float  # s
    lockup: float | None  # s, when the ring reaches standstill on the commanded ramp
    limit_time: float | None  # s, when the disc temperature reaches the limit; None: never
    heat: float  # J, the start's heat at the forecast lockup
    # False while the ring still runs near its free speed: the clutch is still filling,
    # the pressure rising, and the forecast, which holds it, is low
    settled: bool = True


@dataclass
class Estimate:
    """What the estimator publishes after each sample."""

    time: float
    state: str  # "idle", "slipping", "locked"
    disc_temperature: float  # degC
    clutch_power: float  # W
    clutch_heat: float  # J, since the estimator began
    ring_speed: float  # rad/s
    pressure: float  # Pa
    input_power: float  # W
    start: int | None  # index of the current or last start
    start_heat: float | None  # J
    start_peak: float | None  # degC
    forecast: Forecast | None
    notes: list[str]  # empty: Good; otherwise why the estimate is Uncertain

    @property
    def good(self) -> bool:
        return not self.notes


class DriveEstimator:
    """The estimator of one drive: one C model, stepped sample by sample."""

    def __init__(
        self,
        params: str | ParameterSet = "cst-example",
        overrides=None,
        options: EstimatorOptions | None = None,
        *,
        oil_temperature: bool = True,
        allow_implausible: bool = False,
    ):
        self.options = options or EstimatorOptions()
        pset = load_parameter_set(params)
        if overrides:
            pset = pset.with_overrides(overrides, "override")
        if not allow_implausible and implausible(pset):
            raise ParameterError(implausible(pset))
        # the measured pressure is the clutch pressure: no valve lag (as the replay)
        self.pset = pset.with_overrides({"actuator.time_constant": 0.0}, "observer")
        values = self.pset.resolved()
        self.gear = gear_model(self.pset)
        per_motor = kinematics(self.gear, [1.0, 0.0], [0.0, 1.0])[2][0]
        self.ring_free = float(abs(per_motor * values["motor.speed"]))
        self.tau_visc = float(viscous_input_torque(self.gear))
        self.min_rise = 0.02 * values["actuator.supply_pressure"]
        self.top = values["actuator.supply_pressure"]
        self.ramp_rate = self.ring_free / values["controller.ramp_time"]
        self.use_oil = oil_temperature
        self.model: CoreModel | None = None
        self._ahead = CoreModel()
        self.t0 = math.nan  # time of the first sample: the model's zero
        self.last: Row | None = None  # the last sample the model was advanced to
        self.recent: deque[Row] = deque()
        self.free_p = TimedValues(self.options.idle_level_window)
        self.base = math.nan
        self._base_at = -math.inf
        self.state = "idle"
        self.current: Start | None = None
        self.starts: list[Start] = []  # the last KEEP_STARTS finished starts
        self.count = 0  # starts begun
        self.pending: list[Row] = []  # slow samples waiting for the lockup decision
        self.prev_end = math.nan  # idle windows begin no earlier than this
        self.forecast: Forecast | None = None
        self._forecast_at = -math.inf
        self.warnings: list[str] = []

    # -- checkpoints --------------------------------------------------------------------
    def snapshot(self) -> tuple[bytes, dict]:
        """The whole estimator: the C model's state, and the rest as JSON-ready data."""
        rows = list(self.recent)
        index = {id(r): k for k, r in enumerate(rows)}

        def row(r: Row) -> list:
            return [getattr(r, name) for name in Row.__slots__]

        meta = {
            "version": SNAPSHOT_VERSION,
            "parameters": self.pset.resolved(),
            "t0": self.t0,
            "recent": [row(r) for r in rows],
            "last": row(self.last) if self.last is not None else None,
            "pending": [index[id(r)] for r in self.pending],
            "free_p": self.free_p.packed(),
            "base": [self.base, self._base_at, self.top],
            "state": self.state,
            "current": asdict(self.current) if self.current is not None else None,
            "current_done": self.current is not None and self.current in self.starts,
            "starts": [asdict(s) for s in self.starts],
            "count": self.count,
            "prev_end": self.prev_end,
            "forecast": [asdict(self.forecast) if self.forecast else None, self._forecast_at],
        }
        return (self.model.save_state() if self.model is not None else b""), meta

    def restore(self, model: bytes, meta: dict) -> None:
        """Continue from a :meth:`snapshot` (of an estimator with the same parameters)."""
        if meta.get("version") not in (1, SNAPSHOT_VERSION):
            raise ValueError(
                f"a checkpoint of version {meta.get('version')!r}, not {SNAPSHOT_VERSION}"
            )
        if json.dumps(meta.get("parameters"), sort_keys=True) != json.dumps(
            self.pset.resolved(), sort_keys=True
        ):  # as text: NaN (not set) equals NaN
            raise ValueError("the checkpoint was made with other parameter values")

        def row(values: list) -> Row:
            r = Row.__new__(Row)
            for name, v in zip(Row.__slots__, values, strict=True):
                setattr(r, name, v)
            return r

        rows = [row(v) for v in meta["recent"]]
        if model:
            m = CoreModel()
            m.restore_state(model)
            self.model = m
            self._ahead.restore_state(model)  # set up now, as in _advance
        self.t0 = meta["t0"]
        self.recent = deque(rows)
        last = meta["last"]
        self.last = None if last is None else next((r for r in rows if r.t == last[0]), row(last))
        self.pending = [rows[k] for k in meta["pending"]]
        window = self.options.idle_level_window
        if meta["version"] == 1:
            self.free_p = TimedValues(window, meta["free_p"])
        else:
            self.free_p = TimedValues.unpack(window, meta["free_p"])
        self.base, self._base_at, self.top = meta["base"]
        self.state = meta["state"]
        self.starts = [Start(**s) for s in meta["starts"]]
        cur = meta["current"]
        if cur is None:
            self.current = None
        elif meta["current_done"] and self.starts:
            self.current = self.starts[-1]
        else:
            self.current = Start(**cur)
        self.count = meta["count"]
        self.prev_end = meta["prev_end"]
        forecast, self._forecast_at = meta["forecast"]
        self.forecast = Forecast(**forecast) if forecast else None

    # -- the stages ---------------------------------------------------------------------
    def push(self, sample: Sample) -> list[Estimate]:
        """Take one sample; the estimates of the samples decided by it (0 or more)."""
        if self.last is not None and not sample.time > self.last.t:
            raise ValueError(
                f"sample at {sample.time} s is not after the last one at {self.last.t} s"
            )
        row = self._derive(sample)
        out = []
        for r in self._detect(row):
            self._advance(r)
            self._account(r)
            out.append(self._estimate(r))
        return out

    def _derive(self, s: Sample) -> Row:
        v = s.values
        w_motor, w_out = float(v["motor_speed"]), float(v["output_speed"])
        ring = float(kinematics(self.gear, [w_motor], [w_out])[2][0])
        notes = list(s.notes)
        if ring < -NEGATIVE_TOLERANCE * self.ring_free:
            notes.append(
                "the output speed is faster than the gear allows from the motor speed (the "
                "ring would turn backwards): a glitch, a wrong unit or another gear ratio?"
            )
        oil = float(v["oil_temperature"]) if self.use_oil and "oil_temperature" in v else None
        p = float(v["clutch_pressure"])
        return Row(s.time, p, ring, w_motor, float(v["input_power"]), oil, notes)

    def _threshold(self, t: float) -> tuple[float, float]:
        """(threshold, idle level) of the pressure rise, as the replay's find_engagements."""
        if t - self._base_at >= self.options.idle_level_refresh or math.isnan(self.base):
            pressures = self.free_p.values()
            if len(pressures) < 3:
                pressures = np.array([r.p for r in self.recent])
            if len(pressures):
                self.base = float(np.percentile(pressures, IDLE_LEVEL_PERCENTILE))
                self._base_at = t
        base = self.base
        opts = self.options.replay
        return base + max(opts.pressure_threshold * (self.top - base), self.min_rise), base

    def _remember(self, row: Row) -> None:
        o = self.options
        self.recent.append(row)
        keep = max(o.memory, o.replay.idle_window + IDLE_WINDOW_GAP + 20.0)
        while self.recent and self.recent[0].t < row.t - keep:
            self.recent.popleft()
        if row.ring > FREE_RUNNING * self.ring_free:
            self.free_p.add(row.t, row.p)
        self.top = max(self.top, row.p)

    def _detect(self, row: Row) -> list[Row]:
        """The engagement state after ``row``, and the samples now decided."""
        if math.isnan(self.prev_end):
            self.prev_end = row.t
        self._remember(row)
        opts = self.options.replay
        locked_speed = opts.lock_fraction * self.ring_free
        if self.state == "idle":
            thr, base = self._threshold(row.t)
            if not row.p > thr:
                return [row]
            self._begin(row, thr, base)
            if self.state == "locked":
                row.locked, row.slip = True, 0.0
                return [row]
        cur = self.current
        assert cur is not None
        if not row.p > cur.threshold:  # the pressure falls: the engagement ends here
            decided = self.pending + [row]
            self.pending = []
            self._release(row)
            return decided
        if self.state == "locked":
            row.locked, row.slip = True, 0.0
            return [row]
        if abs(row.ring) < locked_speed:
            self.pending.append(row)
            if len(self.pending) >= opts.lock_samples:
                for r in self.pending:
                    r.locked, r.slip = True, 0.0
                cur.lockup = self.pending[0].t
                self.state = "locked"
                decided, self.pending = self.pending, []
                return decided
            return []
        decided = self.pending + [row]
        self.pending = []
        return decided

    def _begin(self, row: Row, thr: float, base: float) -> None:
        """A pressure rise: walk back to where it began; the idle torque before it."""
        half = base + 0.5 * (thr - base)
        rows = list(self.recent)
        i = len(rows) - 1
        while i > 0 and rows[i - 1].p > half:
            i -= 1
        first = rows[i]
        held = abs(first.ring) < self.options.replay.lock_fraction * self.ring_free
        cur = Start(index=self.count + 1, start=first.t, crossing=row.t, threshold=thr, held=held)
        cur.q_start = first.q if first is not row else math.nan
        cur.start_temperature = first.temp if first is not row else math.nan
        if held:
            cur.notes.append(
                f"a pressure rise at t = {first.t:.1f} s with the ring already standing "
                "still (clutch locked): not an engagement"
            )
        elif first is rows[0] and self.count == 0 and self.last is None:
            cur.notes.append(
                "under way at the first sample: its start, heat and metrics miss what came "
                "before the observer"
            )
        self._idle_torque(cur, rows)
        if not held:
            self.count += 1
        self.current = cur
        self.state = "locked" if held else "slipping"
        self.forecast = None
        self._forecast_at = -math.inf
        # the samples of the rise before the crossing were stepped already: their share
        # of the static heat, now that the bias is known
        for r in rows[i:-1]:  # stepped already: their share of the peak
            if r.temp > cur.peak_disc_temperature:
                cur.peak_disc_temperature, cur.time_of_peak = r.temp, r.t
        if cur.idle_bias is not None:
            prev = None
            cur.heat_static = 0.0
            for r in rows[i:-1]:
                r.p_static = self._static_power(r, cur.idle_bias)
                if prev is not None:
                    cur.heat_static += 0.5 * (prev.p_static + r.p_static) * (r.t - prev.t)
                prev = r

    def _idle_torque(self, cur: Start, rows: list[Row]) -> None:
        """tau_comp: the median input torque over the idle window (Eqs. 7.5-7.7)."""
        opts = self.options.replay
        if opts.tau_comp is not None:
            cur.tau_comp = float(opts.tau_comp)
        else:
            w1 = cur.start - IDLE_WINDOW_GAP
            w0 = max(w1 - opts.idle_window, self.prev_end)
            tau = [r.tau0 for r in rows if w0 <= r.t <= w1 and not math.isnan(r.tau0)]
            if len(tau) < 3:
                cur.notes.append(
                    f"no idle running before the start to measure the idle torque (needs "
                    f"{opts.idle_window:g} s): no static heat (give tau_comp)"
                )
                return
            if w1 - opts.idle_window < self.prev_end:
                cur.notes.append(
                    f"the idle torque is measured over {w1 - w0:.1f} s, not the "
                    f"{opts.idle_window:g} s asked"
                )
            cur.tau_comp = float(np.median(tau))
            cur.idle_window = [w0, w1]
        cur.idle_bias = cur.tau_comp - self.tau_visc

    def _release(self, row: Row) -> None:
        cur = self.current
        assert cur is not None
        cur.release = row.t
        if cur.lockup is None and not cur.held:
            cur.notes.append(f"never locks up (released at t = {row.t:.1f} s)")
        if not cur.held:
            self.starts.append(cur)
            del self.starts[:-KEEP_STARTS]
        self.prev_end = row.t + RELEASE_SETTLE
        self.state = "idle"
        self.forecast = None

    def _static_power(self, r: Row, bias: float) -> float:
        tau_cl = static_torques(self.gear, [r.power], [r.w_motor], [bias])[1][0]
        return float(tau_cl) * r.slip

    # -- the model ----------------------------------------------------------------------
    def _inputs(self, r: Row) -> dict[str, float]:
        inputs = {"slip_speed": r.slip, "pressure_command": max(r.p, 0.0)}
        if r.oil is not None:
            inputs["ambient_temperature"] = r.oil
        return inputs

    def _build(self, r: Row) -> CoreModel:
        inputs = {k: Signal(np.array([0.0]), np.array([v])) for k, v in self._inputs(r).items()}
        scn = Scenario(
            name="observer",
            params=self.pset.name,
            kinematics="prescribed-slip",
            clutch_control="pressure-command",
            inputs=inputs,
        )
        model = build_model(scn, self.pset, self.options.rtol)
        model.initialize(0.0)
        return model

    def _advance(self, r: Row) -> None:
        """The model from the last sample to ``r``, the inputs linear in between."""
        if self.model is None:
            self.t0 = r.t
            self.model = self._build(r)
            # the forecast's copy set up now (its C memory, about 130 kB with the HTC
            # delay's history), so that a drive's memory is whole from its first sample
            # and does not rise at its first start
            self._ahead.restore_state(self.model.save_state())
        elif self.last is not None:
            step(
                self.model,
                self._inputs(self.last),
                self._inputs(r),
                self.last.t - self.t0,
                r.t - self.t0,
                self.options.max_substep,
            )
        out = self.model.outputs()
        r.q = float(out[OUT["clutch_heat"]])
        r.temp = float(out[OUT["disc_temperature"]])
        r.p_model = float(out[OUT["clutch_power"]])
        self.last = r

    def _account(self, r: Row) -> None:
        """The current start's heat, peak and static heat after sample ``r``."""
        cur = self.current
        if cur is None or cur.held:
            return
        if math.isnan(cur.q_start):
            cur.q_start, cur.start_temperature = r.q, r.temp
        in_slip = cur.lockup is None or r.t <= cur.lockup
        if in_slip and (cur.release is None or r.t < cur.release):
            cur.heat_model = r.q - cur.q_start
            if cur.idle_bias is not None and cur.heat_static is not None:
                r.p_static = self._static_power(r, cur.idle_bias)
                prev = self._previous(r)
                if prev is not None and not math.isnan(prev.p_static) and prev.t >= cur.start:
                    cur.heat_static += 0.5 * (prev.p_static + r.p_static) * (r.t - prev.t)
        if cur.release is None or r.t <= cur.release:
            if r.temp > cur.peak_disc_temperature:
                cur.peak_disc_temperature, cur.time_of_peak = r.temp, r.t
        if self.state == "slipping" and r.t - self._forecast_at >= self.options.forecast_interval:
            self.forecast = self._run_ahead(r, cur)
            self._forecast_at = r.t

    def _previous(self, r: Row) -> Row | None:
        for k in range(len(self.recent) - 1, 0, -1):
            if self.recent[k] is r:
                return self.recent[k - 1]
        return None

    def _run_ahead(self, r: Row, cur: Start) -> Forecast:
        """A copy of the model run on: the ring on the commanded ramp to standstill, the
        pressure held (the start continuing as the controller commands it)."""
        assert self.model is not None
        o = self.options
        ahead = self._ahead
        ahead.restore_state(self.model.save_state())
        t_now = r.t - self.t0
        duration = min(r.slip / self.ramp_rate, o.forecast_horizon)
        n = max(1, math.ceil(duration / o.forecast_step))
        # the start's peak so far counts: a forecast after the peak is the peak
        peak, t_peak = cur.peak_disc_temperature, cur.time_of_peak or r.t
        limit_t = r.t if peak >= o.limit else None
        hold = self._inputs(r)
        heat = r.q
        for k in range(n):
            t1 = t_now + duration * (k + 1) / n
            mid = t_now + duration * (k + 0.5) / n
            inputs = dict(hold, slip_speed=max(r.slip - self.ramp_rate * (mid - t_now), 0.0))
            for name, value in inputs.items():
                ahead.set_input(name, value)
            ahead.advance(t1)
            out = ahead.outputs()
            temp = float(out[OUT["disc_temperature"]])
            if temp > peak:
                peak, t_peak = temp, t1 + self.t0
            if limit_t is None and temp >= o.limit:
                limit_t = t1 + self.t0
            heat = float(out[OUT["clutch_heat"]])
        lockup = r.t + duration if duration < o.forecast_horizon else None
        settled = r.slip < SETTLED * self.ring_free
        return Forecast(r.t, peak, t_peak, lockup, limit_t, heat - cur.q_start, settled)

    def _estimate(self, r: Row) -> Estimate:
        cur = self.current if self.current is not None and not self.current.held else None
        if cur is None and self.starts:
            cur = self.starts[-1]
        return Estimate(
            time=r.t,
            state="locked" if r.locked else "slipping" if self.state == "slipping" else "idle",
            disc_temperature=r.temp,
            clutch_power=r.p_model,
            clutch_heat=r.q,
            ring_speed=r.ring,
            pressure=r.p,
            input_power=r.power,
            start=cur.index if cur else None,
            start_heat=cur.heat_model if cur else None,
            start_peak=cur.peak_disc_temperature if cur else None,
            forecast=self.forecast if self.state == "slipping" else None,
            notes=list(r.notes),
        )


class TimedValues:
    """The values of the last ``window`` seconds, in a ring of fixed size (numpy): its
    memory does not grow, and does not depend on how long the service runs. At more
    than ``capacity / window`` samples a second the oldest go first (a shorter window)."""

    def __init__(self, window: float, items=(), capacity: int = 8192):
        self.window = window
        self.t = np.full(capacity, -np.inf)
        self.v = np.zeros(capacity)
        self.n = 0  # values added in all
        for t, v in items:
            self.add(t, v)

    def add(self, t: float, v: float) -> None:
        k = self.n % len(self.t)
        self.t[k], self.v[k] = t, v
        self.n += 1
        self.newest = t

    def values(self) -> np.ndarray:
        if self.n == 0:
            return self.v[:0]
        return self.v[self.t >= self.newest - self.window]

    def _kept(self) -> tuple[np.ndarray, np.ndarray]:
        """The times and values in the window, oldest first."""
        if self.n == 0:
            return self.t[:0], self.v[:0]
        k = np.argsort(self.t, kind="stable")
        keep = self.t[k] >= self.newest - self.window
        return self.t[k][keep], self.v[k][keep]

    def items(self) -> list[list[float]]:
        """(time, value) pairs, oldest first."""
        t, v = self._kept()
        return [[float(a), float(b)] for a, b in zip(t, v, strict=True)]

    def packed(self) -> dict[str, str]:
        """The values in the window for a checkpoint: their times and values, oldest
        first, each as base64 of little-endian float64. Two strings where a list per
        value would be thousands of Python objects for every drive at every checkpoint."""
        t, v = self._kept()
        return {"t": _pack(t), "v": _pack(v)}

    @classmethod
    def unpack(cls, window: float, d: dict, capacity: int = 8192) -> TimedValues:
        """The ring of a :meth:`packed` checkpoint."""
        t, v = _unpack(d["t"]), _unpack(d["v"])
        if len(t) != len(v):
            raise ValueError(f"{len(t)} times but {len(v)} values of the idle level")
        out = cls(window, capacity=capacity)
        for a, b in zip(t.tolist(), v.tolist(), strict=True):
            out.add(a, b)
        return out


def _pack(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f8").tobytes()).decode("ascii")


def _unpack(text: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text.encode("ascii"), validate=True), dtype="<f8")


def step(model: CoreModel, a: dict, b: dict, t_a: float, t_b: float, max_substep: float) -> None:
    """Advance ``model`` from ``t_a`` to ``t_b`` with inputs going linearly from ``a`` to
    ``b``: constant on sub-steps no longer than ``max_substep``, each at its mid-point
    (so the input's integral over each sub-step is the linear one's)."""
    n = max(1, math.ceil((t_b - t_a) / max_substep - 1e-9))
    for k in range(n):
        f = (k + 0.5) / n
        for name, vb in b.items():
            va = a.get(name, vb)
            model.set_input(name, va + f * (vb - va))
        model.advance(t_a + (t_b - t_a) * (k + 1) / n)
