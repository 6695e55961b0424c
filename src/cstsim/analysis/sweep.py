"""Sweeps: a grid of runs over one or two (or more) parameters, through the batch
engine, with a table and a figure of chosen results against the swept values.

    cstsim sweep cst-start --vary controller.ramp_time=30s..90s:7
    cstsim sweep cst-start --vary controller.ramp_time=30s..90s:7 --vary load.scale=0.8..1.2:5

An axis is ``NAME=LOW..HIGH:N`` (N evenly spaced values, ends included) or
``NAME=V1,V2,...``; values take units. ``NAME`` is a parameter or a multiplier of
:mod:`cstsim.model.scales` (``load.scale``, ``clutch.area_scale``, ...)."""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..core import PARAMETERS
from ..errors import ParameterError
from ..files import RunOutput, write_table
from ..model.drives import DRIVE_RESULTS
from ..model.output import OutputOptions
from ..model.scales import SCALES, name_problem
from ..model.units import UnitError, display_unit, to_unit
from ..text import frame_markdown, suggest
from .batch import RESULT_NAMES, RunSpec, result_units, run_batch
from .limits import Limit, channels, judge, judge_drives

MAX_RUNS = 100_000  # a grid beyond this is a study, not a sweep
DEFAULT_OUTPUTS = ("peak_disc_temperature", "clutch_heat", "lockup_time")
SERIES_POINTS = 401  # samples of a channel judged by a limit, per run

_RANGE = re.compile(r"^(?P<lo>.+?)\.\.(?P<hi>.+?):(?P<n>\d+)$")


@dataclass(frozen=True)
class Axis:
    name: str
    values: tuple[float, ...]  # SI
    unit: str

    @property
    def label(self) -> str:
        unit, _ = display_unit(self.unit, "engineering")
        return f"{self.name} [{unit or '-'}]"

    def text(self, value: float) -> str:
        """One of its values in engineering units, with the unit."""
        unit, f = display_unit(self.unit, "engineering")
        return f"{value * f:.6g} {unit}".rstrip()

    def shown(self) -> np.ndarray:
        """The values in engineering units, for tables and figures."""
        return np.asarray(self.values) * display_unit(self.unit, "engineering")[1]


def parse_axis(text: str) -> Axis:
    """``NAME=LOW..HIGH:N`` or ``NAME=V1,V2,...`` (values with units)."""
    name, sep, body = text.partition("=")
    name = name.strip()
    if not sep or not name or not body.strip():
        raise ParameterError(f"--vary {text}: expected NAME=LOW..HIGH:N or NAME=V1,V2,...")
    why = name_problem(name)
    if why == "" and name.startswith("scenario."):
        raise ParameterError(
            f"--vary {text}: {name!r} is a scenario setting, which a sweep does not vary; "
            f"give it for every run with --set {name}=..., or run one sweep per value"
        )
    if why == "":
        known = [*PARAMETERS, *SCALES]
        raise ParameterError(f"--vary {text}: {name!r} is not a parameter{suggest(name, known)}")
    if why is not None:
        raise ParameterError(f"--vary {text}: {why}")
    unit = "" if name in SCALES else PARAMETERS[name].unit
    try:
        m = _RANGE.match(body.strip())
        if m:
            n = int(m.group("n"))
            if n < 1:
                raise ParameterError(f"--vary {text}: N must be at least 1")
            lo, hi = (to_unit(_spaced(m.group(k)), unit) for k in ("lo", "hi"))
            # to 12 digits: 0.3..0.7:5 has 0.4, which a run's --set 0.4 reruns to the last
            # bit, not linspace's 0.39999999999999997
            values = tuple(float(f"{v:.12g}") for v in np.linspace(lo, hi, n))
        else:
            values = tuple(to_unit(_spaced(v), unit) for v in body.split(","))
    except UnitError as exc:
        raise ParameterError(f"--vary {text}: {exc}") from None
    if not all(math.isfinite(v) for v in values):
        raise ParameterError(f"--vary {text}: the values must be finite")
    return Axis(name, values, unit)


def _spaced(raw: str) -> object:
    """``30s`` -> ``"30 s"``, ``12`` -> 12.0: a unit may follow the number directly."""
    raw = raw.strip()
    m = re.match(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*)$", raw)
    if not m:
        return raw
    return f"{m.group(1)} {m.group(2)}" if m.group(2) else float(m.group(1))


