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

A factor, an override or a batch column named after a parameter is that parameter in
its own unit (``thermal.htc`` is the constant HTC in W/m^2/K, as in ``cstsim run --set``).
Multipliers have names of their own (nominal 1), for the derived quantities of the
thesis's Ch. 6 list (:mod:`cstsim.model.scales`):

- ``clutch.area_scale``: the friction area π(R_o² − R_i²), changed by scaling both
  radii together (which also scales R_e);
- ``thermal.separator_volume_scale``: area × thickness, changed by the thickness;
- ``thermal.htc_scale`` (a parameter of the core): the HTC, constant or table.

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

from ..core import PARAMETERS, effusivity_split, viscous_drag_from_oil
from ..errors import ParameterError
from ..files import builtin_names, builtin_path, read_toml, resolve_builtin
from ..model.scales import BARE, SCALES, htc_table_message, name_problem, targets
from ..model.simulation import DEFAULT_RTOL
from ..model.units import UnitError, to_unit
from ..text import suggest
from .batch import RESULT_NAMES, RunSpec

LABELS = {
    "clutch.piston_area": "Piston area",
    "clutch.friction_slope": "Friction coefficient 1 (C1)",
    "clutch.friction_offset": "Friction coefficient 2 (C2)",
    "clutch.viscous_drag": "Viscous friction (beta_v)",
    "clutch.slip_smoothing": "Clutch parameter (gamma)",
    "clutch.return_spring_force": "Return spring force",
    "clutch.lockup_tolerance": "Lockup tolerance",
    "thermal.ambient_temperature": "Ambient temperature",
    "thermal.htc": "HTC (constant)",
    "thermal.htc_scale": "HTC (scale)",
    "thermal.htc_delay": "HTC delay",
    "thermal.htc_rise_time": "HTC rise time",
    "thermal.htc_fall_time": "HTC fall time",
    **{k: v[0] for k, v in SCALES.items()},
}
# the probability range the Morris grid spans for an unbounded law: the central 95 %
MORRIS_QUANTILES = (0.025, 0.975)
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
    "morris": {"trajectories", "levels", "resamples", "quantiles"},
    "mc": {"n", "percentiles", "series_points", "temperature_limit"},
}

# the longest run a study may ask for: a day (each of its hundreds of runs would
# otherwise be a run of its own)
MAX_STUDY_DURATION = 86_400.0


def _whole(lo: int, hi: int, even: bool = False):
    """A rule: a whole number in [lo, hi] (TOML integers only; not a boolean)."""

    def rule(v) -> str | None:
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            return f"must be a whole number from {lo:,} to {hi:,}"
        if even and v % 2:
            return "must be an even whole number (SALib's Morris grid)"
        return None

    return rule


def _numbers(lo: float, hi: float, *, nonzero=False, distinct=False, at_most=1000):
    """A rule: a non-empty list of finite numbers in [lo, hi]."""

    def rule(v) -> str | None:
        ok = isinstance(v, list) and 0 < len(v) <= at_most
        ok = ok and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v
        )
        what = f"a list of 1 to {at_most} finite numbers from {lo:g} to {hi:g}"
        if not ok or not all(lo <= x <= hi for x in v):
            return f"must be {what}"
        if nonzero and any(x == 0 for x in v):
            return f"must be {what}, none of them 0"
        if distinct and len(set(v)) != len(v):
            return f"must be {what}, each given once"
        return None

    return rule


def _boolean(v) -> str | None:
    return None if isinstance(v, bool) else "must be true or false"


# Each setting's type and range.  The upper bounds keep a study within a day of runs
# and its arrays in memory: a Sobol sample has n (2k + 2) rows, Morris r (k + 1).
SETTING_RULES = {
    ("oat", "steps"): _numbers(-0.99, 100.0, nonzero=True, distinct=True, at_most=50),
    ("oat", "series_points"): _whole(2, 100_000),
    ("sobol", "n"): _whole(2, 2**16),
    ("sobol", "second_order"): _boolean,
    ("sobol", "resamples"): _whole(10, 100_000),
    ("morris", "trajectories"): _whole(2, 100_000),
    ("morris", "levels"): _whole(2, 100, even=True),
    ("morris", "resamples"): _whole(10, 100_000),
    ("morris", "quantiles"): _numbers(0.0, 1.0, distinct=True),
    ("mc", "n"): _whole(2, 1_000_000),
    ("mc", "percentiles"): _numbers(0.0, 100.0, distinct=True),
    ("mc", "series_points"): _whole(2, 100_000),
}


