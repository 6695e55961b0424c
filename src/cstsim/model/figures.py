"""Figures of a run, and what every figure of cstsim shares: the provenance line of its
title (:func:`provenance`), numbers with their units (:func:`quantity`), one legend
for an axes and its twin (:func:`twin_legend`) and the marker for texts placed outside
an axes on purpose (:data:`OUTSIDE_AXES`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")  # figures are written to files; set once here, for every module
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import transforms  # noqa: E402

from ..core import PARAMETERS  # noqa: E402
from .params import ParameterSet  # noqa: E402
from .units import RPM_PER_RAD_S as RPM  # noqa: E402

TITLE_WIDTH = 90  # characters of a provenance line before its overrides are cut short
TITLE_SIZE = 9  # pt: the figure title (two lines: provenance, then what the figure shows)
SMALL = 7  # pt: legends, annotations; the smallest text of any figure
# the gid of a text that belongs to an axes but is placed outside its box on purpose
# (labels above the top panel); every other text of an axes lies inside its box
OUTSIDE_AXES = "cstsim:outside-axes"
# parameters whose own origin names an override: cstsim run --set, and the overrides
# given to simulate, replay or a study
OVERRIDE_ORIGINS = ("--set", "override")


def _value_text(name: str, value: object) -> str:
    """An override's value for a title: as written, or a number with its SI unit."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return " ".join(str(value).split())
    info = PARAMETERS.get(name)
    return quantity(float(value), info.unit if info else "")


def provenance(
    subject: str,
    params: ParameterSet,
    overrides: Mapping[str, object] | None = None,
    *,
    width: int = TITLE_WIDTH,
) -> str:
    """The first line of every figure title: what ran, on which parameter set from where,
    with which overrides.

    ``"cst-start on cst-example · thermal.htc=375, clutch.return_spring_force=18 kN"``:
    ``subject`` (a scenario's name, "replay of LOG", "study NAME: SCENARIO"), the set's
    name, its file's name when it is not a built-in set, and the ``overrides`` as
    ``name=value``. Beyond ``width`` characters the overrides that do not fit are cut
    with an ellipsis that counts them ("… +2 more")."""
    head = f"{subject} on {params.name}"
    if params.path is not None and not params.builtin:
        head += f" ({params.path.name})"
    parts = [f"{k}={_value_text(k, v)}" for k, v in (overrides or {}).items()]
    text = head + (" · " + ", ".join(parts) if parts else "")
    if len(text) <= width:
        return text
    if not parts:  # a name longer than the line (a study named by an absolute path)
        return head[: width - 1] + "…"
    shown: list[str] = []
    for p in parts:
        rest = len(parts) - len(shown) - 1
        tail = f", … +{rest} more" if rest else ""
        if len(head + " · " + ", ".join([*shown, p]) + tail) > width:
            break
        shown.append(p)
    if not shown:  # not even the first fits: cut it
        room = max(width - len(head) - len(" · ") - len(f"… +{len(parts) - 1} more") - 1, 8)
        first = parts[0][:room] + "…"
        more = f" +{len(parts) - 1} more" if len(parts) > 1 else ""
        return f"{head} · {first}{more}"
    return f"{head} · {', '.join(shown)}, … +{len(parts) - len(shown)} more"


def set_overrides(params: ParameterSet, origins=OVERRIDE_ORIGINS) -> dict[str, object]:
    """The overrides a parameter set carries (name -> value as given): the parameters
    whose origin is one of ``origins``, those of ``--set`` and of the ``overrides`` of
    :func:`~cstsim.simulate`, the replay and a study."""
    return {
        k: params.text.get(k, params.values.get(k))
        for k, origin in params.origin.items()
        if origin in origins
    }


# an SI unit -> (factor, the unit shown) for numbers in titles and on axes
_SHOWN = {"N": (1e-3, "kN"), "Pa": (1e-5, "bar"), "W": (1e-3, "kW"), "J": (1e-6, "MJ")}


def quantity(value: float, unit: str, digits: int = 4) -> str:
    """A number with its unit for a person: ``18300 N`` -> ``18.3 kN``, ``0.1138`` (no
    unit) -> ``0.1138``; forces in kN, pressures in bar, power in kW, heat in MJ."""
    if not math.isfinite(value):
        return f"{value} {unit}".strip()
    factor, shown = _SHOWN.get(unit, (1.0, unit))
    if unit == "N" and abs(value) < 1e3:
        factor, shown = 1.0, "N"
    shown = {"degC": "°C", "": ""}.get(shown, shown)
    return f"{value * factor:.{digits}g} {shown}".strip()


