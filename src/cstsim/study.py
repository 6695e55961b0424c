"""Study files: what a sensitivity or uncertainty analysis varies, and how.

A study is a TOML file::

    [study]
    name = "clutch-design-review"
    scenario = "cst-start"            # built-in name or path
    params = "cst-example"            # optional, default: the scenario's set
    duration = "200 s"                # optional
    seed = 2015
    outputs = ["peak_disc_temperature", "clutch_heat", "lockup_time"]

    [study.overrides]                 # optional parameter or scenario overrides
    "clutch.lockup_model" = "switch"

    [oat]                             # settings of each analysis (all optional)
    steps = [0.2, 0.1, -0.1, -0.2]
    [sobol]
    n = 1024
    [morris]
    trajectories = 20
    levels = 4
    [mc]
    n = 500

    [[factor]]
    name = "clutch.piston_area"       # a dotted parameter or a derived factor
    relative = 0.1                    # uniform within +-10 % of the nominal value
    [[factor]]
    name = "clutch.friction_offset"
    distribution = "normal"           # uniform (low, high), normal (mean, std),
    mean = 0.12                       # lognormal (median, sigma: of log), triangular
    std = 0.005                       # (low, mode, high); values may carry units

Derived factors, in the sense of the thesis's Ch. 6 list:

- ``clutch.area`` [m²]: the friction area π(R_o² − R_i²), changed by scaling both
  radii together (which also scales R_e);
- ``thermal.separator_volume`` [m³]: area × thickness, changed by the thickness;
- ``thermal.htc``: a multiplier on the HTC (constant or table), i.e. ``thermal.htc_scale``.

The one-at-a-time analysis moves every factor by the relative ``steps`` of its
nominal value and needs no distributions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy import stats

from .batch import RESULT_NAMES, RunSpec
from .core import PARAMETERS, viscous_drag_from_oil
from .errors import ParameterError
from .params import builtin_names, builtin_path, read_toml, suggest
from .units import UnitError, to_unit

DERIVED = {
    "clutch.area": ("m^2", "Clutch area (radii scaled together)"),
    "thermal.separator_volume": ("m^3", "Separator disc volume"),
    "thermal.htc": ("", "HTC (scale on constant or table)"),
}
LABELS = {
    "clutch.piston_area": "Piston area",
    "clutch.friction_slope": "Friction coefficient 1 (C1)",
    "clutch.friction_offset": "Friction coefficient 2 (C2)",
    "clutch.viscous_drag": "Viscous friction (beta_v)",
    "clutch.slip_smoothing": "Clutch parameter (gamma)",
    "thermal.ambient_temperature": "Ambient temperature",
    "clutch.return_spring_force": "Return spring force",
    **{k: v[1] for k, v in DERIVED.items()},
}
DISTRIBUTIONS = ("uniform", "normal", "lognormal", "triangular")
STUDY_KEYS = {
    "name",
    "description",
    "scenario",
    "log",
    "map",
    "params",
    "duration",
    "seed",
    "outputs",
    "overrides",
    "rtol",
}
SECTION_KEYS = {
    "oat": {"steps", "series_points"},
    "sobol": {"n", "second_order", "resamples"},
    "morris": {"trajectories", "levels", "resamples"},
    "mc": {"n", "percentiles", "series_points"},
}


@dataclass(frozen=True)
class Factor:
    """One varied quantity, with its nominal value and (for global methods) its law."""

    name: str
    unit: str
    nominal: float
    distribution: str = ""
    args: tuple[float, ...] = ()

    @property
    def label(self) -> str:
        return LABELS.get(self.name, self.name)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Values at probabilities u in (0, 1) (inverse cumulative distribution)."""
        u = np.clip(u, 1e-12, 1 - 1e-12)
        d, a = self.distribution, self.args
        if d == "uniform":
            return a[0] + u * (a[1] - a[0])
        if d == "normal":
            return stats.norm.ppf(u, loc=a[0], scale=a[1])
        if d == "lognormal":
            return stats.lognorm.ppf(u, s=a[1], scale=a[0])
        if d == "triangular":
            lo, mode, hi = a
            return stats.triang.ppf(u, c=(mode - lo) / (hi - lo), loc=lo, scale=hi - lo)
        raise ParameterError(f"factor {self.name}: no distribution given")

    def bounds(self) -> tuple[float, float]:
        """A range for plots: the support, or the 0.1 % and 99.9 % quantiles."""
        lo, hi = self.ppf(np.array([1e-3, 1 - 1e-3]))
        return float(lo), float(hi)


