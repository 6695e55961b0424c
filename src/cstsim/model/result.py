"""What a run produced and what it means: :class:`Result` (time series, summary,
events), the summary with its energy and heat balances, and the plain-language
warnings about a run that finished but may not mean what it seems."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..core import OUTPUT_NAMES, OUTPUTS, CoreModel
from ..errors import SolverError
from ..files import RunOutput, json_number, write_table
from .belt import BeltOutputs
from .output import OutputOptions
from .params import ParameterSet
from .scenario import Scenario
from .units import RPM_PER_RAD_S, UNIT_SYSTEMS, display_unit

INTEGER_COLUMNS = ("locked", "carrier_stuck")
# the outputs that are negative when the drive runs forward (thesis signs, docs/model.md
# section 1): --forward-positive flips them
FORWARD_NEGATIVE = ("omega_sun", "omega_carrier")


class Outputs:
    """The output rows of a run, one column per channel of :data:`cstsim.core.OUTPUTS`,
    read as NumPy arrays by name (a DataFrame is made only when asked for)."""

    def __init__(self, rows: np.ndarray):
        self.rows = rows

    def __getitem__(self, name: str) -> np.ndarray:
        return self.rows[:, OUTPUT_INDEX[name]]

    def __len__(self) -> int:
        return len(self.rows)

    def __contains__(self, name: object) -> bool:
        return name in OUTPUT_INDEX

    def frame(self) -> pd.DataFrame:
        df = pd.DataFrame(self.rows, columns=OUTPUT_NAMES)
        for col in INTEGER_COLUMNS:
            df[col] = df[col].astype(int)
        return df

    def table(self, units: str = "si", forward_positive: bool = False) -> pd.DataFrame:
        """The outputs in a unit system (:data:`~cstsim.model.units.UNIT_SYSTEMS`),
        optionally with the forward speeds positive; ``attrs["units"]`` names each
        column's unit."""
        if units not in UNIT_SYSTEMS:
            raise ValueError(f"units must be one of {', '.join(UNIT_SYSTEMS)} (got {units!r})")
        df = self.frame()
        shown = {}
        for c in OUTPUTS:
            unit, factor = display_unit(c.unit, units)
            if forward_positive and c.name in FORWARD_NEGATIVE:
                factor = -factor
            if factor != 1.0:
                df[c.name] = df[c.name] * factor + 0.0  # + 0.0: no -0 in files
            shown[c.name] = unit
        df.attrs["units"] = shown
        return df


OUTPUT_INDEX = {name: i for i, name in enumerate(OUTPUT_NAMES)}
# a follower's pulley channels in its drive-NAME file, as pulley_<channel> [N]
PULLEY_COLUMNS = ("t1", "t2", "slip_margin")


