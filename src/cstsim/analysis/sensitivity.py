"""Sensitivity and uncertainty analyses of a study (thesis Ch. 6 and beyond).

- :func:`run_oat`: one at a time, each factor moved by +-10 % and +-20 % as in the
  thesis, with its Table 6.1 (R_comp) and Table 6.2 (largest temperature
  difference), the nominal and perturbed temperature curves (Appendix B) and a
  tornado chart.
- :func:`run_sobol`, :func:`run_morris`: global indices with SALib.
- :func:`run_mc`: Monte Carlo propagation: percentile bands of the disc
  temperature and the distribution of the outputs.

All of them sample centrally from the study's seed, evaluate through
:func:`cstsim.batch.run_batch` (any executor, or a Dask cluster) and return an
:class:`Analysis` that :func:`save` writes as CSV and Markdown tables, PNG figures
and a self-contained HTML report.

**R_comp** (the thesis lost its definition with section 6.1). cstsim defines it
as the mean squared deviation of the separator disc temperature from the
nominal run over the whole run,

    R_comp = (1/t_end) ∫ (T_SD,perturbed(t) − T_SD,nominal(t))² dt     [K²],

and reports with it the unit-free R_norm = sqrt(R_comp) / (T_peak,nominal −
T_amb,nominal), the RMS deviation as a fraction of the nominal temperature rise.
Being quadratic, R_comp of a response linear in a parameter grows four-fold from
±10 % to ±20 %, the behaviour of the thesis's Table 6.1.
"""

from __future__ import annotations

import base64
import html
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.text import Text

from ..errors import CstError
from ..files import RunOutput
from ..model.figures import (
    OVERRIDE_ORIGINS,
    SMALL,
    TITLE_SIZE,
    plt,
    provenance,
    quantity,
)
from ..model.scales import SCALES
from ..model.units import UnitError, to_unit
from ..text import frame_markdown
from .batch import RESULT_UNITS, BatchResult, run_batch
from .study import MORRIS_QUANTILES, Factor, Study, label

DEFAULT_STEPS = (0.2, 0.1, -0.1, -0.2)
from scipy.integrate import trapezoid as _trapezoid  # noqa: E402


class AnalysisError(CstError, RuntimeError):
    """An analysis could not be completed (e.g. too many failed runs)."""