@dataclass
class Study:
    name: str
    spec: RunSpec
    factors: list[Factor]
    outputs: list[str]
    seed: int = 0
    description: str = ""
    settings: dict[str, dict] = field(default_factory=dict)
    path: str = ""

    def setting(self, section: str, key: str, default):
        return self.settings.get(section, {}).get(key, default)

    # -- from factor values to parameter values ---------------------------------
    def parameter_names(self) -> list[str]:
        names: list[str] = []
        for f in self.factors:
            for p in targets(f.name):
                if p not in names:
                    names.append(p)
        return names

    def parameter_values(self, x: np.ndarray) -> np.ndarray:
        """Rows of factor values (runs x factors) -> rows of parameter values (SI)."""
        x = np.atleast_2d(x)
        names = self.parameter_names()
        base = self.spec.params.resolved()
        nominal = np.array([nominal_parameter(self.spec, p, base) for p in names])
        out = np.tile(nominal, (x.shape[0], 1))
        col = {p: i for i, p in enumerate(names)}
        for j, f in enumerate(self.factors):
            for p, v in factor_to_parameters(self.spec, f, x[:, j], base).items():
                out[:, col[p]] = v
        return out


def targets(name: str) -> list[str]:
    if name == "clutch.area":
        return ["clutch.outer_radius", "clutch.inner_radius"]
    if name == "thermal.separator_volume":
        return ["thermal.separator_thickness"]
    if name == "thermal.htc":
        return ["thermal.htc_scale"]
    return [name]


def nominal_parameter(spec: RunSpec, name: str, base: Mapping[str, float]) -> float:
    """Nominal SI value of a parameter, with the rules the core applies to NaN."""
    v = base[name]
    if name == "clutch.viscous_drag" and math.isnan(v):
        if all(
            math.isfinite(base[k])
            for k in ("clutch.oil_viscosity", "clutch.oil_density", "clutch.plate_clearance")
        ):
            return viscous_drag_from_oil(
                base["clutch.friction_surfaces"],
                base["clutch.oil_viscosity"],
                base["clutch.oil_density"],
                base["clutch.outer_radius"],
                base["clutch.inner_radius"],
                base["clutch.plate_clearance"],
            )
        return 0.0
    if name == "thermal.initial_temperature" and math.isnan(v):
        return base["thermal.ambient_temperature"]
    return v


def nominal_factor(spec: RunSpec, name: str) -> float:
    base = spec.params.resolved()
    if name == "clutch.area":
        return math.pi * (base["clutch.outer_radius"] ** 2 - base["clutch.inner_radius"] ** 2)
    if name == "thermal.separator_volume":
        area = math.pi * (base["clutch.outer_radius"] ** 2 - base["clutch.inner_radius"] ** 2)
        return area * base["thermal.separator_thickness"]
    if name == "thermal.htc":
        return 1.0
    return nominal_parameter(spec, name, base)


def factor_to_parameters(
    spec: RunSpec, f: Factor, x: np.ndarray, base: Mapping[str, float]
) -> dict[str, np.ndarray]:
    if f.name == "clutch.area":
        s = np.sqrt(x / f.nominal)
        return {
            "clutch.outer_radius": base["clutch.outer_radius"] * s,
            "clutch.inner_radius": base["clutch.inner_radius"] * s,
        }
    if f.name == "thermal.separator_volume":
        return {"thermal.separator_thickness": base["thermal.separator_thickness"] * x / f.nominal}
    if f.name == "thermal.htc":
        return {"thermal.htc_scale": base["thermal.htc_scale"] * x}
    return {f.name: x}