def twin_legend(ax, twin, **kwargs):
    """One legend for an axes and its twin, drawn on the twin (which lies above the axes,
    so that the twin's lines do not cross the legend)."""
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = twin.get_legend_handles_labels()
    kwargs.setdefault("fontsize", SMALL)
    return twin.legend(h1 + h2, l1 + l2, **kwargs)


def _mark_events(axes, result) -> None:
    """The belt's breakaway and the lockup: a line through every panel, named once above
    the top panel (where no legend is); names closer than a tenth of the width apart go
    on rows of their own."""
    s = result.summary
    t0, t1 = axes[0].get_xlim()
    placed: list[float] = []
    for key, label, style in (
        ("conveyor_breakaway_time", "belt starts", ":"),
        ("lockup_time", "lockup", "--"),
    ):
        t = s.get(key)
        if t is None:
            continue
        for a in axes:
            a.axvline(t, color="0.4", lw=0.8, ls=style)
        x = (t - t0) / (t1 - t0) if t1 > t0 else 0.5
        row = sum(1 for p in placed if abs(p - x) < 0.1)
        placed.append(x)
        top = axes[0]
        shift = transforms.offset_copy(
            top.get_xaxis_transform(), fig=top.figure, y=2 + 10 * row, units="points"
        )
        top.text(
            t,
            1.0,
            label,
            transform=shift,
            va="bottom",
            ha="center",
            fontsize=SMALL,
            color="0.3",
            gid=OUTSIDE_AXES,
        )


def overview(result, path: str | Path | None = None):
    """Five stacked panels: speeds, torques, pressure and force, temperature, HTC; and a
    sixth with an induction motor: its speed and line current."""
    t = result.outputs["time"]
    motor = _has_induction_motor(result)
    fig, axes = plt.subplots(
        5 + motor, 1, figsize=(9, 11 + motor), sharex=True, layout="constrained"
    )
    s = result.summary
    fig.suptitle(
        f"{provenance(result.scenario.name, result.params, s.get('overrides'))}\n"
        f"peak disc temperature {s['peak_disc_temperature']:.1f} °C at "
        f"{s['time_of_peak']:.1f} s, clutch heat {s['clutch_heat'] / 1e6:.3g} MJ",
        fontsize=TITLE_SIZE,
    )
    _speeds(axes[0], result, t)
    _torques(axes[1], result, t)
    _pressure_and_force(axes[2], result, t)
    _temperature(axes[3], result, t)

    ax = axes[4]
    groove = result.params.display("thermal.htc") == "groove-flow"
    ax.plot(
        t,
        result.outputs["htc_table"],
        lw=0.9,
        label="groove flow (undelayed)" if groove else "table (undelayed)",
    )
    ax.plot(t, result.outputs["htc"], label="after delay and lag")
    ax.set_ylabel("HTC [W/m²K]")
    ax.legend(fontsize=SMALL, loc="best")
    if motor:
        _motor(axes[5], result, t)
    axes[-1].set_xlabel("time [s]")

    for a in axes:
        a.grid(alpha=0.3)
    _mark_events(axes, result)
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig


def _has_induction_motor(result) -> bool:
    return (
        result.scenario.kinematics == "gearbox"
        and result.params.display("motor.model") == "induction"
    )


def _motor(ax, result, t) -> None:
    """The induction motor's speed and, where its datasheet gives one, its line current."""
    out = result.outputs
    ax.plot(t, out["omega_motor"] * RPM, color="C0", label="motor speed")
    ax.set_ylabel("motor speed [rpm]")
    if result.summary.get("peak_motor_current") is None:
        ax.legend(fontsize=SMALL, loc="best")
        return
    ax2 = ax.twinx()
    ax2.plot(t, out["motor_current"], color="C1", lw=1.0, label="line current (right)")
    ax2.set_ylabel("line current [A]", color="C1")
    twin_legend(ax, ax2, loc="best")


