"""A synthetic site log: two conveyor starts simulated with the full model, then
recorded as a PLC would record them.

The site logs of the thesis (Titania A/S, Ch. 7) are not public. This generator
makes a stand-in with known truth, to test the replay and the fitting on:

1. start A with one belt load (mass and running resistance), held locked, then the
   valve closes and the belt coasts to a stop;
2. start B with a heavier load, from rest, the discs still warm from A.

Both are simulated by the C core on a "plant" parameter set that differs from the
nominal one in the uncertain values (return spring, friction level, HTC) so that a
fit has something to find. The record then gets what a PLC adds: sampling every
``sample_interval`` seconds, a motor idle loss in the power signal, sensor offsets,
Gaussian noise, quantisation, and normalisation by nominal values.

Written: ``<name>.csv`` (the log), ``<name>.map.toml`` (its column map, for
``cstsim replay --map``), and ``<name>.truth.json`` (the plant's parameters, the
sensor effects and the true heat and peak temperature of each start).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ..files import RunOutput, write_json
from ..model.gearbox import kinematics
from ..model.params import load_parameter_set
from ..model.simulation import simulate
from ..model.units import RAD_S_PER_RPM
from .logs import SIGNALS


@dataclass
class SensorModel:
    """What the PLC record adds to the true signals (sampled by :func:`simulate_site`)."""

    idle_loss: float = 12e3  # W, motor and gearbox loss added to the input power
    noise_power: float = 0.003  # standard deviations, as fractions of the nominal values
    noise_speed: float = 0.001
    noise_pressure: float = 0.0005  # 0.035 bar: a filtered 0-100 bar transducer
    noise_temperature: float = 0.2  # K
    offset_pressure: float = 0.2e5  # Pa
    quantum: float = 1e-4  # resolution of the normalised values
    noise: bool = True


@dataclass
class Plant:
    """The 'true' drive: values a fit should recover, and the two belt loads."""

    return_spring_force: float = 18e3  # N (nominal set: 15 kN)
    friction_offset: float = 0.115  # C2 (nominal 0.12)
    htc_scale: float = 0.9  # (nominal 1)
    masses: tuple[float, float] = (62500.0, 80000.0)  # kg m^2 at the carrier
    running: tuple[float, float] = (40e3, 46e3)  # N m at the carrier
    extra: dict = field(default_factory=dict)

    def overrides(self, k: int) -> dict:
        return {
            "clutch.return_spring_force": self.return_spring_force,
            "clutch.friction_offset": self.friction_offset,
            "thermal.htc_scale": self.htc_scale,
            "load.inertia": self.masses[k],
            "load.coulomb_torque": self.running[k],
            "load.breakaway_torque": 1.3 * self.running[k],
            **self.extra,
        }


def _full_output_speed(motor_speed: float, params: str = "cst-example") -> float:
    """The output speed with the ring held (clutch locked) at ``motor_speed``."""
    ring = kinematics(load_parameter_set(params), [motor_speed, 0.0], [0.0, 1.0])[2]
    return float(-ring[0] / ring[1])  # where the ring speed is zero


NOMINALS = {  # what 1.0 stands for in the normalised columns
    "input_power": 800e3,  # W
    "motor_speed": 1490 * RAD_S_PER_RPM,
    "output_speed": _full_output_speed(1490 * RAD_S_PER_RPM),  # of cst-example
    "clutch_pressure": 69e5,
}
COLUMNS = {
    "input_power": "P_in",
    "motor_speed": "n_motor",
    "output_speed": "n_out",
    "clutch_pressure": "p_clutch",
}


def simulate_site(
    plant: Plant,
    sample_interval: float = 1.0,
    *,
    start_a: float = 300.0,
    hold_a: float = 400.0,
    gap: float = 100.0,
    hold_b: float = 600.0,
    params: str = "cst-example",
) -> tuple[pd.DataFrame, dict]:
    """The true signals of the two starts, on one time axis, and their true results."""
    ramp = load_parameter_set(params).resolved()["controller.ramp_time"]
    fill = start_a - 5.0
    release = start_a + ramp + hold_a
    end_a = release + gap
    over_a = {
        **plant.overrides(0),
        "controller.fill_time": fill,
        "controller.ramp_start": start_a,
        "controller.release_time": release,
    }
    a = simulate(
        "cst-start", params, overrides=over_a, duration=end_a, output_interval=sample_interval
    )
    t_warm = float(a.timeseries["disc_temperature"].iloc[-1])
    start_b = 100.0
    over_b = {
        **plant.overrides(1),
        "controller.fill_time": start_b - 5.0,
        "controller.ramp_start": start_b,
        "thermal.initial_temperature": t_warm,
    }
    b = simulate(
        "cst-start",
        params,
        overrides=over_b,
        duration=start_b + ramp + hold_b,
        output_interval=sample_interval,
    )
    da = a.timeseries
    db = b.timeseries.iloc[1:].copy()  # its t = 0 is A's last row
    db["time"] += end_a
    for col in ("clutch_heat", "cooling_heat", "input_work", "load_work"):
        db[col] += da[col].iloc[-1]
    true = pd.concat([da, db], ignore_index=True)
    results = []
    t = true["time"].to_numpy()
    heat = true["clutch_heat"].to_numpy()
    for res, offset, ramp_start in ((a, 0.0, start_a), (b, end_a, start_b)):
        s = res.summary
        fill_t = offset + ramp_start - 5.0
        lock = (s["lockup_time"] or math.nan) + offset
        results.append(
            {
                "fill": fill_t,
                "ramp_start": offset + ramp_start,
                "lockup": lock,
                # heat over the engagement, from the start of the pressure rise to lockup
                "clutch_heat": float(np.interp(lock, t, heat) - np.interp(fill_t, t, heat)),
                "peak_disc_temperature": s["peak_disc_temperature"],
                "time_of_peak": s["time_of_peak"] + offset,
            }
        )
    return true, {"engagements": results}


def record(true: pd.DataFrame, sensors: SensorModel, rng: np.random.Generator) -> pd.DataFrame:
    """The PLC's record of the true signals: loss, offsets, noise, quantisation, scaling."""
    n = len(true)
    w_motor = true["omega_motor"].to_numpy()
    power = true["tau_motor"].to_numpy() * w_motor + sensors.idle_loss
    signals = {
        "input_power": power,
        "motor_speed": w_motor,
        "output_speed": -true["omega_carrier"].to_numpy(),
        "clutch_pressure": true["pressure"].to_numpy() + sensors.offset_pressure,
    }
    noise = {
        "input_power": sensors.noise_power,
        "motor_speed": sensors.noise_speed,
        "output_speed": sensors.noise_speed,
        "clutch_pressure": sensors.noise_pressure,
    }
    out = pd.DataFrame({"time_s": true["time"].to_numpy() - true["time"].iloc[0]})
    for name, values in signals.items():
        x = values / NOMINALS[name]
        if sensors.noise:
            x = x + rng.normal(0.0, noise[name], n)
        if sensors.quantum > 0:
            x = np.round(x / sensors.quantum) * sensors.quantum
        out[COLUMNS[name]] = x
    t_oil = true["ambient_temperature"].to_numpy()
    if sensors.noise:
        t_oil = t_oil + rng.normal(0.0, sensors.noise_temperature, n)
    out["T_oil"] = np.round(t_oil, 1)
    return out


