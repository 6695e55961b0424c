"""Start-profile optimisation: the start that heats the clutch least within the belt's
and the drive's limits, optionally robust to uncertain parameters.

A study file (TOML) declares:

    [optimise]
    name = "gentle-start"
    scenario = "cst-start"            # and params, overrides, duration, as a study
    objectives = ["clutch_heat"]      # one: a single-objective search; two or more: a
                                      # Pareto front (NSGA-II)
    constraints = ["lockup_time<=90s", "max_output_acceleration<=0.02rad/s^2"]
    method = "auto"                   # auto, cobyla, nelder-mead, nsga2
    seed = 1

    [profile]
    shape = "s-curve"                 # linear, s-curve, spline
    knots = 3                         # spline only

    [[variable]]                      # each with low and high, units allowed
    name = "controller.ramp_time"     # any parameter (controller.pretension_speed and
    low = "30 s"                      # pretension_time among them), or a spline's
    high = "120 s"                    # profile.increment_k

    [nsga2]                           # population, generations
    [single]                          # starts, max_evaluations
    [robust]                          # samples, statistic ("mean" or "q90"), probability
    [[robust.factor]]                 # uncertain parameters, as a study's factors

The objectives and constraints name a run result (:data:`METRICS`: the batch results
and the peaks the runs' sampled series give). Every candidate is run in the C core.
The linear and S-curve shapes and the pre-tension are the core's own ramp
(``controller.ramp_shape``, ``pretension_speed``, ``pretension_time``), so a whole
population (times its robust samples) is one batch through one set-up model, on all
cores or a Dask cluster; a spline is the ring reference's table, set up per candidate."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ..core import ENUMS, PARAMETERS
from ..errors import CstError, ParameterError
from ..files import read_toml, resolve_builtin
from ..model.gearbox import kinematics
from ..model.scenario import Signal
from ..model.units import UnitError, to_unit
from ..text import suggest
from .batch import RESULT_NAMES, RESULT_UNITS, RunSpec, default_workers, run_batch
from .limits import Limit, parse_limits
from .profiles import SHAPES, Profile
from .study import Factor, parse_factor

# the peaks of sampled series a candidate is judged by, beside the batch results:
# name -> (output channel, unit, how)
SERIES_METRICS = {
    "max_output_acceleration": ("omega_carrier", "rad/s^2", "largest |d omega_C / dt|"),
    "peak_clutch_torque": ("tau_clutch", "N*m", "largest |tau_clutch|"),
    "peak_motor_torque": ("tau_motor", "N*m", "largest |tau_motor|"),
    "peak_clutch_power": ("clutch_power", "W", "largest clutch power"),
}
METRICS = [*RESULT_NAMES, *SERIES_METRICS]
METRIC_UNITS = {**RESULT_UNITS, **{k: v[1] for k, v in SERIES_METRICS.items()}}
SAMPLES = 1501  # series samples per run (the acceleration is a difference of them)
OPTIMISE_KEYS = {
    "name",
    "description",
    "scenario",
    "params",
    "overrides",
    "duration",
    "rtol",
    "objectives",
    "constraints",
    "method",
    "seed",
}
METHODS = ("auto", "cobyla", "nelder-mead", "nsga2")
RAMP_SHAPE = "controller.ramp_shape"  # set by [profile] shape, not a decision
MAX_EVALUATIONS = 200_000  # candidates x robust samples: beyond this, a smaller study


@dataclass(frozen=True)
class Variable:
    name: str
    low: float  # SI
    high: float
    unit: str

    @property
    def is_parameter(self) -> bool:
        return self.name in PARAMETERS


@dataclass
class Robust:
    factors: list[Factor]
    samples: int = 50
    statistic: str = "mean"  # "mean", or "qNN": the NN-th percentile
    probability: float = 0.9  # each constraint holds in at least this share of samples

    def quantile(self, values: np.ndarray, upper: bool) -> float:
        """The value an upper limit must keep for it to hold in ``probability`` of the
        samples (a lower limit: the (1 - probability)-quantile); a failed sample counts
        as breaking the limit."""
        v = np.where(np.isfinite(values), values, np.inf if upper else -np.inf)
        q = float(np.quantile(v, self.probability if upper else 1.0 - self.probability))
        return q if math.isfinite(q) else (math.inf if upper else -math.inf)

    def aggregate(self, values: np.ndarray) -> float:
        v = values[np.isfinite(values)]
        if len(v) < len(values):  # a failed or never-locking sample counts as the worst
            return math.inf
        if self.statistic == "mean":
            return float(np.mean(v))
        return float(np.percentile(v, float(self.statistic[1:])))


@dataclass
class Problem:
    """An optimisation study, loaded and checked."""

    name: str
    spec: RunSpec
    variables: list[Variable]
    objectives: list[str]
    constraints: list[Limit]
    profile: Profile
    ring_free: float  # rad/s: the ring's speed with the clutch open and the belt at rest
    method: str = "auto"
    seed: int = 0
    settings: dict[str, dict] = field(default_factory=dict)
    robust: Robust | None = None
    description: str = ""
    overrides: dict = field(default_factory=dict)  # the study's own, as written
    path: str = ""
    default_spec: RunSpec | None = None  # the start the set and overrides give

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.array([v.low for v in self.variables]),
            np.array([v.high for v in self.variables]),
        )

    def setting(self, section: str, key: str, default):
        return self.settings.get(section, {}).get(key, default)


# ---- loading a study ---------------------------------------------------------------


def load_problem(ref: str | Path) -> Problem:
    """Load an optimisation study (built-in name or path); every problem at once."""
    path, label = resolve_builtin("optimise", ref, "optimisation study", "optimisation studies")
    data = read_toml(path)
    head = data.pop("optimise", None)
    if not isinstance(head, Mapping):
        raise ParameterError(f"{label}: an optimisation study needs an [optimise] table")
    problems = [
        f"{label}: optimise.{k}: unknown key{suggest(k, OPTIMISE_KEYS)}"
        for k in head
        if k not in OPTIMISE_KEYS
    ]
    sections = {k: data.pop(k, {}) for k in ("profile", "nsga2", "single", "robust")}
    raw_vars = data.pop("variable", [])
    for extra in data:
        problems.append(f"{label}: {extra}: unknown table")
    profile_table = sections["profile"]
    shape = profile_table.get("shape", "linear")
    if shape not in SHAPES:
        problems.append(
            f"{label}: profile.shape: one of {', '.join(SHAPES)}{suggest(shape, SHAPES)}"
        )
        shape = "linear"
    default_spec = _spec(label, head, problems)  # the start as the study's set has it
    spec = default_spec
    if shape != "spline" and default_spec is not None:
        # the core draws it: the shape is a parameter of the runs
        head = {**head, "overrides": {**head.get("overrides", {}), RAMP_SHAPE: shape}}
        spec = _spec(label, head, problems)
    knots = profile_table.get("knots", 3)
    if not isinstance(knots, int) or isinstance(knots, bool) or not 1 <= knots <= 12:
        problems.append(f"{label}: profile.knots: a whole number from 1 to 12")
        knots = 3
    variables = _variables(label, raw_vars, shape, knots, problems)
    objectives = _objectives(label, head, problems)
    try:
        constraints = parse_limits(
            list(head.get("constraints", [])), f"{label}: constraint", METRIC_UNITS
        )
    except ParameterError as exc:
        problems += exc.problems
        constraints = []
    for c in constraints:
        if c.name not in METRICS:
            problems.append(
                f"{label}: constraint {c.text}: not a result of a run ({', '.join(METRICS)})"
            )
    method = head.get("method", "auto")
    if method not in METHODS:
        problems.append(f"{label}: optimise.method: one of {', '.join(METHODS)}")
    seed = head.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        problems.append(f"{label}: optimise.seed: a whole number >= 0")
        seed = 0
    if problems or spec is None or default_spec is None:
        raise ParameterError(problems)
    robust = _robust(label, spec, sections["robust"], problems)
    if robust is not None:
        both = {f.name for f in robust.factors} & {v.name for v in variables}
        if both:
            problems.append(
                f"{label}: {', '.join(sorted(both))}: both decided and uncertain; a parameter "
                "is one or the other"
            )
    if problems:
        raise ParameterError(problems)
    values = spec.params.resolved()
    ring_free = float(kinematics(spec.params, [values["motor.speed"]], [0.0])[2][0])
    increments = (1.0,) * (knots + 1) if shape == "spline" else ()
    profile = Profile(
        shape,
        values["controller.ramp_start"],
        values["controller.ramp_time"],
        values["controller.pretension_speed"],
        values["controller.pretension_time"],
        increments=increments,
    )
    prob = Problem(
        str(head.get("name", path.stem)),
        spec,
        variables,
        objectives,
        constraints,
        profile,
        ring_free,
        method,
        seed,
        {k: dict(v) for k, v in sections.items() if isinstance(v, Mapping)},
        robust,
        str(head.get("description", "")),
        dict(head.get("overrides", {})),
        label,
        default_spec,
    )
    _check_sizes(label, prob)
    return prob


def _spec(label: str, head: Mapping, problems: list[str]) -> RunSpec | None:
    overrides = head.get("overrides", {})
    if not isinstance(overrides, Mapping):
        problems.append(f"{label}: optimise.overrides: must be a table")
        return None
    duration = None
    if "duration" in head:
        try:
            duration = to_unit(head["duration"], "s")
        except UnitError as exc:
            problems.append(f"{label}: optimise.duration: {exc}")
            return None
    try:
        return RunSpec.create(
            head.get("scenario", "cst-start"),
            head.get("params"),
            dict(overrides),
            duration=duration,
            rtol=float(head.get("rtol", 1e-6)),
        )
    except ParameterError as exc:
        problems += exc.problems
        return None


def _variables(label, raw, shape: str, knots: int, problems: list[str]) -> list[Variable]:
    allowed = [f"profile.increment_{k}" for k in range(1, knots + 2)] if shape == "spline" else []
    out: list[Variable] = []
    if not isinstance(raw, list) or not raw:
        problems.append(f"{label}: no [[variable]] tables: nothing to optimise")
        return out
    for i, body in enumerate(raw, start=1):
        where = f"{label}: variable {i}"
        if not isinstance(body, Mapping) or not isinstance(body.get("name"), str):
            problems.append(f"{where}: needs a name")
            continue
        name = body["name"]
        if name in PARAMETERS:
            info = PARAMETERS[name]
            if info.check >= 100 or name == RAMP_SHAPE:
                problems.append(f"{where} ({name}): an enumerated parameter cannot be varied")
                continue
            unit = info.unit
        elif name in allowed:
            unit = ""
        else:
            problems.append(
                f"{where}: {name!r} is not a parameter or a variable of a {shape} profile"
                f"{suggest(name, [*PARAMETERS, *allowed])}"
            )
            continue
        try:
            low, high = (to_unit(body[k], unit) for k in ("low", "high"))
        except KeyError as exc:
            problems.append(f"{where} ({name}): needs {exc.args[0]!r}")
            continue
        except UnitError as exc:
            problems.append(f"{where} ({name}): {exc}")
            continue
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            problems.append(f"{where} ({name}): needs finite low < high")
            continue
        out.append(Variable(name, low, high, unit))
    names = [v.name for v in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        problems.append(f"{label}: variables given twice: {', '.join(twice)}")
    return out


def _objectives(label, head: Mapping, problems: list[str]) -> list[str]:
    objectives = head.get("objectives", ["clutch_heat"])
    if isinstance(objectives, str):
        objectives = [objectives]
    if not isinstance(objectives, list) or not objectives:
        problems.append(f"{label}: optimise.objectives: a list of run results")
        return []
    for o in objectives:
        if o not in METRICS:
            problems.append(
                f"{label}: objective {o!r} is not a run result{suggest(str(o), METRICS)}; "
                f"results are {', '.join(METRICS)}"
            )
    return [str(o) for o in objectives]


def _robust(label, spec: RunSpec, table, problems: list[str]) -> Robust | None:
    if not table:
        return None
    if not isinstance(table, Mapping):
        problems.append(f"{label}: robust: must be a table")
        return None
    factors = []
    for i, body in enumerate(table.get("factor", []), start=1):
        try:
            factors.append(parse_factor(spec, body))
        except (ParameterError, UnitError, ValueError) as exc:
            problems.append(f"{label}: robust factor {i}: {exc}")
    if not factors and not problems:
        problems.append(f"{label}: robust: no [[robust.factor]]: nothing is uncertain")
    n = table.get("samples", 50)
    if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= 10_000:
        problems.append(f"{label}: robust.samples: a whole number from 2 to 10000")
        n = 2
    stat = table.get("statistic", "mean")
    ok = stat == "mean" or (
        isinstance(stat, str) and stat[:1] == "q" and stat[1:].isdigit() and 0 < int(stat[1:]) < 100
    )
    if not ok:
        problems.append(f"{label}: robust.statistic: 'mean' or 'qNN' (a percentile, e.g. q90)")
        stat = "mean"
    p = table.get("probability", 0.9)
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0 < p <= 1:
        problems.append(f"{label}: robust.probability: a number in (0, 1]")
        p = 0.9
    return Robust(factors, n, stat, float(p))


def _check_sizes(label: str, prob: Problem) -> None:
    per = prob.robust.samples if prob.robust else 1
    if len(prob.objectives) > 1 or prob.method == "nsga2":
        n = int(prob.setting("nsga2", "population", 40)) * int(
            prob.setting("nsga2", "generations", 50)
        )
    else:
        n = int(prob.setting("single", "starts", 4)) * int(
            prob.setting("single", "max_evaluations", 200)
        )
    if n * per > MAX_EVALUATIONS:
        raise ParameterError(
            f"{label}: {n:,} candidates x {per} samples = {n * per:,} runs; an "
            f"optimisation takes at most {MAX_EVALUATIONS:,}: fewer generations or samples"
        )


# ---- evaluating candidates ------------------------------------------------------------


@dataclass
class Evaluation:
    """The candidates run so far: decision values, metrics, objectives, constraints."""

    x: list[np.ndarray] = field(default_factory=list)
    metrics: list[dict[str, float]] = field(default_factory=list)
    runs: int = 0
    batch_time: float = 0.0  # s spent in the batch engine


class Evaluator:
    """Runs candidates (rows of decision values) through the C batch engine."""

    def __init__(self, prob: Problem, *, executor: Executor | None = None, workers=None):
        self.prob = prob
        self.executor = executor
        self.workers = workers
        self.log = Evaluation()
        self._samples = np.zeros((1, 0))
        if prob.robust is not None:  # common random numbers: the same samples for all
            self._samples = robust_samples(prob.robust, prob.seed)

    def profile_of(self, x: np.ndarray) -> Profile:
        p = self.prob.profile
        vals = dict(zip([v.name for v in self.prob.variables], x, strict=True))
        inc = tuple(
            vals.get(f"profile.increment_{k}", d) for k, d in enumerate(p.increments, start=1)
        )
        return replace(
            p,
            ramp_start=vals.get("controller.ramp_start", p.ramp_start),
            ramp_time=vals.get("controller.ramp_time", p.ramp_time),
            pretension_speed=vals.get("controller.pretension_speed", p.pretension_speed),
            pretension_time=vals.get("controller.pretension_time", p.pretension_time),
            increments=inc,
        )

    def spec_of(self, x: np.ndarray) -> RunSpec:
        """The run spec of candidate ``x``: its parameters, and a spline profile as the
        ring reference's table."""
        spec = self.prob.spec
        params = {v.name: float(xi) for v, xi in zip(self.prob.variables, x, strict=True)}
        params = {k: v for k, v in params.items() if k in PARAMETERS}
        pset = spec.params.with_overrides(params, "optimiser") if params else spec.params
        scn = spec.scenario
        profile = self.profile_of(x)
        if profile.needs_table:
            t, w = profile.table(self.prob.ring_free)
            scn = replace(scn, inputs={**scn.inputs, "ring_speed_reference": Signal(t, w)})
        return replace(spec, scenario=scn, params=pset)

    def __call__(self, X: np.ndarray) -> list[dict[str, float]]:
        """Metrics of each row of ``X`` (a robust study: aggregated over its samples)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        t0 = time.perf_counter()
        if not self.prob.profile.needs_table:  # the decisions are the batch's parameters
            names = [v.name for v in self.prob.variables]
            rows = self._runs(self.prob.spec, names, X, self.executor, self.workers)
        else:  # a spline: each candidate's own reference table, one batch each

            def one(x):
                return self._runs(self.spec_of(x), [], np.zeros((1, 0)), self.executor, 1)[0]

            with ThreadPoolExecutor(max_workers=self.workers or default_workers()) as pool:
                rows = list(pool.map(one, X))
        self.log.batch_time += time.perf_counter() - t0
        self.log.x += [x.copy() for x in X]
        self.log.metrics += rows
        return rows

    def _series(self) -> list[str]:
        return sorted({SERIES_METRICS[m][0] for m in self._needed() if m in SERIES_METRICS})

    def _runs(self, spec: RunSpec, names: list[str], X: np.ndarray, executor, workers):
        """The metrics of each row of ``X`` (values of ``names``) on ``spec``: every row
        times its robust samples in one batch through the C batch engine."""
        n_samp = len(self._samples)
        values = np.repeat(X, n_samp, axis=0)
        if self.prob.robust is not None:
            names = names + [f.name for f in self.prob.robust.factors]
            values = np.hstack([values, np.tile(self._samples, (len(X), 1))])
        series = self._series()
        res = run_batch(
            spec,
            names,
            values,
            series=series,
            n_samples=SAMPLES,
            executor=executor,
            workers=workers,
            progress=False,
        )
        self.log.runs += len(values)
        times = np.linspace(0.0, spec.duration, SAMPLES)
        table = res.table
        per_run = _metrics(
            table[list(RESULT_NAMES)].to_numpy(),
            table["status"].to_numpy(),
            series,
            res.series,
            times,
        )
        rows = []
        for i in range(len(X)):
            part = {k: v[i * n_samp : (i + 1) * n_samp] for k, v in per_run.items()}
            if self.prob.robust is None:
                rows.append({k: float(v[0]) for k, v in part.items()})
            else:
                rows.append(self._robust_metrics(part))
        return rows

    def _robust_metrics(self, per_run: dict[str, np.ndarray]) -> dict[str, float]:
        rob = self.prob.robust
        if rob is None:
            raise CstError("not a robust study")
        out = {k: rob.aggregate(v) for k, v in per_run.items()}
        for c in self.prob.constraints:
            v = per_run[c.name]
            # the share of samples that keep it, and the value it must keep in the
            # asked share of them: the probability-quantile (its other end for a lower
            # limit), which, unlike the share, moves smoothly with the decisions
            out[f"share:{c.text}"] = float(np.mean([c.judge(float(x)) for x in v]))
            out[f"quantile:{c.text}"] = rob.quantile(v, c.upper)
        return out

    def _needed(self) -> set[str]:
        return set(self.prob.objectives) | {c.name for c in self.prob.constraints}


def robust_samples(robust: Robust, seed: int) -> np.ndarray:
    """The uncertain factors' samples (samples x factors): a Latin hypercube through
    each factor's inverse distribution. Points spread evenly over each factor's range
    estimate a share or a quantile with a smaller error than as many random ones, so
    that a constraint kept at its probability on these samples keeps it on a fresh
    Monte Carlo sample."""
    from scipy.stats import qmc

    u = qmc.LatinHypercube(d=len(robust.factors), seed=seed).random(robust.samples)
    return np.column_stack([f.ppf(u[:, j]) for j, f in enumerate(robust.factors)])


def _metrics(results, status, series: Sequence[str], sampled, times) -> dict[str, np.ndarray]:
    """Per-run metrics: the batch results, and the peaks of the sampled series."""
    ok = status == 0
    out = {k: np.where(ok, results[:, j], np.nan) for j, k in enumerate(RESULT_NAMES)}
    for name, (channel, _, _) in SERIES_METRICS.items():
        if channel not in series:
            continue
        y = sampled[:, :, list(series).index(channel)]
        if name == "max_output_acceleration":
            y = np.gradient(y, times, axis=1)
        peak = np.max(np.abs(y), axis=1) if name != "peak_clutch_power" else y.max(axis=1)
        out[name] = np.where(ok, peak, np.nan)
    return out


# ---- the optimisation ------------------------------------------------------------------


@dataclass
class Outcome:
    problem: Problem
    method: str
    table: pd.DataFrame  # every candidate: decision values, metrics, feasible, rank
    best: list[int]  # rows of the best candidate(s): one, or the Pareto set
    evaluations: Evaluation
    wall_time: float
    notes: list[str] = field(default_factory=list)
    default: dict[str, float] = field(default_factory=dict)  # the default start's metrics

    @property
    def best_rows(self) -> pd.DataFrame:
        return self.table.iloc[self.best]


def objective_vector(prob: Problem, m: Mapping[str, float]) -> np.ndarray:
    return np.array([m.get(o, math.nan) for o in prob.objectives], dtype=float)


def constraint_vector(prob: Problem, m: Mapping[str, float]) -> np.ndarray:
    """g <= 0 where a constraint holds, scaled by its limit (a robust study: its
    probability-quantile over the samples against the limit)."""
    g = []
    for c in prob.constraints:
        key = f"quantile:{c.text}" if prob.robust is not None else c.name
        v = m.get(key, math.nan)
        scale = abs(c.value) if c.value != 0 else 1.0
        if not math.isfinite(v):
            g.append(1.0)  # a failed run, or a start that never locked, breaks it
        else:
            g.append(((v - c.value) if c.upper else (c.value - v)) / scale)
    return np.array(g, dtype=float)


def optimise(prob: Problem, *, executor=None, workers=None, progress=None) -> Outcome:
    """Search the decision variables' box for the best start (see the module doc)."""
    t0 = time.perf_counter()
    ev = Evaluator(prob, executor=executor, workers=workers)
    method = prob.method
    if method == "auto":
        method = "nsga2" if len(prob.objectives) > 1 else "cobyla"
    if len(prob.objectives) > 1 and method != "nsga2":
        raise CstError(f"{len(prob.objectives)} objectives need method nsga2, not {method}")
    bar = _bar(prob, method, progress)
    if method == "nsga2":
        _nsga2(prob, ev, bar)
    else:
        _single(prob, ev, method, bar)
    if bar is not None:
        bar.close()
    table, best = _tabulate(prob, ev)
    notes = []
    if not table["feasible"].any():
        notes.append("no candidate kept every constraint: the best shown breaks the fewest")
    default = default_start(prob, executor=executor, workers=workers)
    return Outcome(prob, method, table, best, ev.log, time.perf_counter() - t0, notes, default)


