"""What ``cstsim optimise`` writes: the best start(s) as scenario files ready for
``cstsim run``, the candidates and the best set as tables, figures (the front or the
search's progress, the profiles, the best start against the default) and an HTML
report."""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

import numpy as np

from ..files import RunOutput, write_table
from ..model.simulation import simulate
from ..model.units import display_unit
from ..text import frame_markdown
from .optimise import METRIC_UNITS, Evaluator, Outcome, Problem, default_profile

MAX_SCENARIOS = 5  # scenario files written for a Pareto set: its ends and points between


def save(out: Outcome, directory: str | Path, overwrite: bool = False) -> list:
    """Every file of an optimisation into ``directory`` (all at once)."""
    prob = out.problem
    with RunOutput(directory, overwrite=overwrite) as run:
        table = out.table.copy()
        table.attrs["units"] = _units(prob, table.columns)
        write_table(run.path("candidates.csv"), table, run_id=run.run_id)
        best = out.best_rows.copy()
        best.attrs["units"] = table.attrs["units"]
        write_table(run.path("best.csv"), best, run_id=run.run_id)
        run.write_text("best.md", frame_markdown(_shown(prob, best)) + "\n")
        picks = _picks(out)
        names = []
        for k, i in enumerate(picks, start=1):
            name = "best.toml" if len(picks) == 1 else f"best-{k}.toml"
            run.write_text(name, scenario_toml(prob, np.array(_x(prob, out, i)), out, i))
            names.append(name)
        images = {}
        for name, fig in figures(out, picks).items():
            p = run.path(f"{name}.png")
            fig.savefig(p, dpi=110, metadata={"Description": run.run_id})
            images[name] = base64.b64encode(p.read_bytes()).decode()
            from ..model.figures import plt

            plt.close(fig)
        run.write_text("report.html", _html(out, images, names))
        return run.commit(summary(out, names))


def _x(prob: Problem, out: Outcome, i: int) -> list[float]:
    return [float(out.table[v.name].iloc[i]) for v in prob.variables]


def _picks(out: Outcome) -> list[int]:
    """The best candidate, or up to MAX_SCENARIOS points spread along the front."""
    best = out.best
    if len(best) <= MAX_SCENARIOS:
        return list(best)
    idx = np.unique(np.linspace(0, len(best) - 1, MAX_SCENARIOS).round().astype(int))
    return [best[i] for i in idx]


def _file_label(picks: list[int], k: int, i: int) -> str:
    """A pick as its scenario file names it, with its row in candidates.csv."""
    name = "best.toml" if len(picks) == 1 else f"best-{k + 1}.toml"
    return f"{name} (candidate {i})"


def _units(prob: Problem, columns) -> dict[str, str]:
    units = {v.name: v.unit for v in prob.variables}
    units.update({k: METRIC_UNITS.get(k, "") for k in columns if k not in units})
    return units


def best_table(out: Outcome, picked: bool = False):
    """The best candidate(s) for people, in engineering units (``picked``: only those
    written as scenario files, labelled by their file)."""
    best = out.best_rows.copy()
    if picked:
        picks = _picks(out)
        best = out.table.loc[picks].copy()
        best.index = ["best.toml"] if len(picks) == 1 else [
            f"best-{k}.toml" for k in range(1, len(picks) + 1)]  # fmt: skip
    best.attrs["units"] = _units(out.problem, out.table.columns)
    return _shown(out.problem, best)


def _shown(prob: Problem, best):
    """The best set for people: decisions, objectives and constrained results, in
    engineering units."""
    cols = [v.name for v in prob.variables] + list(prob.objectives)
    cols += [c.name for c in prob.constraints if c.name not in cols]
    shown = best[cols].copy()
    header = []
    for c in cols:
        unit = best.attrs["units"].get(c, "")
        eng, f = display_unit(unit, "engineering")
        shown[c] = shown[c] * f
        header.append(f"{c} [{eng}]" if eng else c)
    shown.columns = header
    return shown