def map_text(name: str) -> str:
    lines = [
        f"# Column map of the synthetic site log {name}.csv (cstsim synth-log).",
        "",
        "[log]",
        'time = { column = "time_s", unit = "s" }',
    ]
    for sig, col in COLUMNS.items():
        nominal = NOMINALS[sig]
        unit = SIGNALS[sig][0]
        lines.append(f'{sig} = {{ column = "{col}", nominal = "{nominal:.10g} {unit}" }}')
    lines.append('oil_temperature = { column = "T_oil", unit = "degC" }')
    return "\n".join(lines) + "\n"


def write_site_log(
    out_dir: str | Path,
    *,
    name: str = "site-log",
    seed: int = 0,
    noise: bool = True,
    sample_interval: float = 1.0,
    plant: Plant | None = None,
    sensors: SensorModel | None = None,
    overwrite: bool = False,
) -> dict[str, Path]:
    """Simulate, record and write the log, its column map and its truth into ``out_dir``,
    with the run's manifest ``summary.json``, all or nothing
    (:class:`~cstsim.files.RunOutput`: an earlier log's files there are replaced, none
    stays behind, none is written through a symbolic link)."""
    plant = plant or Plant()
    sensors = sensors or SensorModel()
    if not noise:
        sensors = replace(
            sensors,
            noise_power=0.0,
            noise_speed=0.0,
            noise_pressure=0.0,
            noise_temperature=0.0,
            offset_pressure=0.0,
            quantum=0.0,
            noise=False,
        )
    true, results = simulate_site(plant, sample_interval)
    log = record(true, sensors, np.random.default_rng(seed))
    with RunOutput(out_dir, overwrite=overwrite) as run:
        _write_site_files(run, name, seed, noise, sample_interval, plant, sensors, log, results)
        run.commit(
            {
                "kind": "synth-log",
                "synthetic": True,
                "name": name,
                "seed": seed,
                "noise": noise,
                "sample_interval": sample_interval,
            }
        )
    out = Path(out_dir)
    return {
        "log": out / f"{name}.csv",
        "map": out / f"{name}.map.toml",
        "truth": out / f"{name}.truth.json",
    }


def _write_site_files(run, name, seed, noise, sample_interval, plant, sensors, log, results):
    """The log, its map and its truth, into the run's folder."""
    paths = {
        "log": run.path(f"{name}.csv"),
        "map": run.path(f"{name}.map.toml"),
        "truth": run.path(f"{name}.truth.json"),
    }
    header = (
        "# SYNTHETIC site log made by cstsim synth-log (not plant data): two starts of "
        f"the illustrative cst-example drive, seed {seed}, noise {'on' if noise else 'off'}"
        "; normalised columns, see the .map.toml\n"
    )
    with open(paths["log"], "w") as fh:
        fh.write(header)
        log.to_csv(fh, index=False, float_format="%.6g")
    paths["map"].write_text(map_text(name))
    truth = {
        "synthetic": True,
        "seed": seed,
        # a pressure-sensor offset dp acts like A_piston * dp of extra spring force: this
        # is the spring force a fit can recover from the log
        "return_spring_force_effective": plant.return_spring_force
        + load_parameter_set("cst-example").resolved()["clutch.piston_area"]
        * sensors.offset_pressure,
        "plant": {
            "clutch.return_spring_force": plant.return_spring_force,
            "clutch.friction_offset": plant.friction_offset,
            "thermal.htc_scale": plant.htc_scale,
            "load.inertia": list(plant.masses),
            "load.coulomb_torque": list(plant.running),
        },
        "sensors": {"sample_interval": sample_interval, **asdict(sensors)},
        "nominals": NOMINALS,
        **results,
    }
    write_json(paths["truth"], truth)
