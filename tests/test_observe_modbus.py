"""Modbus TCP as an input: the observer polls a small Modbus TCP server written here
(function 3, read holding registers; an independent peer on 127.0.0.1), scales the
registers, never uses a value of an exception response, and reconnects after the
server went away."""

from __future__ import annotations

import asyncio
import sqlite3
import struct

from cstsim.observe.config import load_config
from cstsim.observe.service import Observer


class Plc:
    """Holding registers over Modbus TCP; ``failing`` answers with exception 4."""

    def __init__(self):
        self.registers = [0] * 16
        self.failing = False
        self.server: asyncio.base_events.Server | None = None
        self.requests = 0
        self.clients: list = []

    def put_float(self, address: int, value: float) -> None:
        hi, lo = struct.unpack(">HH", struct.pack(">f", value))
        self.registers[address : address + 2] = [hi, lo]

    async def start(self, port: int = 0) -> int:
        self.server = await asyncio.start_server(self.serve, "127.0.0.1", port)
        return self.server.sockets[0].getsockname()[1]

    async def stop(self) -> None:
        assert self.server is not None
        self.server.close()
        for w in self.clients:
            w.close()
        await self.server.wait_closed()

    async def serve(self, reader, writer) -> None:
        self.clients.append(writer)
        try:
            while True:
                head = await reader.readexactly(7)  # MBAP: transaction, protocol, length, unit
                tid, _, length, unit = struct.unpack(">HHHB", head)
                pdu = await reader.readexactly(length - 1)
                self.requests += 1
                func, start, count = struct.unpack(">BHH", pdu[:5])
                if self.failing or func != 3 or start + count > len(self.registers):
                    body = struct.pack(">BB", func | 0x80, 4 if self.failing else 2)
                else:
                    regs = self.registers[start : start + count]
                    body = struct.pack(f">BB{count}H", 3, 2 * count, *regs)
                writer.write(struct.pack(">HHHB", tid, 0, len(body) + 1, unit) + body)
                await writer.drain()
        except (asyncio.IncompleteReadError, ConnectionError):
            writer.close()


CONFIG = """
[service]
history = "history.db"
batch_interval = "0.1 s"
[[drive]]
name = "CV-7"
input = "modbus"
max_hold = "0.3 s"
[drive.modbus]
endpoint = "127.0.0.1:{port}"
poll_interval = "0.1 s"
max_backoff = "0.5 s"
[drive.signals]
input_power = {{ register = 0, unit = "kW" }}
motor_speed = {{ register = 2, unit = "rpm" }}
output_speed = {{ register = 4, unit = "rpm" }}
clutch_pressure = {{ register = 6, unit = "bar" }}
oil_temperature = {{ register = 8, registers = 1, unit = "degC" }}
"""


def test_modbus_values_scaled_bad_answers_unused_and_reconnect(tmp_path):
    async def go():
        plc = Plc()
        port = await plc.start()
        for addr, v in ((0, 20.0), (2, 1490.0), (4, 0.0), (6, 0.3)):
            plc.put_float(addr, v)
        plc.registers[8] = 41  # degC, a 16-bit integer
        cfg = tmp_path / "observer.toml"
        cfg.write_text(CONFIG.format(port=port))
        obs = Observer(load_config(cfg))
        stop = asyncio.Event()
        task = asyncio.create_task(obs.run(stop))
        await asyncio.sleep(1.5)
        plc.failing = True  # the device answers with an exception: Bad
        plc.put_float(6, 999.0)
        await asyncio.sleep(1.0)
        plc.failing = False
        plc.put_float(6, 0.3)
        await plc.stop()  # the PLC goes away ...
        await asyncio.sleep(1.0)
        await plc.start(port)  # ... and comes back
        await asyncio.sleep(2.0)
        stop.set()
        await asyncio.wait_for(task, 20)
        return obs

    obs = asyncio.run(asyncio.wait_for(go(), 60))
    with sqlite3.connect(tmp_path / "history.db") as c:
        p, w = c.execute("SELECT MAX(pressure), MIN(input_power) FROM samples").fetchone()
        journal = c.execute("SELECT state FROM journal WHERE kind = 'link'").fetchall()
        n = c.execute("SELECT COUNT(*) FROM samples").fetchone()[0]
    assert abs(p - 0.3e5) < 1.0 and abs(w - 20e3) < 1e-3  # bar and kW in SI; 999 bar unused
    states = {s for (s,) in journal}
    assert {"connected", "bad", "recovered", "dropped"} <= states, states
    assert "lost" in states or "unreachable" in states
    inp = obs.inputs["CV-7"]
    assert inp.connects >= 2 and n > 20