def _speeds(ax, result, t) -> None:
    out = result.outputs
    if result.scenario.kinematics == "gearbox":
        ax.plot(t, out["omega_ring"] * RPM, label="ring (= slip)")
        ax.plot(t, out["ring_speed_reference"] * RPM, "--", lw=0.9, label="ring reference")
        ax.plot(t, -out["omega_carrier"] * RPM, label="carrier (output), sign flipped")
        ax.plot(t, -out["omega_sun"] * RPM, label="sun, sign flipped")
    else:
        ax.plot(t, out["omega_ring"] * RPM, label="slip speed (prescribed)")
    ax.set_ylabel("speed [rpm]")
    ax.legend(fontsize=SMALL, loc="best")


def _torques(ax, result, t) -> None:
    """The torques; the clutch capacity as a wide pale band under the clutch torque, which
    it equals while the clutch slips, so that both stay visible."""
    out = result.outputs
    gear = result.scenario.kinematics == "gearbox"
    cols = ["tau_clutch"] + (["tau_load", "tau_sun"] if gear else [])
    big = max(float(abs(out[c]).max()) for c in cols) > 5e3
    scale, unit = (1e3, "kN m") if big else (1.0, "N m")
    if gear:
        ax.plot(t, out["tau_load"] / scale, label="load on carrier", zorder=2.2)
        ax.plot(t, out["tau_sun"] / scale, label="sun", zorder=2.2)
    if not result.scenario.torque_driven:
        cap, tau = out["clutch_capacity"], out["tau_clutch"]
        slipping = out["locked"] == 0
        same = bool(
            slipping.any()
            and (abs(cap - tau)[slipping] <= 1e-3 * max(float(abs(cap).max()), 1e-30)).all()
        )
        label = "clutch capacity (band)"
        if same:
            label += ": = clutch torque " + (
                "while slipping" if (~slipping).any() else "(slipping throughout)"
            )
        ax.plot(t, cap / scale, color="C3", lw=5.0, alpha=0.3, solid_capstyle="butt", label=label)
    ax.plot(t, out["tau_clutch"] / scale, color="C2", lw=1.3, label="clutch", zorder=2.5)
    ax.set_ylabel(f"torque [{unit}]")
    ax.legend(fontsize=SMALL, loc="best")


def _pressure_and_force(ax, result, t) -> None:
    out = result.outputs
    scn = result.scenario
    if scn.pressure_driven:
        ax.plot(t, out["pressure"] / 1e5, label="clutch pressure")
        ax.plot(t, out["pressure_command"] / 1e5, "--", lw=0.9, label="valve command")
        ax.set_ylabel("pressure [bar]")
        ax2 = ax.twinx()
        ax2.plot(t, out["applied_force"] / 1e3, color="C3", lw=1.0, label="applied force (right)")
        ax2.set_ylabel("applied force [kN]", color="C3")
        twin_legend(ax, ax2, loc="best")
        return
    label = "applied force"
    if "applied_force" in scn.inputs:
        if scn.clutch_control == "prescribed-torque":
            label += " (prescribed, for the HTC look-up only)"
    elif scn.torque_driven:
        label += " (behind the commanded torque, for the HTC)"
    ax.plot(t, out["applied_force"] / 1e3, color="C3", label=label)
    ax.set_ylabel("applied force [kN]")
    ax.legend(fontsize=SMALL, loc="best")


def _temperature(ax, result, t) -> None:
    out = result.outputs
    ax.plot(t, out["disc_temperature"], color="C3", label="separator disc")
    if out["lube_mass_flow"].max() > 0.0:  # an oil path (docs/model.md section 11)
        if result.params.display("thermal.pack_model") == "three-node":
            ax.plot(t, out["disc_core_temperature"], color="C5", lw=0.9, label="friction discs")
        ax.plot(t, out["oil_outlet_temperature"], color="C0", lw=0.9, label="oil, pack outlet")
        ax.plot(t, out["oil_inlet_temperature"], ":", color="0.4", label="oil, pack inlet")
        if "sump.oil_mass" in result.params.values:
            ax.plot(t, out["sump_temperature"], color="C2", lw=0.9, label="sump")
    else:
        ax.plot(t, out["ambient_temperature"], ":", color="0.4", label="oil (ambient)")
    ax.set_ylabel("temperature [°C]")
    ax2 = ax.twinx()
    ax2.plot(
        t, out["clutch_power"] / 1e3, color="C1", lw=0.9, alpha=0.8, label="clutch power (right)"
    )
    ax2.set_ylabel("clutch power [kW]", color="C1")
    twin_legend(ax, ax2, loc="upper right")


