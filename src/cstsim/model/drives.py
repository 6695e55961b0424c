"""Several drives on one elastic belt (docs/model.md section 14): the follower drives of a
scenario's ``[[drives]]`` built as models of their own and attached to the master, their
rows and what a conveyor engineer reads from them: each drive's torque, its share of the
master's, its clutch heat and peak separator temperature, and the tensions and the
Euler-Eytelwein slip margin at each drive's pulley."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core import BATCH_RESULTS, BELT_OUTPUTS, CoreModel
from ..errors import ParameterError
from ..files import json_number
from .belt import ratio_text
from .params import ParameterSet, implausible
from .result import Outputs
from .scales import SCALES, apply_multipliers
from .scenario import DriveSpec, Scenario

BELT_INDEX = {c.name: c.id for c in BELT_OUTPUTS}

# a pulley's tensions and slip check in a drive's summary row: the core's extremes of the
# run at that pulley (cstsim_belt.def) and its limit e^(mu theta)
PULLEY_KEYS = (
    "peak_t1",
    "min_t2",
    "max_tension_ratio",
    "min_slip_margin",
    "min_slip_margin_time",
    "slip_duration",
)

# what a batch (a sweep's row) has of each follower, named "<drive>.<result>": its run's
# results as the core gives them (its clutch, thermal model, motor and pulley), but for
# the belt's own tensions and the solver's counts, which are the master's; then the share
# and its pulley's tensions of its row of the drives summary
SHARED_RESULTS = ("peak_belt_tension", "min_belt_tension", "steps", "rhs_evaluations")
DRIVE_RESULTS = {c.name: c.unit for c in BATCH_RESULTS if c.name not in SHARED_RESULTS} | {
    "share_after_ramp": "",
    "mean_torque_after_ramp": "N*m",
    "peak_torque": "N*m",
    "peak_t1": "N",
    "min_t2": "N",
    "max_tension_ratio": "",
    "slip_duration": "s",
}


def drive_results(scn: Scenario) -> dict[str, str]:
    """The names and units of the followers' results in a batch of ``scn``."""
    return {f"{d.name}.{k}": unit for d in scn.drives for k, unit in DRIVE_RESULTS.items()}


def drive_result_values(runs: list[DriveRun], rows: list[dict]) -> list[float]:
    """The followers' results (:func:`drive_results`' order) from a run's followers and
    their rows of its drives summary (the head's first); NaN where a run has none (no
    lockup, a run that ends before the ramp does)."""
    out = []
    for d, row in zip(runs, rows[1:], strict=True):
        for k in DRIVE_RESULTS:
            v = d.results[k] if k in d.results else row.get(k)
            out.append(math.nan if v is None else float(v))
    return out


# the share after the ramp is the ratio of the mean carrier torques over the second half of
# the time between the ramp's end and the run's end: the first half leaves the belt's
# waves after lockup and a follower's share controller time to settle
SETTLE_FRACTION = 0.5
# the most one drive pulley is wrapped, with a snub pulley (about 210-240 deg); a set's
# larger wrap is a tandem's, the head's
SINGLE_PULLEY_WRAP = math.radians(240.0)


@dataclass
class DriveRun:
    """One follower's part of a run: its set, rows, core summary and events."""

    spec: DriveSpec
    params: ParameterSet
    outputs: Outputs
    core_summary: dict
    events: list = field(default_factory=list)
    # its pulley's summary (pulley_summary) and, per output row, the belt's channels at
    # its pulley (belt_speed, drive_force, t1, t2, slip_margin; the others NaN)
    pulley: dict = field(default_factory=dict)
    pulley_rows: np.ndarray | None = None
    # its run's summary as the master's (make_summary of its model): what its warnings
    # and a run's --limit judge it by
    summary: dict = field(default_factory=dict)
    # its results as a batch row has them (cstsim.core.BATCH_RESULTS; NaN for the belt's
    # own tensions and the shared solver's counts are the master's)
    results: dict = field(default_factory=dict)

    def pulley_channel(self, name: str) -> np.ndarray:
        """One of the belt's channels at this drive's pulley, per output row."""
        if self.pulley_rows is None:
            raise ValueError(f"drive {self.spec.name}: the run kept no pulley rows")
        return self.pulley_rows[:, BELT_INDEX[name]]

    @property
    def share(self) -> float:
        """The set share it ran with (the entry's, or an override's)."""
        return self.params.resolved()["drive.share"]


