"""The observer under load: 100 drives at 10 Hz for 10 minutes of simulated time, on
one core, with the history (SQLite, batched) and the observer's OPC UA server
publishing every estimate.

Each drive plays a 10-minute window of the synthetic site log at 10 Hz (every window
holds a start, at a different time for each drive). The samples are handed to the
drives' frame assemblers tick by tick as fast as the observer takes them (a
time-lapse), so that

* the CPU share is the CPU time over the simulated time: the share of one core the
  observer needs at real time;
* the latency is, per sample, from its readings reaching the observer to its estimate
  published on the OPC UA server (the queueing of a loop that keeps up at real time,
  plus the work);
* memory is the resident size, sampled each simulated minute: bounded if it stops
  growing once the buffers are full.

    python bench/bench_observer.py [--drives 100] [--minutes 10] [--no-server]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import os
import socket
import tempfile
import time
from pathlib import Path

import numpy as np

from cstsim.io.logs import read_log
from cstsim.io.synthlog import Plant, SensorModel, map_text, record, simulate_site
from cstsim.observe.config import DriveConfig, ServiceConfig, SignalSource
from cstsim.observe.frames import Reading
from cstsim.observe.history import History
from cstsim.observe.service import DriveRuntime, Observer

PLANT = {
    "clutch.return_spring_force": 18.4e3,
    "clutch.friction_offset": 0.115,
    "thermal.htc_scale": 0.9,
}


def rss_mib() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return math.nan


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_log(folder: Path):
    true, _ = simulate_site(Plant(), 0.1)
    log = record(true, SensorModel(), np.random.default_rng(3))
    log.to_csv(folder / "site10hz.csv", index=False, float_format="%.6g")
    (folder / "site10hz.map.toml").write_text(map_text("site10hz"))
    return read_log(folder / "site10hz.csv")


async def run(args) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="cstsim-bench-"))
    log = make_log(tmp)
    data = log.data
    signals = [c for c in data.columns if c != "time"]
    columns = {c: data[c].to_numpy(float) for c in signals}
    dt = 0.1
    n_ticks = int(args.minutes * 60 / dt)
    drives = [
        DriveConfig(
            f"CV-{k:03d}",
            "cst-example",
            dict(PLANT),
            "csv",
            {s: SignalSource(s, s, None) for s in signals},
        )  # type: ignore[arg-type]
        for k in range(args.drives)
    ]
    cfg = ServiceConfig("bench", drives, history=str(tmp / "history.db"))
    if not args.no_server:
        cfg.server_endpoint = f"opc.tcp://127.0.0.1:{free_port()}/observer/"
    obs = Observer(cfg)
    obs.history = History(cfg.history).open()
    for d in drives:
        obs.drives[d.name] = DriveRuntime(d, obs.history, tuple(signals))
        obs.drives[d.name].flood = obs.flood
    if cfg.server_endpoint:
        from cstsim.observe.opcua import ObserverServer

        obs.server = ObserverServer(cfg.server_endpoint, list(obs.drives))
        await obs.server.start()
    # each drive's window: 10 min from its own offset, so that its start comes when it does
    offsets = [int(round((200.0 + (k * 6.0) % 594.0) / dt)) for k in range(args.drives)]
    latencies: list[float] = []
    memory = []
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for i in range(n_ticks):
        t = i * dt
        arrived = {}
        for (name, rt), off in zip(obs.drives.items(), offsets, strict=True):
            j = off + i
            arrived[name] = time.perf_counter()
            rt.on_readings([Reading(s, columns[s][j], t) for s in signals])
        if obs.server is not None:
            for name, rt in obs.drives.items():
                est = rt.latest
                if est is not None and est.time == t:
                    await obs.server.publish(name, est, est.state, "", rt.alarms.blocked)
                    latencies.append(time.perf_counter() - arrived[name])
        else:
            latencies += [time.perf_counter() - a for a in arrived.values()]
        if i % 10 == 9:  # once a simulated second: the history batch
            obs.write()
        if i % 600 == 0:
            memory.append(rss_mib())
        await asyncio.sleep(0)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    memory.append(rss_mib())
    obs.write(checkpoint=True)
    n = obs.history.query("SELECT COUNT(*) FROM samples")[0][0]
    starts = obs.history.query("SELECT COUNT(*) FROM starts")[0][0]
    obs.history.close()
    if obs.server is not None:
        await obs.server.stop()
    lat = np.array(latencies) * 1e3
    return {
        "drives": args.drives,
        "simulated": n_ticks * dt,
        "cpu": cpu,
        "wall": wall,
        "samples": n,
        "starts": starts,
        "p50": float(np.percentile(lat, 50)),
        "p99": float(np.percentile(lat, 99)),
        "memory": memory,
        "db": os.path.getsize(cfg.history) / 2**20,
    }


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--drives", type=int, default=100)
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--no-server", action="store_true", help="without the OPC UA publication")
    args = p.parse_args()
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    r = asyncio.run(run(args))
    rate = r["drives"] * 10
    print(
        f"{r['drives']} drives at 10 Hz ({rate} samples/s), {r['simulated']:.0f} s simulated,"
        f" one core, OPC UA server {'off' if args.no_server else 'on'}"
    )
    print(
        f"  CPU {r['cpu']:.1f} s for {r['simulated']:.0f} s: {r['cpu'] / r['simulated']:.0%} "
        f"of one core at real time (wall {r['wall']:.1f} s)"
    )
    print(
        f"  samples in the history: {r['samples']} of {rate * r['simulated']:.0f}; "
        f"starts: {r['starts']}; history file {r['db']:.0f} MiB"
    )
    mem = r["memory"]
    print(f"  memory (RSS) each simulated minute: {', '.join(f'{m:.0f}' for m in mem)} MiB")
    print(f"  latency, sample to published estimate: p50 {r['p50']:.2f} ms, p99 {r['p99']:.2f} ms")


if __name__ == "__main__":
    main()
