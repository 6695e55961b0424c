"""Calibration of the groove-flow HTC against a measured map (docs/cooling.md section
2.9, C29c): ``cstsim htc fit MAP --params SET``.

The model's counterpart of a map value HTC(F_i, n_j) is the table-equivalent HTC h_eff
(C29b) of one face, evaluated by the C core (``cst_groove_flow_htc``) with the set's
grooves, lube flow and oil, both the oil and the separator at the set's ambient
temperature (a map has no temperature axis). The free coefficients C_g, C_r and, with
the pressure factor, p_ref are fitted by least squares in log-coordinates (so that they
stay positive); the map is read raw, as it belongs to the clutch the set describes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from ..errors import ParameterError
from ..model.params import HtcTable, ParameterSet, load_htc_table
from ..model.simulation import build_model, prepare

# start of the search: the textbook duct law, Sparrow and Gregg's rotating disc and a
# pressure of a few MPa, the contact pressures of wet clutches
START = {"groove_coefficient": 1.0, "slip_coefficient": 0.62, "htc_pressure_reference": 3e6}


@dataclass
class HtcFit:
    coefficients: dict[str, float]
    rms: float  # W/(m^2 K) over the grid
    max_abs: float
    rms_relative: float
    model: np.ndarray  # h_eff on the grid, force x speed
    table: HtcTable
    params: str

    def toml(self) -> str:
        lines = [
            f"# groove-flow coefficients fitted to {self.table.label} with the geometry of "
            f"{self.params}",
            f"# RMS {self.rms:.3g} W/(m^2 K) over the {self.model.shape[0]} x "
            f"{self.model.shape[1]} grid ({100 * self.rms_relative:.2g} % relative), largest "
            f"{self.max_abs:.3g} W/(m^2 K)",
            "[thermal]",
        ]
        for k, v in self.coefficients.items():
            lines.append(
                f'{k} = "{v:.6g} Pa"' if k == "htc_pressure_reference" else f"{k} = {v:.6g}"
            )
        return "\n".join(lines) + "\n"

    def as_dict(self) -> dict:
        return {
            "coefficients": self.coefficients,
            "rms": self.rms,
            "max_abs": self.max_abs,
            "rms_relative": self.rms_relative,
            "map": self.table.label,
            "parameter_set": self.params,
        }


def fit_htc_map(
    table: str | Path | HtcTable,
    params: str | Path | ParameterSet,
    fit_pressure: bool = True,
) -> HtcFit:
    """Fit C_g, C_r (and p_ref) of the set's groove-flow HTC to ``table`` (C29c)."""
    if not isinstance(table, HtcTable):
        table = load_htc_table(str(table), Path.cwd())
    over: dict[str, object] = {"thermal.htc": "groove-flow"}
    scn, pset = prepare("thermal-step", params, over)
    model = build_model(scn, pset, 1e-6)
    temp = float(pset.values.get("thermal.ambient_temperature", math.nan))
    if not math.isfinite(temp):
        raise ParameterError([f"{pset.name}: thermal.ambient_temperature: is needed by the fit"])
    names = ["groove_coefficient", "slip_coefficient"]
    if fit_pressure:
        names.append("htc_pressure_reference")
    else:
        model.set_param("thermal.htc_pressure_reference", math.nan)

    def grid(x: np.ndarray) -> np.ndarray:
        for name, v in zip(names, x, strict=True):
            model.set_param(f"thermal.{name}", math.exp(v))
        model.initialize(0.0)
        return np.array(
            [
                [model.groove_flow_htc(w, f, temp, temp)["htc_effective"] for w in table.speed]
                for f in table.force
            ]
        )

    x0 = np.log([START[n] for n in names])
    res = least_squares(lambda x: (grid(x) - table.values).ravel(), x0, xtol=1e-12, ftol=1e-12)
    fitted = grid(res.x)
    resid = fitted - table.values
    return HtcFit(
        coefficients={n: float(math.exp(v)) for n, v in zip(names, res.x, strict=True)},
        rms=float(np.sqrt(np.mean(resid**2))),
        max_abs=float(np.max(np.abs(resid))),
        rms_relative=float(np.sqrt(np.mean((resid / table.values) ** 2))),
        model=fitted,
        table=table,
        params=pset.name,
    )


__all__ = ["HtcFit", "fit_htc_map"]
