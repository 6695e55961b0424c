"""Batches: one scenario, many parameter sets, run by the C core in chunks.

A batch is a table of parameter values, one row per run. It is cut into
chunks; each chunk is one call of the C function ``cst_batch_run``, which runs
its rows one after the other with no Python work in between. Chunks go to a
``concurrent.futures.Executor``:

- by default a thread pool over all local cores (the C call releases the GIL,
  so the threads run in parallel);
- any other executor, such as a ``ProcessPoolExecutor`` or the executor of a
  Dask ``distributed.Client`` (:func:`dask_executor`): the chunk task rebuilds
  the model from a picklable :class:`RunSpec` once per process.

Rows are reassembled in their original order, so the same table gives the
same results on one worker or many, locally or on a cluster. A run that fails
(an invalid sample, a solver error) is recorded with its reason and does not
stop the batch.
"""

from __future__ import annotations

import hashlib
import math
import os
import pickle
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import CancelledError, Executor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..core import BATCH_RESULTS, E_NONFINITE, OUTPUT_NAMES, PARAMETERS, CoreModel, lib
from ..errors import CstError, ParameterError
from ..model.drives import drive_result_values, drive_results
from ..model.params import ParameterSet
from ..model.scales import SCALES, apply_multipliers, check_names, expand
from ..model.scenario import ENTRY_PARAMETERS, Scenario
from ..model.simulation import (
    DEFAULT_RTOL,
    build_model,
    entry_settings,
    ignored_load_settings,
    prepare,
    set_up,
    simulate,
)

RESULT_NAMES = [c.name for c in BATCH_RESULTS]
RESULT_UNITS = {c.name: c.unit for c in BATCH_RESULTS}
# the status of a simulated run (several drives) whose values are refused, or that the
# solver could not finish, as the C batch gives them
E_PARAM, E_SOLVER = int(lib.CST_E_PARAM), int(lib.CST_E_SOLVER)
# between the warnings of one run in a batch's warnings column (a warning has "; " in it)
WARNING_SEPARATOR = " | "


@dataclass(frozen=True)
class DrivesSource:
    """What the runs of a scenario with several drives (``[[drives]]``) start from: each
    is :func:`cstsim.simulate` of the scenario and set given, with these overrides and its
    row's, as ``cstsim run --set`` runs it (a value given is every drive's, over the
    followers' entries)."""

    scenario: str | Path | Scenario  # as given
    params: str | Path | ParameterSet | None
    overrides: tuple[tuple[str, object], ...]
    allow_implausible: bool = False


