"""Identification of uncertain parameters from a plant log (thesis 7.1.2 and beyond).

- :func:`fit_spring_onset`: the thesis's fit of the return spring force, which moves
  the onset of the modelled clutch power onto the onset of the rise in measured
  input power.
- :func:`fit`: bounded nonlinear least squares of any chosen parameters over the
  whole log or chosen engagements. The residuals are the modelled clutch torque
  (pressure model, Eq. 4.4) minus the clutch torque derived from the measured input
  power (Eqs. 7.3 and 3.8), in the slipping part of each engagement. Each estimate
  comes with a 95 % confidence interval from the Jacobian at the optimum and the
  residual variance, t-distributed; with the correlation matrix.

A fit that did not converge, or whose parameters the data cannot tell apart
(singular or nearly singular Jacobian, correlations beyond 0.999), is refused with
a message saying so, not reported.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import optimize, stats

from ..core import PARAMETERS
from ..errors import CstError
from ..files import RunOutput
from ..model.params import ParameterSet
from ..model.simulation import build_model, prepare, sample_outputs
from ..text import frame_markdown, suggest
from .replay import ReplayResult

ALIASES = {
    "F_spring": "clutch.return_spring_force",
    "C1": "clutch.friction_slope",
    "C2": "clutch.friction_offset",
    "htc_scale": "thermal.htc_scale",
    "gamma": "clutch.slip_smoothing",
    "A_piston": "clutch.piston_area",
    "beta_v": "clutch.viscous_drag",
}


class FitError(CstError, RuntimeError):
    """A fit that cannot be reported: not converged, or not identifiable."""


def resolve_names(names) -> list[str]:
    """Dotted names of the parameters to fit: a list of names or aliases (:data:`ALIASES`),
    or one string of them separated by commas ("F_spring,C2")."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    elif not all(isinstance(n, str) for n in names):
        raise TypeError("the free parameters must be names (strings), e.g. ['F_spring', 'C2']")
    out, problems = [], []
    for n in names:
        full = ALIASES.get(n, n)
        if full not in PARAMETERS:
            problems.append(
                f"free parameter {n!r}: not a parameter or alias"
                f"{suggest(n, [*ALIASES, *PARAMETERS])}"
            )
        elif PARAMETERS[full].check >= 100:
            problems.append(f"free parameter {n!r}: an enumerated parameter cannot be fitted")
        else:
            out.append(full)
    if problems:
        raise CstError("\n".join(problems))
    if not out:
        raise CstError("no free parameter given")
    if len(set(out)) != len(out):
        raise CstError("the free parameters name one parameter twice")
    return out


def _by_name(what: str, given, names: list[str]) -> dict:
    """``given`` (bounds or start values) keyed by dotted name; aliases resolved, and a
    key that is not one of the free ``names`` refused."""
    if given is not None and not isinstance(given, Mapping):
        raise TypeError(f"{what} must be a mapping {{name: value}}, not {type(given).__name__}")
    out, problems = {}, []
    for key, value in (given or {}).items():
        full = ALIASES.get(key, key)
        if full not in PARAMETERS:
            problems.append(
                f"{what} {key!r}: not a parameter or alias{suggest(key, [*ALIASES, *PARAMETERS])}"
            )
        elif full not in names:
            problems.append(f"{what} {key!r}: not one of the free parameters ({', '.join(names)})")
        elif full in out:
            problems.append(f"{what}: {full} given twice")
        else:
            out[full] = value
    if problems:
        raise CstError("\n".join(problems))
    return out


def nominal_value(pset: ParameterSet, name: str) -> float:
    from .study import model_value

    return float(model_value(name, pset.resolved()))


class ModelRuns:
    """The replay's clutch model, built once, run again with other values of parameters.

    A fit runs the model tens of times with only its free parameters changed, so the C
    model is set up once (:func:`~cstsim.simulation.build_model`, as the replay's own run
    was) and each evaluation sets the values, initialises and runs; the core checks the
    values when it initialises. The solver tolerance is the replay's: a fit compares with
    the model the replay ran, and at the replay's values gives back its ``model_*``
    columns (which :func:`onset_times` uses for the measured side)."""

    def __init__(self, rep: ReplayResult, until: float | None = None):
        # the scenario and the set as the replay's run had them (the scenario's overrides
        # applied to the set), checked by that run already
        self.scenario, pset = prepare(rep.scenario, rep.params, None, allow_implausible=True)
        self.model = build_model(self.scenario, pset, rep.rtol)
        t = rep.column("time")
        self.t_rel = t - t[0]
        # the log's time up to which the samples are needed (None: all): the runs stop
        # there, the same numbers up to it (sample_outputs), NaN after it
        self.until = None if until is None else until - t[0]

    def run(self, values: Mapping[str, float], *columns: str) -> list[np.ndarray]:
        """``columns`` of the model's outputs at the log's samples, with ``values`` set
        (the run sampled in pieces: a long log's run holds a piece of its rows at a time)."""
        for name, value in values.items():
            self.model.set_param(name, value)
        t_end, dt = float(self.scenario.duration), float(self.scenario.output_interval)
        return sample_outputs(self.model, t_end, dt, self.t_rel, columns, self.until)