@dataclass
class Result:
    """The outcome of one run.

    ``timeseries``: a DataFrame with one row per output time and the columns
    of :data:`cstsim.core.OUTPUTS` (SI units, temperatures in degC), made on first use
    from ``outputs`` (the same numbers as arrays).
    ``summary``: peak temperature, heat, lockup, energy balance, solver counts.
    """

    scenario: Scenario
    params: ParameterSet
    outputs: Outputs
    summary: dict
    events: list = field(default_factory=list)
    belt: BeltOutputs | None = None  # load.model = belt: the belt's rows
    drives: list = field(default_factory=list)  # follower drives (model.drives.DriveRun)
    # the run's results as a batch (a sweep's row) has them: cstsim.core.BATCH_RESULTS
    results: dict = field(default_factory=dict)
    _frame: pd.DataFrame | None = field(default=None, repr=False, compare=False)

    @property
    def timeseries(self) -> pd.DataFrame:
        if self._frame is None:
            self._frame = self.outputs.frame()
        return self._frame

    def plot(self, path: str | Path | None = None, metadata: dict | None = None):
        """Overview figure: speeds, torques, pressure, temperature and HTC.

        Saved as PNG when ``path`` is given (with ``metadata`` in the file); the
        matplotlib figure is returned."""
        from .figures import overview

        fig = overview(self)
        if path is not None:
            from .figures import plt

            fig.savefig(path, dpi=110, metadata=metadata)
            plt.close(fig)
        return fig

    def to_engineering(self, forward_positive: bool = False) -> pd.DataFrame:
        """The time series in rpm, bar, kN, kN m, kW, MJ and degC (``attrs["units"]``
        names each column's unit); the forward speeds positive if asked."""
        return self.outputs.table("engineering", forward_positive)

    def to_csv(self, path: str | Path) -> None:
        self.timeseries.to_csv(path, index=False, float_format="%.10g")

    def save(
        self,
        directory: str | Path,
        plot: bool = True,
        *,
        output: OutputOptions | None = None,
        overwrite: bool = False,
    ) -> list[Path]:
        """Write the time series (``timeseries.csv``, or .xlsx / .parquet), the overview
        figure and ``summary.json`` into ``directory``, all or nothing
        (:class:`~cstsim.files.RunOutput`: an earlier run's files there are replaced)."""
        output = output or OutputOptions()
        with RunOutput(directory, overwrite=overwrite) as run:
            table = self.outputs.table(output.units, output.forward_positive)
            target = run.path(f"timeseries.{output.format}")
            write_table(target, table, output.format, output.decimal_comma, run.run_id)
            if plot:
                self.plot(run.path("overview.png"), metadata={"Description": run.run_id})
            if self.belt is not None:
                self._save_belt(run, output, plot)
            for d in self.drives:  # each follower drive's time series beside the master's
                t = d.outputs.table(output.units, output.forward_positive)
                if d.pulley_rows is not None:  # and the tensions at its pulley
                    unit, factor = display_unit("N", output.units)
                    for channel in PULLEY_COLUMNS:
                        t[f"pulley_{channel}"] = d.pulley_channel(channel) * factor + 0.0
                        t.attrs["units"][f"pulley_{channel}"] = unit
                name = f"drive-{d.spec.name}.{output.format}"  # a file name (read_drives)
                write_table(run.path(name), t, output.format, output.decimal_comma, run.run_id)
            if plot and self.drives:
                from .figures import drives_figure, plt

                fig = drives_figure(self)
                fig.savefig(run.path("drives.png"), dpi=110, metadata={"Description": run.run_id})
                plt.close(fig)
            summary = dict(self.summary)
            summary["units"] = table.attrs["units"]
            summary["output"] = output.describe()
            return run.commit(summary)

    def _save_belt(self, run: RunOutput, output: OutputOptions, plot: bool) -> None:
        """belt.csv (the belt's channels) and, for an elastic belt, belt_tension.csv
        (wide or long, ``output.belt_table``) and the heat map belt.png."""
        assert self.belt is not None
        write_table(run.path("belt.csv"), self.belt.channels(), "csv", False, run.run_id)
        if self.belt.n == 0:
            return
        table = self.belt.tension_table(output.belt_table)
        write_table(run.path("belt_tension.csv"), table, "csv", False, run.run_id)
        if plot:
            from .figures import belt_heatmap, plt

            fig = belt_heatmap(self)
            fig.savefig(run.path("belt.png"), dpi=110, metadata={"Description": run.run_id})
            plt.close(fig)


# the switch model's creep check: the ring dwelling within CREEP_BAND above the lockup
# tolerance for more than CREEP_WARN_TIME [s] before it locks. A lockup at the end of a
# deceleration crosses that band in a fraction of a second (0.2-0.3 s in cst-start with
# the tolerance at gamma); a creeping ring stays for seconds, and then a 10 % change of
# the tolerance moves the lockup by about as much.
CREEP_BAND = 0.1
CREEP_WARN_TIME = 1.0


def creep_before_lockup(out: Outputs, t_lock: float, tol: float) -> float:
    """Seconds the ring spent slipping below (1 + CREEP_BAND) tol before it locked.

    The entry into the band is interpolated between output rows; the result is less
    one output interval, so that a coarse output grid does not make a creep of it."""
    t = out["time"]
    w = np.abs(out["omega_ring"])
    edge = (1 + CREEP_BAND) * tol
    before = np.flatnonzero(t < t_lock)
    if len(before) < 2:
        return 0.0
    fast = before[w[before] > edge]
    if len(fast) == 0:
        return 0.0
    i = fast[-1]
    t_in = t[i]
    if i + 1 < len(t) and w[i] > w[i + 1]:
        t_in += (t[i + 1] - t[i]) * (w[i] - edge) / (w[i] - w[i + 1])
    dt = float(t[min(i + 1, len(t) - 1)] - t[i])
    return max(0.0, float(t_lock - t_in) - dt)


def assess(
    scn: Scenario, pset: ParameterSet, out: Outputs, summary: dict, fixed_step: float
) -> list[str]:
    """Plain-language warnings about a run that finished but may not mean what it seems:
    inputs that look like a wrong unit, a start that did not go as a start should, a
    solution that is not accurate, and an HTC table read beyond its grid."""
    values = pset.resolved()
    return [
        *_unusual_inputs(scn, values, summary),
        *_start_outcome(scn, pset, out, summary, values),
        *_accuracy(summary, values, fixed_step),
        *_table_edge(pset, summary, values),
        *_cooling(out, summary, values),
    ]