def build_followers(
    scn: Scenario,
    pset: ParameterSet,
    build,
    caller: dict | None = None,
    caller_origin: str = "override",
    allow_implausible: bool = False,
) -> list[tuple[DriveSpec, ParameterSet, CoreModel]]:
    """A model per ``[[drives]]`` entry of ``scn``, on ``pset`` with the entry's
    overrides, set up by ``build(scn, pset)``; every problem at once, each naming the
    scenario file and the drive. The ``caller``'s overrides (``--set``, named
    ``caller_origin``), already in ``pset``, win over the entry's, as they win over the
    scenario's, except the drive's position. A plain number of an entry's overrides no
    CST could have is refused as the main parameters' are, unless ``allow_implausible``."""
    out, problems = [], []
    label = scn.path or scn.name
    again = {k: v for k, v in (caller or {}).items() if k != "drive.position"}
    for i, spec in enumerate(scn.drives):
        origin = f"{label}: drives[{i}] ({spec.name})"
        try:
            sub, found = pset.try_overrides(spec.settings(), origin)
            if not found and not allow_implausible:  # the entry's own plain numbers
                found = [p for p in implausible(sub) if p.startswith(f"{origin}: ")]
            if found:
                raise ParameterError(found)
            plain = {k: v for k, v in again.items() if k not in SCALES}
            if plain:
                sub = sub.with_overrides(plain, caller_origin)
            # a multiplier scales the values of the follower's own entry; those it takes
            # from the set are the master's, scaled already
            own = {k for k, where in sub.origin.items() if where == origin}
            sub, found = apply_multipliers(sub, again, caller_origin, only=own)
            if found:
                raise ParameterError(found)
            out.append((spec, sub, build(scn, sub)))
        except ParameterError as exc:  # named by the drive unless they are already
            problems += [p if p.startswith(origin) else f"{origin}: {p}" for p in exc.problems]
    if problems:
        raise ParameterError(problems)
    return out


def pulley_summary(belt_summary: dict, slip_limit: float) -> dict:
    """A pulley's part of a drive's summary row from the core's belt summary of the model
    that drives it: its largest T1, smallest T2, largest T1/T2, its limit e^(mu theta),
    the smallest margin T2 e^(mu theta) - T1 and when, the time with a negative one."""
    out: dict[str, object] = {k: json_number(belt_summary[k]) for k in PULLEY_KEYS}
    out["slip_limit"] = json_number(slip_limit)
    return out


def ramp_end(values: dict) -> float:
    """When the master's ring-speed reference reaches zero [s]."""
    return (
        values["controller.ramp_start"]
        + values.get("controller.pretension_time", 0.0)
        + values["controller.ramp_time"]
    )