@dataclass
class SweepResult:
    spec: RunSpec
    axes: list[Axis]
    outputs: list[str]
    limits: list[Limit]
    table: pd.DataFrame  # SI: one row per run, the axes' values, the results, status
    verdicts: list[list] = field(default_factory=list)  # per run, one per limit
    overrides: dict = field(default_factory=dict)  # the --set values every run had
    wall_time: float = 0.0

    @property
    def n_failed(self) -> int:
        return int((self.table["status"] != 0).sum())

    @property
    def passed(self) -> list[bool]:
        return [all(v.passed for v in row) for row in self.verdicts]


def run_sweep(
    spec: RunSpec,
    axes: Sequence[Axis],
    outputs: Sequence[str] = DEFAULT_OUTPUTS,
    limits: Sequence[Limit] = (),
    **options,
) -> SweepResult:
    """Every point of the grid of ``axes``, run in the C batch engine."""
    axes, outputs = list(axes), list(outputs)
    units = result_units(spec)
    bad = [o for o in outputs if o not in units]
    if bad:
        drives = (
            f"; and each follower's ({', '.join(d.name for d in spec.scenario.drives)}) as "
            f"<drive>.<result>: {', '.join(DRIVE_RESULTS)}"
            if spec.drives is not None
            else ""
        )
        head = "(the head drive's, unprefixed) " if drives else ""
        raise ParameterError(
            [
                f"--output {o}: not a run result{suggest(o, list(units))}; results are "
                f"{head}{', '.join(RESULT_NAMES)}{drives}"
                for o in bad
            ]
        )
    twice = sorted({a.name for a in axes if [b.name for b in axes].count(a.name) > 1})
    if twice:
        raise ParameterError(f"--vary: {', '.join(twice)} given twice")
    n = math.prod(len(a.values) for a in axes)
    if n > MAX_RUNS:
        raise ParameterError(
            f"--vary: the grid has {n:,} points; a sweep takes at most {MAX_RUNS:,} "
            "(use fewer values, or a study: cstsim sensitivity)"
        )
    grid = np.array(list(itertools.product(*(a.values for a in axes))), dtype=float)
    series = channels(limits)
    res = run_batch(
        spec,
        [a.name for a in axes],
        grid,
        series=series,
        n_samples=SERIES_POINTS,
        label="sweep",
        **options,
    )
    table = res.table
    verdicts = []
    for i in range(len(table)):
        row = {k: float(table[k].iloc[i]) for k in RESULT_NAMES}
        if spec.drives is not None:  # every drive judged, as a run judges them
            each = [("head", row, None)] + [
                (d.name, {k: float(table[f"{d.name}.{k}"].iloc[i]) for k in DRIVE_RESULTS}, None)
                for d in spec.scenario.drives
            ]
            verdicts.append(judge_drives(limits, each))
            continue
        s = {c: res.sampled()[i, :, j] for j, c in enumerate(series)} if series else None
        verdicts.append(judge(limits, row, s))
    out = SweepResult(spec, axes, outputs, list(limits), table, verdicts)
    if limits:
        out.table["passed"] = out.passed
    return out


def shown_table(res: SweepResult) -> pd.DataFrame:
    """The table for people: the axes and the chosen results in engineering units."""
    cols = {}
    units = {}
    for a in res.axes:
        unit, f = display_unit(a.unit, "engineering")
        cols[a.name] = res.table[a.name].to_numpy() * f
        units[a.name] = unit
    for o in res.outputs:
        unit, f = display_unit(result_units(res.spec).get(o, ""), "engineering")
        cols[o] = res.table[o].to_numpy() * f
        units[o] = unit
    if res.limits:
        cols["passed"] = np.array(res.passed)
        units["passed"] = ""
    cols["status"] = res.table["status"].to_numpy()
    units["status"] = ""
    frame = pd.DataFrame(cols)
    frame.attrs["units"] = units
    return frame


def with_units(shown: pd.DataFrame) -> pd.DataFrame:
    """``shown_table``'s frame with each column's unit in its name, ``name [unit]``."""
    header = [f"{c} [{u}]" if u else c for c, u in shown.attrs["units"].items()]
    return shown.set_axis(header, axis=1)


