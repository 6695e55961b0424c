"""Running a scenario on a parameter set: :func:`simulate` and :class:`Result`."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .core import OUTPUT_NAMES, OUTPUTS, CoreModel
from .errors import ParameterError, SolverError
from .params import ParameterSet, load_parameter_set
from .scenario import Scenario, load_scenario

DEFAULT_RTOL = 1e-6


@dataclass
class Result:
    """The outcome of one run.

    ``timeseries``: a DataFrame with one row per output time and the columns
    of :data:`cstsim.core.OUTPUTS` (SI units, temperatures in degC).
    ``summary``: peak temperature, heat, lockup, energy balance, solver counts.
    """

    scenario: Scenario
    params: ParameterSet
    timeseries: pd.DataFrame
    summary: dict
    events: list = field(default_factory=list)

    def plot(self, path: str | Path | None = None):
        """Overview figure: speeds, torques, pressure, temperature and HTC.

        Saved as PNG when ``path`` is given; the matplotlib figure is returned."""
        from .plotting import overview

        return overview(self, path)

    def to_csv(self, path: str | Path) -> None:
        self.timeseries.to_csv(path, index=False, float_format="%.10g")

    def save(self, directory: str | Path, plot: bool = True) -> list[Path]:
        """Write timeseries.csv, summary.json and overview.png into ``directory``."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        files = [out / "timeseries.csv", out / "summary.json"]
        self.to_csv(files[0])
        files[1].write_text(json.dumps(self.summary, indent=2, allow_nan=False) + "\n")
        if plot:
            files.append(out / "overview.png")
            self.plot(files[-1])
        return files


def _json_number(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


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
            problems.append(f"{where}: {key}: {reason}{hint}")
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
    """
    scn = load_scenario(scenario)
    overrides = dict(overrides or {})
    scn_settings = {
        k: v
        for k, v in overrides.items()
        if k.startswith("scenario.") and k not in ("scenario.kinematics", "scenario.clutch_control")
    }
    for key in ("scenario.kinematics", "scenario.clutch_control"):
        if key in overrides:
            scn_settings[key] = overrides[key]
    param_overrides = {k: v for k, v in overrides.items() if not k.startswith("scenario.")}
    scn = scn.with_settings(scn_settings)
    pset = load_parameter_set(params if params is not None else scn.params)
    pset = pset.with_overrides(scn.overrides, scn.path or scn.name)
    pset = pset.with_overrides(param_overrides, "override")
    t_end = float(duration if duration is not None else scn.duration)
    dt = float(output_interval if output_interval is not None else scn.output_interval)
    if not (dt > 0 and t_end > 0):
        raise ParameterError("output_interval and duration must be > 0")

    model = build_model(scn, pset, rtol, max_step, fixed_step)
    model.initialize(0.0)
    rows = model.run(t_end, dt)
    check_finite_rows(rows)
    df = pd.DataFrame(rows, columns=OUTPUT_NAMES)
    for col in ("locked", "carrier_stuck"):
        df[col] = df[col].astype(int)
    summary = make_summary(scn, pset, model, rtol, fixed_step)
    return Result(scn, pset, df, summary, model.events())


def check_finite_rows(rows: np.ndarray) -> None:
    """Refuse to return outputs that hold NaN or inf, naming the first one."""
    bad = ~np.isfinite(rows)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise SolverError(
            f"output {OUTPUT_NAMES[j]} is {rows[i, j]} at t = {rows[i, 0]:.9g} s; "
            "the run is not valid (check the parameters and inputs for extreme values)"
        )


def make_summary(
    scn: Scenario, pset: ParameterSet, model: CoreModel, rtol: float, fixed_step: float
) -> dict:
    s = model.summary()
    stats = model.stats()
    gear = scn.kinematics == "gearbox"
    dke = s["kinetic_energy_end"] - s["kinetic_energy_start"]
    if gear:
        w_in, w_load, q = s["input_work"], s["load_work"], s["clutch_heat"]
        resid = w_in - w_load - q - dke
        scale = max(abs(w_in), abs(w_load), abs(q), abs(dke), 1e-300)
        energy = {
            "input_work": w_in,
            "load_work": w_load,
            "clutch_heat": q,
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
    th_res = q - st - cool
    thermal = {
        "clutch_heat": q,
        "stored_heat": st,
        "cooling_heat": cool,
        "residual": th_res,
        "relative_residual": th_res / max(abs(q), abs(st), abs(cool), 1e-300),
    }
    return {
        "scenario": scn.name,
        "parameter_set": pset.name,
        "duration": s["t_end"] - s["t_start"],
        "peak_disc_temperature": s["peak_disc_temperature"],
        "time_of_peak": s["time_of_peak"],
        "clutch_heat": q,
        "lockup_time": _json_number(s["lockup_time"]),
        "conveyor_breakaway_time": _json_number(s["breakaway_time"]),
        "energy": {k: _json_number(v) if isinstance(v, float) else v for k, v in energy.items()},
        "thermal_balance": thermal,
        "solver": {
            "method": "fixed-step Rodas4" if fixed_step > 0 else "Rodas4 (adaptive)",
            "rtol": rtol,
            **stats,
        },
        "units": {c.name: c.unit for c in OUTPUTS},
    }


def timeseries_units() -> dict[str, str]:
    return {c.name: c.unit for c in OUTPUTS}


__all__ = ["simulate", "Result", "build_model"]
