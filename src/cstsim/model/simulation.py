"""Running a scenario on a parameter set: :func:`simulate`, which returns a
:class:`~cstsim.model.result.Result`."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .. import __version__
from ..core import CoreModel, lib
from ..errors import ParameterError, SolverError
from . import DEFAULT_RTOL
from .belt import BELT_INDEX, belt_energy, belt_summary, belt_warnings, collect, has_belt
from .drives import DriveRun, build_followers, drives_summary, drives_warnings, pulley_summary
from .params import (
    ParameterSet,
    curve_note,
    implausible,
    load_parameter_set,
    other_origins,
)
from .result import (
    OUTPUT_INDEX,
    Outputs,
    Result,
    assess,
    assess_drive,
    check_finite_rows,
    first_nonfinite,
    make_summary,
    nonfinite_error,
)
from .scales import SCALES, apply_multipliers
from .scenario import ENTRY_PARAMETERS, DriveSpec, Scenario, load_scenario


def build_model(
    scenario: Scenario,
    pset: ParameterSet,
    rtol: float,
    max_step: float = 0.0,
    fixed_step: float = 0.0,
) -> CoreModel:
    """Set up a C model for ``scenario`` on ``pset``; raise with every problem found."""
    model = CoreModel()
    pset.apply_to(model)
    for key, value in scenario.settings().items():
        model.set_param(key, value)
    for name, sig in scenario.inputs.items():
        model.set_signal(name, sig.time, sig.value, sig.interpolation)
    model.set_solver(rtol, max_step, fixed_step)
    problems = []
    set_label = pset.files[-1] if pset.files else pset.name
    for key, reason in model.validate():
        if "." not in key:  # an input signal
            problems.append(f"{scenario.path or scenario.name}: inputs.{key}: {reason}")
        elif key.startswith("scenario."):
            problems.append(f"{scenario.path or scenario.name}: {key}: {reason}")
        else:
            where = pset.origin.get(key, set_label)
            hint = "" if key in pset.origin else f" (scenario {scenario.name} uses it)"
            problems.append(
                f"{where}: {key}: {reason}{hint}{curve_note(pset, key, reason)}"
                f"{other_origins(pset, key, reason)}"
            )
    if problems:
        raise ParameterError(problems)
    return model


def simulate(
    scenario: str | Path | Scenario = "cst-start",
    params: str | Path | ParameterSet | None = None,
    *,
    overrides: Mapping[str, object] | None = None,
    rtol: float = DEFAULT_RTOL,
    output_interval: float | None = None,
    duration: float | None = None,
    max_step: float = 0.0,
    fixed_step: float = 0.0,
    overrides_origin: str = "override",
    allow_implausible: bool = False,
) -> Result:
    """Run a scenario and return its :class:`Result`.

    Parameters
    ----------
    scenario : built-in scenario name, path to a scenario TOML, or a Scenario.
    params : built-in parameter set name, path, or ParameterSet; default the
        scenario's own set.
    overrides : dotted name -> value (number in SI or string with unit).
        ``scenario.*`` keys change scenario settings.
    rtol : relative tolerance of the adaptive solver.
    output_interval : seconds between rows of the timeseries (default: the
        scenario's).
    duration : end time in s (default: the scenario's).
    max_step : largest solver step in s (0 = no limit).
    fixed_step : > 0 integrates with this fixed step instead (real-time use).
    overrides_origin : how error messages name the source of ``overrides``.
    allow_implausible : run even with plain numbers no CST could have (a motor speed of
        1490 rad/s), which are otherwise refused, naming the unit likely meant.
    """
    scn, pset = prepare(
        scenario, params, overrides, overrides_origin, allow_implausible, several_drives=True
    )
    t_end = float(duration if duration is not None else scn.duration)
    dt = float(output_interval if output_interval is not None else scn.output_interval)
    check_grid(t_end, dt)
    caller = {k: v for k, v in (overrides or {}).items() if not k.startswith("scenario.")}
    model, followers = set_up(
        scn, pset, caller, rtol, max_step, fixed_step, overrides_origin, allow_implausible
    )
    with_belt = has_belt(scn, pset)
    if with_belt:
        rows, belt_rows = model.run(t_end, dt, belt=True)
    else:
        rows = model.run(t_end, dt)
    check_finite_rows(rows)
    out = Outputs(rows)
    events = model.events()
    summary = make_summary(scn, pset, model, rtol, fixed_step)
    summary["events"] = [{"time": t, "kind": k} for t, k in events]
    summary["warnings"] = assess(scn, pset, out, summary, fixed_step)
    summary["overrides"] = {k: str(v) for k, v in (overrides or {}).items()}
    summary["scenario_settings"] = {
        "kinematics": scn.kinematics,
        "clutch_control": scn.clutch_control,
        "duration": t_end,
        "output_interval": dt,
        "inputs": sorted(scn.inputs),
    }
    summary["parameters"] = pset.nested()
    summary["version"] = __version__
    runs = []
    for spec, sub, follower in followers:
        assert follower.drive_rows is not None
        check_finite_rows(follower.drive_rows)
        pulley = pulley_summary(follower.belt_summary(), follower.derived()["belt.slip_limit"])
        runs.append(
            DriveRun(
                spec,
                sub,
                Outputs(follower.drive_rows),
                follower.summary(),
                follower.events(),
                pulley,
                follower.pulley_rows,
                make_summary(scn, sub, follower, rtol, fixed_step),
                follower.batch_results(),
            )
        )
    belt = None
    if with_belt:
        values = pset.resolved()
        belt = collect(model, rows[:, 0], belt_rows, values["belt.length"])
        drives = int(values["belt.drives"])
        k = len(BELT_INDEX)
        start = dict(zip(BELT_INDEX, belt_rows[0, :k], strict=True))
        end = dict(zip(BELT_INDEX, belt_rows[-1, :k], strict=True))
        energy = belt_energy(model.summary(), end, start, drives, [r.core_summary for r in runs])
        summary["belt"] = belt_summary(model, summary["derived"], drives, energy)
        summary["warnings"] += belt_warnings(summary["belt"])
    if runs:
        values = pset.resolved()
        head = summary.get("belt")
        summary["drives"] = drives_summary(
            out,
            model.summary(),
            int(values["belt.drives"]),
            runs,
            values,
            pulley_summary(head, head["slip_limit"]) if head else None,
            caller,
        )
        summary["warnings"] += drives_warnings(summary["drives"], runs)
        if "drive.share" in caller:
            entries = ", ".join(f"{d.name}: {d.share:g}" for d in scn.drives)
            summary["warnings"].append(
                f"{overrides_origin} drive.share={caller['drive.share']} sets the share of "
                f"every follower, over their [[drives]] entries' share ({entries})"
            )
        head_warnings = list(summary["warnings"])
        for d in runs:  # each follower's own start, separator and inputs
            own = assess_drive(scn, d.params, d.outputs, d.summary, head_warnings)
            summary["warnings"] += [f"drive {d.spec.name}: {w}" for w in own]
    return Result(
        scn, pset, out, summary, events, belt=belt, drives=runs, results=model.batch_results()
    )


def set_up(
    scn: Scenario,
    pset: ParameterSet,
    caller: Mapping[str, object],
    rtol: float = DEFAULT_RTOL,
    max_step: float = 0.0,
    fixed_step: float = 0.0,
    caller_origin: str = "override",
    allow_implausible: bool = False,
) -> tuple[CoreModel, list[tuple[DriveSpec, ParameterSet, CoreModel]]]:
    """The initialised model of a prepared scenario and set and the followers of its
    ``[[drives]]`` attached to it (:func:`~cstsim.model.drives.build_followers`, with the
    ``caller``'s parameter overrides over their entries'); every problem at once, a
    follower's named by its entry."""
    model = build_model(scn, pset, rtol, max_step, fixed_step)
    followers = build_followers(
        scn,
        pset,
        lambda s, p: build_model(s, p, rtol, max_step, fixed_step),
        dict(caller),
        caller_origin,
        allow_implausible,
    )
    attach_followers(scn, pset, model, followers)
    try:
        model.initialize(0.0)
    except SolverError as exc:  # the core numbers the followers from 2: name them
        text = str(exc)
        label = scn.path or scn.name
        for k, (spec, _, _) in enumerate(followers):
            text = text.replace(f"drive {k + 2}:", f"{label}: drives[{k}] ({spec.name}):")
        raise SolverError(text) from None
    return model, followers


# followers on one belt besides the master's drive (CST_MAX_DRIVES in cstsim.h)
MAX_FOLLOWERS = int(lib.CST_MAX_DRIVES) - 1


def attach_followers(
    scn: Scenario,
    pset: ParameterSet,
    master: CoreModel,
    followers: list[tuple[DriveSpec, ParameterSet, CoreModel]],
) -> None:
    """Attach the ``followers`` (:func:`~cstsim.model.drives.build_followers`) to
    ``master``, refusing, with every problem at once in the usual form (file: drives[i]
    (name): key: reason), more followers than the core takes, the core's rules of a
    follower (docs/model.md section 14) and two followers on one pulley."""
    label = scn.path or scn.name
    if len(followers) > MAX_FOLLOWERS:
        raise ParameterError(
            f"{label}: drives: at most {MAX_FOLLOWERS} follower drives on one belt, one per "
            f"pulley besides the head's (got {len(followers)} [[drives]] tables)"
        )
    for _, _, follower in followers:
        master.add_drive(follower)
    problems = [  # the master's rules with followers: the elastic belt, pressure-pi
        f"{label if key.startswith('scenario.') else pset.origin.get(key, label)}: {key}: "
        f"{reason} (with the followers of {label})"
        for key, reason in master.validate()
    ]
    if problems:
        raise ParameterError(problems)
    values = pset.resolved()
    n, length = int(values["belt.elements"]), values["belt.length"]
    for i, (spec, sub, follower) in enumerate(followers):
        origin = f"{label}: drives[{i}] ({spec.name})"
        for key, reason in follower.validate():  # with its master: the follower's rules
            note = ""
            if key == "drive.distance" and "not at a node" in reason:
                note = f"; the belt (belt.length) is {length:g} m long"
            elif key in sub.origin and sub.origin[key] != origin:
                note = f" ({key} from {sub.origin[key]})"
            problems.append(f"{origin}: {key}: {reason}{note}")
    if problems:
        raise ParameterError(problems)
    # the pulley each turns, as the core picks it (drives_node): the tail's node N, a
    # carry drive's the node nearest its distance
    taken: dict[int, int] = {}
    for i, (spec, sub, _) in enumerate(followers):
        node = n
        if spec.position == "carry":
            node = int(math.floor(sub.resolved()["drive.distance"] / (length / n) + 0.5))
        if node in taken:
            j = taken[node]
            place = (
                "the tail pulley"
                if node == n
                else f"the carry strand's node {node}, {node * length / n:g} m from the head"
            )
            problems.append(
                f"{label}: drives[{i}] ({spec.name}): position: drives[{j}] "
                f"({followers[j][0].name}) turns the same pulley ({place}): one drive per "
                "pulley (a second drive on the head pulley is belt.drives)"
            )
        else:
            taken[node] = i
    if problems:
        raise ParameterError(problems)


MAX_ROWS = 5_000_000
# rows of a run's piece when its outputs are sampled (sample_outputs): what a long run
# holds of its rows at a time (50 outputs of 8 bytes: 20 MB)
PIECE_ROWS = 50_000


def sample_outputs(
    model: CoreModel, t_end: float, dt: float, times, columns, until: float | None = None
) -> list[np.ndarray]:
    """The output ``columns`` of ``model`` (set up) run from t = 0 to ``t_end`` with rows
    every ``dt``, at ``times`` (increasing): ``np.interp(times, rows' time, rows'
    column)`` of the run's rows, bit for bit, from a run in pieces of :data:`PIECE_ROWS`
    rows (:meth:`~cstsim.core.CoreModel.run_pieces`), so that a run of millions of rows
    holds a piece at a time. Non-finite outputs are refused after the run, as
    :func:`~cstsim.model.result.check_finite_rows` refuses them in one run's rows.

    ``until``: only the samples up to this time are needed (a fit of the first
    engagements of a long log): the run stops with the first piece that reaches it, the
    samples after that piece are NaN, and the outputs are checked up to there."""
    times = np.asarray(times, dtype=float)
    ids = [OUTPUT_INDEX[c] for c in columns]
    out = [np.empty(len(times)) for _ in columns]
    none_t, none_v = np.empty(0), np.empty((0, len(ids)))
    last_t, last_v = none_t, none_v  # the last row of the piece before: time, columns
    bad = None  # the first non-finite output: (time, column, value)
    done = 0  # samples interpolated so far
    for first, rows in model.run_pieces(0.0, t_end, dt, PIECE_ROWS):
        if first == 0:  # the first piece, or all the rows again in one
            last_t, last_v, done, bad = none_t, none_v, 0, None
        if bad is None:
            bad = first_nonfinite(rows)
        t = np.concatenate((last_t, rows[:, 0]))
        v = np.concatenate((last_v, rows[:, ids]))
        # the samples up to the piece's last row lie between its rows (or the row before)
        upto = int(np.searchsorted(times, t[-1], side="right"))
        for k, column in enumerate(out):
            column[done:upto] = np.interp(times[done:upto], t, v[:, k])
        done = upto
        last_t, last_v = t[-1:].copy(), v[-1:].copy()
        if until is not None and t[-1] >= until:
            break
    else:
        if bad is not None:
            raise nonfinite_error(*bad)
        for k, column in enumerate(out):  # samples after the last row: its values
            column[done:] = np.interp(times[done:], last_t, last_v[:, k])
        return out
    if bad is not None:
        raise nonfinite_error(*bad)
    for column in out:  # the samples after ``until`` the run did not reach
        column[done:] = np.nan
    return out


def check_grid(t_end: float, dt: float) -> None:
    """Refuse end times and output intervals that cannot give a sensible table."""
    problems = []
    if not (math.isfinite(t_end) and t_end > 0):
        problems.append(f"duration: must be a finite time > 0 s (got {t_end:g})")
    if not (math.isfinite(dt) and dt > 0):
        problems.append(f"output_interval: must be a finite time > 0 s (got {dt:g})")
    if not problems and t_end / dt + 1 > MAX_ROWS:
        problems.append(
            f"output_interval: {dt:g} s over {t_end:g} s gives {t_end / dt + 1:.3g} rows; "
            f"the limit is {MAX_ROWS:,} (use at least {t_end / (MAX_ROWS - 1):.3g} s)"
        )
    if problems:
        raise ParameterError(problems)


def ignored_load_settings(pset, sources) -> list[str]:
    """Load settings the set's load model would ignore, each source's once: a belt's
    (belt.*) on a set without a belt, and the rigid load's (load.* but load.model,
    load.scale included) on a set whose load is its belt, which derives them from the
    belt's data. ``sources``: (where, names or overrides) pairs."""
    model = pset.display("load.model")
    if model == "belt":

        def ignored(k: str) -> bool:
            return k.startswith("load.") and k != "load.model"

        why = (
            'takes its load from its belt (load.model = "belt"), which gives the rigid '
            "load's inertia and torques, so these settings would be ignored; change the "
            "belt's data instead (belt.load_factor for more or less material, "
            "belt.load_per_metre, belt.mass_per_metre, belt.lift, belt.friction_factor)"
        )
    else:

        def ignored(k: str) -> bool:
            return k.startswith("belt.")

        why = (
            f"has no belt (load.model = {model!r}), so the belt's settings would be ignored; "
            'run it with a set that has one (load.model = "belt" and the belt\'s data, e.g. '
            '--params belt-3km, or a set of your own with base = "belt-3km" and the sections '
            "you change)"
        )
    out = []
    for where, given in sources:
        keys = sorted(k for k in given if ignored(k))
        if keys:
            more = f" and {len(keys) - 1} more" if len(keys) > 1 else ""
            out.append(f"{where}: {keys[0]}{more}: parameter set {pset.name} {why}")
    return out


def prepare(
    scenario,
    params,
    overrides,
    origin: str = "override",
    allow_implausible: bool = False,
    several_drives: bool = False,
):
    """Scenario and parameter set with every override applied; all problems at once.

    A plain number no CST could have (a motor speed of 1490 rad/s) is an error naming
    the unit likely meant, unless ``allow_implausible``. A scenario with ``[[drives]]``
    is refused unless ``several_drives`` (a run of :func:`simulate`, a sweep): studies,
    duty cycles, replay, the FMU and the observer model one drive."""
    scn = load_scenario(scenario)
    if scn.drives and not several_drives:
        raise ParameterError(
            f"{scn.path or scn.name}: drives: several drives on one belt run with `cstsim "
            "run` (cstsim.simulate) and `cstsim sweep` only; studies, duty cycles, the "
            "optimiser, the FMU, replay and the observer model one drive (remove the "
            "[[drives]] tables)"
        )
    overrides = dict(overrides or {})
    scn_keys = {k: v for k, v in overrides.items() if k.startswith("scenario.")}
    problems: list[str] = []
    try:
        scn = scn.with_settings(scn_keys, origin)
    except ParameterError as exc:
        problems += exc.problems
    try:
        pset = load_parameter_set(params if params is not None else scn.params)
    except ParameterError as exc:
        also = [] if allow_implausible else exc.implausible
        raise ParameterError(problems + exc.problems + also) from None
    plain = {k: v for k, v in overrides.items() if not k.startswith("scenario.")}
    for where, given in ((scn.path or scn.name, scn.overrides), (origin, plain)):
        pset, found = pset.try_overrides({k: v for k, v in given.items() if k not in SCALES}, where)
        problems += found
        pset, found = apply_multipliers(pset, given, where)
        problems += found
    problems += ignored_load_settings(
        pset, [(scn.path or scn.name, scn.overrides), (origin, plain)]
    )
    if not allow_implausible:
        problems += implausible(pset)
    problems += entry_settings(scn, pset, origin)
    if problems:
        raise ParameterError(problems)
    return scn, pset


def entry_settings(scn: Scenario, pset: ParameterSet, caller: str) -> list[str]:
    """The drive.position, drive.distance and drive.share given anywhere but in a
    ``[[drives]]`` entry (a parameter set, the scenario's [overrides], ``--set``), where
    they would do nothing: the master's drive is at the head with its own torque, and each
    follower's are its entry's. Only ``--set drive.share`` (from ``caller``) on a scenario
    with followers is taken: it sets every follower's share."""
    label = scn.path or scn.name
    out = []
    for key, own in ENTRY_PARAMETERS.items():
        where = pset.origin.get(key)
        if where is None or (key == "drive.share" and scn.drives and where == caller):
            continue
        if not scn.drives:
            out.append(
                f"{where}: {key}: {label} has no follower drives ([[drives]] tables), so "
                f"{key} would do nothing: the scenario's own drive is the master at the head "
                "pulley; a follower is a [[drives]] entry with its own position, distance "
                "and share (docs/model.md section 14)"
            )
        else:
            also = " (or --set drive.share=... for every follower)" if own == "share" else ""
            out.append(
                f"{where}: {key}: each follower's {own} is the `{own}` of its [[drives]] "
                f"entry in {label} ({', '.join(d.name for d in scn.drives)}), which wins "
                f"over this: give it there{also}"
            )
    return out


__all__ = ["simulate", "prepare", "build_model", "sample_outputs", "Result"]
