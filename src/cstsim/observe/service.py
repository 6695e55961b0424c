"""The observer service: inputs, estimators, history and outputs of every drive, in
one asyncio loop.

Each drive has an input (OPC UA, Modbus TCP or a replayed log), a frame assembler, an
estimator and its alarms. The service writes the history in batches and the
estimators' checkpoints with them; at start it restores each drive's checkpoint and
asks its input for what came after it.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from .alarms import DriveAlarms, Flood
from .config import DriveConfig, ServiceConfig
from .estimator import DriveEstimator, Estimate, Sample
from .frames import FrameAssembler, Reading
from .history import Checkpoint, History, HistoryError

if TYPE_CHECKING:
    from .dashboard import Dashboard
    from .opcua import ObserverServer

log = logging.getLogger("cstsim.observe")

Listener = Callable[[str, Estimate], None]


class DriveRuntime:
    """One drive: its assembler, its estimator and where its estimates go."""

    def __init__(self, cfg: DriveConfig, history: History, signals: tuple[str, ...]):
        self.cfg = cfg
        self.history = history
        self.estimator = DriveEstimator(
            cfg.params, cfg.overrides, oil_temperature="oil_temperature" in signals
        )
        required = tuple(s for s in signals if s != "oil_temperature")
        self.assembler = FrameAssembler(
            signals, required, cfg.max_delay, cfg.max_hold, cfg.frozen_after
        )
        self.last_input = -math.inf  # source time of the last sample the estimator took
        self.last_wall = time.monotonic()  # when it took it
        self.arrived = self.last_wall  # when the last readings arrived
        self.latest: Estimate | None = None
        self.listeners: list[Listener] = []
        self._reported = 0  # finished starts written
        self.restored = False
        self.stale = False  # reported stale, and no frame since
        self.alarms = DriveAlarms(cfg.name, cfg.alarms)
        self.flood: Flood | None = None
        self.oil: float | None = None
        cp = history.load_checkpoint(cfg.name)
        if cp is not None:
            try:
                self.estimator.restore(cp.model, cp.meta)
            except (ValueError, KeyError, TypeError) as exc:
                raise HistoryError(
                    f"{history.url}: the checkpoint of drive {cfg.name} cannot be used: {exc} "
                    "(delete it to start the drive afresh: cstsim history --drop-checkpoint)"
                ) from None
            for name, state in cp.meta.get("alarms", {}).items():
                if name in self.alarms.alarms:
                    self.alarms.alarms[name].restore(state)
            self.last_input = cp.t
            self._reported = self.estimator.count
            self.restored = True
            log.info("%s: continues from its checkpoint at t = %.3f s", cfg.name, cp.t)

    def on_readings(self, readings: list[Reading]) -> None:
        self.arrived = time.monotonic()
        for r in readings:
            for s in self.assembler.add(r):
                self.on_sample(s)
        self._events()

    def expire(self, now: float) -> None:
        for s in self.assembler.expire(now):
            self.on_sample(s)
        self._events()

    def on_sample(self, s: Sample) -> None:
        if s.time <= self.last_input:  # taken before a restart
            return
        self.oil = s.values.get("oil_temperature", self.oil)
        for est in self.estimator.push(s):
            self.history.add_sample(self.cfg.name, est)
            self.latest = est
            self._alarms(est)
            for fn in self.listeners:
                fn(self.cfg.name, est)
        self.last_input = s.time
        self.last_wall = time.monotonic()

    def _alarms(self, est: Estimate) -> None:
        last = self.estimator.starts[-1] if self.estimator.starts else None
        rise = last.rise if last is not None else None
        for c in self.alarms.evaluate(est, self.oil, rise, time.time()):
            self.journal(c)
            alarm = self.alarms.alarms[c.alarm]
            if c.state == "unack_active" and self.flood is not None and alarm.annunciated:
                self.flood.add(time.time())

    def journal(self, c) -> None:
        log.info(
            "%s: alarm %s: %s: %s%s",
            c.drive,
            c.alarm,
            c.state,
            c.message,
            f" (by {c.user})" if c.user else "",
        )
        self.history.journal(c.drive, c.t, "alarm", c.alarm, c.state, c.message, c.user)

    def act(self, alarm: str, action: str, user: str = "", duration: float | None = None):
        """An operator's action on one of the drive's alarms: acknowledge, shelve (for
        ``duration`` s, or one-shot), unshelve, out_of_service, in_service."""
        a = self.alarms.get(alarm)
        wall = time.time()
        if action == "acknowledge":
            change = a.acknowledge(user)
        elif action == "shelve":
            change = a.shelve(wall, duration, user)
        elif action == "unshelve":
            change = a.unshelve(user)
        elif action in ("out_of_service", "in_service"):
            change = a.set_out_of_service(action == "out_of_service", user)
        else:
            from .alarms import AlarmError

            raise AlarmError(f"unknown action {action!r}")
        if change is not None:
            self.journal(change)
        return a.as_dict()

    def _events(self) -> None:
        a = self.assembler
        for e in a.events:
            log.warning("%s: %s", self.cfg.name, e.message)
            self.history.journal(self.cfg.name, e.time, "link", e.signal, e.kind, e.message)
        a.events.clear()

    def queue_starts(self) -> None:
        est = self.estimator
        done = [s for s in est.starts if s.index > self._reported]
        for s in done:
            self.history.put_start(self.cfg.name, s.as_dict())
            self._reported = s.index
        cur = est.current
        if cur is not None and not cur.held and cur not in est.starts:
            self.history.put_start(self.cfg.name, cur.as_dict())

    def checkpoint(self) -> Checkpoint:
        model, meta = self.estimator.snapshot()
        meta["alarms"] = {name: a.snapshot() for name, a in self.alarms.alarms.items()}
        return Checkpoint(self.cfg.name, self.last_input, model, meta)


class Observer:
    """The service: ``await Observer(cfg).run(stop)`` until ``stop`` is set."""

    def __init__(self, cfg: ServiceConfig, *, exit_when_done: bool = False):
        self.cfg = cfg
        self.exit_when_done = exit_when_done
        self.history = History(cfg.history, cfg.retention)
        self.drives: dict[str, DriveRuntime] = {}
        self.flood = Flood()
        self.inputs: dict[str, object] = {}
        self._checkpoint_at = 0.0
        self.server: ObserverServer | None = None
        self.dashboard: Dashboard | None = None
        self._unpublished: dict[str, Estimate] = {}
        self._publish = asyncio.Event()
        self.latency: list[float] = []  # s from a sample's arrival to its publication
        self.age: list[float] = []  # s from a sample's source time to its publication

    def _to_publish(self, drive: str, est: Estimate) -> None:
        self._unpublished[drive] = est
        self._publish.set()

    async def _publisher(self) -> None:
        """Publish the newest estimate of each drive as soon as the loop is free."""
        assert self.server is not None
        while True:
            await self._publish.wait()
            self._publish.clear()
            batch, self._unpublished = self._unpublished, {}
            for drive, est in batch.items():
                rt = self.drives[drive]
                shown = [a.name for a in rt.alarms.alarms.values() if a.annunciated]
                await self.server.publish(drive, est, est.state, ",".join(shown), rt.alarms.blocked)
                self.latency.append(time.monotonic() - rt.arrived)
                self.age.append(time.time() - est.time)
            del self.age[:-100_000]
            del self.latency[:-100_000]

    def _make_input(self, d: DriveConfig):
        if d.input == "csv":
            from .csvinput import CsvInput

            return CsvInput(d.csv_path, d.csv_map, d.speed, d.csv_start)
        if d.input == "opcua":
            from .opcua import OpcUaInput

            return OpcUaInput(
                d.endpoint, d.signals, backoff=(min(0.5, d.max_backoff), d.max_backoff)
            )
        if d.input == "modbus":
            from .modbus import ModbusInput

            return ModbusInput(
                d.endpoint,
                d.signals,
                unit_id=d.unit_id,
                poll_interval=d.poll_interval,
                backoff=(min(0.5, d.max_backoff), d.max_backoff),
            )
        raise HistoryError(f"{d.name}: input {d.input!r} is not available")

    def setup(self) -> None:
        self.history.open()
        for d in self.cfg.drives:
            inp = self._make_input(d)
            self.inputs[d.name] = inp
            self.drives[d.name] = DriveRuntime(d, self.history, inp.signals)
            self.drives[d.name].flood = self.flood

    async def run(self, stop: asyncio.Event) -> None:
        """Start, watch, stop: the inputs and outputs run until ``stop`` is set (or,
        with ``exit_when_done``, until every input has ended); then the history gets
        its last batch and every drive's checkpoint."""
        if not self.drives:
            self.setup()
        inputs = [
            asyncio.create_task(
                inp.run(self.drives[name].on_readings, self.drives[name].last_input),  # type: ignore[attr-defined]
                name=f"input {name}",
            )
            for name, inp in self.inputs.items()
        ]
        services = [asyncio.create_task(self._writer(stop), name="history")]
        try:
            services += await self._start_outputs()
            await self._watch(stop, inputs, services)
        finally:
            await self._shutdown(inputs + services)

    async def _start_outputs(self) -> list[asyncio.Task]:
        tasks = []
        if self.cfg.server_endpoint:
            from .opcua import ObserverServer

            self.server = ObserverServer(self.cfg.server_endpoint, list(self.drives))
            await self.server.start()
            for rt in self.drives.values():
                rt.listeners.append(self._to_publish)
            tasks.append(asyncio.create_task(self._publisher(), name="server"))
        if self.cfg.dashboard:
            from .dashboard import Dashboard

            self.dashboard = Dashboard(self, self.cfg.dashboard)
            await self.dashboard.start()
            tasks.append(asyncio.create_task(self.dashboard.run_pushes(), name="dashboard"))
        return tasks

    async def _watch(self, stop: asyncio.Event, inputs: list, services: list) -> None:
        """Once a second: a task that failed stops the service with its error; the
        links' events go to the journal; frames of links gone quiet are closed."""
        while not stop.is_set():
            waiter = asyncio.create_task(stop.wait())
            done, _ = await asyncio.wait(
                [waiter, *inputs, *services], timeout=1.0, return_when=asyncio.FIRST_COMPLETED
            )
            waiter.cancel()
            for t in done:
                if t is not waiter and t.exception() is not None:
                    raise t.exception()
            if self.exit_when_done and all(t.done() for t in inputs):
                return
            now = time.time()
            for name, inp in self.inputs.items():
                events = getattr(inp, "events", [])
                for _, kind, message in events:
                    self.history.journal(name, None, "link", "", kind, message)
                events.clear()
            for rt in self.drives.values():
                if rt.cfg.input != "csv":
                    rt.expire(now)
            await self._stale()

    async def _stale(self) -> None:
        """A drive without a frame for ``stale_after``: reported once, and its values on
        the OPC UA server made Uncertain, until frames come again."""
        for name, rt in self.drives.items():
            quiet = time.monotonic() - rt.last_wall
            if quiet < rt.cfg.stale_after or rt.stale:
                rt.stale = quiet >= rt.cfg.stale_after
                continue
            rt.stale = True
            reason = f"stale: no data for {quiet:.0f} s"
            log.warning("%s: %s", name, reason)
            self.history.journal(name, None, "link", "", "stale", reason)
            if self.server is not None and rt.latest is not None:
                await self.server.mark_stale(name, reason)

    async def _shutdown(self, tasks: list) -> None:
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        for rt in self.drives.values():
            rt.expire(math.inf)
        self.write(checkpoint=True)
        self.history.close()
        if self.server is not None:
            await self.server.stop()
        if self.dashboard is not None:
            await self.dashboard.stop()

    def write(self, checkpoint: bool = False) -> int:
        """Queue the starts (and the checkpoints, when due) and write the batch."""
        wall = time.monotonic()
        due = checkpoint or wall - self._checkpoint_at >= self.cfg.checkpoint_interval
        for rt in self.drives.values():
            rt.queue_starts()
            if due:
                self.history.checkpoint(rt.checkpoint())
        if due:
            self._checkpoint_at = wall
        n = self.history.flush()
        self.history.prune()
        return n

    async def _writer(self, stop: asyncio.Event) -> None:
        while not stop.is_set():
            await asyncio.sleep(self.cfg.batch_interval)
            self.write()