@dataclass(frozen=True)
class RunSpec:
    """What every run of a batch shares: scenario, parameter set, solver settings; with
    several drives, what each run is simulated from (``drives``)."""

    scenario: Scenario
    params: ParameterSet
    duration: float
    rtol: float = DEFAULT_RTOL
    max_step: float = 0.0
    fixed_step: float = 0.0
    drives: DrivesSource | None = None

    @classmethod
    def create(
        cls,
        scenario="cst-start",
        params=None,
        overrides=None,
        *,
        duration=None,
        rtol=DEFAULT_RTOL,
        max_step=0.0,
        fixed_step=0.0,
        scales=None,
        scales_origin="override",
        allow_implausible=False,
        several_drives=False,
    ) -> RunSpec:
        """Resolve names and overrides (as :func:`cstsim.simulate` does, every problem at
        once) into a spec.

        ``scales``: multipliers of :mod:`cstsim.model.scales` (``{"clutch.area_scale": 1.2}``),
        applied on the set as overridden; ``scales_origin`` names them in messages.
        ``several_drives``: a scenario with ``[[drives]]`` is taken (its runs are
        simulated one by one, :class:`DrivesSource`), not refused."""
        scn, pset = prepare(
            scenario,
            params,
            overrides,
            allow_implausible=allow_implausible,
            several_drives=several_drives,
        )
        unknown = [k for k in scales or {} if k not in SCALES]
        if unknown:
            raise ParameterError([f"{scales_origin}: {k}: not a multiplier" for k in unknown])
        if scales:  # the master's set as scaled; each follower scales its own (below)
            pset, problems = apply_multipliers(pset, scales, scales_origin)
            if problems:
                raise ParameterError(problems)
        # several drives: each run is simulated from what was given, the multipliers
        # among its overrides, so that every drive's own values are scaled
        given = tuple({**(overrides or {}), **(scales or {})}.items())
        spec = cls(
            scn,
            pset,
            float(duration if duration is not None else scn.duration),
            rtol,
            max_step,
            fixed_step,
            DrivesSource(scenario, params, given, allow_implausible) if scn.drives else None,
        )
        spec.template()  # every problem of the base configuration is reported here
        return spec

    def simulate(self, overrides: dict | None = None, origin: str = "override"):
        """One run of this spec outside the batch (:func:`cstsim.simulate`), with
        ``overrides`` (named ``origin``) over its own; with several drives from what was
        given (:class:`DrivesSource`), as ``cstsim run --set`` runs it."""
        src = self.drives
        scenario, params, given, allow = (
            (self.scenario, self.params, dict(overrides or {}), False)
            if src is None
            else (src.scenario, src.params, dict(src.overrides) | dict(overrides or {}),
                  src.allow_implausible)
        )  # fmt: skip
        return simulate(
            scenario,
            params,
            overrides=given,
            rtol=self.rtol,
            duration=self.duration,
            max_step=self.max_step,
            fixed_step=self.fixed_step,
            overrides_origin=origin,
            allow_implausible=allow,
        )

    @property
    def key(self) -> str:
        return hashlib.sha1(pickle.dumps(self)).hexdigest()

    def template(self) -> CoreModel:
        """The set-up C model of this spec, built once per process; with several drives,
        the master with its followers attached (built to report every problem of the
        configuration, since each run is simulated from the source)."""
        if self.drives is not None:
            caller = {k: v for k, v in self.drives.overrides if not k.startswith("scenario.")}
            master, _ = set_up(  # the followers are kept by the master (add_drive)
                self.scenario,
                self.params,
                caller,
                self.rtol,
                self.max_step,
                self.fixed_step,
                allow_implausible=self.drives.allow_implausible,
            )
            return master
        key = self.key
        with _LOCK:
            model = _TEMPLATES.get(key)
            if model is None:
                model = build_model(
                    self.scenario, self.params, self.rtol, self.max_step, self.fixed_step
                )
                if len(_TEMPLATES) > 16:
                    _TEMPLATES.clear()
                _TEMPLATES[key] = model
        return model


_TEMPLATES: dict[str, CoreModel] = {}
_LOCK = threading.Lock()


@dataclass
class ChunkResult:
    start: int
    results: np.ndarray
    status: np.ndarray
    errors: list[str]
    series: np.ndarray | None
    # per run, its warnings joined by " | " (a simulated run's, with several drives); None
    # where the runs give none (the C batch)
    warnings: list[str] | None = None


def check_samples(n_samples) -> None:
    """Refuse a number of series samples the C core cannot space (it needs two)."""
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 2:
        raise ParameterError(
            f"n_samples: a series needs an integer number of samples >= 2, got {n_samples!r}"
        )


def run_chunk(
    spec: RunSpec,
    names: Sequence[str],
    values: np.ndarray,
    start: int = 0,
    series: Sequence[str] = (),
    n_samples: int = 0,
) -> ChunkResult:
    """Run the rows of ``values`` (runs x len(names), SI) in the C core; with ``series``
    (output names), each sampled at ``n_samples`` >= 2 times from 0 to the duration."""
    if series:
        check_samples(n_samples)
    model = spec.template()
    ids = [PARAMETERS[k].id for k in names]
    sids = [OUTPUT_NAMES.index(c) for c in series]
    out, status, msgs, ser = model.batch_run(
        spec.duration, ids, values, sids, n_samples if sids else 0
    )
    return ChunkResult(start, out, status, msgs, ser)