def model_torque(
    rep: ReplayResult, values: dict[str, float], runs: ModelRuns | None = None
) -> np.ndarray:
    """Modelled clutch torque at the log's samples, with ``values`` in place."""
    return (runs or ModelRuns(rep)).run(values, "tau_clutch")[0]


def slip_samples(rep: ReplayResult, engagements=None) -> np.ndarray:
    """Boolean mask of the slipping samples of the chosen engagements (1-based)."""
    t = rep.column("time")
    mask = np.zeros(len(t), bool)
    chosen = (
        rep.engagements
        if not engagements
        else [e for e in rep.engagements if e["index"] in set(engagements)]
    )
    if engagements and len(chosen) != len(set(engagements)):
        have = [e["index"] for e in rep.engagements]
        raise CstError(f"engagements {list(engagements)}: the log has engagements {have}")
    for e in chosen:
        mask |= (t >= e["start"]) & (t <= e["end"])
    return mask


@dataclass
class FitResult:
    names: list[str]
    estimates: np.ndarray
    stderr: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    start: np.ndarray
    bounds: tuple[np.ndarray, np.ndarray]
    correlation: pd.DataFrame
    residuals: pd.DataFrame
    sigma: float
    dof: int
    nfev: int
    message: str
    wall_time: float
    notes: list[str] = field(default_factory=list)
    at_bound: list[bool] = field(default_factory=list)  # per parameter: estimate on a bound

    def table(self) -> pd.DataFrame:
        return pd.DataFrame(
            {
                "parameter": self.names,
                "unit": [PARAMETERS[n].unit for n in self.names],
                "start": self.start,
                "estimate": self.estimates,
                "std_error": self.stderr,
                "ci95_low": self.ci_low,
                "ci95_high": self.ci_high,
                "at_bound": self.at_bound or [False] * len(self.names),
            }
        )

    def values(self) -> dict[str, float]:
        return dict(zip(self.names, (float(v) for v in self.estimates), strict=True))


def fit(
    rep: ReplayResult,
    free,
    *,
    engagements=None,
    bounds=None,
    start: dict[str, float] | None = None,
    residual: str = "dynamic",
) -> FitResult:
    """Least-squares estimates of the ``free`` parameters from a replayed log.

    ``free``: names or aliases (:data:`ALIASES`), a list or one comma-separated
    string. ``bounds`` ({name: (low, high)}, None for no limit) and ``start``
    ({name: value}) take the same names, SI values; parameters without one get
    :func:`default_bounds` and their value in the replay's parameter set.

    The stages: the problem (start, bounds, target samples), the least-squares solve,
    the covariance with its identifiability checks, and the result with 95 % intervals."""
    t0 = time.perf_counter()
    prob = _problem(rep, free, engagements, bounds, start, residual)
    sol = _solve(rep, prob)
    cov, corr = _covariance(prob, sol)
    return _result(rep, prob, sol, cov, corr, time.perf_counter() - t0)


@dataclass
class _Problem:
    """A fit's unknowns, bounds, scaling and target samples."""

    names: list[str]
    x0: np.ndarray
    scale: np.ndarray  # each unknown is solved for as x / scale
    lo: np.ndarray
    hi: np.ndarray
    mask: np.ndarray  # the signal rows that are slip samples of the chosen engagements
    target: np.ndarray  # the measured clutch torque there, finite [N m]
    ok: np.ndarray  # which of the masked samples are finite
    tscale: float  # residuals are solved for in units of the largest target