def _cooling(out: Outputs, summary: dict, values: dict) -> list[str]:
    """The cooling's warnings (docs/model.md section 11): the oil leaving the pack hotter
    than the separators (a table or constant HTC without the stream limit, at a small
    lube flow), and the separators above the lining's limit."""
    warnings = []
    if out["lube_mass_flow"].max() > 0.0:
        excess = out["oil_outlet_temperature"] - out["disc_temperature"]
        if excess.max() > 1e-6:
            warnings.append(
                f"the oil left the pack up to {excess.max():.3g} K hotter than the "
                "separators: the HTC exceeds what the lube flow can carry; set "
                "thermal.effectiveness_limit = true"
            )
    above = summary["cooling"]["time_above_limit"]
    if above > 0.0:
        warnings.append(
            f"the separators were above thermal.separator_limit "
            f"({values['thermal.separator_limit']:g} degC) for {above:.1f} s "
            f"({summary['cooling']['degree_seconds_above_limit']:.3g} K s)"
        )
    return warnings


def _unusual_inputs(scn: Scenario, values: dict, summary: dict) -> list[str]:
    warnings = []
    t_amb = values["thermal.ambient_temperature"]
    if not -40.0 <= t_amb <= 150.0:
        warnings.append(
            f"the oil temperature {t_amb:g} degC is unusual (-40 to 150 degC is usual; a "
            "plain number is read as degC, a kelvin value needs its unit, as in '313 K')"
        )
    if scn.kinematics == "gearbox":
        rpm = values["motor.speed"] * RPM_PER_RAD_S
        if not 100.0 <= rpm <= 4000.0:
            rad = values["motor.speed"]
            warnings.append(
                f"the motor speed {rpm:.0f} rpm ({rad:g} rad/s) is unusual (100 to 4000 rpm "
                f"is usual; a plain number is read as rad/s: for {rad:g} rpm write "
                f"'{rad:g} rpm')"
            )
    touch = summary["derived"]["actuator.touch_point_pressure"]
    if scn.pressure_driven and touch is not None:
        if values["actuator.supply_pressure"] <= touch:
            warnings.append(
                f"the supply pressure ({values['actuator.supply_pressure'] / 1e5:.3g} bar) "
                f"is below the touch point F_spring/A_piston ({touch / 1e5:.3g} bar): the "
                "clutch can never close (plain numbers are Pa; write '69 bar')"
            )
    return warnings


RUN_UP_SPEED = 0.95  # of the rated speed: an induction motor is up to speed beyond it


def _start_outcome(
    scn: Scenario, pset: ParameterSet, out: Outputs, summary: dict, values: dict
) -> list[str]:
    warnings: list[str] = []
    if scn.kinematics != "gearbox":
        return warnings
    if pset.display("load.model") == "conveyor" and summary["conveyor_breakaway_time"] is None:
        warnings.append(
            "the belt never broke away: the drive torque at the carrier stayed below "
            "load.breakaway_torque"
        )
    switch = pset.display("clutch.lockup_model") == "switch"
    if scn.closed_loop and summary["lockup_time"] is None:
        hint = ""
        if switch:
            hint = (
                " (with the switch model the ring creeps at about slip_smoothing * "
                "atanh(holding torque / capacity); clutch.lockup_tolerance must be above that)"
            )
        warnings.append(f"the clutch never locked within {summary['duration']:g} s{hint}")
    if switch and summary["lockup_time"]:
        warnings += _creep_warning(out, summary, values)
    w_nom = values["motor.speed"]
    warnings += _engaged_during_run_up(pset, out, w_nom)
    w_end = abs(float(out["omega_motor"][-1]))
    if w_end < 0.5 * w_nom:
        warnings.append(
            f"the motor slowed to {w_end * RPM_PER_RAD_S:.0f} rpm of "
            f"{w_nom * RPM_PER_RAD_S:.0f} rpm (motor.torque_limit too low?)"
        )
    back = np.flatnonzero(out["omega_carrier"] > 1e-3 * w_nom)
    if back.size:
        t_back = float(out["time"][back[0]])
        warnings.append(f"the belt ran backwards (from t = {t_back:.2f} s)")
    return warnings