@dataclass
class BatchResult:
    """Per-run results in input order.

    ``table``: the varied parameters, the results of ``RESULT_NAMES``, ``status``
    (0 = ok) and ``error`` (the reason of a failed run). ``series``: array of
    runs x times x channels when requested, with ``times`` and ``channels``.
    """

    table: pd.DataFrame
    series: np.ndarray | None = None
    times: np.ndarray | None = None
    channels: list[str] = field(default_factory=list)

    def sampled(self) -> np.ndarray:
        """The series (runs x times x channels); an error if the batch sampled none."""
        if self.series is None:
            raise ValueError("the batch sampled no series (run it with series=...)")
        return self.series

    def sample_times(self) -> np.ndarray:
        """The times of the series [s]; an error if the batch sampled none."""
        if self.times is None:
            raise ValueError("the batch sampled no series (run it with series=...)")
        return self.times

    @property
    def failed(self) -> pd.DataFrame:
        return self.table[self.table["status"] != 0]


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class SimulationTask:
    """Chunk task: runs of ``spec`` with the parameters ``names`` set per row."""

    spec: RunSpec
    names: tuple[str, ...]
    series: tuple[str, ...] = ()
    n_samples: int = 0

    result_names = tuple(RESULT_NAMES)

    def prepare(self) -> None:
        self.spec.template()

    def __call__(self, values: np.ndarray, start: int) -> ChunkResult:
        return run_chunk(self.spec, self.names, values, start, self.series, self.n_samples)


@dataclass(frozen=True)
class DrivesTask:
    """Chunk task of a scenario with several drives: each row one :func:`cstsim.simulate`
    of ``spec.drives`` with the row's values as overrides beside the source's (a run's
    results, then every follower's, :func:`cstsim.model.drives.drive_results`)."""

    spec: RunSpec
    names: tuple[str, ...]

    @property
    def result_names(self) -> tuple[str, ...]:
        return (*RESULT_NAMES, *drive_results(self.spec.scenario))

    def prepare(self) -> None:
        pass

    def __call__(self, values: np.ndarray, start: int) -> ChunkResult:
        spec = self.spec
        k = len(self.result_names)
        out = np.full((len(values), k), np.nan)
        status = np.zeros(len(values), dtype=np.intc)
        errors, warnings = [], []
        for i, row in enumerate(values):
            try:
                res = spec.simulate(
                    {n: float(v) for n, v in zip(self.names, row, strict=True)}, "batch"
                )
            except CstError as exc:  # this row's values, or its run, failed
                status[i] = E_PARAM if isinstance(exc, ParameterError) else E_SOLVER
                errors.append(str(exc).replace("\n", "; "))
                warnings.append("")
                continue
            out[i] = [res.results[n] for n in RESULT_NAMES] + drive_result_values(
                res.drives, res.summary["drives"]
            )
            errors.append("")
            warnings.append(WARNING_SEPARATOR.join(res.summary["warnings"]))
        return ChunkResult(start, out, status, errors, None, warnings)


@dataclass(frozen=True)
class FunctionTask:
    """Chunk task around a plain function of the rows (vectorised over runs).

    ``fn(values) -> (runs x len(result_names))``; used to check the analysis
    machinery on functions with known answers through the same executor path."""

    fn: Callable[[np.ndarray], np.ndarray]
    result_names: tuple[str, ...]

    def prepare(self) -> None:
        pass

    def __call__(self, values: np.ndarray, start: int) -> ChunkResult:
        out = np.asarray(self.fn(values), dtype=float).reshape(len(values), -1)
        ok = np.isfinite(out).all(axis=1)
        status = np.where(ok, 0, E_NONFINITE).astype(np.intc)
        errors = ["" if g else "non-finite result" for g in ok]
        return ChunkResult(start, out, status, errors, None)


