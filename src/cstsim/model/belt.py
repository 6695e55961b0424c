"""The belt behind the drive pulley (``load.model = "belt"``): its output rows (the
channels of :data:`cstsim.core.BELT_OUTPUTS`, and for an elastic belt the tension of
every element and the speed of every node along the loop), its summary and the warnings
a conveyor engineer needs (slip on the drive pulley, sag, a slack belt)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..core import BELT_OUTPUTS, CoreModel
from ..files import json_number

BELT_INDEX = {c.name: c.id for c in BELT_OUTPUTS}


def has_belt(scn, pset) -> bool:
    """Whether a run of this scenario on this set has a belt (load.model = belt)."""
    return scn.kinematics == "gearbox" and pset.display("load.model") == "belt"


BELT_TABLE_FORMS = ("wide", "long")


@dataclass
class BeltOutputs:
    """One row per output time: ``rows[:, :len(BELT_OUTPUTS)]`` the channels, then
    ``n`` element tensions and ``n`` node speeds (``n`` = 2 belt.elements, 0 for a
    rigid belt) at the positions ``element_positions`` and ``node_positions`` along the
    loop from the drive pulley, in travel direction (return strand, tail, carry strand)."""

    time: np.ndarray
    rows: np.ndarray
    element_positions: np.ndarray
    node_positions: np.ndarray
    length: float  # of one strand [m]

    @property
    def n(self) -> int:
        return len(self.element_positions)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.rows[:, BELT_INDEX[name]]

    @property
    def tension(self) -> np.ndarray:
        """Element tensions, time x element [N]."""
        k = len(BELT_OUTPUTS)
        return self.rows[:, k : k + self.n]

    @property
    def speed(self) -> np.ndarray:
        """Node speeds, time x node [m/s]."""
        k = len(BELT_OUTPUTS) + self.n
        return self.rows[:, k : k + self.n]

    def channels(self) -> pd.DataFrame:
        df = pd.DataFrame(self.rows[:, : len(BELT_OUTPUTS)], columns=list(BELT_INDEX))
        df.insert(0, "time", self.time)
        df.attrs["units"] = {"time": "s", **{c.name: c.unit for c in BELT_OUTPUTS}}
        return df

    def tension_table(self, form: str = "wide") -> pd.DataFrame:
        """Tension along the belt over time: ``wide`` has a row per time and a column
        per element (its position along the loop in m); ``long`` a row per time and
        element with its position, strand and tension."""
        if form not in BELT_TABLE_FORMS:
            raise ValueError(f"form must be one of {', '.join(BELT_TABLE_FORMS)} (got {form!r})")
        if form == "wide":
            cols = [f"{s:.6g} m" for s in self.element_positions]
            df = pd.DataFrame(self.tension, columns=cols)
            df.insert(0, "time", self.time)
            df.attrs["units"] = {"time": "s", **{c: "N" for c in cols}}
            return df
        nt, ne = self.tension.shape
        strand = np.where(self.element_positions < self.length, "return", "carry")
        df = pd.DataFrame(
            {
                "time": np.repeat(self.time, ne),
                "position": np.tile(self.element_positions, nt),
                "strand": np.tile(strand, nt),
                "tension": self.tension.reshape(-1),
            }
        )
        df.attrs["units"] = {"time": "s", "position": "m", "strand": "", "tension": "N"}
        return df


def collect(model: CoreModel, time: np.ndarray, rows: np.ndarray, length: float) -> BeltOutputs:
    el, nodes = model.belt_positions()
    return BeltOutputs(time, rows, el, nodes, length)


def belt_summary(model: CoreModel, derived: dict, drives: int, energy: dict) -> dict:
    """The belt's part of a run's summary: the core's extremes over the run, the
    closed-form facts (steady running tension, sag and slip limits) and the ratios and
    margins between them; the energy balance of the belt and all its drives."""
    s = model.belt_summary()
    steady = derived["belt.steady_running_tension"]
    out: dict[str, object] = {k: json_number(v) for k, v in s.items()}
    out["drives"] = drives
    out["steady_running_tension"] = steady
    out["peak_dynamic_ratio"] = json_number(s["peak_tension"] / steady)
    out["slip_limit"] = derived["belt.slip_limit"]
    out["sag_tension_carry"] = derived["belt.sag_tension_carry"]
    out["sag_tension_return"] = derived["belt.sag_tension_return"]
    for strand in ("carry", "return"):
        lo, sag = s[f"min_tension_{strand}"], derived[f"belt.sag_tension_{strand}"]
        out[f"sag_margin_{strand}"] = json_number(lo - sag)
    out["energy"] = energy
    return out


def belt_energy(
    summary_core: dict, end: dict, start: dict, drives: int, followers: Sequence[dict] = ()
) -> dict:
    """Input work of all drives = their clutch and mesh heat + their drivetrains' kinetic energy +
    the belt's kinetic and strain energy + the take-up's potential energy + the work of
    the resistances, dampers and take-up friction (docs/model.md section 12): the
    ``drives`` identical head drives of ``summary_core`` and each follower drive's core
    summary in ``followers``."""
    parts = [(drives, summary_core)] + [(1, f) for f in followers]
    w_in = sum(k * s["input_work"] for k, s in parts)
    q = sum(k * s["clutch_heat"] for k, s in parts)
    mesh = sum(k * s["mesh_heat"] for k, s in parts)
    dke_drive = sum(k * (s["kinetic_energy_end"] - s["kinetic_energy_start"]) for k, s in parts)
    terms = {
        "input_work": w_in,
        "clutch_heat": q,
        **({"mesh_heat": mesh} if mesh else {}),
        "drive_kinetic_energy_change": dke_drive,
        "belt_kinetic_energy_change": end["belt_kinetic_energy"] - start["belt_kinetic_energy"],
        "strain_energy_change": end["strain_energy"] - start["strain_energy"],
        "takeup_energy_change": end["takeup_energy"] - start["takeup_energy"],
        "resistance_work": end["resistance_work"] - start["resistance_work"],
        "damping_work": end["damping_work"] - start["damping_work"],
        "takeup_friction_work": end["takeup_friction_work"] - start["takeup_friction_work"],
    }
    if any(math.isnan(v) for v in terms.values()):
        return {"note": "a rigid belt: its energy is the load work of the drive's balance"}
    absorbed = sum(v for k, v in terms.items() if k != "input_work")
    resid = w_in - absorbed
    scale = max(abs(v) for v in terms.values())
    return {**terms, "residual": resid, "relative_residual": resid / max(scale, 1e-300)}


def ratio_text(ratio: float | None, limit: float | None, word: str = "of") -> str:
    """``T1/T2 up to 3.74 of 9.02``: a pulley's largest tension ratio against its limit,
    or that its slack side never had a positive tension to divide by (None)."""
    if ratio is None:
        lim = "" if limit is None else f"; limit {limit:.2f}"
        return f"no T1/T2 (the slack side was never in tension{lim})"
    return f"T1/T2 up to {ratio:.2f}" + ("" if limit is None else f" {word} {limit:.2f}")


def belt_warnings(belt: dict) -> list[str]:
    """Slip on the drive pulley (Euler-Eytelwein), sag beyond the admissible, a slack
    belt."""
    w = []
    margin = belt["min_slip_margin"]
    if margin is not None and margin < 0:
        w.append(
            f"the belt slips on the drive pulley: T2 e^(mu theta) - T1 fell to {margin / 1e3:.1f} "
            f"kN at {belt['min_slip_margin_time']:.1f} s "
            f"({ratio_text(belt['max_tension_ratio'], belt['slip_limit'], 'against the limit')}; "
            "raise the take-up tension, the wrap or the lagging's friction, or soften the start)"
        )
    for strand in ("carry", "return"):
        lo = belt[f"min_tension_{strand}"]
        sag = belt[f"sag_tension_{strand}"]
        if lo is not None and lo < 0:
            w.append(
                f"the {strand} strand went slack (tension {lo / 1e3:.1f} kN at "
                f"{belt[f'min_tension_{strand}_time']:.1f} s); the linear elements do not "
                "model a belt that cannot take compression"
            )
        elif lo is not None and lo < sag:
            w.append(
                f"the {strand} strand's tension fell to {lo / 1e3:.1f} kN at "
                f"{belt[f'min_tension_{strand}_time']:.1f} s, below the {sag / 1e3:.1f} kN "
                "that keeps its sag within belt.sag_ratio"
            )
    return w


__all__ = ["BeltOutputs", "BELT_TABLE_FORMS", "collect", "belt_summary", "belt_warnings"]