def scenario_toml(prob: Problem, x: np.ndarray, out: Outcome, i: int) -> str:
    """A scenario file for ``cstsim run`` of candidate ``x``: the study's scenario and
    set, its overrides and the candidate's decisions (and its profile as a table)."""
    scn, spec = prob.spec.scenario, prob.spec
    lines = [
        f"# The start found by cstsim optimise ({prob.name}, {out.method}), candidate {i}.",
        "# Run it with: cstsim run THIS_FILE",
        "",
        "[scenario]",
        f"description = {_q(f'{prob.name}: optimised start (candidate {i})')}",
        f"params = {_q(spec.params.ref or spec.params.name)}",
        f'duration = "{spec.duration!r} s"',
        f'output_interval = "{scn.output_interval!r} s"',
        f"kinematics = {_q(scn.kinematics)}",
        f"clutch_control = {_q(scn.clutch_control)}",
        "",
        "[overrides]",
    ]
    overrides = {**scn.overrides, **prob.overrides}
    for v, xi in zip(prob.variables, x, strict=True):
        if v.is_parameter:
            overrides[v.name] = f"{float(xi)!r} {v.unit}".strip() if v.unit else float(xi)
    for k, val in overrides.items():
        lines.append(f"{_q(k)} = {_value(val)}")
    ev = Evaluator(prob)
    profile = ev.profile_of(x)
    if profile.needs_table:
        t, w = profile.table(prob.ring_free)
        lines += [
            "",
            f"# the ring-speed reference of a {profile.shape} profile (rad/s): pre-tension "
            f"{profile.pretension_speed:.3g} of full speed over {profile.pretension_time:.3g} s, "
            f"then {profile.ramp_time:.4g} s",
            "[inputs.ring_speed_reference]",
            "time = [" + ", ".join(f"{v!r}" for v in t) + "]",
            "value = [" + ", ".join(f"{v!r}" for v in w) + "]",
        ]
    return "\n".join(lines) + "\n"


def _q(text: str) -> str:
    """A TOML basic string (JSON's escapes are TOML's)."""
    return json.dumps(str(text))


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    return _q(str(v))


def summary(out: Outcome, scenario_files: list[str]) -> dict:
    prob = out.problem
    best = out.best_rows
    return {
        "kind": "optimise",
        "study": prob.name,
        "scenario": prob.spec.scenario.name,
        "parameter_set": prob.spec.params.name,
        "method": out.method,
        "objectives": prob.objectives,
        "constraints": [c.text for c in prob.constraints],
        "variables": {
            v.name: {"low": v.low, "high": v.high, "unit": v.unit} for v in prob.variables
        },
        "robust": None
        if prob.robust is None
        else {
            "samples": prob.robust.samples,
            "statistic": prob.robust.statistic,
            "probability": prob.robust.probability,
            "factors": [f.name for f in prob.robust.factors],
        },
        "candidates": len(out.table),
        "runs": out.evaluations.runs,
        "wall_time": out.wall_time,
        "batch_time": out.evaluations.batch_time,
        "best": best.to_dict(orient="records"),
        "default": out.default,
        "margins": margins(out),
        "scenario_files": scenario_files,
        "notes": out.notes,
        "units": _units(prob, out.table.columns),
    }


def margins(out: Outcome) -> list[dict]:
    """Each constraint's margin at the best candidate (positive: kept, by that much, in
    the limit's unit; a robust study: at the probability-quantile, with the share of
    samples that keep it) and its words for people (``text``)."""
    prob = out.problem
    rows = []
    i = out.best[0]
    for c in prob.constraints:
        key = c.name if prob.robust is None else f"quantile:{c.text}"
        v = float(out.table[key].iloc[i])
        m = (c.value - v) if c.upper else (v - c.value)
        ok = math.isfinite(m)
        text = f"{m:.4g} {c.unit}".strip() if ok else "not reached (a run failed or never locked)"
        row: dict = {"constraint": c.text, "value": v, "margin": m if ok else None, "unit": c.unit}
        if prob.robust is not None:
            row["share"] = share = float(out.table[f"share:{c.text}"].iloc[i])
            text += (
                f" at the {prob.robust.probability:.0%} quantile; kept in {share:.1%} of the "
                f"{prob.robust.samples} samples"
            )
        row["text"] = text
        rows.append(row)
    return rows