def run_batch(
    spec: RunSpec,
    names: Sequence[str],
    values,
    *,
    series: Sequence[str] = (),
    n_samples: int = 201,
    **options,
) -> BatchResult:
    """Run every row of ``values`` (runs x len(names), SI units) of ``spec``.

    ``names`` are dotted parameter names, each in its own unit (``thermal.htc`` is
    the constant HTC in W/m^2/K), or the multipliers of :mod:`cstsim.model.scales`
    (``clutch.area_scale``, ``thermal.separator_volume_scale``), as in a study.
    ``series``: output names to sample at ``n_samples`` (>= 2) times from 0 to the
    duration. Options as :func:`run_task`."""
    names = list(names)
    check_names(names, "batch")
    values = np.atleast_2d(np.asarray(values, dtype=np.float64))
    if values.shape[1] != len(names):
        raise ValueError(f"values have {values.shape[1]} columns for {len(names)} names")
    ignored = ignored_load_settings(spec.params, [("batch", names)])
    # a follower's position, distance or share varied where it would do nothing (no
    # followers; its [[drives]] entry's own position and distance win), as --set is
    entry = {j: n for j, n in enumerate(names) if n in ENTRY_PARAMETERS}
    if entry and len(values):  # judged as a run's --set of the first row's values
        first = {n: float(values[0, j]) for j, n in entry.items()}
        ignored += entry_settings(
            spec.scenario, spec.params.with_overrides(first, "batch"), "batch"
        )
    if ignored:
        raise ParameterError(ignored)
    bad_series = [c for c in series if c not in OUTPUT_NAMES]
    if bad_series:
        raise ParameterError([f"batch: {c}: unknown output" for c in bad_series])
    if series:
        check_samples(n_samples)
    if spec.drives is not None:  # several drives: each row simulated, multipliers as given
        if series:
            raise ParameterError(
                f"batch: {', '.join(series)}: a scenario with several drives gives its runs' "
                "results, not sampled output channels (judge a result, such as "
                "peak_disc_temperature, or run the point with cstsim run)"
            )
        return run_task(DrivesTask(spec, tuple(names)), names, values, **options)
    params, param_values = expand(names, values, spec.params.resolved())
    task = SimulationTask(spec, tuple(params), tuple(series), n_samples if series else 0)
    out = run_task(task, params, param_values, **options)
    for j, name in enumerate(names):
        if name not in params:  # a multiplier: show the value given beside what it set
            out.table.insert(j, name, values[:, j])
    if series:
        out.times = np.linspace(0.0, spec.duration, n_samples)
        out.channels = list(series)
    return out


def result_units(spec: RunSpec) -> dict[str, str]:
    """The SI unit of every result a batch of ``spec`` has: the run's, and with several
    drives each follower's (``tail.clutch_heat``)."""
    return RESULT_UNITS | (drive_results(spec.scenario) if spec.drives is not None else {})