# -- reading study files --------------------------------------------------------------


def builtin_studies() -> list[str]:
    return builtin_names("studies")


def load_study(ref: str | Path) -> Study:
    """Load a study by built-in name or path; every problem is reported at once."""
    ref_s = str(ref)
    builtin = builtin_path("studies", ref_s)
    if builtin is not None:
        path, label = builtin, f"{ref_s}.toml"
    else:
        path, label = Path(ref_s), ref_s
        if not path.is_file():
            names = builtin_studies()
            raise ParameterError(
                f"{ref_s}: no such study; built-in studies are "
                f"{', '.join(names)}{suggest(ref_s, names)}, or give a path"
            )
    data = read_toml(path)
    problems: list[str] = []
    head = data.pop("study", None)
    if not isinstance(head, Mapping):
        raise ParameterError(f"{label}: a study file needs a [study] table")
    for k in head:
        if k not in STUDY_KEYS:
            problems.append(f"{label}: study.{k}: unknown key{suggest(k, STUDY_KEYS)}")
    settings: dict[str, dict] = {}
    for section, keys in SECTION_KEYS.items():
        body = data.pop(section, {})
        for k in body:
            if k not in keys:
                problems.append(f"{label}: {section}.{k}: unknown key{suggest(k, keys)}")
        settings[section] = dict(body)
    raw_factors = data.pop("factor", [])
    for extra in data:
        problems.append(
            f"{label}: {extra}: unknown table{suggest(extra, ['study', 'factor', *SECTION_KEYS])}"
        )
    if problems:
        raise ParameterError(problems)
    overrides = dict(head.get("overrides", {}))
    if "duration" in head:
        try:
            duration = to_unit(head["duration"], "s")
        except UnitError as exc:
            raise ParameterError(f"{label}: study.duration: {exc}") from None
    else:
        duration = None
    if "log" in head and "scenario" in head:
        raise ParameterError(f"{label}: study: give a scenario or a log, not both")
    if "log" in head:
        spec = log_spec(
            head["log"],
            head.get("map"),
            head.get("params") or "cst-example",
            overrides,
            path.parent,
            float(head.get("rtol", 1e-6)),
        )
    else:
        spec = RunSpec.create(
            head.get("scenario", "cst-start"),
            head.get("params"),
            overrides,
            duration=duration,
            rtol=float(head.get("rtol", 1e-6)),
        )
    outputs = list(head.get("outputs", ["peak_disc_temperature", "clutch_heat", "lockup_time"]))
    for o in outputs:
        if o not in RESULT_NAMES:
            problems.append(
                f"{label}: study.outputs: {o!r} is not a run result"
                f"{suggest(o, RESULT_NAMES)}; results are {', '.join(RESULT_NAMES)}"
            )
    factors = []
    for i, body in enumerate(raw_factors):
        try:
            factors.append(parse_factor(spec, body))
        except (ParameterError, UnitError, ValueError) as exc:
            problems.append(f"{label}: factor {i + 1} ({body.get('name', '?')}): {exc}")
    if not factors and not problems:
        problems.append(f"{label}: no [[factor]] tables: nothing to vary")
    if problems:
        raise ParameterError(problems)
    return Study(
        str(head.get("name", path.stem)),
        spec,
        factors,
        outputs,
        int(head.get("seed", 0)),
        str(head.get("description", "")),
        settings,
        label,
    )