@dataclass
class Analysis:
    kind: str
    study: Study
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    # name -> figure, or a function that draws it when it is saved
    figures: dict[str, Figure | Callable[[], Figure]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    runs: pd.DataFrame | None = None
    wall_time: float = 0.0
    started: float = field(default_factory=time.perf_counter, init=False, repr=False, compare=False)

    @property
    def n_runs(self) -> int:
        return 0 if self.runs is None else len(self.runs)

    @property
    def n_failed(self) -> int:
        return 0 if self.runs is None else int((self.runs["status"] != 0).sum())


def _evaluate(study: Study, x: np.ndarray, *, series_points=None, **options) -> BatchResult:
    """The runs of ``study`` at the factor values ``x`` (runs x factors) by
    :func:`cstsim.batch.run_batch`, with the factor values first (``factor:<name>``) and,
    given ``series_points``, the disc temperature at that many times."""
    names = [f.name for f in study.factors]
    series = ("disc_temperature",) if series_points is not None else ()
    res = run_batch(study.spec, names, x, series=series, n_samples=series_points, **options)
    # a multiplier's value is in its factor column, the parameters it sets in theirs
    res.table = res.table.drop(columns=[k for k in names if k in SCALES])
    for j, f in enumerate(study.factors):
        res.table.insert(j, f"factor:{f.name}", x[:, j])
    return res


def _pct(step: float) -> str:
    return f"{step * 100:+.0f} %"


# ---- one at a time ------------------------------------------------------------------


def run_oat(study: Study, *, steps=None, **options) -> Analysis:
    """Thesis Ch. 6: each factor alone moved by the relative ``steps``.

    The stages: the runs (the nominal one first), the metrics of each run against the
    nominal temperature curve, the tables (wide, ranked, nominal), the figures and notes."""
    out = _begin("oat", study)
    steps = tuple(steps or study.setting("oat", "steps", DEFAULT_STEPS))
    points = study.setting("oat", "series_points", 601)
    rows, labels = _oat_runs(study, steps, out)
    res = _evaluate(study, np.array(rows), series_points=points, label="OAT", **options)
    res.table.insert(0, "factor", [lab[0] for lab in labels])
    res.table.insert(1, "step", [lab[1] for lab in labels])
    out.runs = res.table
    if res.table["status"].iloc[0] != 0:
        raise AnalysisError(f"the nominal run failed: {res.table['error'].iloc[0]}")
    t = res.sample_times()
    temp = res.sampled()[:, :, 0]
    t_amb = study.spec.params.resolved()["thermal.ambient_temperature"]
    rise = float(np.max(temp[0]) - t_amb)
    m = _oat_metrics(study, res.table, labels, t, temp, rise)
    out.tables["metrics"] = m
    _oat_tables(out, m, steps, res.table)
    out.figures["curves"] = partial(_oat_curves, study, labels, t, temp, steps)
    for f in study.factors:  # one figure per factor as well, like the thesis's Appendix B
        if any(lab[0] == f.name for lab in labels):
            out.figures[f"curves_{f.name}"] = partial(
                _oat_curves, study, labels, t, temp, steps, only=f.name
            )
    if not m.empty:
        out.figures["tornado"] = partial(_tornado, study, m, steps)
    out.notes.append(
        "R_comp = (1/t_end) ∫ (T_SD,perturbed − T_SD,nominal)² dt [K²]; R_norm = sqrt(R_comp) "
        f"/ (nominal peak − ambient), with the nominal rise {rise:.2f} K; dT_max = max over t of "
        "|T_SD,perturbed − T_SD,nominal| [K] (thesis Table 6.2)."
    )
    if not m.empty:
        out.notes.append(
            f"The ranking orders the factors by R_comp at {_smallest_step(m)[1]}, a measure "
            "of the whole temperature curve; the tornado chart orders them by the largest "
            "change of the peak temperature over all steps. A factor that moves the curve "
            "away from its peak (the cooling after lockup, a lockup that comes later) ranks "
            "higher in the first; one that moves only the peak ranks higher in the second."
        )
    return _finish(out)


def _oat_runs(study: Study, steps, out: Analysis) -> tuple[list[np.ndarray], list[tuple]]:
    """The factor values of each run, the nominal first, and (factor, step) of each."""
    nominal = np.array([f.nominal for f in study.factors])
    rows, labels = [nominal.copy()], [("nominal", 0.0)]
    for j, f in enumerate(study.factors):
        if f.nominal == 0.0:
            out.warnings.append(
                f"{f.name}: nominal value is 0, a relative change does nothing; left out"
            )
            continue
        for s in steps:
            x = nominal.copy()
            x[j] = f.nominal * (1.0 + s)
            rows.append(x)
            labels.append((f.name, s))
    return rows, labels


def _oat_metrics(study: Study, runs, labels, t, temp, rise: float) -> pd.DataFrame:
    """R_comp, R_norm and dT_max of each run against the nominal curve, and the change of
    each output."""
    t_nom = temp[0]
    metrics = []
    for i, (name, s) in enumerate(labels[1:], start=1):
        ok = runs["status"].iloc[i] == 0
        d = temp[i] - t_nom
        r_comp = float(_trapezoid(d * d, t) / (t[-1] - t[0])) if ok else math.nan
        row = {
            "factor": name,
            "label": label(name),
            "step": s,
            "change": _pct(s),
            "R_comp": r_comp,
            "R_norm": math.sqrt(r_comp) / rise if ok and rise > 0 else math.nan,
            "dT_max": float(np.max(np.abs(d))) if ok else math.nan,
        }
        for o in study.outputs:
            row[f"d_{o}"] = runs[o].iloc[i] - runs[o].iloc[0]
        row["error"] = runs["error"].iloc[i]
        metrics.append(row)
    return pd.DataFrame(metrics)


def _smallest_step(m: pd.DataFrame) -> tuple[float, str]:
    small = float(m["step"].abs().min())
    return small, f"±{small * 100:.3g} %"


def _oat_tables(out: Analysis, m: pd.DataFrame, steps, runs) -> None:
    """The metrics wide (factor x step), the ranking at the smallest step (the thesis's
    ±10 %), and the nominal outputs."""
    study = out.study
    labels_by = {f.name: f.label for f in study.factors}
    for key, title in (("R_comp", "r_comp"), ("R_norm", "r_norm"), ("dT_max", "dT_max")):
        if m.empty:
            break
        wide = m.pivot(index="factor", columns="step", values=key)
        wide = wide[[s for s in steps if s in wide.columns]]
        wide.columns = [_pct(s) for s in wide.columns]
        wide.index = [labels_by.get(k, k) for k in wide.index]
        order = [labels_by[f.name] for f in study.factors if labels_by[f.name] in wide.index]
        out.tables[title] = wide.loc[order]
    if not m.empty:
        small, at = _smallest_step(m)
        rank = (
            m[np.isclose(m["step"].abs(), small)]
            .groupby("factor")["R_comp"]
            .mean()
            .sort_values(ascending=False)
        )
        out.tables["ranking"] = pd.DataFrame(
            {
                "factor": [labels_by.get(k, k) for k in rank.index],
                f"mean R_comp at {at} [K²]": rank.to_numpy(),
            }
        )
    out.tables["nominal"] = pd.DataFrame(
        {
            "output": study.outputs,
            "meaning": [_output_meaning(study, o) for o in study.outputs],
            "unit": [RESULT_UNITS.get(o, "") for o in study.outputs],
            "value": [runs[o].iloc[0] for o in study.outputs],
        }
    )


def _study_title(study: Study, what: str) -> str:
    """A study figure's title: the provenance line (the study, its scenario or log, the
    parameter set and the study's overrides), then ``what`` the figure shows."""
    pset = study.spec.params
    mine = f"{study.path}: overrides"  # the multipliers' origin (they set parameters)
    overrides = {
        k: pset.text.get(k, pset.values.get(k))
        for k, origin in pset.origin.items()
        if origin in OVERRIDE_ORIGINS or origin.startswith(mine)
    }
    runs = f"replay of {study.log_info['log']}" if study.log_driven else study.spec.scenario.name
    return f"{provenance(f'study {study.name}: {runs}', pset, overrides)}\n{what}"


def _oat_curves(study, labels, t, temp, steps, only=None):
    """The disc temperature of the nominal run and of each step, one panel per factor,
    on one temperature scale; one legend for all panels."""
    names = [f.name for f in study.factors if any(lab[0] == f.name for lab in labels)]
    if only is not None:
        names = [only]
    n = max(1, len(names))
    cols = 3 if n > 4 else min(n, 2)
    nrows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        nrows,
        cols,
        figsize=(max(8.0, 3.6 * cols), 2.6 * nrows + 1.3),
        squeeze=False,
        sharex=True,
        sharey=True,
        layout="constrained",
    )
    cmap = plt.get_cmap("coolwarm")
    lab = {f.name: f.label for f in study.factors}
    big = max(abs(x) for x in steps)
    for k, name in enumerate(names):
        ax = axes[k // cols][k % cols]
        ax.plot(t, temp[0], color="k", lw=1.4, label="nominal")
        for i, (fname, s) in enumerate(labels):
            if fname == name:
                ax.plot(t, temp[i], lw=0.9, color=cmap(0.5 + s / (2 * big)), label=_pct(s))
        ax.set_title(lab[name], fontsize=8)
        ax.grid(alpha=0.3)
        if k % cols == 0:
            ax.set_ylabel("T_SD [°C]")
    for k in range(n, nrows * cols):
        axes[k // cols][k % cols].axis("off")
    for c in range(cols):  # the lowest panel of each column shows the time scale
        last = max(k for k in range(n) if k % cols == c)
        ax = axes[last // cols][c]
        ax.xaxis.set_tick_params(labelbottom=True)
        ax.set_xlabel("time [s]")
    handles, texts = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, texts, loc="outside lower center", ncols=len(texts), fontsize=SMALL)
    what = f"disc temperature, nominal and with {'each' if only is None else 'the'} factor changed"
    fig.suptitle(_study_title(study, what), fontsize=TITLE_SIZE)
    return fig


def _tornado(study, m, steps):
    lab = {f.name: f.label for f in study.factors}
    key = "d_peak_disc_temperature" if "d_peak_disc_temperature" in m else "dT_max"
    big = max(abs(s) for s in steps)
    small = min(abs(s) for s in steps)
    spans = m.groupby("factor")[key].agg(lambda v: np.nanmax(np.abs(v))).sort_values()
    fig, ax = plt.subplots(figsize=(8, 0.4 * len(spans) + 2.0), layout="constrained")
    y = np.arange(len(spans))
    for size, alpha in ((big, 0.45), (small, 0.95)):
        for sign, color in ((1, "C3"), (-1, "C0")):
            vals = []
            for name in spans.index:
                sel = m[(m["factor"] == name) & np.isclose(m["step"], sign * size)]
                vals.append(float(sel[key].iloc[0]) if len(sel) else 0.0)
            ax.barh(y, vals, color=color, alpha=alpha, label=f"{_pct(sign * size)}")
    ax.set_yticks(y, [lab.get(k, k) for k in spans.index], fontsize=8)
    ax.axvline(0, color="k", lw=0.8)
    what = "peak disc temperature" if key.startswith("d_peak") else "largest difference"
    ax.set_xlabel(f"change of the {what} from the nominal run [K]")
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=SMALL, title="factor change", title_fontsize=SMALL, loc="lower right")
    fig.suptitle(
        _study_title(study, f"one at a time: factors sorted by the largest change of the {what}"),
        fontsize=TITLE_SIZE,
    )
    return fig


# ---- global: Sobol and Morris ---------------------------------------------------------


def _problem(factors: list[Factor]) -> dict:
    return {
        "num_vars": len(factors),
        "names": [f.name for f in factors],
        "bounds": [[0.0, 1.0]] * len(factors),
    }


def to_values(factors: list[Factor], u: np.ndarray) -> np.ndarray:
    """Unit-hypercube samples -> factor values through each factor's law."""
    return np.column_stack([f.ppf(u[:, j]) for j, f in enumerate(factors)])


def sobol_indices(
    factors: list[Factor],
    evaluate: Callable[[np.ndarray], pd.DataFrame],
    outputs: list[str],
    n: int,
    seed: int,
    second_order: bool = False,
    resamples: int = 200,
) -> tuple[dict[str, pd.DataFrame], pd.DataFrame, list]:
    """Saltelli sampling, evaluation and Sobol indices with 95 % bootstrap intervals.

    ``evaluate(values) -> DataFrame`` with the ``outputs`` columns and ``status``;
    this is the path both studies and the Ishigami check go through."""
    from SALib.analyze import sobol as analyze
    from SALib.sample import sobol as sample

    problem = _problem(factors)
    notes: list[str] = []
    if n & (n - 1):
        notes.append(f"Sobol n = {n} is not a power of 2; the sequence loses its balance")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u = sample.sample(problem, n, calc_second_order=second_order, seed=seed)
    runs = evaluate(to_values(factors, u))
    tables = {}
    for o in outputs:
        y = runs[o].to_numpy()
        bad = ~np.isfinite(y)
        if bad.any():
            notes.append(
                f"{o}: {int(bad.sum())} of {len(y)} runs have no value (e.g. no "
                "lockup, or failed): no Sobol indices for it"
            )
            continue
        si = analyze.analyze(
            problem,
            y,
            calc_second_order=second_order,
            num_resamples=resamples,
            conf_level=0.95,
            seed=seed,
        )
        t = pd.DataFrame(
            {
                "factor": problem["names"],
                "S1": si["S1"],
                "S1_conf": si["S1_conf"],
                "ST": si["ST"],
                "ST_conf": si["ST_conf"],
            }
        )
        tables[o] = t
        worst = float(np.nanmax(np.r_[si["S1_conf"], si["ST_conf"]]))
        if worst > 0.1:
            notes.append(
                f"{o}: 95 % intervals up to ±{worst:.2f}: the sample (n = {n}) is too "
                "small for the indices to be told apart; increase sobol.n"
            )
    return tables, runs, notes


def run_sobol(study: Study, **options) -> Analysis:
    out = _begin("sobol", study)
    n = int(study.setting("sobol", "n", 1024))
    so = bool(study.setting("sobol", "second_order", False))

    def evaluate(x):
        return _evaluate(study, x, label="Sobol", **options).table

    tables, runs, notes = sobol_indices(
        study.factors,
        evaluate,
        study.outputs,
        n,
        study.seed,
        so,
        int(study.setting("sobol", "resamples", 200)),
    )
    if n < 512:
        notes.insert(
            0,
            f"n = {n} < 512: Sobol estimates of this size are rough; "
            "treat the ranking as indicative",
        )
    out.warnings += notes
    out.runs = runs
    variation = output_variation(study, runs)
    out.tables["outputs"] = variation
    for _, row in variation.iterrows():
        if row["negligible"] and row["output"] in tables:
            out.warnings.append(
                f"{row['output']} hardly varies (std {row['std']:.3g} {row['unit']}, "
                f"{row['CV [%]']:.2g} % of {row['CV of']}): its indices apportion a spread "
                f"below {100 * NEGLIGIBLE_CV:g} % of its level, which matters for few "
                "purposes; do not read them as a finding"
            )
    labels = {f.name: f.label for f in study.factors}
    for o, t in tables.items():
        t = t.copy()
        t.insert(1, "label", [labels[k] for k in t["factor"]])
        out.tables[f"sobol_{o}"] = t.sort_values("ST", ascending=False, kind="stable")
    if tables:
        out.figures["sobol"] = partial(_index_bars, study, tables, variation)
    out.notes.append(
        f"Saltelli/Sobol sequence, n = {n} ({len(runs)} runs), "
        f"{'with' if so else 'without'} second order; 95 % bootstrap intervals. The samples "
        "follow each factor's full law, tails included (the indices are fractions of the "
        "output variance under those laws); the sampled ranges are in the factors table. "
        "Indices are fractions of each output's variance: read them with its spread "
        "(outputs table)."
    )
    return _finish(out)


NEGLIGIBLE_CV = 0.01  # an output whose coefficient of variation is below 1 %


def output_variation(study: Study, runs: pd.DataFrame, percentiles=()) -> pd.DataFrame:
    """Mean, standard deviation, coefficient of variation and ``percentiles`` (columns
    ``p5``, ...) of each output over the completed runs that have it. For a temperature
    [degC] the CV is of the rise above the nominal ambient temperature (a CV of degrees
    Celsius would depend on where 0 °C is)."""
    t_amb = study.spec.params.resolved()["thermal.ambient_temperature"]
    ok = runs["status"].to_numpy() == 0
    rows = []
    for o in study.outputs:
        y = runs[o].to_numpy(dtype=float)[ok]
        y = y[np.isfinite(y)]
        unit = RESULT_UNITS.get(o, "")
        mean = float(np.mean(y)) if len(y) else math.nan
        std = float(np.std(y, ddof=1)) if len(y) > 1 else math.nan
        ref, of = (mean - t_amb, "the rise above ambient") if unit == "degC" else (mean, "mean")
        cv = std / abs(ref) if ref else math.nan
        row = {
            "output": o,
            "unit": unit,
            "runs with a value": len(y),
            "mean": mean,
            "std": std,
            "CV [%]": 100 * cv,
            "CV of": of,
            "negligible": bool(cv < NEGLIGIBLE_CV),
        }
        for p in percentiles:
            row[f"p{p:g}"] = float(np.percentile(y, p)) if len(y) else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def _index_bars(study, tables, variation):
    """Sobol indices S1 and ST of each output with their 95 % intervals, the output's
    mean and spread above each panel; one legend for all panels."""
    fig, axes = plt.subplots(
        1,
        len(tables),
        figsize=(max(8.0, 4.6 * len(tables)), 4.4),
        squeeze=False,
        layout="constrained",
    )
    lab = {f.name: f.label for f in study.factors}
    var = variation.set_index("output")
    for ax, (o, t) in zip(axes[0], tables.items(), strict=False):
        t = t.sort_values("ST", kind="stable")  # largest total index at the top
        y = np.arange(len(t))
        ax.barh(y - 0.2, t["S1"], 0.4, xerr=t["S1_conf"], label="first order S1", color="C0")
        ax.barh(y + 0.2, t["ST"], 0.4, xerr=t["ST_conf"], label="total ST", color="C1")
        ax.set_yticks(y, [lab[k] for k in t["factor"]], fontsize=SMALL)
        v = var.loc[o]
        rise = " of the rise" if v["unit"] == "degC" else ""
        head = (
            f"{o}\nmean {quantity(v['mean'], v['unit'])}, std {quantity(v['std'], _spread(v))}"
            f", CV {v['CV [%]']:.2g} %{rise}"
        )
        if v["negligible"]:
            head += "\nnegligible spread"
        ax.set_title(head, fontsize=8, color="C3" if v["negligible"] else "k")
        ax.set_xlim(left=min(0.0, float(np.nanmin(t[["S1", "ST"]].to_numpy())) - 0.05))
        ax.set_xlabel("Sobol index [-]")
        ax.grid(alpha=0.3, axis="x")
    handles, texts = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, texts, loc="outside lower center", ncols=2, fontsize=SMALL)
    fig.suptitle(
        _study_title(
            study, "Sobol indices: fractions of each output's variance, with 95 % intervals"
        ),
        fontsize=TITLE_SIZE,
    )
    return fig