def _engaged_during_run_up(pset: ParameterSet, out: Outputs, w_nom: float) -> list[str]:
    """An induction motor on the line whose clutch takes force before the motor is up
    to speed (a staggered start whose motor comes after its fill): the run-up and the
    engagement overlap, which a CST's start sequence (pump, motor, fill) avoids."""
    if pset.display("motor.model") != "induction":
        return []
    engaged = np.flatnonzero(np.asarray(out["applied_force"]) > 0.0)
    if engaged.size == 0:
        return []
    k = int(engaged[0])
    w = abs(float(out["omega_motor"][k]))
    if w >= RUN_UP_SPEED * w_nom:
        return []
    return [
        f"the clutch took force at {float(out['time'][k]):.2f} s with the motor at "
        f"{w / w_nom:.0%} of its speed: its run-up and the engagement overlap (start the "
        "motor earlier, motor.start_time, or fill later, controller.fill_time)"
    ]


def _creep_warning(out: Outputs, summary: dict, values: dict) -> list[str]:
    tol = values["clutch.lockup_tolerance"]
    crept = creep_before_lockup(out, summary["lockup_time"], tol)
    if crept <= CREEP_WARN_TIME:
        return []
    return [
        f"the clutch locked at {summary['lockup_time']:.1f} s only after the ring had "
        f"crept for {crept:.1f} s at less than {1 + CREEP_BAND:g} x "
        f"clutch.lockup_tolerance ({tol:g} rad/s): with the switch model the ring "
        "creeps at about slip_smoothing * atanh(holding torque / capacity) "
        f"(slip_smoothing = {values['clutch.slip_smoothing']:g} rad/s), so the lockup "
        "time and the heat depend on the tolerance; set clutch.lockup_tolerance "
        "clearly above the creep speed (e.g. 2 x slip_smoothing) or use "
        "lockup_model = stick-slip"
    ]


def assess_drive(
    scn: Scenario, pset: ParameterSet, out: Outputs, summary: dict, head: list[str]
) -> list[str]:
    """The warnings of :func:`assess` about a follower drive's own run (docs/model.md
    section 14): its start, its separator's peak and limit, its HTC table's edge, and its
    inputs where they are not the head drive's (``head``: the head's warnings). Its
    ``summary`` is :func:`make_summary` of its model; the solver and the energy balance
    are the master's."""
    values = pset.resolved()
    return [
        *[w for w in _unusual_inputs(scn, values, summary) if w not in head],
        *_start_outcome(scn, pset, out, summary, values),
        *_disc_peak(summary),
        *_table_edge(pset, summary, values),
        *_cooling(out, summary, values),
    ]


def _disc_peak(summary: dict) -> list[str]:
    if summary["peak_disc_temperature"] > 200.0:
        return [
            f"the separator disc reached {summary['peak_disc_temperature']:.0f} degC, far "
            "beyond the usual range of wet clutches"
        ]
    return []


def _accuracy(summary: dict, values: dict, fixed_step: float) -> list[str]:
    warnings = _disc_peak(summary)
    res = summary["energy"].get("relative_residual")
    if res is not None and abs(res) > 1e-4:
        warnings.append(
            f"the energy balance misses by {res:.1e} of the largest term: the solution is not "
            "accurate (a fixed step too coarse, or rtol too loose)"
        )
    delay = values["thermal.htc_delay"]
    if fixed_step > delay > 0:
        warnings.append(f"the fixed step is limited to the HTC delay ({delay:g} s)")
    return warnings


def _table_edge(pset: ParameterSet, summary: dict, values: dict) -> list[str]:
    """The HTC table read at or beyond its grid's edge while slipping (held at its edge
    values there): how long, as the core counted it, and whether the peak was there."""
    edge = summary["htc_table_edge"]
    if pset.htc_table is None or not math.isnan(values["thermal.htc"]):
        return []
    if not edge["edge_duration"] > 0:
        return []
    at_peak = (
        ", including the temperature peak, which therefore rests on the table's edge values"
        if edge["peak_at_edge"]
        else ""
    )
    return [
        f"the HTC table was read at or beyond its grid (held at its edge values) for "
        f"{edge['edge_duration']:.0f} of {edge['slip_duration']:.0f} s of slip{at_peak}"
    ]


def check_finite_rows(rows: np.ndarray) -> None:
    """Refuse to return outputs that hold NaN or inf, naming the first one."""
    bad = first_nonfinite(rows)
    if bad is not None:
        raise nonfinite_error(*bad)