def default_profile(prob: Problem) -> Profile:
    """The ring reference of the start the study's set and overrides give."""
    values = (prob.default_spec or prob.spec).params.resolved()
    code = int(values[RAMP_SHAPE])
    return Profile(
        next(w for w, c in ENUMS[RAMP_SHAPE].items() if c == code),
        values["controller.ramp_start"],
        values["controller.ramp_time"],
        values["controller.pretension_speed"],
        values["controller.pretension_time"],
    )


def default_start(prob: Problem, **options) -> dict[str, float]:
    """The metrics of the start the study's set and overrides give, without its
    decisions or profile (over the robust samples, if any): what the best is weighed
    against. Run apart, so that it is not counted as a candidate."""
    spec = prob.default_spec or prob.spec
    plain = replace(prob, spec=spec, variables=[], profile=default_profile(prob))
    return Evaluator(plain, **options)(np.zeros((1, 0)))[0]


def nominal_decisions(prob: Problem) -> list[float]:
    """The study's own start: every variable at its value in the set (clipped to its
    bounds, profile variables at zero pre-tension and equal increments)."""
    values = prob.spec.params.resolved()
    out = []
    for v in prob.variables:
        x = values[v.name] if v.is_parameter else (1.0 if "increment" in v.name else 0.0)
        out.append(float(np.clip(x, v.low, v.high)))
    return out


