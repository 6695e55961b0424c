"""Sensitivity and uncertainty analyses of a study (thesis Ch. 6 and beyond).

- :func:`run_oat`: one at a time, each factor moved by +-10 % and +-20 % as in the
  thesis, with its Table 6.1 (R_comp) and Table 6.2 (largest temperature
  difference), the nominal and perturbed temperature curves (Appendix B) and a
  tornado chart.
- :func:`run_sobol`, :func:`run_morris`: global indices with SALib.
- :func:`run_mc`: Monte Carlo propagation: percentile bands of the disc
  temperature and the distribution of the outputs.

All of them sample centrally from the study's seed, evaluate through
:func:`cstsim.batch.run_task` (any executor, or a Dask cluster) and return an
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
import io
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .batch import RESULT_UNITS, BatchResult, SimulationTask, run_task  # noqa: E402
from .errors import CstError  # noqa: E402
from .study import Factor, Study  # noqa: E402

DEFAULT_STEPS = (0.2, 0.1, -0.1, -0.2)
_trapezoid = getattr(np, "trapezoid", None) or np.trapz


class AnalysisError(CstError, RuntimeError):
    """An analysis could not be completed (e.g. too many failed runs)."""


@dataclass
class Analysis:
    kind: str
    study: Study
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, object] = field(default_factory=dict)  # name -> figure or its builder
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    runs: pd.DataFrame | None = None
    wall_time: float = 0.0

    @property
    def n_runs(self) -> int:
        return 0 if self.runs is None else len(self.runs)

    @property
    def n_failed(self) -> int:
        return 0 if self.runs is None else int((self.runs["status"] != 0).sum())


def _evaluate(study: Study, x: np.ndarray, *, series: bool, points: int, **options) -> BatchResult:
    names = study.parameter_names()
    task = SimulationTask(
        study.spec, tuple(names), ("disc_temperature",) if series else (), points if series else 0
    )
    res = run_task(task, names, study.parameter_values(x), **options)
    for j, f in enumerate(study.factors):
        res.table.insert(j, f"factor:{f.name}", x[:, j])
    if series:
        res.times = np.linspace(0.0, study.spec.duration, points)
        res.channels = ["disc_temperature"]
    return res


def _pct(step: float) -> str:
    return f"{step * 100:+.0f}%"


# ---- one at a time ------------------------------------------------------------------


def run_oat(study: Study, *, steps=None, **options) -> Analysis:
    """Thesis Ch. 6: each factor alone moved by the relative ``steps``."""
    t0 = time.perf_counter()
    steps = tuple(steps or study.setting("oat", "steps", DEFAULT_STEPS))
    points = int(study.setting("oat", "series_points", 601))
    out = Analysis("oat", study)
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
    res = _evaluate(study, np.array(rows), series=True, points=points, label="OAT", **options)
    res.table.insert(0, "factor", [lab[0] for lab in labels])
    res.table.insert(1, "step", [lab[1] for lab in labels])
    out.runs = res.table
    if res.table["status"].iloc[0] != 0:
        raise AnalysisError(f"the nominal run failed: {res.table['error'].iloc[0]}")
    t = res.times
    temp = res.series[:, :, 0]
    t_nom = temp[0]
    t_amb = study.spec.params.resolved()["thermal.ambient_temperature"]
    rise = float(np.max(t_nom) - t_amb)
    metrics = []
    for i, (name, s) in enumerate(labels[1:], start=1):
        ok = res.table["status"].iloc[i] == 0
        d = temp[i] - t_nom
        r_comp = float(_trapezoid(d * d, t) / (t[-1] - t[0])) if ok else math.nan
        row = {
            "factor": name,
            "step": s,
            "R_comp": r_comp,
            "R_norm": math.sqrt(r_comp) / rise if ok and rise > 0 else math.nan,
            "dT_max": float(np.max(np.abs(d))) if ok else math.nan,
        }
        for o in study.outputs:
            row[f"d_{o}"] = res.table[o].iloc[i] - res.table[o].iloc[0]
        row["error"] = res.table["error"].iloc[i]
        metrics.append(row)
    m = pd.DataFrame(metrics)
    out.tables["metrics"] = m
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
        rank = (
            m[m["step"].abs() == 0.1]
            .groupby("factor")["R_comp"]
            .mean()
            .sort_values(ascending=False)
        )
        out.tables["ranking"] = pd.DataFrame(
            {
                "factor": [labels_by.get(k, k) for k in rank.index],
                "mean R_comp at +-10% [K^2]": rank.to_numpy(),
            }
        )
    nominal_table = pd.DataFrame({o: [res.table[o].iloc[0]] for o in study.outputs})
    out.tables["nominal"] = nominal_table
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
    _add_failures(out)
    out.wall_time = time.perf_counter() - t0
    return out


def _oat_curves(study, labels, t, temp, steps, only=None):
    names = [f.name for f in study.factors if any(lab[0] == f.name for lab in labels)]
    if only is not None:
        names = [only]
    n = max(1, len(names))
    cols = 3 if n > 4 else min(n, 2)
    nrows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        nrows,
        cols,
        figsize=(4.2 * cols, 2.9 * nrows),
        squeeze=False,
        sharex=True,
        constrained_layout=True,
    )
    cmap = plt.get_cmap("coolwarm")
    lab = {f.name: f.label for f in study.factors}
    for k, name in enumerate(names):
        ax = axes[k // cols][k % cols]
        ax.plot(t, temp[0], color="k", lw=1.4, label="nominal")
        for i, (fname, s) in enumerate(labels):
            if fname == name:
                ax.plot(
                    t,
                    temp[i],
                    lw=0.9,
                    color=cmap(0.5 + s / (2 * max(abs(x) for x in steps))),
                    label=_pct(s),
                )
        ax.set_title(lab[name], fontsize=9)
        ax.grid(alpha=0.3)
        if k % cols == 0:
            ax.set_ylabel("T_SD [°C]")
        if k == 0:
            ax.legend(fontsize=7)
    for k in range(n, nrows * cols):
        axes[k // cols][k % cols].axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    title = "disc temperature, nominal and perturbed"
    fig.suptitle(f"{study.name}: {title}" if only is None else title, fontsize=10)
    return fig


def _tornado(study, m, steps):
    lab = {f.name: f.label for f in study.factors}
    key = "d_peak_disc_temperature" if "d_peak_disc_temperature" in m else "dT_max"
    big = max(abs(s) for s in steps)
    small = min(abs(s) for s in steps)
    spans = m.groupby("factor")[key].agg(lambda v: np.nanmax(np.abs(v))).sort_values()
    fig, ax = plt.subplots(figsize=(7, 0.45 * len(spans) + 1.5), constrained_layout=True)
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
    ax.set_xlabel(f"change of the {what} [K]")
    ax.legend(fontsize=7)
    ax.set_title(f"{study.name}: one at a time", fontsize=10)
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
    t0 = time.perf_counter()
    out = Analysis("sobol", study)
    n = int(study.setting("sobol", "n", 1024))
    so = bool(study.setting("sobol", "second_order", False))
    _need_distributions(study)

    def evaluate(x):
        return _evaluate(study, x, series=False, points=0, label="Sobol", **options).table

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
    labels = {f.name: f.label for f in study.factors}
    for o, t in tables.items():
        t = t.copy()
        t.insert(1, "label", [labels[k] for k in t["factor"]])
        out.tables[f"sobol_{o}"] = t
    if tables:
        out.figures["sobol"] = partial(_index_bars, study, tables)
    out.notes.append(
        f"Saltelli/Sobol sequence, n = {n} ({len(runs)} runs), "
        f"{'with' if so else 'without'} second order; 95 % bootstrap intervals."
    )
    _add_failures(out)
    out.wall_time = time.perf_counter() - t0
    return out


def _index_bars(study, tables):
    fig, axes = plt.subplots(
        1, len(tables), figsize=(4.6 * len(tables), 3.8), squeeze=False, constrained_layout=True
    )
    lab = {f.name: f.label for f in study.factors}
    for ax, (o, t) in zip(axes[0], tables.items(), strict=False):
        y = np.arange(len(t))
        ax.barh(y - 0.2, t["S1"], 0.4, xerr=t["S1_conf"], label="first order S1", color="C0")
        ax.barh(y + 0.2, t["ST"], 0.4, xerr=t["ST_conf"], label="total ST", color="C1")
        ax.set_yticks(y, [lab[k] for k in t["factor"]], fontsize=7)
        ax.set_title(o, fontsize=9)
        ax.set_xlim(left=min(0.0, float(np.nanmin(t[["S1", "ST"]].to_numpy())) - 0.05))
        ax.grid(alpha=0.3, axis="x")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{study.name}: Sobol indices (95 % intervals)", fontsize=10)
    return fig


def run_morris(study: Study, **options) -> Analysis:
    from SALib.analyze import morris as analyze
    from SALib.sample import morris as sample

    t0 = time.perf_counter()
    out = Analysis("morris", study)
    _need_distributions(study)
    r = int(study.setting("morris", "trajectories", 20))
    levels = int(study.setting("morris", "levels", 4))
    problem = _problem(study.factors)
    u = sample.sample(problem, r, num_levels=levels, seed=study.seed)
    res = _evaluate(
        study, to_values(study.factors, u), series=False, points=0, label="Morris", **options
    )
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
        fig, axes = plt.subplots(
            1, len(tables), figsize=(4.6 * len(tables), 3.8), squeeze=False, constrained_layout=True
        )
        for ax, (o, t) in zip(axes[0], tables.items(), strict=False):
            ax.errorbar(t.iloc[:, 2], t.iloc[:, 4], xerr=t["mu_star_conf"], fmt="o", ms=4)
            for _, row in t.iterrows():
                ax.annotate(
                    row["label"],
                    (row.iloc[2], row.iloc[4]),
                    fontsize=6,
                    xytext=(3, 2),
                    textcoords="offset points",
                )
            ax.set_xlabel("mu* (mean |elementary effect| over the range)")
            ax.set_ylabel("sigma")
            ax.set_title(o, fontsize=9)
            ax.grid(alpha=0.3)
        fig.suptitle(f"{study.name}: Morris screening", fontsize=10)
        out.figures["morris"] = fig
    out.notes.append(
        f"Morris, {r} trajectories on a {levels}-level grid ({len(res.table)} runs); "
        "effects are per full range of each factor."
    )
    _add_failures(out)
    out.wall_time = time.perf_counter() - t0
    return out


# ---- Monte Carlo ---------------------------------------------------------------------------


def run_mc(study: Study, **options) -> Analysis:
    t0 = time.perf_counter()
    out = Analysis("mc", study)
    _need_distributions(study)
    n = int(study.setting("mc", "n", 500))
    pcts = list(study.setting("mc", "percentiles", [5, 50, 95]))
    points = int(study.setting("mc", "series_points", 601))
    rng = np.random.default_rng(study.seed)
    x = to_values(study.factors, rng.random((n, len(study.factors))))
    res = _evaluate(study, x, series=True, points=points, label="Monte Carlo", **options)
    out.runs = res.table
    ok = res.table["status"].to_numpy() == 0
    temp = res.series[ok, :, 0]
    if len(temp) == 0:
        raise AnalysisError(
            f"every Monte Carlo run failed; first reason: {res.table['error'].iloc[0]}"
        )
    bands = np.percentile(temp, pcts, axis=0)
    band_table = pd.DataFrame(
        {"time": res.times, **{f"p{p:g}": b for p, b in zip(pcts, bands, strict=True)}}
    )
    out.tables["temperature_bands"] = band_table
    stats_rows = []
    for o in study.outputs:
        y = res.table[o].to_numpy()[ok]
        y = y[np.isfinite(y)]
        row = {"output": o, "unit": RESULT_UNITS.get(o, ""), "runs with a value": len(y)}
        if len(y):
            row.update(
                {
                    "mean": y.mean(),
                    "std": y.std(ddof=1) if len(y) > 1 else math.nan,
                    **{f"p{p:g}": np.percentile(y, p) for p in pcts},
                }
            )
        stats_rows.append(row)
    out.tables["outputs"] = pd.DataFrame(stats_rows)
    if n < 100:
        out.warnings.append(f"n = {n}: percentile bands from fewer than 100 runs are rough")
    fig, (ax1, ax2) = plt.subplots(
        1, 2, figsize=(11, 4), constrained_layout=True, gridspec_kw={"width_ratios": [2, 1]}
    )
    lo, hi = bands[0], bands[-1]
    ax1.fill_between(res.times, lo, hi, color="C3", alpha=0.25, label=f"p{pcts[0]:g}-p{pcts[-1]:g}")
    if len(pcts) >= 3:
        mid = bands[len(pcts) // 2]
        ax1.plot(res.times, mid, color="C3", lw=1.4, label=f"p{pcts[len(pcts) // 2]:g}")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("T_SD [°C]")
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    peak = res.table["peak_disc_temperature"].to_numpy()[ok]
    ax2.hist(peak, bins=min(40, max(10, len(peak) // 10)), color="C3", alpha=0.8)
    for p in (pcts[0], pcts[-1]):
        ax2.axvline(np.percentile(peak, p), color="k", lw=0.8, ls="--")
    ax2.set_xlabel("peak disc temperature [°C]")
    ax2.set_ylabel("runs")
    fig.suptitle(f"{study.name}: Monte Carlo, {int(ok.sum())} runs", fontsize=10)
    out.figures["bands"] = fig
    out.notes.append(f"{n} samples drawn with seed {study.seed} from the factors' laws.")
    _add_failures(out)
    out.wall_time = time.perf_counter() - t0
    return out


# ---- common -----------------------------------------------------------------------------------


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


ANALYSES = {"oat": run_oat, "sobol": run_sobol, "morris": run_morris, "mc": run_mc}


def save(result: Analysis, directory: str | Path) -> list[Path]:
    """Tables (CSV and Markdown), figures (PNG), all runs (CSV) and report.html."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for name, table in result.tables.items():
        index = name in ("r_comp", "r_norm", "dT_max")
        p = out / f"{name}.csv"
        table.to_csv(p, index=index, float_format="%.6g")
        files.append(p)
        p = out / f"{name}.md"
        p.write_text(_markdown(table, index) + "\n")
        files.append(p)
    images = {}
    for name, fig in result.figures.items():
        if callable(fig):
            fig = fig()  # figures are drawn when saved
        p = out / f"{name}.png"
        fig.savefig(p, dpi=110)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=90)
        images[name] = base64.b64encode(buf.getvalue()).decode()
        plt.close(fig)
        files.append(p)
    if result.runs is not None:
        p = out / "runs.csv"
        result.runs.to_csv(p, index=False, float_format="%.9g")
        files.append(p)
    p = out / "report.html"
    p.write_text(_html(result, images))
    files.append(p)
    return files