def _spread(row) -> str:
    """The unit of a spread (a difference) of an output: K for a temperature."""
    return "K" if row["unit"] == "degC" else row["unit"]


def run_morris(study: Study, **options) -> Analysis:
    from SALib.analyze import morris as analyze
    from SALib.sample import morris as sample

    out = _begin("morris", study)
    r = int(study.setting("morris", "trajectories", 20))
    levels = int(study.setting("morris", "levels", 4))
    q = study.setting("morris", "quantiles", MORRIS_QUANTILES)
    try:
        q = (float(q[0]), float(q[1])) if len(q) == 2 else ()
    except (TypeError, ValueError):
        q = ()
    if not (q and 0 < q[0] < q[1] < 1):
        raise AnalysisError(
            "morris.quantiles must be two probabilities 0 < p1 < p2 < 1, e.g. [0.025, 0.975]"
        )
    problem = _problem(study.factors)
    u = sample.sample(problem, r, num_levels=levels, seed=study.seed)
    x = np.column_stack([f.grid_ppf(u[:, j], q) for j, f in enumerate(study.factors)])
    res = _evaluate(study, x, label="Morris", **options)
    out.runs = res.table
    if r < 10:
        out.warnings.append(f"{r} trajectories: too few for mu* intervals to mean much (>= 10)")
    lab = {f.name: f.label for f in study.factors}
    tables = {}
    for o in study.outputs:
        y = res.table[o].to_numpy()
        if not np.isfinite(y).all():
            out.warnings.append(f"{o}: runs without a value: no Morris indices for it")
            continue
        si = analyze.analyze(
            problem,
            u,
            y,
            num_levels=levels,
            conf_level=0.95,
            num_resamples=int(study.setting("morris", "resamples", 200)),
            seed=study.seed,
        )
        unit = RESULT_UNITS.get(o, "")
        t = pd.DataFrame(
            {
                "factor": problem["names"],
                "label": [lab[k] for k in problem["names"]],
                f"mu_star [{unit}]": si["mu_star"],
                "mu_star_conf": si["mu_star_conf"],
                f"sigma [{unit}]": si["sigma"],
                f"mu [{unit}]": si["mu"],
            }
        )
        tables[o] = t.sort_values(t.columns[2], ascending=False)
        out.tables[f"morris_{o}"] = tables[o]
    if tables:
        out.figures["morris"] = partial(_morris_chart, study, tables)
    unbounded = [f.name for f in study.factors if not f.bounded]
    out.notes.append(
        f"Morris, {r} trajectories on a {levels}-level grid ({len(res.table)} runs); "
        "effects are per full range of each factor: the support of a uniform or triangular "
        "law"
        + (
            f", and for the unbounded laws ({', '.join(unbounded)}) the {q[0]:.1%} to "
            f"{q[1]:.1%} quantiles (morris.quantiles), so that the grid's ends are values "
            "the law gives with some probability"
            if unbounded
            else ""
        )
        + "; the sampled ranges are in the factors table."
    )
    return _finish(out)


