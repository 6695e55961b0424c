"""Scale factors on derived quantities, for studies and batches.

Every dotted name a study or a batch accepts means one thing everywhere: a parameter's
dotted name (``cstsim params list``) is that parameter in its own unit, and a
multiplier has a name of its own ending in ``_scale``. Two quantities of the thesis's
Ch. 6 list are not parameters but follow from them; they are varied through these
multipliers (nominal 1):

- ``clutch.area_scale``: multiplies the friction area π(R_o² − R_i²) by scaling both
  radii by its square root (which also scales R_e);
- ``thermal.separator_volume_scale``: multiplies the separator disc volume (area ×
  thickness) through the thickness.

``thermal.htc_scale``, the multiplier on the HTC (constant or table), is a parameter
of the core itself. The bare names ``clutch.area`` and ``thermal.separator_volume``
are refused with a message that says what to use, and so is ``thermal.htc`` where it
cannot mean the constant HTC (a parameter set that uses an HTC table).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..core import PARAMETERS
from ..errors import ParameterError
from .units import UnitError, to_unit

if TYPE_CHECKING:
    from .params import ParameterSet


def _area_scale(x: np.ndarray, base: Mapping[str, float]) -> dict[str, np.ndarray]:
    s = np.sqrt(np.asarray(x, dtype=float))
    return {
        "clutch.outer_radius": base["clutch.outer_radius"] * s,
        "clutch.inner_radius": base["clutch.inner_radius"] * s,
    }


def _volume_scale(x: np.ndarray, base: Mapping[str, float]) -> dict[str, np.ndarray]:
    return {"thermal.separator_thickness": base["thermal.separator_thickness"] * np.asarray(x)}


# name -> (label, the parameters it sets, values of those parameters from the multiplier)
LOAD_SCALED = (
    "load.torque",
    "load.inertia",
    "load.coulomb_torque",
    "load.viscous_coefficient",
    "load.gravity_torque",
    "load.breakaway_torque",
)


def _load_scale(x: np.ndarray, base: Mapping[str, float]) -> dict[str, np.ndarray]:
    """Every torque and the inertia of the rigid load, times x ("20 % more load")."""
    return {k: x * base[k] for k in LOAD_SCALED if np.isfinite(base[k])}


SCALES = {
    "clutch.area_scale": (
        "Clutch area (scale, radii together)",
        ("clutch.outer_radius", "clutch.inner_radius"),
        _area_scale,
    ),
    "thermal.separator_volume_scale": (
        "Separator disc volume (scale)",
        ("thermal.separator_thickness",),
        _volume_scale,
    ),
    "load.scale": ("Load (scale of its torques and inertia)", LOAD_SCALED, _load_scale),
}

# names that are not parameters, with what to use instead
BARE = {
    "clutch.area": (
        "clutch.area is not a parameter (the friction area π(R_o² − R_i²) follows from "
        "the radii): vary clutch.area_scale, a multiplier on the area that scales both "
        "radii together, or the radii clutch.outer_radius and clutch.inner_radius themselves"
    ),
    "thermal.separator_volume": (
        "thermal.separator_volume is not a parameter (the disc volume is area × "
        "thickness): vary thermal.separator_volume_scale, a multiplier on the volume "
        "through the thickness, or thermal.separator_thickness itself"
    ),
}


def htc_table_message(pset_name: str) -> str:
    return (
        f"thermal.htc is the constant heat transfer coefficient [W/m^2/K], and parameter "
        f"set {pset_name} uses an HTC table instead, so it has no value to vary: vary "
        "thermal.htc_scale (a multiplier on the table, nominal 1), or first set a "
        'constant, e.g. study.overrides "thermal.htc" = "375 W/m^2/K"'
    )


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot be varied in a study or batch: None if it can, "" if it is
    unknown (the caller words that, with suggestions), else the reason."""
    if name in SCALES:
        return None
    if name in BARE:
        return BARE[name]
    if name in PARAMETERS:
        if PARAMETERS[name].check >= 100:
            return f"{name} is an enumerated parameter and cannot be varied"
        return None
    return ""


def targets(name: str) -> list[str]:
    """The parameters a factor or batch column sets."""
    return list(SCALES[name][1]) if name in SCALES else [name]


def to_parameters(name: str, x, base: Mapping[str, float]) -> dict[str, np.ndarray]:
    """Values of the parameters set by ``name`` = ``x`` (SI), on the values ``base``."""
    if name in SCALES:
        return SCALES[name][2](np.asarray(x, dtype=float), base)
    return {name: np.asarray(x, dtype=float)}


def expand(
    names: Sequence[str], values: np.ndarray, base: Mapping[str, float]
) -> tuple[list[str], np.ndarray]:
    """Columns of names (parameters and scale factors) -> columns of parameters only.

    A parameter set directly wins over the same parameter set through a multiplier."""
    values = np.atleast_2d(np.asarray(values, dtype=float))
    params: list[str] = []
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(names):
        for p, v in to_parameters(name, values[:, j], base).items():
            if p in cols and name in SCALES:
                continue
            if p not in cols:
                params.append(p)
            cols[p] = v
    out = np.column_stack([cols[p] for p in params]) if params else values[:, :0]
    return params, out


def check_names(names: Sequence[str], where: str) -> None:
    """Refuse names that are neither parameters nor scale factors, all at once."""
    from ..text import suggest

    problems = []
    for k in names:
        why = name_problem(k)
        if why is None:
            continue
        if not why:
            why = f"{k}: unknown parameter{suggest(k, [*PARAMETERS, *SCALES])}"
        problems.append(f"{where}: {why}")
    if problems:
        raise ParameterError(problems)


def apply_multipliers(
    pset: ParameterSet, given: Mapping, origin: str, only: set[str] | None = None
) -> tuple[ParameterSet, list[str]]:
    """The multipliers of :mod:`cstsim.model.scales` among ``given`` (``load.scale =
    1.2``: every torque and the inertia of the rigid load 20 % up) as overrides of the
    parameters they set, on the set's values, from ``origin``; a parameter ``given``
    beside them wins, as in a batch; with ``only``, only those parameters are set. Returns
    the set and the problems."""
    problems: list[str] = []
    values: dict[str, float] = {}
    base = pset.resolved()
    for name in [k for k in given if k in SCALES]:
        try:
            x = to_unit(given[name], "")
        except UnitError as exc:
            problems.append(f"{origin}: {name}: {exc}")
            continue
        if not (math.isfinite(x) and x > 0.0):
            problems.append(f"{origin}: {name}: must be a multiplier > 0 (got {given[name]!r})")
            continue
        for key, value in to_parameters(name, x, base).items():
            if key not in given and (only is None or key in only):
                values[key] = float(value)
    if not values:
        return pset, problems
    pset, found = pset.try_overrides(values, origin)
    return pset, problems + found