def _problem(rep, free, engagements, bounds, start, residual) -> _Problem:
    names = resolve_names(free)
    start = _by_name("start", start, names)
    bounds = _by_name("bounds", bounds, names)
    x0 = np.array([float(start.get(n, nominal_value(rep.params, n))) for n in names])
    scale = np.where(np.abs(x0) > 0, np.abs(x0), 1.0)
    lo, hi = _bounds(names, x0, bounds)
    outside = [
        f"{n} = {v:g} not in [{a:g}, {b:g}]"
        for n, v, a, b in zip(names, x0, lo, hi, strict=True)
        if not a <= v <= b
    ]
    if outside:
        raise CstError(f"the start values lie outside the bounds: {'; '.join(outside)}")
    mask = slip_samples(rep, engagements)
    col = "tau_clutch_dynamic" if residual == "dynamic" else "tau_clutch_static"
    target = rep.column(col)[mask]
    ok = np.isfinite(target)
    if ok.sum() <= len(names):
        raise FitError(f"only {int(ok.sum())} usable samples for {len(names)} parameters")
    tscale = float(np.max(np.abs(target[ok]))) or 1.0
    return _Problem(names, x0, scale, lo, hi, mask, target[ok], ok, tscale)


def _solve(rep: ReplayResult, prob: _Problem):
    # the model runs as far as the last sample fitted: a fit of a long log's first
    # engagements does not run through the rest of it each time
    runs = ModelRuns(rep, until=float(rep.column("time")[np.flatnonzero(prob.mask)[-1]]))

    def resid(u):
        values = dict(zip(prob.names, u * prob.scale, strict=True))
        tau = model_torque(rep, values, runs)[prob.mask][prob.ok]
        return (tau - prob.target) / prob.tscale

    try:
        sol = optimize.least_squares(
            resid,
            prob.x0 / prob.scale,
            bounds=(prob.lo / prob.scale, prob.hi / prob.scale),
            diff_step=1e-5,
            x_scale=1.0,
            xtol=1e-10,
            ftol=1e-10,
            gtol=1e-10,
            max_nfev=200 * (len(prob.names) + 1),
        )
    except CstError as exc:
        raise FitError(f"the model failed during the fit: {exc}") from None
    if not sol.success or sol.status <= 0:
        raise FitError(f"the fit did not converge: {sol.message}")
    return sol


def _covariance(prob: _Problem, sol) -> tuple[np.ndarray, np.ndarray]:
    """The estimates' covariance s^2 (J^T J)^-1 and correlation; refuses a singular or
    degenerate problem, naming what cannot be identified."""
    names = prob.names
    dof = len(sol.fun) - len(names)
    s2 = float(np.sum(sol.fun**2)) / dof
    jac = sol.jac
    jtj = jac.T @ jac
    if not np.all(np.isfinite(jtj)):
        raise FitError("the model gave non-finite sensitivities at the optimum")
    sv = np.linalg.svd(jac, compute_uv=False)
    if sv[-1] <= 1e-10 * sv[0] or sv[0] == 0:
        cond = sv[0] / sv[-1] if sv[-1] > 0 else math.inf
        # a parameter whose column is (next to) zero does not change the residual at all
        norms = np.linalg.norm(jac, axis=0)
        inert = [
            n for n, c in zip(names, norms, strict=True) if c <= 1e-10 * max(norms.max(), 1e-300)
        ]
        what = (
            f"{', '.join(inert)} {'has' if len(inert) == 1 else 'have'} no effect on the residual "
            "(the modelled clutch torque)"
            if inert
            else "a combination of the parameters has no effect on the residual"
        )
        raise FitError(
            "the parameters are not identifiable from this log: the Jacobian is singular "
            f"(condition number {cond:.2g}): {what}; free fewer parameters or use "
            "engagements that excite them"
        )
    cov_u = s2 * np.linalg.inv(jtj)
    # residual scaling cancels in s2 (J^T J)^-1; only the parameter scaling remains
    cov = cov_u * np.outer(prob.scale, prob.scale)
    se = np.sqrt(np.diag(cov))
    corr = cov / np.outer(se, se)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            if abs(corr[i, j]) > 0.999:
                raise FitError(
                    f"{names[i]} and {names[j]} cannot be told apart by this log "
                    f"(correlation {corr[i, j]:.4f}); fix one of them"
                )
    return cov, corr