def log_spec(log_ref, map_ref, params, overrides, base_dir: Path, rtol: float) -> RunSpec:
    """A study driven by a plant log: the pressure-driven clutch model on the log's
    measured ring speed and pressure (as the thesis's Ch. 6), via the replay."""
    from .logs import load_map, read_log
    from .replay import replay

    log_path = Path(str(log_ref))
    if not log_path.is_absolute() and (base_dir / log_path).is_file():
        log_path = base_dir / log_path
    if not log_path.is_file():
        shipped = builtin_path("logs", str(log_ref), ".csv")
        if shipped is None:
            raise ParameterError(f"study.log: no log {log_ref!r} (a path, or site-log-synthetic)")
        log_path = shipped
    if map_ref is None:
        map_path = log_path.with_name(log_path.stem + ".map.toml")
    else:
        map_path = Path(str(map_ref))
        if not map_path.is_absolute():
            map_path = base_dir / map_path
    rep = replay(read_log(log_path, load_map(map_path)), params, overrides=overrides or None)
    scn = rep.model.scenario
    # the set's ambient temperature, not the log's oil temperature, so that it can vary
    inputs = {k: v for k, v in scn.inputs.items() if k != "ambient_temperature"}
    scn = replace(scn, inputs=inputs)
    return RunSpec.create(
        scn, rep.params, {"actuator.time_constant": 0.0}, duration=scn.duration, rtol=rtol
    )


FACTOR_KEYS = {
    "name",
    "relative",
    "distribution",
    "low",
    "high",
    "mean",
    "std",
    "median",
    "sigma",
    "mode",
}


def parse_factor(spec: RunSpec, body: Mapping) -> Factor:
    name = body.get("name")
    if not isinstance(name, str):
        raise ValueError("needs a name")
    extra = set(body) - FACTOR_KEYS
    if extra:
        raise ValueError(f"unknown key(s) {', '.join(sorted(extra))}")
    if name in DERIVED:
        unit = DERIVED[name][0]
    elif name in PARAMETERS:
        unit = PARAMETERS[name].unit
        if PARAMETERS[name].check >= 100:
            raise ValueError("an enumerated parameter cannot be varied")
    else:
        raise ValueError(
            f"not a parameter or derived factor{suggest(name, [*PARAMETERS, *DERIVED])}"
        )
    nominal = nominal_factor(spec, name)
    if not math.isfinite(nominal):
        raise ValueError("has no nominal value in this parameter set")

    def q(key):
        if key not in body:
            raise ValueError(f"a {dist or 'uniform'} factor needs {key!r}")
        return to_unit(body[key], unit)

    dist = body.get("distribution", "uniform" if ("relative" in body or "low" in body) else "")
    if dist and dist not in DISTRIBUTIONS:
        raise ValueError(
            f"distribution must be one of {', '.join(DISTRIBUTIONS)}"
            f"{suggest(str(dist), DISTRIBUTIONS)}"
        )
    args: tuple[float, ...] = ()
    if "relative" in body:
        r = float(body["relative"])
        if not 0 < r < 1:
            raise ValueError("relative must be in (0, 1)")
        lo, hi = sorted((nominal * (1 - r), nominal * (1 + r)))
        args = (lo, hi)
        dist = "uniform" if dist in ("", "uniform") else dist
        if dist != "uniform":
            raise ValueError("relative gives a uniform range; use mean/std for other laws")
    elif dist == "uniform":
        args = (q("low"), q("high"))
        if not args[0] < args[1]:
            raise ValueError("needs low < high")
    elif dist == "normal":
        # a temperature spread is a difference: read it in K even if the mean is in degC
        std = q("std") if unit != "degC" else float(body.get("std", math.nan))
        args = (q("mean"), std)
        if not args[1] > 0:
            raise ValueError("needs std > 0")
    elif dist == "lognormal":
        args = (q("median"), float(body.get("sigma", math.nan)))
        if not (args[0] > 0 and args[1] > 0):
            raise ValueError("needs median > 0 and sigma > 0")
    elif dist == "triangular":
        args = (q("low"), q("mode"), q("high"))
        if not args[0] <= args[1] <= args[2] or args[0] == args[2]:
            raise ValueError("needs low <= mode <= high, low < high")
    return Factor(name, unit, float(nominal), dist, tuple(float(a) for a in args))