def drives_summary(
    master: Outputs,
    master_core: dict,
    heads: int,
    followers: list[DriveRun],
    values: dict,
    head_pulley: dict | None = None,
    caller: dict | None = None,
) -> list[dict]:
    """Per drive: position, set and measured share, mean carrier torque after the ramp,
    clutch heat, peak separator temperature and its time, lockup, and its pulley's
    tensions and slip margin (``head_pulley`` the head pulley's, a :func:`pulley_summary`);
    the master first (one of its ``heads`` identical drives on the head pulley). A
    follower's ``overrides`` are its entry's with the ``caller``'s (``--set``), which win
    over them, as it ran with them."""
    t = master["time"]
    t0 = ramp_end(values)
    t_from = t0 + SETTLE_FRACTION * (t[-1] - t0)
    window = t >= t_from
    if t0 >= t[-1] or window.sum() < 2:
        window = np.zeros_like(t, dtype=bool)
    tau_master = float(np.mean(master["tau_load"][window])) if window.any() else float("nan")

    def entry(name, position, count, share_set, out, core):
        tau = float(np.mean(out["tau_load"][window])) if window.any() else float("nan")
        return {
            "name": name,
            "position": position,
            "drives": count,
            "share_set": share_set,
            "share_after_ramp": json_number(tau / tau_master) if window.any() else None,
            "mean_torque_after_ramp": json_number(tau),
            "peak_torque": float(np.max(np.abs(out["tau_load"]))),
            "clutch_heat": core["clutch_heat"],
            "peak_disc_temperature": core["peak_disc_temperature"],
            "time_of_peak": core["time_of_peak"],
            "lockup_time": json_number(core["lockup_time"]),
            "peak_motor_current": json_number(core["peak_motor_current"]),
        }

    rows = [entry("head", "head", heads, 1.0, master, master_core) | (head_pulley or {})]
    n, length = int(values["belt.elements"]), values["belt.length"]
    for d in followers:
        row = entry(d.spec.name, d.spec.position, 1, d.share, d.outputs, d.core_summary)
        row.update(d.pulley)
        if d.spec.position == "carry":  # the node its pulley turns, nearest its distance
            step = length / n
            row["distance"] = round(d.params.resolved()["drive.distance"] / step) * step
        given = {**d.spec.overrides, **(caller or {})}
        given.pop("drive.position", None)  # a --set drive.position is refused (prepare)
        row["overrides"] = {k: str(v) for k, v in given.items()}
        rows.append(row)
    for r in rows:
        r["window"] = [json_number(t_from), float(t[-1])] if window.any() else None
    return rows


def drives_warnings(rows: list[dict], followers: list[DriveRun]) -> list[str]:
    """A follower whose share after the ramp is more than 5 % from the set ratio; a
    follower's pulley on which the belt would slip (Euler-Eytelwein)."""
    w = []
    for r, d in zip(rows[1:], followers, strict=True):
        margin = r.get("min_slip_margin")
        if margin is not None and margin < 0:
            w.append(
                f"drive {r['name']}: the belt slips on its pulley ({r['position']}): T2 "
                f"e^(mu theta) - T1 fell to {margin / 1e3:.1f} kN at "
                f"{r['min_slip_margin_time']:.1f} s "
                f"({ratio_text(r['max_tension_ratio'], r['slip_limit'], 'against its limit')}, "
                f"{r['slip_duration']:.1f} s in all; "
                "raise the take-up tension, its pulley's wrap or lagging friction "
                "(belt.wrap_angle, belt.pulley_friction in its overrides), or lower its "
                "drive.share)"
            )
        for key, text in d.spec.overrides.items():  # the caller's value over the entry's
            given = d.params.origin.get(key, "")
            if "drives[" not in given and given:
                w.append(
                    f"drive {r['name']}: {given} {key}={d.params.text.get(key)} replaces its "
                    f"entry's own {key} = {text} (a --set value is every drive's)"
                )
        wrap = d.params.resolved()["belt.wrap_angle"]
        where = d.params.origin.get("belt.wrap_angle", "")
        own = "drives[" in where or where.startswith("--set")  # its own, or given for all
        if not own and wrap > SINGLE_PULLEY_WRAP:
            # the set's wrap is the head's, often two pulleys in tandem lumped together
            w.append(
                f"drive {r['name']}: its pulley's slip check uses the belt's wrap angle, "
                f"{math.degrees(wrap):.0f} deg (the head's), more than one pulley takes; "
                "give its own in its overrides ([drives.overrides.belt] wrap_angle = "
                '"180 deg")'
            )
        asked = d.params.resolved().get("drive.distance", math.nan)
        if "distance" in r and abs(r["distance"] - asked) > 1e-6 * max(abs(asked), 1.0):
            w.append(
                f"drive {r['name']}: drive.distance {asked:g} m is taken at the belt's node at "
                f"{r['distance']:g} m (the nearest; more belt.elements give more places)"
            )
        got, want = r["share_after_ramp"], r["share_set"]
        if got is None:
            w.append(
                f"drive {r['name']}: the run ends before the ramp does, so no share after the "
                "ramp is measured (lengthen scenario.duration)"
            )
        elif abs(got - want) > 0.05 * want:
            why = _share_reason(d, got < want, r["window"])
            w.append(
                f"drive {r['name']}: it carries {got:.3f} of the master's torque after the ramp "
                f"against the set {want:.3f}; {why}"
            )
    return w