def _head_problems(label: str, head: Mapping) -> list[str]:
    """The [study] table's fields by type and range."""
    problems = []
    seed = head.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        problems.append(f"{label}: study.seed: must be a whole number from 0 to 2**32 - 1")
    if not isinstance(head.get("overrides", {}), Mapping):
        problems.append(f"{label}: study.overrides: must be a table of parameter = value")
    outputs = head.get("outputs", [])
    if not (isinstance(outputs, list) and all(isinstance(o, str) for o in outputs)):
        problems.append(f"{label}: study.outputs: must be a list of output names")
    for key in ("name", "description", "scenario", "params", "log", "map"):
        v = head.get(key, "")
        if not isinstance(v, str) or len(v) > 1000:
            problems.append(f"{label}: study.{key}: must be a text of at most 1000 characters")
    return problems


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
        return label(self.name)

    @property
    def bounded(self) -> bool:
        """True for laws with a finite support (uniform, triangular)."""
        return self.distribution in ("uniform", "triangular")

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

    def grid_ppf(self, u: np.ndarray, quantiles=MORRIS_QUANTILES) -> np.ndarray:
        """Values of a grid on [0, 1] (the Morris levels): the support of a bounded law,
        and for an unbounded one (normal, lognormal) the probability range
        ``quantiles``, so that the ends of the grid are values the law gives with some
        probability (its 2.5 and 97.5 % quantiles by default) instead of ±7 sigma."""
        u = np.asarray(u, dtype=float)
        if self.bounded:
            return self.ppf(u)
        lo, hi = quantiles
        return self.ppf(lo + u * (hi - lo))

    def describe(self) -> str:
        """The law in words, in the factor's unit."""
        u = f" {self.unit}" if self.unit else ""
        a = self.args
        if self.distribution == "uniform":
            return f"uniform {a[0]:.4g} to {a[1]:.4g}{u}"
        if self.distribution == "normal":
            return f"normal, mean {a[0]:.4g}{u}, std {a[1]:.4g}"
        if self.distribution == "lognormal":
            return f"lognormal, median {a[0]:.4g}{u}, sigma of the log {a[1]:.4g}"
        if self.distribution == "triangular":
            return f"triangular {a[0]:.4g} / {a[1]:.4g} / {a[2]:.4g}{u}"
        return "no distribution (one at a time only)"


def label(name: str) -> str:
    """A readable name of a factor or parameter."""
    if name in LABELS:
        return LABELS[name]
    if name in PARAMETERS and PARAMETERS[name].description:
        return PARAMETERS[name].description
    return name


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
    log_info: dict = field(default_factory=dict)  # a log-driven study: what it drops

    @property
    def log_driven(self) -> bool:
        return bool(self.log_info)

    def setting(self, section: str, key: str, default):
        return self.settings.get(section, {}).get(key, default)


def _drag_from_oil(base: Mapping[str, float]) -> float:
    # the core computes beta_v from the oil data when the clutch torque is force-based
    # (which then requires that data) and has no use for it otherwise
    oil = ("clutch.oil_viscosity", "clutch.oil_density", "clutch.plate_clearance")
    if not all(math.isfinite(base[k]) for k in oil):
        return 0.0
    return viscous_drag_from_oil(
        base["clutch.friction_surfaces"],
        base["clutch.oil_viscosity"],
        base["clutch.oil_density"],
        base["clutch.outer_radius"],
        base["clutch.inner_radius"],
        base["clutch.plate_clearance"],
    )


# the value the core uses for a parameter left NaN: one rule for each word of
# params.SPECIAL_WORDS ("from-oil", "supply", "ambient", "effusivity", "from-flow"), as the
# core's derive() and initial state apply them
NAN_RULES = {
    "clutch.viscous_drag": _drag_from_oil,
    "controller.lockup_pressure": lambda base: base["actuator.supply_pressure"],
    "thermal.initial_temperature": lambda base: base["thermal.ambient_temperature"],
    # docs/model.md section 11: the effusivity split (C4), the delay from the flow (C7)
    "thermal.separator_heat_fraction": lambda base: effusivity_split(
        base["thermal.separator_conductivity"],
        base["thermal.separator_density"],
        base["thermal.separator_heat_capacity"],
        base["thermal.lining_conductivity"],
        base["thermal.lining_density"],
        base["thermal.lining_heat_capacity"],
    ),
    "thermal.htc_delay": lambda base: base["oil.feed_volume"] / base["oil.lube_flow"],
}


