"""A simulated CST PLC (``cstsim plc-sim``): an OPC UA server that plays a drive's
signals from a log (a plant log, or the synthetic log with known truth that
:mod:`cstsim.io.synthlog` makes), in real time or as a time-lapse.

Each signal is a variable ``ns=2;s=<drive>.<signal>`` in the units a PLC shows
(:data:`PLC_UNITS`); every tick writes all of them with one source timestamp. For tests
it can break the link on purpose (:class:`Fault`): a Bad status, a frozen value, a
sample sent late or out of order, and the server going away and coming back.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from dataclasses import dataclass
from datetime import UTC, datetime

from asyncua import Server, ua

from ..io.logs import Log
from ..model.units import conversion
from .opcua import eu_information

log = logging.getLogger("cstsim.observe.plcsim")

NAMESPACE = "urn:cstsim:plc-sim"
PLC_UNITS = {  # the unit each signal is published in, and its SI unit in the log
    "input_power": ("kW", "W"),
    "motor_speed": ("rpm", "rad/s"),
    "output_speed": ("rpm", "rad/s"),
    "clutch_pressure": ("bar", "Pa"),
    "oil_temperature": ("degC", "degC"),
}


@dataclass(frozen=True)
class Fault:
    """Something wrong with the link from ``start`` to ``end`` [s of log time].

    kinds: ``bad`` (the signal's samples carry a Bad status and a wild value),
    ``freeze`` (the signal keeps its value at ``start``), ``late`` (the signal's sample
    of each tick is sent again ``delay`` s later with its old timestamp), ``swap`` (the
    signal's sample comes after the next tick's), ``outage`` (the server is gone)."""

    kind: str
    start: float
    end: float
    signal: str = ""
    delay: float = 3.0


def node_id(idx: int, drive: str, signal: str) -> ua.NodeId:
    return ua.NodeId(f"{drive}.{signal}", idx)


class PlcSim:
    def __init__(
        self,
        log_: Log,
        endpoint: str = "opc.tcp://127.0.0.1:4840/plc/",
        drive: str = "CV-101",
        *,
        speed: float = 1.0,
        start: float | None = None,
        end: float | None = None,
        faults: tuple[Fault, ...] = (),
    ):
        self.log = log_
        self.endpoint = endpoint
        self.drive = drive
        self.speed = speed
        d = log_.data
        t = d["time"].to_numpy(float)
        sel = (t >= (start if start is not None else -math.inf)) & (
            t <= (end if end is not None else math.inf)
        )
        self.times = t[sel]
        self.signals = [s for s in PLC_UNITS if s in d.columns]
        self.values = {}
        for s in self.signals:
            plc, si = PLC_UNITS[s]
            a, b = conversion(si, plc) if plc != si else (1.0, 0.0)
            self.values[s] = a * d[s].to_numpy(float)[sel] + b
        self.faults = faults
        self.server: Server | None = None
        self.idx = 2
        self.base = math.nan  # wall time that log time 0 of the play stands for
        self.played = 0  # ticks written
        self.done = False

    def address(self, signal: str) -> str:
        return node_id(self.idx, self.drive, signal).to_string()

    async def open(self) -> None:
        s = Server()
        await s.init()
        s.set_endpoint(self.endpoint)
        s.set_server_name("cstsim plc-sim")
        self.idx = await s.register_namespace(NAMESPACE)
        obj = await s.nodes.objects.add_object(ua.NodeId(self.drive, self.idx), self.drive)
        for sig in self.signals:
            var = await obj.add_variable(
                node_id(self.idx, self.drive, sig), sig, math.nan, ua.VariantType.Double
            )
            await var.add_property(0, "EngineeringUnits", eu_information(PLC_UNITS[sig][0]))
        await s.start()
        self.server = s

    async def close(self) -> None:
        if self.server is not None:
            server, self.server = self.server, None
            await server.stop()

    def _active(self, kind: str, t: float, signal: str = "") -> Fault | None:
        for f in self.faults:
            if f.kind == kind and f.start <= t < f.end and (not signal or f.signal == signal):
                return f
        return None

    async def _write(self, sig: str, value: float, ts: float, bad: bool = False) -> None:
        if self.server is None:
            return
        code = ua.StatusCode(ua.StatusCodes.BadSensorFailure if bad else ua.StatusCodes.Good)
        dv = ua.DataValue(
            ua.Variant(float(value), ua.VariantType.Double),
            StatusCode=code,
            SourceTimestamp=datetime.fromtimestamp(ts, UTC),
            ServerTimestamp=datetime.now(UTC),
        )
        await self.server.write_attribute_value(node_id(self.idx, self.drive, sig), dv)

    async def play(self) -> None:
        """Play the log once; each tick's samples carry the source time ``base + t``."""
        if self.server is None:
            await self.open()
        t0 = float(self.times[0])
        wall0 = time.monotonic()
        self.base = time.time() - t0
        held: dict[str, float] = {}
        later: list[tuple[float, str, float, float]] = []  # (log time due, signal, value, ts)
        swapped: list[tuple[str, float, float]] = []
        for k, t in enumerate(self.times):
            t = float(t)
            wait = wall0 + (t - t0) / self.speed - time.monotonic() if self.speed > 0 else 0
            await asyncio.sleep(max(wait, 0.0))
            # a server coming back takes a while to start: the play goes on from there
            wall0 += await self._outage(t)
            ts = self.base + t
            overdue, swapped = swapped, []
            for sig in self.signals:
                v = float(self.values[sig][k])
                if self._active("freeze", t, sig):
                    v = held.setdefault(sig, v)
                else:
                    held.pop(sig, None)
                if self._active("swap", t, sig):
                    swapped.append((sig, v, ts))
                    continue
                bad = self._active("bad", t, sig) is not None
                await self._write(sig, 9999.0 if bad else v, ts, bad)
                f = self._active("late", t, sig)
                if f is not None:
                    later.append((t + f.delay, sig, v, ts))
            for sig, value, old in overdue:  # the last tick's, after this one's
                await self._write(sig, value, old)
            for item in [x for x in later if x[0] <= t]:
                later.remove(item)
                await self._write(item[1], item[2], item[3])
            self.played += 1
        self.done = True

    async def _outage(self, t: float) -> float:
        """Stop or restart the server as the faults say; the seconds that took."""
        gone = self._active("outage", t) is not None
        began = time.monotonic()
        if gone and self.server is not None:
            log.warning("plc-sim: server going away at t = %.1f s", t)
            await self.close()
        elif not gone and self.server is None:
            await self.open()
            log.warning("plc-sim: server back at t = %.1f s", t)
        return time.monotonic() - began