def figures(out: Outcome, picks: list[int]) -> dict:
    from ..model.figures import TITLE_SIZE, plt, provenance, set_overrides

    prob = out.problem
    title = provenance(f"optimisation {prob.name}: {prob.spec.scenario.name}", prob.spec.params,
                       set_overrides(prob.spec.params))  # fmt: skip
    figs = {"search": _search(out, plt, title, TITLE_SIZE)}
    figs["profiles"] = _profiles(out, picks, plt, title, TITLE_SIZE)
    figs["best_vs_default"] = _best_vs_default(out, picks[0], plt, title, TITLE_SIZE)
    return figs


def _label(name: str, unit: str) -> tuple[str, float]:
    eng, f = display_unit(unit, "engineering")
    return f"{name} [{eng or '-'}]", f


def _search(out: Outcome, plt, title: str, size: int):
    prob, t = out.problem, out.table
    fig, ax = plt.subplots(figsize=(8, 5), layout="constrained")
    feas = t["feasible"].to_numpy()
    o1 = prob.objectives[0]
    y1, f1 = _label(o1, METRIC_UNITS.get(o1, ""))
    if len(prob.objectives) >= 2:
        o2 = prob.objectives[1]
        y2, f2 = _label(o2, METRIC_UNITS.get(o2, ""))
        ax.scatter(
            t[o1][~feas] * f1, t[o2][~feas] * f2, s=10, c="0.75", label="breaks a constraint"
        )
        ax.scatter(t[o1][feas] * f1, t[o2][feas] * f2, s=12, c="C0", label="keeps every constraint")
        b = out.best_rows.sort_values(o1)
        ax.plot(b[o1] * f1, b[o2] * f2, "o-", c="C3", ms=5, label="Pareto front")
        ax.set_xlabel(y1)
        ax.set_ylabel(y2)
        what = f"{len(t)} candidates, {len(out.best)} on the front"
    else:
        n = np.arange(1, len(t) + 1)
        ax.scatter(n[~feas], t[o1][~feas] * f1, s=10, c="0.75", label="breaks a constraint")
        ax.scatter(n[feas], t[o1][feas] * f1, s=12, c="C0", label="keeps every constraint")
        i = out.best[0]
        ax.scatter([i + 1], [t[o1].iloc[i] * f1], s=60, marker="*", c="C3", label="best", zorder=3)
        ax.set_xlabel("candidate [-]")
        ax.set_ylabel(y1)
        what = f"{len(t)} candidates, {out.method}"
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    fig.suptitle(f"{title}\n{what}", fontsize=size)
    return fig


def _profiles(out: Outcome, picks: list[int], plt, title: str, size: int):
    prob = out.problem
    ev = Evaluator(prob)
    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    nominal = default_profile(prob)
    end = max(ev.profile_of(np.array(_x(prob, out, i))).end for i in picks)
    end = max(end, nominal.end) * 1.1
    t = np.linspace(0.0, end, 600)
    ax.plot(t, nominal.belt_fraction(t) * 100, "--", c="0.4", label="the default start")
    for k, i in enumerate(picks):
        p = ev.profile_of(np.array(_x(prob, out, i)))
        ax.plot(t, p.belt_fraction(t) * 100, c=f"C{k}", label=_file_label(picks, k, i))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("belt speed asked for [% of full speed]")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.suptitle(f"{title}\nstart profiles ({prob.profile.shape})", fontsize=size)
    return fig


