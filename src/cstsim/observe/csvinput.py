"""A replayed log as an observer input, for tests and demos: the rows of a plant log
(read and checked by :func:`cstsim.io.logs.read_log`, with its column map) played as
readings, in real time or faster."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from ..io.logs import read_log
from .frames import Reading


class CsvInput:
    def __init__(self, path: str, map_path: str = "", speed: float = 1.0, start=-float("inf")):
        self.log = read_log(path, map_path or None)
        self.speed = speed
        self.start = start
        self.done = False

    @property
    def signals(self) -> tuple[str, ...]:
        return tuple(c for c in self.log.data.columns if c != "time")

    async def run(self, emit: Callable[[list[Reading]], None], after: float = -float("inf")):
        """Emit each row later than ``after`` as readings, at ``speed`` times real time
        (0: as fast as the observer takes them)."""
        t = self.log.data["time"]
        data = self.log.data[(t > after) & (t >= self.start)]
        names = self.signals
        columns = [data[n].to_numpy(float) for n in names]
        times = data["time"].to_numpy(float)
        wall0 = time.monotonic()
        for k, t in enumerate(times):
            if self.speed > 0:
                delay = wall0 + (t - times[0]) / self.speed - time.monotonic()
                if delay > 0:
                    await asyncio.sleep(delay)
            elif k % 50 == 0:
                await asyncio.sleep(0)
            emit(
                [Reading(n, float(col[k]), float(t)) for n, col in zip(names, columns, strict=True)]
            )
        self.done = True