def _result(rep, prob: _Problem, sol, cov, corr, wall_time: float) -> FitResult:
    names = prob.names
    dof = len(sol.fun) - len(names)
    s2 = float(np.sum(sol.fun**2)) / dof
    se = np.sqrt(np.diag(cov))
    q = stats.t.ppf(0.975, dof)
    x = sol.x * prob.scale
    # on a bound: within 1e-6 of the parameter's scale (a bound at 0 included)
    on_bound = [
        bool(abs(v - a) <= 1e-6 * sc or abs(v - b) <= 1e-6 * sc)
        for v, a, b, sc in zip(x, prob.lo, prob.hi, prob.scale, strict=True)
    ]
    at_bound = [n for n, flag in zip(names, on_bound, strict=True) if flag]
    notes = []
    if at_bound:
        notes.append(
            f"at a bound: {', '.join(at_bound)}; "
            f"{'its interval is' if len(at_bound) == 1 else 'their intervals are'} not meaningful"
        )
    t = rep.column("time")[prob.mask][prob.ok]
    res_df = pd.DataFrame(
        {
            "time": t,
            "residual_torque": sol.fun * prob.tscale,
            "model_torque": sol.fun * prob.tscale + prob.target,
            "target_torque": prob.target,
        }
    )
    return FitResult(
        names,
        x,
        se,
        x - q * se,
        x + q * se,
        prob.x0,
        (prob.lo, prob.hi),
        pd.DataFrame(corr, index=names, columns=names),
        res_df,
        math.sqrt(s2) * prob.tscale,
        dof,
        int(sol.nfev),
        str(sol.message),
        wall_time,
        notes,
        on_bound,
    )


DEFAULT_BOUNDS = {
    "clutch.return_spring_force": (0.0, None),
    "clutch.friction_offset": (1e-3, 1.0),
    "thermal.htc_scale": (0.05, 20.0),
}
TEMPERATURE_WINDOW = 50.0  # K either side of the start value: default bounds of a temperature


def default_bounds(name: str, start: float) -> tuple[float, float]:
    """The bounds of a free parameter without given ones, around its start value."""
    if name in DEFAULT_BOUNDS:
        a, b = DEFAULT_BOUNDS[name]
        return (a if a is not None else -np.inf, b if b is not None else max(10 * abs(start), 1.0))
    if PARAMETERS[name].unit == "degC":
        # a fixed window: a share of the value in degC would depend on where 0 degC is
        return (max(start - TEMPERATURE_WINDOW, -273.15), start + TEMPERATURE_WINDOW)
    return (start - 0.9 * abs(start), start + 0.9 * abs(start)) if start != 0 else (-1.0, 1.0)


def _bounds(names, x0, user):
    lo, hi = [], []
    for n, v in zip(names, x0, strict=True):
        a, b = default_bounds(n, v)
        if user and n in user:
            try:
                a, b = user[n]
            except (TypeError, ValueError):
                raise CstError(f"bounds {n}: expected (low, high), got {user[n]!r}") from None
            a = -np.inf if a is None else a
            b = np.inf if b is None else b
            if not a < b:
                raise CstError(f"bounds {n}: low {a} is not below high {b}")
        lo.append(a)
        hi.append(b)
    return np.array(lo, float), np.array(hi, float)


# ---- thesis 7.1.2: F_spring from the onset of power ---------------------------------------


def onset_times(
    rep: ReplayResult, values: dict[str, float] | None = None, runs: ModelRuns | None = None
) -> list[tuple]:
    """Per engagement: (onset of measured-power clutch estimate, onset of model power)."""
    p_model = _model_power(rep, values, runs)
    return [_onsets(rep, k, p_model) for k in range(len(rep.engagements))]


def _model_power(rep: ReplayResult, values, runs: ModelRuns | None) -> np.ndarray:
    """The modelled clutch power at the log's samples: the replay's, or with ``values``."""
    if not values:
        return rep.column("model_clutch_power")
    return (runs or ModelRuns(rep)).run(values, "clutch_power")[0]


def _onsets(rep: ReplayResult, k: int, p_model: np.ndarray | None) -> tuple[float, float]:
    """(measured onset, model onset) of engagement ``k`` (0-based); the model's is inf
    when ``p_model`` is None."""
    e = rep.engagements[k]
    t = rep.column("time")
    sel = (t >= e["start"]) & (t <= e["end"])
    tt, pm = t[sel], rep.column("clutch_power_static")[sel]
    # one absolute threshold for both: a tenth of the way from the idle drag to the
    # peak of the power derived from the measurements
    thr = pm[0] + 0.1 * (np.max(pm) - pm[0])
    model = _first_above(tt, p_model[sel], thr) if p_model is not None else math.inf
    return _first_above(tt, pm, thr), model