# the unit of an elementary effect (a difference of the output per range): a factor to
# it and its name
EFFECT_UNITS = {"degC": (1.0, "K"), "J": (1e-6, "MJ"), "W": (1e-3, "kW"), "": (1.0, "-")}


def _morris_chart(study, tables):
    """mu* against sigma of each output, in the output's unit; the factors named in a
    lane on the right, each joined to its point by a line, so that names of points
    that lie close together (near the origin) do not overlap."""
    fig, axes = plt.subplots(
        1,
        len(tables),
        figsize=(max(8.0, 4.6 * len(tables)), 4.6),
        squeeze=False,
        layout="constrained",
    )
    lanes = []
    for ax, (o, t) in zip(axes[0], tables.items(), strict=False):
        factor, unit = EFFECT_UNITS.get(RESULT_UNITS.get(o, ""), (1.0, RESULT_UNITS.get(o, "")))
        mu = t[next(c for c in t.columns if c.startswith("mu_star ["))].to_numpy(float) * factor
        conf = t["mu_star_conf"].to_numpy(float) * factor
        sigma = t[next(c for c in t.columns if c.startswith("sigma ["))].to_numpy(float) * factor
        ax.errorbar(mu, sigma, xerr=conf, fmt="o", ms=4, lw=0.8, capsize=2)
        ax.set_xlabel(f"μ*, mean |elementary effect| [{unit}]")
        ax.set_ylabel(f"σ of the elementary effects [{unit}]")
        ax.set_title(o, fontsize=9)
        ax.grid(alpha=0.3)
        lanes.append((ax, mu, conf, sigma, list(t["label"])))
    fig.suptitle(
        _study_title(study, "Morris screening: effects per full range of each factor"),
        fontsize=TITLE_SIZE,
    )
    fig.get_layout_engine().execute(fig)  # the axes' final size, to measure the names by
    for lane in lanes:
        _label_lane(*lane)
    return fig