def first_nonfinite(rows: np.ndarray) -> tuple[float, int, float] | None:
    """(time, output index, value) of the first NaN or inf in output rows, or None."""
    bad = ~np.isfinite(rows)
    if not bad.any():
        return None
    i, j = np.argwhere(bad)[0]
    return float(rows[i, 0]), int(j), float(rows[i, j])


def nonfinite_error(t: float, j: int, value: float) -> SolverError:
    return SolverError(
        f"output {OUTPUT_NAMES[j]} is {value} at t = {t:.9g} s; "
        "the run is not valid (check the parameters and inputs for extreme values)"
    )


def make_summary(
    scn: Scenario, pset: ParameterSet, model: CoreModel, rtol: float, fixed_step: float
) -> dict:
    s = model.summary()
    stats = model.stats()
    gear = scn.kinematics == "gearbox"
    dke = s["kinetic_energy_end"] - s["kinetic_energy_start"]
    # the meshes' and bearings' heat (C39), a key of its own only when there is one, so
    # that a lossless gearbox's summary is the thesis's
    mesh = s["mesh_heat"]
    if gear:
        w_in, w_load, q = s["input_work"], s["load_work"], s["clutch_heat"]
        resid = w_in - w_load - q - dke - mesh  # - 0.0 changes no bit without losses
        scale = max(abs(w_in), abs(w_load), abs(q), abs(dke), abs(mesh), 1e-300)
        energy = {
            "input_work": w_in,
            "load_work": w_load,
            "clutch_heat": q,
            **({"mesh_heat": mesh} if mesh else {}),
            "kinetic_energy_change": dke,
            "residual": resid,
            "relative_residual": resid / scale,
        }
    else:
        energy = {
            "input_work": None,
            "load_work": None,
            "clutch_heat": s["clutch_heat"],
            "kinetic_energy_change": None,
            "residual": None,
            "relative_residual": None,
            "note": "slip is prescribed: no drivetrain energy balance",
        }
    q, st, cool = s["clutch_heat"], s["stored_heat"], s["cooling_heat"]
    # (C37): the heat that left the stores, through the cooler, the case and into the
    # constant-temperature oil; without a sump and a pack oil node the last is cooling_heat
    # itself, and 0.0 + 0.0 + x = x, so the thesis's balance is unchanged bit for bit
    gone = s["cooler_heat"] + s["case_heat"] + s["reservoir_heat"]
    th_res = q - st - gone + mesh
    thermal = {
        "clutch_heat": q,
        **({"mesh_heat": mesh} if mesh else {}),
        "stored_heat": st,
        "cooling_heat": cool,
        "cooler_heat": s["cooler_heat"],
        "case_heat": s["case_heat"],
        "reservoir_heat": s["reservoir_heat"],
        "residual": th_res,
        "relative_residual": th_res / max(abs(q), abs(mesh), abs(st), abs(gone), 1e-300),
    }
    cooling = {
        "peak_outlet_temperature": json_number(s["peak_outlet_temperature"]),
        "peak_sump_temperature": json_number(s["peak_sump_temperature"]),
        "oxidation_index": s["oxidation_index"],
        "time_above_limit": s["time_above_limit"],
        "degree_seconds_above_limit": s["degree_seconds_above_limit"],
    }
    return {
        "scenario": scn.name,
        "parameter_set": pset.name,
        "duration": s["t_end"] - s["t_start"],
        "peak_disc_temperature": s["peak_disc_temperature"],
        "time_of_peak": s["time_of_peak"],
        "clutch_heat": q,
        "lockup_time": json_number(s["lockup_time"]),
        "conveyor_breakaway_time": json_number(s["breakaway_time"]),
        # an induction motor's line current (None without a current estimate)
        "peak_motor_current": json_number(s["peak_motor_current"]),
        "energy": {k: json_number(v) if isinstance(v, float) else v for k, v in energy.items()},
        "thermal_balance": thermal,
        "cooling": cooling,
        "solver": {
            "method": "fixed-step Rodas4" if fixed_step > 0 else "Rodas4 (adaptive)",
            "rtol": rtol,
            **stats,
        },
        "htc_table_edge": {
            "slip_duration": s["slip_duration"],
            "edge_duration": s["htc_edge_duration"],
            "peak_at_edge": bool(s["peak_at_htc_edge"]),
        },
        "derived": {k: json_number(v) for k, v in model.derived().items()},
        "units": {c.name: c.unit for c in OUTPUTS},
    }


__all__ = ["Result", "Outputs", "make_summary", "assess", "assess_drive", "check_finite_rows"]
