"""Repeated starts (a duty) and the allowed starts per hour (docs/model.md, Cooling:
duty, C47-C50).

A duty is N starts of a scenario, one every ``interval`` seconds. Each start begins from
the scenario's own initial mechanical state (belt at rest, motor at speed, clutch open)
and runs for the whole interval: the start itself and then the scenario's running state
after lockup, in which the clutch is locked, carries no slip heat, and the lube pump and
the cooler keep running. Every thermal state is carried from one start into the next
(the separators, the HTC lag, the friction-disc cores, the pack oil and the sump; the
C core's ``cst_set_carry``). The physics is the C core's; this module only runs it
start after start and reads the results.

The periodic steady state (C49) is the fixed point x* = Phi(x*) of the map Phi from the
carried states at one start to those at the next, found by a chord iteration with a
forward-difference Jacobian. The allowed starts per hour (C50) are the largest number of
starts per hour whose periodic steady state keeps the separator's and the sump's peaks
within the user's limits, found by bisection.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field

import numpy as np

from ..core import CARRY_COUNT, CARRY_NAMES, CoreModel
from ..errors import CstError
from ..model import DEFAULT_RTOL
from ..model.params import ParameterSet
from ..model.result import OUTPUT_INDEX, check_finite_rows
from ..model.scenario import DutySpec, Scenario
from ..model.simulation import build_model, prepare

# forward-difference steps of the Jacobian of Phi (docs/cooling.md section 5): 0.01 K per
# temperature, 1 W/(m^2 K) for the HTC lag
JACOBIAN_STEPS = (0.01, 1.0, 0.01, 0.01, 0.01)
# the fewest starts per hour the search considers: one start in 20 h, a start from the
# idle equilibrium
MIN_STARTS_PER_HOUR = 0.05


class DutyError(CstError):
    """A duty that cannot be run as asked (an interval shorter than the start)."""


@dataclass
class StartReport:
    """One start of a duty: its peaks, heats and damage indices (SI, temperatures in
    degC, times after the start's own beginning)."""

    index: int
    start_time: float
    peak_separator_temperature: float
    time_of_peak: float
    peak_outlet_temperature: float | None
    peak_sump_temperature: float | None
    clutch_heat: float
    cooler_heat: float
    case_heat: float
    heat_stored: float
    oxidation_index: float
    time_above_limit: float
    degree_seconds_above_limit: float
    lockup_time: float | None
    heat_residual: float
    mesh_heat: float = 0.0  # J of the gearbox's mesh and bearing losses (C39)

    def as_dict(self) -> dict:
        return asdict(self)


def _number(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass
class DutyResult:
    """The starts of a duty, its time series (time from the duty's beginning) and the
    thermal states it ends in."""

    scenario: str
    parameter_set: str
    interval: float
    starts: list[StartReport]
    rows: np.ndarray | None
    carry: np.ndarray
    relative_heat_residual: float

    def column(self, name: str) -> np.ndarray:
        if self.rows is None:
            raise ValueError("this duty was run without a time series")
        return self.rows[:, OUTPUT_INDEX[name]]

    def summary(self) -> dict:
        return {
            "scenario": self.scenario,
            "parameter_set": self.parameter_set,
            "starts": len(self.starts),
            "interval": self.interval,
            "starts_per_hour": 3600.0 / self.interval,
            "relative_heat_residual": self.relative_heat_residual,
            "final_state": {n: _number(v) for n, v in zip(CARRY_NAMES, self.carry, strict=True)},
            "per_start": [s.as_dict() for s in self.starts],
        }


class DutyRunner:
    """One C model of a scenario on a set, run start after start."""

    def __init__(self, scn: Scenario, pset: ParameterSet, rtol: float = DEFAULT_RTOL):
        self.scenario = scn
        self.params = pset
        self.rtol = rtol
        self.model: CoreModel = build_model(scn, pset, rtol)

    def rest(self) -> np.ndarray:
        """The carried states of a first start (every one at its usual initial value)."""
        self.model.set_carry(None)
        self.model.initialize(0.0)
        return self.model.carry()

    def start(
        self, carry: np.ndarray | None, interval: float, dt_out: float | None = None
    ) -> tuple[np.ndarray, dict, np.ndarray | None]:
        """One start from ``carry`` over ``interval`` seconds: the carried states at its
        end, the core's summary and, with ``dt_out``, its output rows."""
        m = self.model
        m.set_carry(None if carry is None else np.where(np.isfinite(carry), carry, math.nan))
        m.initialize(0.0)
        rows = None
        if dt_out is None:
            m.advance(interval)
        else:
            rows = m.run(interval, dt_out)
            check_finite_rows(rows)
        s = m.summary()
        out = m.outputs()
        self._check_finished(s, out, interval)
        return m.carry(), s, rows

    def _check_finished(self, s: Mapping, out: np.ndarray, interval: float) -> None:
        """The start must be over by the interval's end: the clutch locked (gearbox) or no
        clutch power (a prescribed slip)."""
        locked = out[OUTPUT_INDEX["locked"]] == 1.0
        power = abs(out[OUTPUT_INDEX["clutch_power"]])
        if self.scenario.kinematics == "gearbox" and not locked:
            raise DutyError(
                f"the start of {self.scenario.name} has not locked the clutch within the "
                f"interval of {interval:g} s: give a longer interval"
            )
        if self.scenario.kinematics != "gearbox" and power > 0.0:
            raise DutyError(
                f"the clutch of {self.scenario.name} still slips at the end of the interval "
                f"({interval:g} s): a duty's start must end within it"
            )

    def period(self, carry: np.ndarray, interval: float) -> np.ndarray:
        """Phi: the carried states one start after ``carry`` (C48)."""
        return self.start(carry, interval)[0]

    def report(self, index: int, t0: float, s: Mapping) -> StartReport:
        gone = s["cooler_heat"] + s["case_heat"] + s["reservoir_heat"]
        mesh = s["mesh_heat"]
        resid = s["clutch_heat"] - s["stored_heat"] - gone + mesh
        return StartReport(
            index=index,
            start_time=t0,
            peak_separator_temperature=s["peak_disc_temperature"],
            time_of_peak=s["time_of_peak"],
            peak_outlet_temperature=_number(s["peak_outlet_temperature"]),
            peak_sump_temperature=_number(s["peak_sump_temperature"]),
            clutch_heat=s["clutch_heat"],
            cooler_heat=s["cooler_heat"],
            case_heat=s["case_heat"],
            heat_stored=s["stored_heat"],
            oxidation_index=s["oxidation_index"],
            time_above_limit=s["time_above_limit"],
            degree_seconds_above_limit=s["degree_seconds_above_limit"],
            lockup_time=_number(s["lockup_time"]),
            heat_residual=resid,
            mesh_heat=mesh,
        )

    def duty(
        self,
        starts: int,
        interval: float,
        carry: np.ndarray | None = None,
        dt_out: float | None = None,
    ) -> DutyResult:
        """``starts`` starts one every ``interval`` seconds from ``carry`` (default: a
        first start, every state at its usual initial value) (C47)."""
        if starts < 1:
            raise DutyError(f"a duty needs at least one start (got {starts})")
        reports, pieces = [], []
        x = carry
        q_total = resid_total = 0.0
        for k in range(starts):
            x, s, rows = self.start(x, interval, dt_out)
            rep = self.report(k + 1, k * interval, s)
            reports.append(rep)
            q_total += abs(rep.clutch_heat) + rep.mesh_heat
            resid_total += rep.heat_residual
            if rows is not None:
                rows = rows.copy()
                rows[:, OUTPUT_INDEX["time"]] += k * interval
                # a start's last row is the next start's first time: keep the next one's
                pieces.append(rows if k == starts - 1 else rows[:-1])
        return DutyResult(
            scenario=self.scenario.name,
            parameter_set=self.params.name,
            interval=interval,
            starts=reports,
            rows=np.vstack(pieces) if pieces else None,
            carry=np.asarray(x),
            relative_heat_residual=resid_total / max(q_total, 1e-300),
        )


@dataclass
class PeriodicState:
    """The periodic steady state of starts every ``interval`` seconds (C49)."""

    interval: float
    carry: np.ndarray
    report: StartReport
    residual: float  # max |Phi(x) - x| over the carried temperatures [K] and the HTC
    periods: int  # periods run to find it
    jacobian: np.ndarray | None = None  # of Phi over the carried states present


def periodic_steady_state(
    runner: DutyRunner,
    interval: float,
    x0: np.ndarray | None = None,
    tol: float = 1e-4,
    max_iter: int = 12,
    jac0: np.ndarray | None = None,
) -> PeriodicState:
    """The fixed point x* = Phi(x*) by a chord iteration (docs/cooling.md section 5): one
    period from ``x0`` (default: a first start), a forward-difference Jacobian of Phi,
    x <- x + (I - J)^-1 (Phi(x) - x); the Jacobian is recomputed when an iteration does
    not shrink the residual tenfold, and the iteration stops at ``tol`` or when the
    residual stops falling (the integration's noise floor); plain iteration if the
    chord diverges. ``jac0``, a Jacobian of a nearby interval, saves computing one (Phi
    is close to affine: its only nonlinearity is the oil's properties')."""
    periods = 0

    def phi(x: np.ndarray) -> np.ndarray:
        nonlocal periods
        periods += 1
        return runner.period(x, interval)

    x = phi(runner.rest() if x0 is None else np.asarray(x0, dtype=float))
    active = np.isfinite(x)
    idx = np.flatnonzero(active)
    steps = np.asarray(JACOBIAN_STEPS)[idx]

    def jacobian(x: np.ndarray, fx: np.ndarray) -> np.ndarray:
        jac = np.empty((idx.size, idx.size))
        for j, (i, h) in enumerate(zip(idx, steps, strict=True)):
            xp = x.copy()
            xp[i] += h
            jac[:, j] = (phi(xp)[idx] - fx[idx]) / h
        return jac

    fx = phi(x)
    r = fx[idx] - x[idx]
    fresh = jac0 is None or jac0.shape != (idx.size, idx.size)
    jac = jacobian(x, fx) if fresh else np.array(jac0)
    eye = np.eye(idx.size)
    for _ in range(max_iter):
        if np.max(np.abs(r)) < tol:
            break
        try:
            dx = np.linalg.solve(eye - jac, r)
        except np.linalg.LinAlgError:
            dx = r  # plain iteration
        xn = x.copy()
        xn[idx] += dx
        fn = phi(xn)
        rn = fn[idx] - xn[idx]
        if np.max(np.abs(rn)) >= np.max(np.abs(r)):
            # no progress: the noise floor, or a chord that diverges; take one plain step
            # and stop if that does not help either
            xp, fp = fx, phi(fx)
            rp = fp[idx] - xp[idx]
            if np.max(np.abs(rp)) >= np.max(np.abs(r)):
                break
            xn, fn, rn = xp, fp, rp
        elif np.max(np.abs(rn)) > 0.1 * np.max(np.abs(r)):
            jac = jacobian(xn, fn)
        x, fx, r = xn, fn, rn
    _, s, _ = runner.start(x, interval)
    periods += 1
    return PeriodicState(
        interval=interval,
        carry=x,
        report=runner.report(1, 0.0, s),
        residual=float(np.max(np.abs(r))),
        periods=periods,
        jacobian=jac,
    )


@dataclass
class AllowedStarts:
    """The allowed starts per hour (C50) and how they were found."""

    starts_per_hour: float  # the largest real rate within the limits
    whole_starts: int  # floor of it: the allowed whole starts per hour
    # "separator", "sump", "the start's duration", or when no rate is allowed the one
    # that binds "even at 0.05 starts per hour"
    binding: str
    separator_limit: float
    sump_limit: float
    state: PeriodicState | None  # the periodic state at starts_per_hour
    at_whole: PeriodicState | None  # and at whole_starts
    evaluations: list[tuple[float, float, float | None]] = field(default_factory=list)

    def as_dict(self) -> dict:
        def st(p: PeriodicState | None) -> dict | None:
            if p is None:
                return None
            return {
                "interval": p.interval,
                "starts_per_hour": 3600.0 / p.interval,
                "residual": p.residual,
                "periods": p.periods,
                **p.report.as_dict(),
            }

        return {
            "starts_per_hour": self.starts_per_hour,
            "whole_starts_per_hour": self.whole_starts,
            "binding_limit": self.binding,
            "separator_limit": self.separator_limit,
            "sump_limit": self.sump_limit,
            "periodic_state": st(self.state),
            "periodic_state_at_whole_starts": st(self.at_whole),
            "search": [
                {"starts_per_hour": n, "peak_separator_temperature": t, "peak_sump_temperature": s}
                for n, t, s in self.evaluations
            ],
        }


def allowed_starts_per_hour(
    runner: DutyRunner,
    separator_limit: float = 150.0,
    sump_limit: float = 80.0,
    n_tol: float = 0.01,
    progress: Callable[[float, float], None] | None = None,
) -> AllowedStarts:
    """Bisection on the starts per hour N in (0.05, 3600/t_start] of the margin
    max(peak_SD - separator_limit, peak_s - sump_limit) of the periodic steady state of
    starts every 3600/N s (C50), until the bracket is below ``n_tol``.

    t_start is the first start's duration (its lockup time, or the time of its last
    clutch power with a prescribed slip), rounded up to the next 0.1 s and 0.1 s more so
    that every interval ends with the start over. The lower end, one start in 20 h, is
    judged by its own periodic state too: the running between starts holds the oil above
    its initial temperature when the gearbox has losses (gearbox.mesh_loss), so that a
    first start from cold would be too kind. When even that rate breaks a limit, none
    is allowed. Each fixed point starts from the nearest rate's state and Jacobian."""
    _, s0, rows0 = runner.start(runner.rest(), _first_interval(runner), dt_out=0.1)
    t_start = math.ceil(_start_duration(runner, s0, rows0) / 0.1 - 1e-9) * 0.1 + 0.1
    n_hi = 3600.0 / t_start
    n_lo = MIN_STARTS_PER_HOUR
    states: dict[float, PeriodicState] = {}
    evaluations: list[tuple[float, float, float | None]] = []

    def fixed_point(n: float) -> PeriodicState:
        if not states:
            return periodic_steady_state(runner, 3600.0 / n)
        near = states[min(states, key=lambda k: abs(k - n))]
        return periodic_steady_state(runner, 3600.0 / n, near.carry, jac0=near.jacobian)

    def judge(n: float, rep: StartReport) -> tuple[float, str]:
        sd, sp = rep.peak_separator_temperature, rep.peak_sump_temperature
        evaluations.append((n, sd, sp))
        if progress:
            progress(n, sd)
        m_sd = sd - separator_limit
        m_s = -math.inf if sp is None else sp - sump_limit
        return max(m_sd, m_s), ("separator" if m_sd >= m_s else "sump")

    def margin(n: float) -> tuple[float, str]:
        ps = fixed_point(n)
        states[n] = ps
        return judge(n, ps.report)

    def result(n: float, binding: str) -> AllowedStarts:
        whole = int(math.floor(n + 1e-9))
        at_whole = None
        if whole >= 1:
            at_whole = states.get(float(whole)) or fixed_point(float(whole))
        return AllowedStarts(
            starts_per_hour=n,
            whole_starts=whole,
            binding=binding,
            separator_limit=separator_limit,
            sump_limit=sump_limit,
            state=states.get(n),
            at_whole=at_whole,
            evaluations=evaluations,
        )

    m_lo, b_lo = margin(n_lo)
    if m_lo > 0.0:
        return result(0.0, f"{b_lo}, even at {n_lo:g} starts per hour")
    m_hi, binding = margin(n_hi)
    if m_hi <= 0.0:
        return result(n_hi, "the start's duration")
    while n_hi - n_lo > n_tol:
        mid = 0.5 * (n_lo + n_hi)
        m_mid, b_mid = margin(mid)
        if m_mid <= 0.0:
            n_lo = mid
        else:
            n_hi, binding = mid, b_mid
    return result(n_lo, binding)


def _first_interval(runner: DutyRunner) -> float:
    return float(runner.scenario.duration)


def _start_duration(runner: DutyRunner, s: Mapping, rows: np.ndarray | None) -> float:
    """How long a start lasts: its lockup time, or the time of its last clutch power."""
    lock = s["lockup_time"]
    if math.isfinite(lock):
        return float(lock)
    assert rows is not None
    p = np.abs(rows[:, OUTPUT_INDEX["clutch_power"]])
    t = rows[:, OUTPUT_INDEX["time"]]
    busy = np.flatnonzero(p > 0.0)
    if busy.size == 0:
        raise DutyError(f"{runner.scenario.name} has no clutch power: nothing to repeat")
    return float(t[min(busy[-1] + 1, t.size - 1)])


def plot_duty(
    result: DutyResult,
    params: ParameterSet,
    path=None,
    *,
    separator_limit: float | None = None,
    sump_limit: float | None = None,
    overrides: Mapping[str, object] | None = None,
):
    """The temperatures over the sequence of starts (separator, friction-disc cores, pack
    outlet, sump) with the limits, and each start's peak separator temperature."""
    from ..model.figures import SMALL, TITLE_SIZE, plt, provenance

    t = result.column("time") / 60.0
    fig, (ax, ax2) = plt.subplots(
        2, 1, figsize=(9, 7), layout="constrained", height_ratios=(3, 1.4)
    )
    n = len(result.starts)
    last = result.starts[-1]
    fig.suptitle(
        f"{provenance(f'duty of {result.scenario}', params, overrides)}\n"
        f"{n} starts every {result.interval:g} s ({3600.0 / result.interval:.3g} per hour): "
        f"last start peaks at {last.peak_separator_temperature:.1f} °C",
        fontsize=TITLE_SIZE,
    )
    ax.plot(t, result.column("disc_temperature"), color="C3", lw=0.9, label="separators")
    if params.display("thermal.pack_model") == "three-node":
        ax.plot(
            t, result.column("disc_core_temperature"), color="C1", lw=0.9, label="friction discs"
        )
    ax.plot(t, result.column("oil_outlet_temperature"), color="C0", lw=0.9, label="pack outlet")
    ax.plot(t, result.column("sump_temperature"), color="C2", lw=1.2, label="sump")
    if separator_limit is not None:
        ax.axhline(separator_limit, color="C3", ls="--", lw=0.8, label="separator limit")
    if sump_limit is not None:
        ax.axhline(sump_limit, color="C2", ls="--", lw=0.8, label="sump limit")
    ax.set_ylabel("temperature [°C]")
    ax.set_xlabel("time [min]")
    ax.legend(fontsize=SMALL, loc="upper left", ncols=2)
    ax.grid(alpha=0.3)
    k = [s.index for s in result.starts]
    ax2.plot(
        k,
        [s.peak_separator_temperature for s in result.starts],
        "o-",
        color="C3",
        ms=4,
        label="separator peak",
    )
    sumps = [s.peak_sump_temperature for s in result.starts]
    if all(v is not None for v in sumps):
        ax2.plot(k, sumps, "s-", color="C2", ms=4, label="sump peak")
    ax2.set_xlabel("start [-]")
    ax2.set_ylabel("peak [°C]")
    ax2.set_xticks(k)
    ax2.legend(fontsize=SMALL, loc="lower right")
    ax2.grid(alpha=0.3)
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig


def prepare_duty(
    scenario,
    params=None,
    overrides: Mapping[str, object] | None = None,
    rtol: float = DEFAULT_RTOL,
    origin: str = "override",
) -> tuple[DutyRunner, DutySpec]:
    """The runner of a scenario's duty and its ``[duty]`` settings (defaults without)."""
    scn, pset = prepare(scenario, params, overrides, origin)
    return DutyRunner(scn, pset, rtol), scn.duty or DutySpec()


__all__ = [
    "CARRY_COUNT",
    "AllowedStarts",
    "DutyError",
    "DutyResult",
    "DutyRunner",
    "PeriodicState",
    "StartReport",
    "allowed_starts_per_hour",
    "periodic_steady_state",
    "plot_duty",
    "prepare_duty",
]