def _first_above(t, p, thr) -> float:
    """First crossing of thr, interpolated between the samples around it."""
    i = np.flatnonzero(p > thr)
    if not len(i):
        return math.inf
    k = int(i[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (thr - p[k - 1]) / (p[k] - p[k - 1]) * (t[k] - t[k - 1]))


def fit_spring_onset(rep: ReplayResult, engagement: int = 1) -> dict:
    """The return spring force that puts the modelled power onset on the measured one."""
    name = "clutch.return_spring_force"
    k = engagement - 1
    if not 0 <= k < len(rep.engagements):
        raise CstError(f"engagement {engagement}: the log has {len(rep.engagements)}")
    values = rep.params.resolved()
    p_max = float(np.max(rep.column("measured_clutch_pressure")))
    upper = 0.95 * values["clutch.piston_area"] * p_max
    runs = ModelRuns(rep, until=rep.engagements[k]["end"])  # its onset is in the engagement
    meas = _onsets(rep, k, None)[0]  # the measured onset does not depend on the spring
    onsets: dict[float, float] = {}  # model onset per spring force tried

    def gap(f):
        if f not in onsets:
            p_model = runs.run({name: f}, "clutch_power")[0]
            onsets[f] = _onsets(rep, k, p_model)[1]
        return onsets[f] - meas

    lo_gap, hi_gap = gap(0.0), gap(upper)
    if not lo_gap < 0 < hi_gap:
        raise FitError(
            "no return spring force between 0 and the largest piston force moves "
            "the modelled onset onto the measured one"
        )
    f = optimize.brentq(gap, 0.0, upper, xtol=0.1)
    model = onsets[f] if f in onsets else gap(f) + meas  # brentq returns a point it tried
    return {
        "parameter": name,
        "estimate": f,
        "onset_measured": meas,
        "onset_model": model,
        "engagement": engagement,
    }


# ---- output -----------------------------------------------------------------------------


def fitted_toml(rep: ReplayResult, values: dict[str, float], fitted: FitResult | None) -> str:
    """A parameter file: the replay's set with the fitted values, for cstsim run --params.

    Its base is the replay's set by built-in name or absolute path, so that the file
    loads from any directory."""
    log_source = rep.log.source
    base = rep.params.ref or rep.params.name  # a set made in Python has no file
    lines = [
        f"# Parameters fitted by cstsim fit on {log_source}.",
        "# Pass this file to cstsim run --params, or use it as a base of your own.",
        "",
        "[set]",
        f'name = "{rep.params.name}-fitted"',
        f"base = {json.dumps(base)}",
        f'description = "{rep.params.name} with values fitted to {Path(log_source).name}"',
    ]
    by_section: dict[str, list[str]] = {}
    for i, (name, v) in enumerate(values.items()):
        section, key = name.split(".", 1)
        unit = PARAMETERS[name].unit
        text = f'"{v:.8g} {unit}"' if unit else f"{v:.8g}"
        comment = ""
        if fitted is not None:
            comment = (
                f"  # 95 % interval {fitted.ci_low[i]:.6g} .. {fitted.ci_high[i]:.6g}"
                f" {unit}".rstrip()
            )
            if fitted.at_bound and fitted.at_bound[i]:
                comment += "; at a bound of the fit: the interval is not meaningful"
        by_section.setdefault(section, []).append(f"{key} = {text}{comment}")
    for section, body in by_section.items():
        lines += ["", f"[{section}]", *body]
    return "\n".join(lines) + "\n"


# engagements the residuals figure shows, a column each (a long log's fit has hundreds:
# as many columns took the figure most of an hour to lay out)
RESIDUAL_COLUMNS = 6


def residuals_figure(rep: ReplayResult, fitted: FitResult):
    """The fitted model against the clutch torque from the input power, and the residuals,
    one column per fitted engagement (its slipping samples; the first
    :data:`RESIDUAL_COLUMNS` of them), with the estimates and their 95 % intervals, in
    their units, in the title."""
    from ..model.figures import SMALL, TITLE_SIZE, plt, provenance, quantity, set_overrides

    r = fitted.residuals
    t = r["time"].to_numpy()
    fitted_engagements = [e for e in rep.engagements if np.any((t >= e["start"]) & (t <= e["end"]))]
    shown = fitted_engagements[:RESIDUAL_COLUMNS]
    fig, axes = plt.subplots(
        2,
        len(shown),
        figsize=(9, 6),
        squeeze=False,
        sharex="col",
        sharey="row",
        layout="constrained",
    )
    for k, e in enumerate(shown):
        sel = (t >= e["start"]) & (t <= e["end"])
        a1, a2 = axes[0][k], axes[1][k]
        a1.plot(
            t[sel],
            r["target_torque"].to_numpy()[sel] / 1e3,
            "o",
            ms=3.5,
            mfc="none",
            mew=0.8,
            label="from input power (measured)",
        )
        a1.plot(
            t[sel],
            r["model_torque"].to_numpy()[sel] / 1e3,
            ".-",
            ms=3,
            lw=0.9,
            label="fitted model",
        )
        res = r["residual_torque"].to_numpy()[sel] / 1e3
        a2.plot(t[sel], res, "o", ms=3.5, color="C3")
        a2.axhline(0, color="k", lw=0.8)
        rms = float(np.sqrt(np.mean(res**2))) if len(res) else float("nan")
        a1.set_title(f"engagement {e['index']} ({e['start']:.0f} to {e['end']:.0f} s)", fontsize=8)
        a2.set_title(f"RMS {rms:.3g} kN m over {int(sel.sum())} samples", fontsize=8)
        a2.set_xlabel("time [s]")
        for a in (a1, a2):
            a.grid(alpha=0.3)
    axes[0][0].set_ylabel("clutch torque [kN m]")
    axes[1][0].set_ylabel("residual, model − measured [kN m]")
    axes[0][0].legend(fontsize=SMALL, loc="lower right")
    parts = [
        f"{n.split('.')[-1]} = {quantity(v, PARAMETERS[n].unit)} "
        f"({quantity(lo, PARAMETERS[n].unit)} to {quantity(hi, PARAMETERS[n].unit)})"
        for n, v, lo, hi in zip(
            fitted.names, fitted.estimates, fitted.ci_low, fitted.ci_high, strict=True
        )
    ]
    parts.append(f"residual std {fitted.sigma / 1e3:.3g} kN m")
    lines = ["fitted, with 95 % intervals: " + parts[0]]
    for p in parts[1:]:  # as many to a line as fit in about 100 characters
        if len(lines[-1]) + len(p) + 2 > 100:
            lines.append(p)
        else:
            lines[-1] += "; " + p
    if len(fitted_engagements) > len(shown):
        lines.append(
            f"residuals of the first {len(shown)} of the {len(fitted_engagements)} "
            "engagements fitted (all of them in residuals.csv)"
        )
    head = provenance(f"fit to {Path(rep.log.source).name}", rep.params, set_overrides(rep.params))
    fig.suptitle("\n".join([head, *lines]), fontsize=TITLE_SIZE)
    return fig


def save(
    rep: ReplayResult,
    fitted: FitResult | None,
    values: dict[str, float],
    directory,
    overwrite: bool = False,
) -> list[Path]:
    """``fitted.toml``, with a least-squares fit its estimates (CSV and Markdown), the
    correlations, the residuals (CSV and figure), and ``summary.json`` in ``directory``,
    all or nothing (:class:`~cstsim.files.RunOutput`: an earlier fit's files there are
    replaced, none stays behind, none is written through a symbolic link)."""
    from ..model.figures import plt

    with RunOutput(directory, overwrite=overwrite) as run:
        run.write_text("fitted.toml", fitted_toml(rep, values, fitted))
        summary: dict[str, object] = {
            "log": rep.log.source,
            "parameter_set": rep.params.name,
            "values": values,
            **rep.diagnostics(),
        }
        if fitted is not None:
            table = fitted.table()
            table.to_csv(run.path("estimates.csv"), index=False, float_format="%.10g")
            run.write_text("estimates.md", frame_markdown(table, False) + "\n")
            fitted.correlation.to_csv(run.path("correlation.csv"), float_format="%.6g")
            fitted.residuals.to_csv(run.path("residuals.csv"), index=False, float_format="%.9g")
            summary.update(
                {
                    "estimates": table.to_dict(orient="records"),
                    "correlation": fitted.correlation.to_dict(),
                    "residual_std": fitted.sigma,
                    "degrees_of_freedom": fitted.dof,
                    "model_runs": fitted.nfev,
                    "wall_time": fitted.wall_time,
                    "fit_notes": fitted.notes,
                }
            )
            fig = residuals_figure(rep, fitted)
            try:
                fig.savefig(run.path("residuals.png"), dpi=110)
            finally:
                plt.close(fig)
        return run.commit(summary)