def save(
    res: SweepResult,
    directory: str | Path,
    output: OutputOptions | None = None,
    overwrite: bool = False,
    plot: bool = True,
) -> list[Path]:
    """``sweep.csv`` (every result, SI or engineering units), ``sweep.md`` (the chosen
    results), ``sweep.png`` and ``summary.json``."""
    output = output or OutputOptions()
    with RunOutput(directory, overwrite=overwrite) as run:
        full = res.table.copy()
        # the parameters a multiplier sets (load.scale: load.inertia, ...) in their own
        units = {c: PARAMETERS[c].unit for c in full.columns if c in PARAMETERS}
        units |= {a.name: a.unit for a in res.axes} | result_units(res.spec)
        units |= {"status": "", "error": "", "passed": ""}
        for col in full.columns:
            unit, f = display_unit(units.get(col, ""), output.units)
            if f != 1.0 and col in units:
                full[col] = full[col] * f
            units[col] = unit
        full.attrs["units"] = units
        write_table(
            run.path(f"sweep.{output.format}"),
            full,
            output.format,
            output.decimal_comma,
            run.run_id,
        )
        md = frame_markdown(with_units(shown_table(res)))
        run.write_text("sweep.md", md + "\n")
        if plot:
            from ..model.figures import plt

            fig = figure(res)
            fig.savefig(run.path("sweep.png"), dpi=110, metadata={"Description": run.run_id})
            plt.close(fig)
        return run.commit(summary(res, output))


def summary(res: SweepResult, output: OutputOptions) -> dict:
    spec = res.spec
    return {
        "kind": "sweep",
        "scenario": spec.scenario.name,
        "parameter_set": spec.params.name,
        "parameter_set_files": spec.params.files,
        "duration": spec.duration,
        "axes": {a.name: {"values": list(a.values), "unit": a.unit} for a in res.axes},
        "outputs": res.outputs,
        "overrides": {k: str(v) for k, v in res.overrides.items()},
        # with several drives: the followers, whose results are <drive>.<result>
        "drives": [d.name for d in spec.scenario.drives] if spec.drives is not None else [],
        "runs": len(res.table),
        "failed_runs": res.n_failed,
        "limits": [[v.describe() for v in row] for row in res.verdicts] if res.limits else [],
        "limits_passed": all(res.passed) if res.limits else None,
        "output": output.describe(),
    }


def judged_by(limit: Limit, result: str) -> bool:
    """Whether ``limit`` judges ``result``: its own, or a follower's of the same name
    (``tail.clutch_heat`` under ``clutch_heat<=20MJ``, every drive being judged)."""
    return limit.result is not None and (
        result == limit.result or result.endswith(f".{limit.result}")
    )


def figure(res: SweepResult):
    """One panel per chosen result: a line against one swept parameter, a filled contour
    over two (the other axes, if any, at their first value); a limit as a dashed line."""
    from ..model.figures import TITLE_SIZE, plt, provenance, set_overrides

    k = len(res.outputs)
    fig, axs = plt.subplots(k, 1, figsize=(7.5, 2.6 * k + 0.6), squeeze=False, layout="constrained")
    t = res.table
    a0 = res.axes[0]
    keep = np.ones(len(t), dtype=bool)
    for extra in res.axes[2:]:
        keep &= t[extra.name].to_numpy() == extra.values[0]
    for ax, o in zip(axs[:, 0], res.outputs, strict=True):
        unit, f = display_unit(result_units(res.spec).get(o, ""), "engineering")
        ylab = f"{o} [{unit or '-'}]"
        y = t[o].to_numpy() * f
        if len(res.axes) == 1:
            ax.plot(a0.shown(), y[keep], "o-", ms=4, label="runs")
            ax.set_xlabel(a0.label)
            ax.set_ylabel(ylab)
            for lim in res.limits:
                if judged_by(lim, o):
                    ax.axhline(lim.value * f, ls="--", color="C3", lw=1, label=lim.text)
                    ax.legend(fontsize=7, loc="best")
        else:
            a1 = res.axes[1]
            z = y[keep].reshape(len(a0.values), len(a1.values))
            cs = ax.contourf(a0.shown(), a1.shown(), z.T, levels=12, cmap="viridis")
            fig.colorbar(cs, ax=ax, label=ylab)
            for lim in res.limits:
                if judged_by(lim, o) and np.nanmin(z) < lim.value * f < np.nanmax(z):
                    ax.contour(
                        a0.shown(), a1.shown(), z.T, [lim.value * f], colors="C3", linestyles="--"
                    )
            ax.set_xlabel(a0.label)
            ax.set_ylabel(a1.label)
        ax.grid(alpha=0.3)
    spec = res.spec
    title = provenance(f"sweep of {spec.scenario.name}", spec.params, set_overrides(spec.params))
    over = " and ".join(a.name for a in res.axes[:2])
    fig.suptitle(f"{title}\n{len(res.table)} runs over {over}", fontsize=TITLE_SIZE)
    return fig
