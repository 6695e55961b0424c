"""The observer live over OPC UA on 127.0.0.1: a simulated PLC (plc-sim) plays the
synthetic log with known truth, the observer subscribes to it and publishes its
estimates on its own server. Every test stops by itself within its time bound."""

from __future__ import annotations

import asyncio
import json
import socket
import sqlite3
from importlib import resources

import pytest
from asyncua import Client, ua

from cstsim.io.logs import read_log
from cstsim.observe.config import load_config
from cstsim.observe.plcsim import Fault, PlcSim
from cstsim.observe.service import Observer

LOG = resources.files("cstsim") / "data" / "logs" / "site-log-synthetic.csv"
TRUTH = json.loads(LOG.with_suffix(".truth.json").read_text())
UNITS = {
    "input_power": "kW",
    "motor_speed": "rpm",
    "output_speed": "rpm",
    "clutch_pressure": "bar",
    "oil_temperature": "degC",
}
PLANT = (  # the plant's values, as a fit of the log gives them
    'overrides = { "clutch.return_spring_force" = "18.4 kN", '
    '"clutch.friction_offset" = 0.115, "thermal.htc_scale" = 0.9 }'
)
SPEED = 15.0  # time-lapse: 15 s of log per second


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def config(tmp_path, sim: PlcSim, server: str = "", drive_extra: str = "") -> str:
    signals = "\n".join(
        f'{s} = {{ node = "{sim.address(s)}", unit = "{u}" }}' for s, u in UNITS.items()
    )
    text = f"""
[service]
history = "history.db"
batch_interval = "0.2 s"
{f'[server]{chr(10)}endpoint = "{server}"' if server else ""}
[[drive]]
name = "CV-101"
input = "opcua"
max_delay = "10 s"   # a time-lapse publishes 1.5 s of log per 0.1 s batch
{drive_extra}
{PLANT}
[drive.opcua]
endpoint = "{sim.endpoint}"
max_backoff = "1 s"
[drive.signals]
{signals}
"""
    path = tmp_path / "observer.toml"
    path.write_text(text)
    return str(path)


async def wait_for_server(endpoint: str, task: asyncio.Task, limit: float = 60.0) -> None:
    """Until the observer's OPC UA server takes a connection (at most ``limit`` s)."""
    loop = asyncio.get_running_loop()
    end = loop.time() + limit
    while True:
        assert not task.done(), task
        try:
            async with Client(endpoint, timeout=2):
                return
        except (TimeoutError, OSError):
            if loop.time() > end:
                raise
            await asyncio.sleep(0.2)


async def observe_play(tmp_path, sim: PlcSim, server: str = "", drive_extra: str = "", after=None):
    await sim.open()
    obs = Observer(load_config(config(tmp_path, sim, server, drive_extra)))
    stop = asyncio.Event()
    task = asyncio.create_task(obs.run(stop))
    try:
        if server:  # its address space takes seconds to build on a busy machine: wait for it
            await wait_for_server(server, task)
        await asyncio.sleep(1.5)  # connected and subscribed
        await sim.play()
        rt, end = obs.drives["CV-101"], sim.base + float(sim.times[-1])
        for _ in range(150):  # until the last sample is in (all in one loop: it may lag)
            if rt.last_input >= end - 1e-3:
                break
            await asyncio.sleep(0.1)
        if after is not None:
            await after(obs)
        assert not task.done(), task
    finally:
        stop.set()
        await asyncio.wait_for(task, 20)
        await sim.close()
    return obs


def query(tmp_path, sql):
    with sqlite3.connect(tmp_path / "history.db") as c:
        return c.execute(sql).fetchall()


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """The first start of the synthetic log (296 .. 359 s), played live with 46 s of
    idle running before it; the observer's server read at the end."""
    tmp_path = tmp_path_factory.mktemp("live")
    server = f"opc.tcp://127.0.0.1:{free_port()}/observer/"
    sim = PlcSim(
        read_log(str(LOG)),
        f"opc.tcp://127.0.0.1:{free_port()}/plc/",
        speed=SPEED,
        start=250.0,
        end=380.0,
    )
    seen = {}

    async def read_server(obs):
        async with Client(server, timeout=5) as c:
            node = c.get_node("ns=2;s=CV-101.DiscTemperature")
            seen["dv"] = await node.read_data_value()
            seen["type"] = await node.read_type_definition()
            seen["props"] = {
                (await p.read_browse_name()).Name: await p.read_value()
                for p in await node.get_properties()
            }
            seen["state"] = await c.get_node("ns=2;s=CV-101.State").read_value()
        seen["last"] = obs.drives["CV-101"].latest

    obs = asyncio.run(asyncio.wait_for(observe_play(tmp_path, sim, server, after=read_server), 90))
    return tmp_path, sim, obs, seen