def belt_heatmap(result):
    """The elastic belt: tension along the loop over time (a heat map, the drive pulley at
    0 and 2L, the tail at L), with T1, T2 and the belt speed at the drive pulley below."""
    belt = result.belt
    t = belt.time
    fig, (ax, ax2) = plt.subplots(
        2, 1, figsize=(9, 8), sharex=True, layout="constrained", height_ratios=(3, 1.4)
    )
    s = result.summary.get("belt", {})
    fig.suptitle(
        f"{provenance(result.scenario.name, result.params, result.summary.get('overrides'))}\n"
        f"belt tension: peak {s.get('peak_tension', float('nan')) / 1e3:.0f} kN "
        f"({s.get('peak_dynamic_ratio') or float('nan'):.2f} x steady running), "
        f"{belt.n // 2} elements per strand",
        fontsize=TITLE_SIZE,
    )
    mesh = ax.pcolormesh(
        t, belt.element_positions, belt.tension.T / 1e3, shading="nearest", cmap="viridis"
    )
    fig.colorbar(mesh, ax=ax, label="tension [kN]")
    ax.axhline(belt.length, color="w", lw=0.8, ls="--")
    ax.text(t[0], belt.length, " tail pulley", color="w", va="bottom", fontsize=SMALL)
    for row in result.summary.get("drives", [])[1:]:  # intermediate drives' pulleys
        if "distance" in row:  # on the carry strand, which runs from 2L (head) back to L
            where = 2 * belt.length - row["distance"]
            ax.axhline(where, color="w", lw=0.8, ls=":")
            ax.text(t[0], where, f" {row['name']}", color="w", va="bottom", fontsize=SMALL)
    ax.set_ylabel("position along the belt from the drive pulley [m]\n(return, then carry)")
    ax2.plot(t, belt["t1"] / 1e3, label="T1 (tight side)")
    ax2.plot(t, belt["t2"] / 1e3, label="T2 (slack side)")
    ax2.set_ylabel("tension [kN]")
    ax2.set_xlabel("time [s]")
    ax2.grid(alpha=0.3)
    axv = ax2.twinx()
    axv.plot(t, belt["belt_speed"], color="k", lw=0.8, label="belt speed (right)")
    axv.set_ylabel("belt speed [m/s]")
    lines = ax2.get_lines() + axv.get_lines()
    ax2.legend(lines, [line.get_label() for line in lines], fontsize=SMALL, loc="upper left")
    return fig


def drives_figure(result):
    """Several drives on the belt: each drive's carrier torque, its share of the master's
    against the set ratio, and each drive's separator temperature and clutch heat."""
    t = result.outputs["time"]
    rows = result.summary.get("drives", [])
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True, layout="constrained")
    fig.suptitle(
        f"{provenance(result.scenario.name, result.params, result.summary.get('overrides'))}\n"
        + ", ".join(
            f"{r['name']}: {r['clutch_heat'] / 1e6:.3g} MJ, {r['peak_disc_temperature']:.1f} °C"
            for r in rows
        ),
        fontsize=TITLE_SIZE,
    )
    master = result.outputs["tau_load"]
    runs = [("head", result.outputs, None)] + [
        (d.spec.name, d.outputs, d.share) for d in result.drives
    ]
    for k, (name, out, share) in enumerate(runs):
        color = f"C{k}"
        axes[0].plot(t, out["tau_load"] / 1e3, color=color, lw=1.0, label=name)
        axes[2].plot(t, out["disc_temperature"], color=color, lw=1.0, label=name)
        if share is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(
                    np.abs(master) > 1e-3 * np.max(np.abs(master)), out["tau_load"] / master, np.nan
                )
            axes[1].plot(t, ratio, color=color, lw=0.8, label=f"{name}: carrier torque / head's")
            axes[1].axhline(
                share, color=color, ls="--", lw=0.8, label=f"{name}: set share {share:g}"
            )
            window = next((r["window"] for r in rows if r["name"] == name), None)
            if window:
                axes[1].axvspan(*window, color=color, alpha=0.08)
    axes[0].set_ylabel("carrier torque [kN m]")
    axes[1].set_ylabel("share of a head drive's torque [-]")
    lo = min(d.share for d in result.drives)
    hi = max(d.share for d in result.drives)
    axes[1].set_ylim(min(0.0, lo - 0.5), hi + 0.5)
    axes[2].set_ylabel("separator temperature [°C]")
    axes[2].set_xlabel("time [s]")
    for a in axes:
        a.grid(alpha=0.3)
        a.legend(fontsize=SMALL, loc="best")
    return fig
