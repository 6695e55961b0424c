"""Modbus TCP as an observer input (pymodbus client): holding registers polled every
``poll_interval`` seconds, in one request spanning the drive's registers.

A signal is a 32-bit IEEE float in two registers (big-endian words, the default) or a
signed 16-bit integer in one, scaled like a log column (unit, nominal, offset). Modbus
has no timestamps: a poll's readings carry the time the answer came. An exception
response from the device makes every reading of that poll Bad (never used); a lost
connection is retried with exponential backoff, as the OPC UA link does.
"""

from __future__ import annotations

import asyncio
import logging
import math
import random
import time
from collections.abc import Callable

from pymodbus.client import AsyncModbusTcpClient
from pymodbus.exceptions import ModbusException

from .config import SignalSource
from .frames import BAD, GOOD, Reading

log = logging.getLogger("cstsim.observe.modbus")


class ModbusInput:
    def __init__(
        self,
        endpoint: str,
        sources: dict[str, SignalSource],
        *,
        unit_id: int = 1,
        poll_interval: float = 0.1,
        timeout: float = 1.0,
        backoff: tuple[float, float] = (0.5, 30.0),
    ):
        host, _, port = endpoint.rpartition(":")
        self.host, self.port = host, int(port)
        self.endpoint = endpoint
        self.sources = sources
        self.unit_id = unit_id
        self.poll_interval = poll_interval
        self.timeout = timeout
        self.backoff = backoff
        self.first = min(int(s.address) for s in sources.values())
        self.count = max(int(s.address) + s.registers for s in sources.values()) - self.first
        self.connects = self.failures = self.polls = 0
        self.events: list[tuple[float, str, str]] = []
        self.connected = False
        self.done = False

    @property
    def signals(self) -> tuple[str, ...]:
        return tuple(self.sources)

    def _event(self, kind: str, message: str) -> None:
        (log.warning if kind != "connected" else log.info)("%s: %s", self.endpoint, message)
        self.events.append((time.time(), kind, message))
        del self.events[:-200]

    def decode(self, registers: list[int], t: float) -> list[Reading]:
        out = []
        for s in self.sources.values():
            k = int(s.address) - self.first
            words = registers[k : k + s.registers]
            if s.registers == 2:
                raw = AsyncModbusTcpClient.convert_from_registers(
                    words, AsyncModbusTcpClient.DATATYPE.FLOAT32
                )
            else:
                raw = AsyncModbusTcpClient.convert_from_registers(
                    words, AsyncModbusTcpClient.DATATYPE.INT16
                )
            value = float(raw)
            if math.isfinite(value):
                out.append(Reading(s.signal, s.scaling(value), t, GOOD))
            else:
                out.append(Reading(s.signal, math.nan, t, BAD, "not a finite number"))
        return out

    async def run(self, emit: Callable[[list[Reading]], None], after: float = -math.inf) -> None:
        delay = self.backoff[0]
        while True:
            try:
                await self._session(emit)
                delay = self.backoff[0]
            except asyncio.CancelledError:
                raise
            except (TimeoutError, ModbusException, OSError, ConnectionError) as exc:
                self.failures += 1
                kind = "lost" if self.connected else "unreachable"
                self._event(kind, f"{kind}: {type(exc).__name__}: {exc}; retrying in {delay:.1f} s")
            self.connected = False
            await asyncio.sleep(delay * random.uniform(0.8, 1.2))
            delay = min(2 * delay, self.backoff[1])

    async def _session(self, emit) -> None:
        client = AsyncModbusTcpClient(
            self.host, port=self.port, timeout=self.timeout, retries=0, reconnect_delay=0
        )
        try:
            if not await client.connect():
                raise ConnectionError("cannot connect")
            self.connected = True
            self.connects += 1
            self._event("connected", f"connected, polling {self.count} registers")
            next_at = time.monotonic()
            while True:
                rr = await client.read_holding_registers(
                    self.first, count=self.count, device_id=self.unit_id
                )
                t = time.time()
                self.polls += 1
                if rr.isError():
                    emit(
                        [
                            Reading(s, math.nan, t, BAD, f"Modbus exception: {rr}")
                            for s in self.sources
                        ]
                    )
                else:
                    emit(self.decode(list(rr.registers), t))
                next_at += self.poll_interval
                await asyncio.sleep(max(0.0, next_at - time.monotonic()))
        finally:
            client.close()