def motor_limit(d: DriveRun) -> tuple[float, str]:
    """The largest torque a follower's motor can give [N m] and what sets it: a PI
    motor's motor.torque_limit, an induction motor's breakdown torque (its curve's
    largest); inf for a speed source, NaN for a motor driven by its torque input."""
    model = d.params.display("motor.model")
    if model == "pi":
        return d.params.resolved()["motor.torque_limit"], "motor.torque_limit"
    if model == "induction":
        top = (d.summary.get("derived") or {}).get("motor.breakdown_torque")
        return (math.nan if top is None else top), "the breakdown torque of its curve"
    return (math.inf if model == "speed-source" else math.nan), ""


# a motor within this fraction of its largest torque is at its limit
AT_LIMIT = 1e-3


def _share_reason(d: DriveRun, below: bool, window: list | None = None) -> str:
    """Why a follower's share after the ramp is off the set one: its motor at its
    torque limit (below the share), a motor that holds its speed (the share frozen at
    lockup, (D6)), its clutch held through the window (below: it passes all its motor
    gives), or else the share controller."""
    model = d.params.display("motor.model")
    limit, what = motor_limit(d)
    tau = np.abs(d.outputs["tau_motor"])
    top = (1.0 - AT_LIMIT) * limit if math.isfinite(limit) else math.inf
    reached = np.flatnonzero(tau >= top)
    times = d.outputs["time"]
    clutch_held = window is not None and bool(
        np.all(d.outputs["omega_ring"][(times >= window[0]) & (times <= window[1])] == 0.0)
    )
    if below and reached.size:
        t = float(d.outputs["time"][reached[0]])
        return (
            f"its motor reached its largest torque ({what}, {limit / 1e3:.4g} kN m) at "
            f"{t:.1f} s, and a clutch can trim its drive's torque only down by slip, so it "
            "cannot carry the share: check drive.share against the motors"
        )
    if model == "speed-source" or (model == "pi" and not reached.size):
        peak = float(np.max(tau)) / 1e3
        held = (
            f"holds its speed ({peak:.3g} kN m at most)"
            if model == "speed-source"
            else f"holds its speed below its torque limit ({peak:.3g} of {limit / 1e3:.3g} "
            "kN m at most)"
        )
        return (
            f"its motor (motor.model = {model}) {held}, so once the clutches hold the "
            "pulleys turn at fixed speeds, the belt's strains are frozen and the share "
            "stays what it was at lockup (docs/model.md section 14, (D6)): give the "
            "motors' curves (motor.model = induction) for a share the controller keeps"
        )
    if below and clutch_held and not reached.size:
        return (
            "its clutch held through the window (its ring at rest), so the drive passes all "
            "its motor gives at the belt's speed, and a clutch can trim a drive's torque only "
            "down by slip: a larger share needs a motor with more torque at that speed (its "
            "motor.* overrides) or a lower drive.share"
        )
    motor = (
        "its motor's torque is its motor_torque input"
        if model == "torque"
        else "it carries more than the share"
        if reached.size
        else "its motor stayed below its largest torque"
    )
    return (
        f"{motor}, so the share controller may need other drive.share_gain or "
        "drive.share_reset_time (or a longer run to settle)"
    )


__all__ = [
    "DRIVE_RESULTS",
    "DriveRun",
    "build_followers",
    "drive_result_values",
    "drive_results",
    "drives_summary",
    "drives_warnings",
    "pulley_summary",
]