def _label_lane(ax, x, xerr, y, names) -> None:
    """Name the points (x, y) in a lane at the right of ``ax``: the x axis is widened so
    that the points keep clear of it, the names keep the points' order from bottom to
    top, spaced at least a line apart, each joined to its point by a thin line."""
    renderer = ax.figure.canvas.get_renderer()
    notes = [
        ax.annotate(
            name,
            xy=(xi, yi),
            xytext=(0.0, 0.0),
            textcoords="axes fraction",
            fontsize=SMALL,
            va="center",
            ha="left",
            arrowprops={"arrowstyle": "-", "color": "0.6", "lw": 0.6, "shrinkA": 2},
        )
        for name, xi, yi in zip(names, x, y, strict=True)
    ]
    box = ax.get_window_extent(renderer)
    widths = [Text.get_window_extent(n, renderer).width for n in notes]
    lane = max(widths) / box.width + 0.03
    xerr = np.nan_to_num(np.asarray(xerr, float))  # an interval SALib could not give
    ends = np.r_[x - xerr, x + xerr]
    ends = ends[np.isfinite(ends)]
    left = min(0.0, float(ends.min())) if len(ends) else 0.0
    right = float(ends.max()) if len(ends) else 1.0
    span = (right - left) or 1.0
    ax.set_xlim(left - 0.04 * span, left + 1.04 * span / max(1.0 - lane - 0.08, 0.2))
    y0, y1 = ax.get_ylim()
    gap = 1.3 * max(Text.get_window_extent(n, renderer).height for n in notes) / box.height
    y = np.where(np.isfinite(y), y, y0)  # a point without a sigma is named at the bottom
    order = np.argsort(y, kind="stable")
    pos = np.clip((y[order] - y0) / ((y1 - y0) or 1.0), gap / 2, 1 - gap / 2)
    for i in range(1, len(pos)):  # up from the lowest
        pos[i] = max(pos[i], pos[i - 1] + gap)
    pos[-1] = min(pos[-1], 1 - gap / 2)
    for i in range(len(pos) - 2, -1, -1):  # and down from the top
        pos[i] = min(pos[i], pos[i + 1] - gap)
    for k, i in enumerate(order):
        notes[i].xyann = (1.0 - lane, float(pos[k]))


# ---- Monte Carlo ---------------------------------------------------------------------------