def _best_vs_default(out: Outcome, i: int, plt, title: str, size: int):
    prob = out.problem
    ev = Evaluator(prob)
    runs = {}
    for label, spec in (
        ("the default start", prob.default_spec or prob.spec),
        (_file_label(_picks(out), 0, i), ev.spec_of(np.array(_x(prob, out, i)))),
    ):
        runs[label] = simulate(spec.scenario, spec.params, duration=spec.duration)
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, layout="constrained")
    for k, (label, r) in enumerate(runs.items()):
        o = r.outputs
        style = "--" if k == 0 else "-"
        axes[0].plot(
            o["time"],
            -o["omega_carrier"] / max(1e-12, float(np.max(np.abs(o["omega_carrier"])))) * 100,
            style,
            c=f"C{k}",
            label=label,
        )  # noqa: E501
        axes[1].plot(o["time"], o["disc_temperature"], style, c=f"C{k}", label=label)
    axes[0].set_ylabel("belt speed [% of its end speed]")
    axes[1].set_ylabel("separator disc temperature [°C]")
    axes[1].set_xlabel("time [s]")
    for a in axes:
        a.legend(fontsize=7, loc="lower right")
        a.grid(alpha=0.3)
    s0, s1 = (r.summary for r in runs.values())
    fig.suptitle(
        f"{title}\nclutch heat {s0['clutch_heat'] / 1e6:.4g} → {s1['clutch_heat'] / 1e6:.4g} MJ, "
        f"peak {s0['peak_disc_temperature']:.1f} → {s1['peak_disc_temperature']:.1f} °C",
        fontsize=size,
    )
    return fig


def _html(out: Outcome, images: dict[str, str], scenario_files: list[str]) -> str:
    prob = out.problem
    e = html.escape
    best = out.best_rows.copy()
    best.attrs["units"] = _units(prob, out.table.columns)
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>cstsim optimise: {e(prob.name)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse;font-size:13px;margin:0.5em 0 1.5em}"
        "td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}th{background:#eee}"
        "img{max-width:100%}</style></head><body>",
        f"<h1>Start optimisation: {e(prob.name)}</h1>",
        f"<p>{e(prob.description)}</p>" if prob.description else "",
        "<ul>",
        f"<li>scenario <b>{e(prob.spec.scenario.name)}</b> on <b>{e(prob.spec.params.name)}</b>"
        f", {prob.spec.duration:g} s; profile {e(prob.profile.shape)}</li>",
        f"<li>objectives: {e(', '.join(prob.objectives))}; constraints: "
        f"{e(', '.join(c.text for c in prob.constraints) or 'none')}</li>",
        f"<li>{out.method}: {len(out.table)} candidates, {out.evaluations.runs} runs in "
        f"{out.wall_time:.1f} s ({out.evaluations.batch_time:.1f} s in the batch engine)</li>",
        f"<li>scenario files: {e(', '.join(scenario_files))} (cstsim run FILE)</li></ul>",
    ]
    parts += [f"<p>{e(n)}</p>" for n in out.notes]
    parts.append("<h2>Best</h2>" + _table_html(_shown(prob, best)))
    parts.append("<h2>Constraint margins at the best</h2><ul>")
    for m in margins(out):
        parts.append(f"<li>{e(m['constraint'])}: margin {e(m['text'])}</li>")
    parts.append("</ul>")
    for name, img in images.items():
        parts.append(f"<h2>{e(name.replace('_', ' '))}</h2><img src='data:image/png;base64,{img}'>")
    parts.append("</body></html>")
    return "\n".join(parts)


def _table_html(frame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in frame.columns)
    rows = [
        "<tr>"
        + "".join(
            f"<td>{v:.4g}</td>" if isinstance(v, float) else f"<td>{html.escape(str(v))}</td>"
            for v in r
        )
        + "</tr>"  # noqa: E501
        for r in frame.itertuples(index=False)
    ]
    return f"<table><tr>{head}</tr>{''.join(rows)}</table>"