def run_task(
    task,
    names: Sequence[str],
    values,
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    progress: bool | None = None,
    label: str = "runs",
) -> BatchResult:
    """Cut ``values`` into chunks, run them on ``executor`` and reassemble in order.

    ``executor``: any concurrent.futures.Executor; default a thread pool of
    ``workers`` threads (default: all cores). ``progress``: show a bar (default:
    only when stderr is a terminal)."""
    names = list(names)
    values = np.atleast_2d(np.asarray(values, dtype=np.float64))
    if values.shape[1] != len(names):
        raise ValueError(f"values have {values.shape[1]} columns for {len(names)} names")
    n = values.shape[0]
    task.prepare()
    workers = workers or default_workers()
    if chunk_size is None:
        chunk_size = max(1, min(500, math.ceil(n / (4 * workers))))
    own = executor is None
    pool: Executor = ThreadPoolExecutor(max_workers=workers) if executor is None else executor
    bar = _progress_bar(n, progress, label)
    chunks: list[ChunkResult] = []
    done = 0  # runs finished
    try:
        futures = [
            pool.submit(task, values[s : s + chunk_size], s) for s in range(0, n, chunk_size)
        ]
        for fut in as_completed(futures):
            try:
                res = fut.result()
            except CancelledError:
                # a Dask client cancels every future when its scheduler goes away
                if isinstance(pool, DaskExecutor):
                    raise pool.gone(done, n) from None
                raise
            chunks.append(res)
            done += len(res.status)
            if bar is not None:
                bar.update(len(res.status))
    finally:
        if bar is not None:
            bar.close()
        if own:
            pool.shutdown()
    chunks.sort(key=lambda c: c.start)
    k = len(task.result_names)
    results = np.concatenate([c.results for c in chunks]) if chunks else np.empty((0, k))
    table = pd.DataFrame(values, columns=names)
    for j, name in enumerate(task.result_names):
        table[name] = results[:, j]
    table["status"] = np.concatenate([c.status for c in chunks]) if chunks else np.empty(0, int)
    table["error"] = [e for c in chunks for e in c.errors]
    if chunks and chunks[0].warnings is not None:
        table["warnings"] = [w for c in chunks for w in c.warnings or [""] * len(c.status)]
    out = BatchResult(table)
    if chunks and chunks[0].series is not None:
        out.series = np.concatenate([c.series for c in chunks])
    return out


def _progress_bar(total: int, progress: bool | None, label: str):
    show = sys.stderr.isatty() if progress is None else progress
    if not show or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="run", desc=label, file=sys.stderr, leave=False)


class ClusterLost(CstError, RuntimeError):
    """The Dask cluster of a batch went away before its runs were done."""


# the Dask client's own account of a lost scheduler (it tries to reconnect for its
# timeout, then closes and cancels every future): ClusterLost says it in one line
QUIET_LOGGERS = ("distributed.client",)


class DaskExecutor(Executor):
    """A concurrent.futures executor on a Dask distributed cluster; closing it (or
    leaving its ``with`` block) closes the connection. If the scheduler goes away, the
    client gives up after ``timeout`` (cancelling the runs), and :func:`run_task` raises
    :class:`ClusterLost`."""

    def __init__(self, address: str, timeout: str = "20s"):
        import logging

        from distributed import Client

        self.address = address
        self.client = Client(address, timeout=timeout)
        self._executor = self.client.get_executor()
        self._levels = {}
        for name in QUIET_LOGGERS:
            logger = logging.getLogger(name)
            self._levels[name] = logger.level
            logger.setLevel(logging.CRITICAL)

    def submit(self, fn, /, *args, **kwargs):
        return self._executor.submit(fn, *args, **kwargs)

    def gone(self, done: int, total: int) -> ClusterLost:
        """The error of a batch whose scheduler went away after ``done`` of its runs."""
        return ClusterLost(
            f"--scheduler {self.address}: the Dask scheduler went away after {done} of "
            f"{total} runs (the cluster was closed or the connection lost); start the "
            "cluster again and rerun the study, or run it here without --scheduler"
        )

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        import logging

        try:
            if self.client.status == "running":
                self._executor.shutdown(wait=wait)
            self.client.close()
        finally:
            for name, level in self._levels.items():
                logging.getLogger(name).setLevel(level)


def dask_executor(address: str) -> DaskExecutor:
    """Executor on the Dask scheduler at ``address`` (``tcp://HOST:PORT``)."""
    try:
        return DaskExecutor(address)
    except (OSError, TimeoutError) as exc:
        raise ParameterError(
            f"--scheduler {address}: cannot reach a Dask scheduler there ({exc})"
        ) from None
    except ValueError as exc:  # an unknown scheme (bogus://), a malformed address
        raise ParameterError(
            f"--scheduler {address[:80]}: not a Dask scheduler address, like "
            f"tcp://10.0.0.5:8786 ({exc})"
        ) from None