def model_value(name: str, base: Mapping[str, float]) -> float:
    """SI value of parameter ``name`` as the model uses it, from the resolved values
    ``base``: the value set, or for a parameter left to its rule (NaN) the rule's."""
    v = base[name]
    if math.isnan(v) and name in NAN_RULES:
        return float(NAN_RULES[name](base))
    return v


def nominal_factor(spec: RunSpec, name: str) -> float:
    """Nominal value of a factor: the parameter's (SI), or 1 for a multiplier."""
    if name in SCALES:
        return 1.0
    return model_value(name, spec.params.resolved())


# -- reading study files --------------------------------------------------------------


def builtin_studies() -> list[str]:
    return builtin_names("studies")


def load_study(ref: str | Path) -> Study:
    """Load a study by built-in name or path; every problem is reported at once.

    The stages: the file's tables and keys, the runs it describes (a scenario or a log,
    with overrides), its outputs, and its factors."""
    path, label = resolve_builtin("studies", ref, "study", "studies")
    head, settings, raw_factors = _study_tables(label, read_toml(path))
    spec, log_info = _study_runs(label, head, path)
    problems: list[str] = []
    outputs = _study_outputs(label, head, problems)
    factors = _study_factors(label, spec, raw_factors, problems)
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
        log_info,
    )


def _study_tables(label: str, data: dict) -> tuple[Mapping, dict[str, dict], list]:
    """The [study] table, the method sections and the [[factor]] tables, with every
    unknown key or table reported."""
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
        if not isinstance(body, Mapping):
            problems.append(f"{label}: {section}: must be a table [{section}]")
            body = {}
        for k in body:
            if k not in keys:
                problems.append(f"{label}: {section}.{k}: unknown key{suggest(k, keys)}")
        settings[section] = dict(body)
    for (section, key), rule in SETTING_RULES.items():
        if key in settings[section] and (why := rule(settings[section][key])):
            got = repr(settings[section][key])
            got = got if len(got) <= 60 else got[:60] + "..."
            problems.append(f"{label}: {section}.{key}: {why} (got {got})")
    problems += _head_problems(label, head)
    raw_factors = data.pop("factor", [])
    for extra in data:
        problems.append(
            f"{label}: {extra}: unknown table{suggest(extra, ['study', 'factor', *SECTION_KEYS])}"
        )
    if problems:
        raise ParameterError(problems)
    return head, settings, raw_factors


def _study_runs(label: str, head: Mapping, path: Path) -> tuple[RunSpec, dict]:
    """The runs the study varies: a scenario, or the replay of a log, with the study's
    overrides (multipliers among them act on the set as overridden otherwise)."""
    problems: list[str] = []
    overrides = dict(head.get("overrides", {}))
    if "duration" in head:
        try:
            duration = to_unit(head["duration"], "s")
        except UnitError as exc:
            raise ParameterError(f"{label}: study.duration: {exc}") from None
        if not (math.isfinite(duration) and 0 < duration <= MAX_STUDY_DURATION):
            raise ParameterError(
                f"{label}: study.duration: must be a time > 0 and at most "
                f"{MAX_STUDY_DURATION:g} s (got {duration:g} s)"
            )
    else:
        duration = None
    if "log" in head and "scenario" in head:
        raise ParameterError(f"{label}: study: give a scenario or a log, not both")
    overrides, scales = _split_overrides(overrides, label, problems)
    if problems:
        raise ParameterError(problems)
    rtol = float(head.get("rtol", DEFAULT_RTOL))
    scaled = {"scales": scales, "scales_origin": f"{label}: overrides {', '.join(scales)}"}
    if "log" in head:
        return log_spec(
            head["log"],
            head.get("map"),
            head.get("params") or "cst-example",
            overrides,
            path.parent,
            rtol,
            **scaled,
        )
    spec = RunSpec.create(
        head.get("scenario", "cst-start"),
        head.get("params"),
        overrides,
        duration=duration,
        rtol=rtol,
        **scaled,
    )
    return spec, {}