def run_mc(study: Study, **options) -> Analysis:
    out = _begin("mc", study)
    n = int(study.setting("mc", "n", 500))
    pcts = list(study.setting("mc", "percentiles", [5, 50, 95]))
    points = study.setting("mc", "series_points", 601)
    rng = np.random.default_rng(study.seed)
    x = to_values(study.factors, rng.random((n, len(study.factors))))
    res = _evaluate(study, x, series_points=points, label="Monte Carlo", **options)
    out.runs = res.table
    ok = res.table["status"].to_numpy() == 0
    temp = res.sampled()[ok, :, 0]
    if len(temp) == 0:
        raise AnalysisError(
            f"every Monte Carlo run failed; first reason: {res.table['error'].iloc[0]}"
        )
    bands = np.percentile(temp, pcts, axis=0)
    out.tables["temperature_bands"] = pd.DataFrame(
        {"time": res.times, **{f"p{p:g}": b for p, b in zip(pcts, bands, strict=True)}}
    )
    stats = output_variation(study, res.table, pcts)
    out.tables["outputs"] = stats
    if n < 100:
        out.warnings.append(f"n = {n}: percentile bands from fewer than 100 runs are rough")
    peak = res.table["peak_disc_temperature"].to_numpy()[ok]
    ends = (pcts[0], pcts[-1])
    if "peak_disc_temperature" in study.outputs:  # the outputs table has them
        row = stats.set_index("output").loc["peak_disc_temperature"]
        marks = [float(row[f"p{p:g}"]) for p in ends]
    else:
        marks = [float(v) for v in np.percentile(peak, ends)]
    limit = study.setting("mc", "temperature_limit", None)
    exceed = None
    if limit is not None:
        try:
            t_lim = float(to_unit(limit, "degC"))
        except UnitError as exc:
            raise AnalysisError(f"mc.temperature_limit: {exc}") from None
        k = int(np.sum(peak > t_lim))
        lo, hi = _wilson(k, len(peak))
        out.tables["exceedance"] = pd.DataFrame(
            {
                "temperature limit [degC]": [t_lim],
                "runs above": [k],
                "runs": [len(peak)],
                "P(peak > limit)": [k / len(peak)],
                "95 % interval low": [lo],
                "95 % interval high": [hi],
            }
        )
        out.notes.append(
            f"P(peak disc temperature > {t_lim:g} °C) = {k}/{len(peak)} = {k / len(peak):.3g} "
            f"(95 % Wilson interval {lo:.3g} to {hi:.3g})."
        )
        exceed = (t_lim, k / len(peak))
    out.figures["bands"] = partial(
        _mc_chart, study, res.times, bands, pcts, peak, list(zip(ends, marks, strict=True)), exceed
    )
    out.notes.append(f"{n} samples drawn with seed {study.seed} from the factors' laws.")
    return _finish(out)