def test_live_heat_and_peak_within_the_acceptance_of_the_truth(live):
    tmp_path, sim, obs, _ = live
    ((start, lockup, heat, peak),) = query(
        tmp_path, "SELECT start, lockup, heat_model, peak_disc_temperature FROM starts"
    )
    truth = TRUTH["engagements"][0]
    assert start - sim.base == pytest.approx(296.0, abs=1e-3)
    assert lockup - sim.base == pytest.approx(359.0, abs=1e-3)
    assert heat == pytest.approx(truth["clutch_heat"], rel=0.01)
    assert peak == pytest.approx(truth["peak_disc_temperature"], abs=2.0)
    c = obs.drives["CV-101"].assembler.counters
    assert (c.late, c.held) == (0, 0)  # a clean link


@pytest.mark.parametrize("fraction", [0.25, 0.5])
def test_live_forecast_during_the_slip_within_5_K_of_the_final_peak(live, fraction):
    tmp_path, _, _, _ = live
    ((start, lockup, peak),) = query(
        tmp_path, "SELECT start, lockup, peak_disc_temperature FROM starts"
    )
    at = start + fraction * (lockup - start)
    ((t, forecast),) = query(
        tmp_path,
        f"SELECT t, forecast_peak FROM samples WHERE forecast_peak IS NOT NULL "
        f"ORDER BY ABS(t - {at}) LIMIT 1",
    )
    assert abs(t - at) <= 1.0
    assert forecast == pytest.approx(peak, abs=5.0)


def test_the_observer_server_publishes_analog_items_with_units_status_and_time(live):
    _, _, _, seen = live
    dv, last = seen["dv"], seen["last"]
    assert seen["type"] == ua.NodeId(ua.ObjectIds.AnalogItemType)
    eu = seen["props"]["EngineeringUnits"]
    assert (eu.NamespaceUri, eu.UnitId, eu.DisplayName.Text) == (
        "http://www.opcfoundation.org/UA/units/un/cefact",
        4408652,
        "°C",  # UNECE CEL
    )
    assert seen["props"]["EURange"].High > seen["props"]["EURange"].Low
    assert dv.StatusCode.is_good()
    assert dv.Value.Value == pytest.approx(last.disc_temperature)
    assert dv.SourceTimestamp.timestamp() == pytest.approx(last.time, abs=1e-3)
    assert seen["state"] == "locked"


def test_faults_are_reported_and_handled_and_no_bad_value_is_used(tmp_path):
    faults = (
        Fault("bad", 260.0, 263.0, "clutch_pressure"),  # sent as 9999 bar, Bad
        Fault("freeze", 262.0, 290.0, "oil_temperature"),
        Fault("swap", 270.0, 271.0, "motor_speed"),
        Fault("late", 265.0, 266.0, "input_power", delay=4.0),
        Fault("outage", 280.0, 300.0),  # the PLC's server gone for 20 s of log (1.3 s)
    )
    sim = PlcSim(
        read_log(str(LOG)),
        f"opc.tcp://127.0.0.1:{free_port()}/plc/",
        speed=SPEED,
        start=250.0,
        end=370.0,
        faults=faults,
    )
    obs = asyncio.run(
        asyncio.wait_for(
            observe_play(tmp_path, sim, drive_extra='frozen_after = "10 s"\nstale_after = "1 s"'),
            90,
        )
    )
    journal = {(kind, state) for kind, state in query(tmp_path, "SELECT kind, state FROM journal")}
    for expected in (
        "bad",
        "recovered",
        "frozen",
        "unfrozen",
        "late",
        "lost",
        "connected",
        "stale",
    ):
        assert ("link", expected) in journal, expected
    c = obs.drives["CV-101"].assembler.counters
    assert c.bad >= 3 and c.late >= 1 and c.reordered >= 1 and c.held >= 3
    ((p_max,),) = query(tmp_path, "SELECT MAX(pressure) FROM samples")
    assert p_max < 100e5  # 9999 bar never used
    times = [t - sim.base for (t,) in query(tmp_path, "SELECT t FROM samples ORDER BY t")]
    assert times[-1] == pytest.approx(370.0, abs=1e-3)  # carried on after the outage
    assert not [t for t in times if 280.5 < t < 299.5]  # nothing made up in the outage
    notes = " ".join(
        n for (n,) in query(tmp_path, "SELECT notes FROM samples WHERE notes IS NOT NULL")
    )
    assert "Bad status (BadSensorFailure)" in notes and "frozen" in notes
    inp = obs.inputs["CV-101"]
    assert inp.connects >= 2 and inp.failures >= 1


def test_plc_sim_command_serves_the_log_and_stops_by_itself(tmp_path):
    import subprocess
    import sys

    port = free_port()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "cstsim",
            "plc-sim",
            "--endpoint",
            f"opc.tcp://127.0.0.1:{port}/plc/",
            "--start",
            "0",
            "--end",
            "10",
            "--speed",
            "10",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert (
        'clutch_pressure = { node = "ns=2;s=CV-101.clutch_pressure", unit = "bar" }' in proc.stdout
    )
    bad = subprocess.run(
        [sys.executable, "-m", "cstsim", "plc-sim", "--speed", "0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "error: --speed must be > 0" in bad.stderr