def _bar(prob: Problem, method: str, progress):
    import sys

    if progress is False or (progress is None and not sys.stderr.isatty()):
        return None
    from tqdm import tqdm

    if method == "nsga2":
        total = int(prob.setting("nsga2", "generations", 50))
        return tqdm(total=total, desc=f"optimise {prob.name}", unit="generation")
    total = int(prob.setting("single", "starts", 4))
    return tqdm(total=total, desc=f"optimise {prob.name}", unit="start")


def _nsga2(prob: Problem, ev: Evaluator, bar) -> None:
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.callback import Callback
    from pymoo.core.problem import Problem as MooProblem
    from pymoo.optimize import minimize

    lo, hi = prob.bounds
    n_con = len(prob.constraints)

    class Starts(MooProblem):
        def __init__(self):
            super().__init__(
                n_var=len(lo), n_obj=len(prob.objectives), n_ieq_constr=n_con, xl=lo, xu=hi
            )

        def _evaluate(self, x, out, *args, **kwargs):
            rows = ev(x)
            f = np.array([objective_vector(prob, m) for m in rows])
            out["F"] = np.where(np.isfinite(f), f, 1e300)
            if n_con:
                out["G"] = np.array([constraint_vector(prob, m) for m in rows])

    class Tick(Callback):
        def notify(self, algorithm):
            if bar is not None:
                bar.update(1)

    pop = int(prob.setting("nsga2", "population", 40))
    gens = int(prob.setting("nsga2", "generations", 50))
    minimize(
        Starts(), NSGA2(pop_size=pop), ("n_gen", gens), seed=prob.seed, callback=Tick(),
        verbose=False,
    )  # fmt: skip