def _study_outputs(label: str, head: Mapping, problems: list[str]) -> list[str]:
    outputs = list(head.get("outputs", ["peak_disc_temperature", "clutch_heat", "lockup_time"]))
    for o in outputs:
        if o not in RESULT_NAMES:
            problems.append(
                f"{label}: study.outputs: {o!r} is not a run result"
                f"{suggest(o, RESULT_NAMES)}; results are {', '.join(RESULT_NAMES)}"
            )
    return outputs


def _study_factors(label: str, spec: RunSpec, raw_factors, problems: list[str]) -> list[Factor]:
    factors = []
    setters: dict[str, tuple[int, str]] = {}  # parameter -> (number, name) of its factor
    for i, body in enumerate(raw_factors, start=1):
        try:
            f = parse_factor(spec, body)
        except (ParameterError, UnitError, ValueError) as exc:
            problems.append(f"{label}: factor {i} ({body.get('name', '?')}): {exc}")
            continue
        factors.append(f)
        clash = _set_twice(f.name, i, setters)
        if clash:
            problems.append(f"{label}: factor {i} ({f.name}): {clash}")
    if not factors and not problems:
        problems.append(f"{label}: no [[factor]] tables: nothing to vary")
    return factors


def _set_twice(name: str, number: int, setters: dict[str, tuple[int, str]]) -> str:
    """Why factor ``name`` (number ``number``) sets a parameter another factor sets
    already, or ""; records the parameters it sets in ``setters`` otherwise."""
    for p in targets(name):
        if p in setters:
            j, other = setters[p]
            if other == name:
                return f"{name} is varied twice (factor {j} too)"
            this, that = (
                f"{k} (which sets {' and '.join(targets(k))})" if k in SCALES else k
                for k in (name, other)
            )
            return (
                f"{this} and factor {j}, {that}, both set {p}: a parameter can be varied "
                "by one factor only; vary one of the two"
            )
    for p in targets(name):
        setters[p] = (number, name)
    return ""


def _split_overrides(overrides: Mapping, label: str, problems: list[str]):
    """Plain overrides (parameters, scenario settings) and multipliers."""
    plain, scales = {}, {}
    for k, v in overrides.items():
        if k in BARE:
            problems.append(f"{label}: study.overrides: {BARE[k]}")
        elif k in SCALES:
            try:
                scales[k] = float(v)
            except (TypeError, ValueError):
                problems.append(f"{label}: study.overrides: {k}: a multiplier is a plain number")
                continue
            if not scales[k] > 0:
                problems.append(f"{label}: study.overrides: {k}: a multiplier must be > 0")
        else:
            plain[k] = v
    return plain, scales


def log_spec(
    log_ref,
    map_ref,
    params,
    overrides,
    base_dir: Path,
    rtol: float,
    *,
    scales=None,
    scales_origin="override",
) -> tuple[RunSpec, dict]:
    """A study driven by a plant log: the pressure-driven clutch model on the log's
    measured ring speed and pressure (as the thesis's Ch. 6), via the replay.
    ``scales``: multipliers, as :meth:`RunSpec.create`."""
    from ..io.logs import default_map_path, load_map, read_log
    from .replay import replay

    log_path = Path(str(log_ref))
    if not log_path.is_absolute() and (base_dir / log_path).is_file():
        log_path = base_dir / log_path
    if not log_path.is_file():
        shipped = builtin_path("logs", str(log_ref), ".csv")
        if shipped is None:
            shipped_logs = ", ".join(builtin_names("logs", ".csv"))
            raise ParameterError(
                f"study.log: no log {log_ref!r} (a path, or a shipped log: {shipped_logs})"
            )
        log_path = shipped
    if map_ref is None:
        map_path = default_map_path(log_path)
    else:
        map_path = Path(str(map_ref))
        if not map_path.is_absolute():
            map_path = base_dir / map_path
    rep = replay(read_log(log_path, load_map(map_path)), params, overrides=overrides or None)
    scn = rep.scenario
    # the set's ambient temperature, not the log's oil temperature, so that it can vary
    oil = scn.inputs.get("ambient_temperature")
    inputs = {k: v for k, v in scn.inputs.items() if k != "ambient_temperature"}
    scn = replace(scn, inputs=inputs)
    spec = RunSpec.create(
        scn,
        rep.params,
        duration=scn.duration,
        rtol=rtol,
        scales=scales,
        scales_origin=scales_origin,
    )
    t0 = float(rep.column("time")[0])
    windows = []
    for e in rep.engagements:  # from the pressure rise to lockup, on the model's clock
        windows.append((e["start"] - t0, e["end"] - t0))
    info: dict[str, object] = {"log": log_path.name, "engagements": windows}
    if oil is not None:
        v = np.asarray(oil.value, dtype=float)
        info["oil_temperature"] = (float(np.mean(v)), float(np.min(v)), float(np.max(v)))
    return spec, info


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
    """One [[factor]] table: what it varies, its nominal value and its law."""
    name, unit, nominal = _factor_target(spec, body)
    dist = body.get("distribution", "uniform" if ("relative" in body or "low" in body) else "")
    if dist and dist not in DISTRIBUTIONS:
        raise ValueError(
            f"distribution must be one of {', '.join(DISTRIBUTIONS)}"
            f"{suggest(str(dist), DISTRIBUTIONS)}"
        )
    if "relative" in body:
        args = _relative_range(body, dist, nominal)
        dist = "uniform"
    elif dist:
        args = LAWS[dist](_FactorValues(body, dist, unit))
    else:
        args = ()
    return Factor(name, unit, float(nominal), dist, tuple(float(a) for a in args))