def _markdown(table: pd.DataFrame, index: bool) -> str:
    t = table.reset_index() if index else table
    cols = [str(c) if str(c) != "index" else "" for c in t.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, row in t.iterrows():
        cells = [f"{v:.4g}" if isinstance(v, (float, np.floating)) else str(v) for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


TITLES = {
    "r_comp": "Table 6.1 analogue: R_comp [K²]",
    "r_norm": "R_norm = sqrt(R_comp) / nominal rise [-]",
    "dT_max": "Table 6.2 analogue: largest temperature difference [K]",
    "ranking": "Ranking by mean R_comp at ±10 %",
    "nominal": "Nominal run",
    "metrics": "All one-at-a-time results",
    "temperature_bands": "Disc temperature percentiles over time",
    "outputs": "Outputs: distribution",
}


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
        if name.startswith("curves_"):
            continue  # the per-factor files repeat the panels of "curves"
        parts.append(f"<h2>{e(name)}</h2><img src='data:image/png;base64,{img}'>")
    for name, table in result.tables.items():
        if name == "temperature_bands":
            table = table.iloc[:: max(1, len(table) // 30)]
        parts.append(f"<h2>{e(TITLES.get(name, name))}</h2>")
        parts.append(
            table.to_html(
                index=name in ("r_comp", "r_norm", "dT_max"),
                float_format=lambda v: f"{v:.4g}",
                border=0,
            )
        )
    parts.append("</body></html>")
    return "\n".join(p for p in parts if p)