def _single(prob: Problem, ev: Evaluator, method: str, bar) -> None:
    """Derivative-free local searches (COBYLA with the constraints, or Nelder-Mead with a
    penalty) from several starts: the nominal start and a Latin hypercube of others."""
    from scipy import optimize
    from scipy.stats import qmc

    lo, hi = prob.bounds
    span = hi - lo
    starts = int(prob.setting("single", "starts", 4))
    budget = int(prob.setting("single", "max_evaluations", 200))
    first = (np.array(nominal_decisions(prob)) - lo) / span
    others = qmc.LatinHypercube(d=len(lo), seed=prob.seed).random(max(starts - 1, 0))
    cache: dict[tuple, dict] = {}

    def metrics(u):
        key = tuple(np.round(np.clip(u, 0, 1), 12))
        if key not in cache:
            cache[key] = ev(lo + span * np.clip(u, 0, 1))[0]
        return cache[key]

    scale = None

    def f(u):
        nonlocal scale
        v = objective_vector(prob, metrics(u))[0]
        if scale is None:
            scale = abs(v) if math.isfinite(v) and v != 0 else 1.0
        val = v / scale if math.isfinite(v) else 1e6
        if method == "nelder-mead":  # bounds and constraints as a penalty
            val += 1e3 * float(np.sum(np.maximum(constraint_vector(prob, metrics(u)), 0.0)))
            val += 1e3 * float(np.sum(np.maximum(-u, 0) + np.maximum(u - 1, 0)))
        return val

    cons = [
        {"type": "ineq", "fun": (lambda u, k=k: -constraint_vector(prob, metrics(u))[k])}
        for k in range(len(prob.constraints))
    ]
    cons += [{"type": "ineq", "fun": (lambda u, j=j: u[j])} for j in range(len(lo))]
    cons += [{"type": "ineq", "fun": (lambda u, j=j: 1.0 - u[j])} for j in range(len(lo))]
    for u0 in [first, *others]:
        if method == "nelder-mead":
            optimize.minimize(
                f, u0, method="Nelder-Mead",
                options={"maxfev": budget, "xatol": 1e-4, "fatol": 1e-6},
            )  # fmt: skip
        else:
            optimize.minimize(
                f, u0, method="COBYLA", constraints=cons,
                options={"maxiter": budget, "rhobeg": 0.25, "tol": 1e-5},
            )  # fmt: skip
        if bar is not None:
            bar.update(1)