def _mc_chart(study, times, bands, pcts, peak, marks, exceed):
    """Percentile bands of T_SD(t) and the histogram of the peak with the outer
    percentiles ``marks`` ((percentile, value) pairs) and the limit (value, probability)."""
    fig, (ax1, ax2) = plt.subplots(
        1, 2, figsize=(11, 4.4), layout="constrained", gridspec_kw={"width_ratios": [2, 1]}
    )
    ax1.fill_between(
        times, bands[0], bands[-1], color="C3", alpha=0.25, label=f"p{pcts[0]:g}-p{pcts[-1]:g}"
    )
    if len(pcts) >= 3:
        mid = bands[len(pcts) // 2]
        ax1.plot(times, mid, color="C3", lw=1.4, label=f"p{pcts[len(pcts) // 2]:g}")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("T_SD [°C]")
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=SMALL)
    ax2.hist(peak, bins=min(40, max(10, len(peak) // 10)), color="C3", alpha=0.8)
    for (p, v), ls in zip(marks, ("--", ":"), strict=True):
        ax2.axvline(v, color="k", lw=0.9, ls=ls, label=f"p{p:g} = {v:.1f} °C")
    if exceed is not None:
        t_lim, share = exceed
        ax2.axvline(t_lim, color="C0", lw=1.2, label=f"limit {t_lim:g} °C: P = {share:.2g}")
    ax2.set_xlabel("peak disc temperature [°C]")
    ax2.set_ylabel("number of runs")
    ax2.legend(fontsize=SMALL, loc="best", framealpha=0.9)
    fig.suptitle(
        _study_title(
            study, f"Monte Carlo, {len(peak)} runs: disc temperature percentiles and the peak"
        ),
        fontsize=TITLE_SIZE,
    )
    return fig


def _wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k/n."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, c - h), min(1.0, c + h)


# ---- common -----------------------------------------------------------------------------------


def _begin(kind: str, study: Study) -> Analysis:
    """The analysis of ``kind`` on ``study``, its clock started; the global methods
    need a law for every factor."""
    if kind != "oat":
        _need_distributions(study)
    return Analysis(kind, study)


def _need_distributions(study: Study) -> None:
    missing = [f.name for f in study.factors if not f.distribution]
    if missing:
        raise AnalysisError(
            "global methods need a range or distribution for every factor; missing for "
            + ", ".join(missing)
            + " (give relative = 0.1, or low/high, or a distribution)"
        )


def _add_failures(out: Analysis) -> None:
    if out.runs is not None and out.n_failed:
        first = out.runs[out.runs["status"] != 0]["error"].iloc[0]
        out.warnings.append(f"{out.n_failed} of {out.n_runs} runs failed; first reason: {first}")


def _finish(out: Analysis) -> Analysis:
    """What every analysis reports besides its own tables: failed runs, unfinished
    starts, the factors' sampled ranges, the nominal run's own warnings and the notes of
    a log-driven study; and the time it took."""
    _add_failures(out)
    _add_unfinished_starts(out)
    if out.runs is not None:
        out.tables["factors"] = _factors_table(out)
    _nominal_checks(out)
    out.wall_time = time.perf_counter() - out.started
    return out


def _output_meaning(study: Study, o: str) -> str:
    """What an output is, with the caveats of the study's kind of run."""
    if study.log_driven and o in ("clutch_heat", "cooling_heat"):
        n = len(study.log_info.get("engagements", []))
        return (
            f"{o.replace('_', ' ')} of the whole log ({n} engagement{'s' if n != 1 else ''} "
            "and the open clutch's drag), not per start"
        )
    return o.replace("_", " ")


def unfinished_starts(study: Study, table: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Runs that completed but did not complete the start: (never locked, no breakaway).

    Only for the controlled gearbox scenarios, where a start is expected to end in
    lockup (as ``cstsim run`` warns); all False otherwise."""
    n = len(table)
    none = np.zeros(n, bool)
    scn = study.spec.scenario
    if scn.kinematics != "gearbox":
        return none, none
    ok = table["status"].to_numpy() == 0
    no_lock = none
    if scn.clutch_control in ("pressure-pi", "torque-pi"):
        no_lock = ok & ~np.isfinite(table["lockup_time"].to_numpy(dtype=float))
    no_break = none
    if study.spec.params.display("load.model") == "conveyor":
        no_break = ok & ~np.isfinite(table["breakaway_time"].to_numpy(dtype=float))
    return no_lock, no_break


def _add_unfinished_starts(out: Analysis) -> None:
    if out.runs is None:
        return
    study, t = out.study, out.runs
    no_lock, no_break = unfinished_starts(study, t)
    bad = no_lock | no_break
    k = int(bad.sum())
    if not k:
        return
    ok = int((t["status"] == 0).sum())
    parts = []
    if no_lock.any():
        parts.append(f"never locked: {int(no_lock.sum())}")
    if no_break.any():
        parts.append(f"no belt breakaway: {int(no_break.sum())}")
    where = []
    if out.kind == "oat" and "step" in t:
        where = [
            "the nominal run" if name == "nominal" else f"{name} {_pct(st)}"
            for name, st in zip(t["factor"][bad], t["step"][bad], strict=True)
        ]
    for f in study.factors if out.kind != "oat" else ():
        # factors whose range among these runs is narrow: the likely cause
        x = t[f"factor:{f.name}"].to_numpy()
        xb = x[bad]
        span = np.ptp(x)
        if span > 0 and np.ptp(xb) < 0.5 * span:
            u = f" {f.unit}" if f.unit else ""
            where.append(f"{f.name} {np.min(xb):.4g} to {np.max(xb):.4g}{u}")
    used = {
        "oat": "their changes are in the tables",
        "sobol": "they enter the indices",
        "morris": "they enter the elementary effects",
        "mc": "they are counted in the percentiles and the histogram",
    }[out.kind]
    out.warnings.append(
        f"{k} of {ok} runs did not complete the start within {study.spec.duration:g} s "
        f"({'; '.join(parts)}): their peak_disc_temperature is the highest temperature of "
        "an unfinished start (often the one at the end of the run), their clutch_heat the "
        f"heat so far, and {used}"
        + (f"; these runs have {', '.join(where)}" if where and out.kind != "oat" else "")
        + (f"; these runs: {', '.join(where)}" if where and out.kind == "oat" else "")
        + "; lengthen study.duration or narrow the ranges if a start must complete"
    )


def _factors_table(out: Analysis) -> pd.DataFrame:
    t = out.runs
    if t is None:
        raise AnalysisError("no runs to tabulate the factors of")
    rows = []
    for f in out.study.factors:
        x = t[f"factor:{f.name}"].to_numpy()
        rows.append(
            {
                "factor": f.name,
                "label": f.label,
                "unit": f.unit,
                "law": f.describe() if out.kind != "oat" else "relative steps",
                "nominal": f.nominal,
                "sampled min": float(np.min(x)),
                "sampled max": float(np.max(x)),
            }
        )
    return pd.DataFrame(rows)


def _nominal_checks(out: Analysis) -> None:
    """The warnings ``cstsim run`` gives for the nominal run, the switch model's creep
    check at the corner of the factor ranges, and a log-driven study's notes."""
    study = out.study
    spec = study.spec
    try:
        nominal = spec.simulate()
    except CstError as exc:
        out.warnings.append(f"the nominal run failed outside the batch: {exc}")
        return
    seen = set()
    for w in nominal.summary.get("warnings", []):
        seen.add(w)
        out.warnings.append(f"nominal run: {w}")
    _creep_corner(out, seen)
    if study.log_driven:
        _log_notes(out, nominal)


def _creep_corner(out: Analysis, seen: set) -> None:
    """The switch model locks only if the lockup tolerance is above the speed the ring
    creeps at, which is proportional to gamma: run the worst corner of the study's
    ranges, the largest gamma with the smallest tolerance (other factors nominal)."""
    study = out.study
    spec = study.spec
    if spec.scenario.kinematics != "gearbox" or out.runs is None:
        return
    if spec.params.display("clutch.lockup_model") != "switch":
        return
    corner, text = {}, []
    for name, pick in (("clutch.slip_smoothing", np.max), ("clutch.lockup_tolerance", np.min)):
        col = f"factor:{name}"
        if col in out.runs:
            ok = out.runs["status"] == 0
            corner[name] = float(pick(out.runs.loc[ok, col]))
            which = "largest" if pick is np.max else "smallest"
            text.append(f"the {which} {name} of the study ({corner[name]:.4g} rad/s)")
    if not corner:
        return
    try:
        res = spec.simulate(corner)
    except CstError:
        return
    for w in res.summary.get("warnings", []):
        if w not in seen and ("crept" in w or "never locked" in w):
            out.warnings.append(
                f"at {' and '.join(text)}, other factors nominal: {w}. The runs near that "
                "corner lock late for numerical reasons: choose a lockup tolerance above the "
                "creep speed over the whole range"
            )


def _log_notes(out: Analysis, nominal) -> None:
    study = out.study
    info = study.log_info
    t_amb = study.spec.params.resolved()["thermal.ambient_temperature"]
    oil = info.get("oil_temperature")
    if oil is not None:
        mean, lo, hi = oil
        text = (
            f"This study runs on the log {info['log']} with the parameter set's constant "
            f"ambient temperature, {t_amb:.4g} °C, so that it can be varied; it does not use "
            f"the log's oil temperature (mean {mean:.1f} °C, {lo:.1f} to {hi:.1f} °C), which "
            "cstsim replay uses. To run at the log's level, set study.overrides "
            f'"thermal.ambient_temperature" = "{mean:.1f} degC".'
        )
        (out.warnings if abs(mean - t_amb) > 2.0 else out.notes).append(text)
    df = nominal.timeseries
    windows = info.get("engagements", [])
    if windows and "clutch_heat" in df:
        t = df["time"].to_numpy()
        q = df["clutch_heat"].to_numpy()
        during = sum(float(np.interp(b, t, q) - np.interp(a, t, q)) for a, b in windows)
        total = float(q[-1])
        out.notes.append(
            f"clutch_heat is the heat of the whole log, not of one start: in the nominal run "
            f"{total / 1e6:.4g} MJ, of which {during / 1e6:.4g} MJ during the "
            f"{len(windows)} engagements (pressure rise to lockup) and "
            f"{(total - during) / 1e6:.4g} MJ outside them (the viscous drag of the open "
            "clutch)."
        )


ANALYSES = {"oat": run_oat, "sobol": run_sobol, "morris": run_morris, "mc": run_mc}
# the tables laid out factor x step (thesis Tables 6.1, 6.2), indexed by the factor
WIDE_TABLES = ("r_comp", "r_norm", "dT_max")


def save(result: Analysis, directory: str | Path, overwrite: bool = False) -> list[Path]:
    """Tables (CSV and Markdown), figures (PNG), all runs (CSV), report.html and the
    run's manifest summary.json in ``directory``, all or nothing
    (:class:`~cstsim.files.RunOutput`: an earlier study's files there are replaced, none
    stays behind, none is written through a symbolic link)."""
    with RunOutput(directory, overwrite=overwrite) as run:
        for name, table in result.tables.items():
            index = name in WIDE_TABLES
            table.to_csv(run.path(f"{name}.csv"), index=index, float_format="%.6g")
            run.write_text(f"{name}.md", frame_markdown(display_table(name, table), index) + "\n")
        images = {}  # the figures the report shows, as the PNG files written
        for name, fig in result.figures.items():
            if not isinstance(fig, Figure):
                fig = fig()  # figures are drawn when saved
            p = run.path(f"{name}.png")
            try:
                fig.savefig(p, dpi=110, metadata={"Description": run.run_id})
            finally:
                plt.close(fig)
            if not name.startswith("curves_"):  # the per-factor files repeat "curves"
                images[name] = base64.b64encode(p.read_bytes()).decode()
        if result.runs is not None:
            result.runs.to_csv(run.path("runs.csv"), index=False, float_format="%.9g")
        run.write_text("report.html", _html(result, images))
        return run.commit(summary(result))


def summary(result: Analysis) -> dict:
    """What a study's summary.json says besides its files: the method, the study, the
    runs and what the study found worth a note or a warning."""
    s = result.study
    return {
        "kind": "sensitivity",
        "method": result.kind,
        "study": s.name,
        "study_file": s.path,
        "parameter_set": s.spec.params.name,
        "seed": s.seed,
        "factors": [f.name for f in s.factors],
        "outputs": list(s.outputs),
        "runs": result.n_runs,
        "failed_runs": result.n_failed,
        "wall_time": result.wall_time,
        "warnings": result.warnings,
        "notes": result.notes,
    }


def display_table(name: str, table: pd.DataFrame) -> pd.DataFrame:
    """The table as shown in Markdown, HTML and on the terminal: readable headers with
    units (the CSV files and ``Analysis.tables`` keep the plain column keys)."""
    t = table
    if name == "metrics":
        t = t.drop(columns=["step"], errors="ignore")
    ren = {}
    for c in t.columns:
        c = str(c)
        if c in COLUMN_HEADERS:
            ren[c] = COLUMN_HEADERS[c]
        elif c.startswith("d_") and c[2:] in RESULT_UNITS:
            unit = RESULT_UNITS[c[2:]]
            unit = "K" if unit == "degC" else unit
            ren[c] = f"change of {c[2:].replace('_', ' ')} [{unit or '-'}]"
    return t.rename(columns=ren)


COLUMN_HEADERS = {
    "R_comp": "R_comp [K²]",
    "R_norm": "R_norm [-]",
    "dT_max": "dT_max [K]",
    "change": "factor change",
    "S1_conf": "S1 ±95 %",
    "ST_conf": "ST ±95 %",
    "mu_star_conf": "mu* ±95 %",
}


TITLES = {
    "r_comp": "Table 6.1 analogue: R_comp [K²]",
    "r_norm": "R_norm = sqrt(R_comp) / nominal rise [-]",
    "dT_max": "Table 6.2 analogue: largest temperature difference [K]",
    "ranking": "Ranking by mean R_comp at the smallest step",
    "nominal": "Nominal run",
    "metrics": "All one-at-a-time results",
    "temperature_bands": "Disc temperature percentiles over time",
    "outputs": "Outputs: spread over the runs (mean, std, coefficient of variation)",
    "factors": "Factors: laws and the values sampled",
    "exceedance": "Probability of exceeding the temperature limit",
}


def title(name: str) -> str:
    if name.startswith("sobol_"):
        return f"Sobol indices of {name[6:]} (sorted by ST)"
    if name.startswith("morris_"):
        return f"Morris screening of {name[7:]} (sorted by mu*)"
    return TITLES.get(name, name)


def _html(result: Analysis, images: dict[str, str]) -> str:
    s = result.study
    e = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>cstsim {e(result.kind)}: {e(s.name)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse;font-size:13px;margin:0.5em 0 1.5em}"
        "td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}"
        "th{background:#eee}.warn{background:#fff3cd;padding:0.6em;border:1px solid #e0c060}"
        "img{max-width:100%}</style></head><body>",
        f"<h1>{e({'oat': 'One at a time', 'sobol': 'Sobol indices', 'morris': 'Morris screening', 'mc': 'Monte Carlo'}[result.kind])}: {e(s.name)}</h1>",  # noqa: E501
        f"<p>{e(s.description)}</p>" if s.description else "",
        "<ul>",
        f"<li>scenario <b>{e(s.spec.scenario.name)}</b> on parameter set "
        f"<b>{e(s.spec.params.name)}</b>, {s.spec.duration:g} s, rtol {s.spec.rtol:g}</li>",
        f"<li>{result.n_runs} runs, {result.n_failed} failed, {result.wall_time:.2f} s; "
        f"seed {s.seed}</li>",
        f"<li>study file: {e(s.path)}</li></ul>",
    ]
    for w in result.warnings:
        parts.append(f"<p class='warn'>⚠ {e(w)}</p>")
    for n in result.notes:
        parts.append(f"<p>{e(n)}</p>")
    for name, img in images.items():
        parts.append(f"<h2>{e(name)}</h2><img src='data:image/png;base64,{img}'>")
    for name, table in result.tables.items():
        if name == "temperature_bands":
            table = table.iloc[:: max(1, len(table) // 30)]
        parts.append(f"<h2>{e(title(name))}</h2>")
        parts.append(
            display_table(name, table).to_html(
                index=name in WIDE_TABLES,
                float_format=lambda v: f"{v:.4g}",
                na_rep="",
                border=0,
            )
        )
    parts.append("</body></html>")
    return "\n".join(p for p in parts if p)