def _factor_target(spec: RunSpec, body: Mapping) -> tuple[str, str, float]:
    """The factor's parameter or multiplier, its unit and its nominal value."""
    name = body.get("name")
    if not isinstance(name, str):
        raise ValueError("needs a name")
    extra = set(body) - FACTOR_KEYS
    if extra:
        raise ValueError(f"unknown key(s) {', '.join(sorted(extra))}")
    why = name_problem(name)
    if why == "":
        raise ValueError(
            f"not a parameter or multiplier{suggest(name, [*PARAMETERS, *SCALES, *BARE])}"
        )
    if why is not None:
        raise ValueError(why)
    unit = "" if name in SCALES else PARAMETERS[name].unit
    nominal = nominal_factor(spec, name)
    if not math.isfinite(nominal):
        if name == "thermal.htc" and spec.params.htc_table is not None:
            raise ValueError(htc_table_message(spec.params.name))
        raise ValueError("has no nominal value in this parameter set")
    return name, unit, nominal


def _relative_range(body: Mapping, dist: str, nominal: float) -> tuple[float, ...]:
    """``relative = r``: a uniform range of +-r around the nominal value."""
    r = float(body["relative"])
    if not 0 < r < 1:
        raise ValueError("relative must be in (0, 1)")
    if dist not in ("", "uniform"):
        raise ValueError("relative gives a uniform range; use mean/std for other laws")
    lo, hi = sorted((nominal * (1 - r), nominal * (1 + r)))
    return (lo, hi)


@dataclass(frozen=True)
class _FactorValues:
    """The numbers of a factor's law, read in the factor's unit."""

    body: Mapping
    dist: str
    unit: str

    def __call__(self, key: str, unit: str | None = None) -> float:
        if key not in self.body:
            raise ValueError(f"a {self.dist} factor needs {key!r}")
        try:
            return to_unit(self.body[key], self.unit if unit is None else unit)
        except UnitError as exc:
            raise UnitError(f"{key}: {exc}") from None


def _uniform(q: _FactorValues) -> tuple[float, ...]:
    args = (q("low"), q("high"))
    if not args[0] < args[1]:
        raise ValueError("needs low < high")
    return args


def _normal(q: _FactorValues) -> tuple[float, ...]:
    if q.unit == "degC":  # a temperature spread is a difference: K, not degC
        try:
            std = q("std", "delta_degC")
        except UnitError as exc:
            raise UnitError(
                f"{exc}; the std of a temperature is a temperature difference: give it in "
                'K, e.g. "2 K"'
            ) from None
    else:
        std = q("std")
    args = (q("mean"), std)
    if not args[1] > 0:
        raise ValueError("needs std > 0")
    return args


def _lognormal(q: _FactorValues) -> tuple[float, ...]:
    args = (q("median"), q("sigma", ""))  # sigma of the log: a plain number
    if not (args[0] > 0 and args[1] > 0):
        raise ValueError("needs median > 0 and sigma > 0")
    return args


def _triangular(q: _FactorValues) -> tuple[float, ...]:
    args = (q("low"), q("mode"), q("high"))
    if not args[0] <= args[1] <= args[2] or args[0] == args[2]:
        raise ValueError("needs low <= mode <= high, low < high")
    return args


LAWS = {"uniform": _uniform, "normal": _normal, "lognormal": _lognormal, "triangular": _triangular}