def _tabulate(prob: Problem, ev: Evaluator) -> tuple[pd.DataFrame, list[int]]:
    X = np.array(ev.log.x)
    rows = []
    for x, m in zip(X, ev.log.metrics, strict=True):
        row = {v.name: float(xi) for v, xi in zip(prob.variables, x, strict=True)}
        row.update(m)
        g = constraint_vector(prob, m)
        row["violation"] = float(np.sum(np.maximum(g, 0.0)))
        row["feasible"] = bool(np.all(g <= 0)) if len(g) else True
        rows.append(row)
    table = pd.DataFrame(rows)
    F = np.array([objective_vector(prob, m) for m in ev.log.metrics])
    F = np.where(np.isfinite(F), F, np.inf)
    feasible = table["feasible"].to_numpy()
    pool = (
        np.flatnonzero(feasible)
        if feasible.any()
        else np.array([int(np.argmin(table["violation"].to_numpy()))])
    )
    if len(prob.objectives) == 1:
        best = [int(pool[np.argmin(F[pool, 0])])]
    else:
        best = [int(i) for i in pool if not _dominated(F, i, pool)]
        best = sorted(best, key=lambda i: tuple(F[i]))
        # one row per distinct point of the front
        seen, unique = set(), []
        for i in best:
            key = tuple(np.round(F[i], 9))
            if key not in seen:
                seen.add(key)
                unique.append(i)
        best = unique
    table["best"] = False
    table.loc[best, "best"] = True
    return table, best


def _dominated(F: np.ndarray, i: int, pool: np.ndarray) -> bool:
    others = F[pool]
    return bool(np.any(np.all(others <= F[i], axis=1) & np.any(others < F[i], axis=1)))
