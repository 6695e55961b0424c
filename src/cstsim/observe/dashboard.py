"""The observer's web dashboard (aiohttp): a live trend per drive, the alarm list with
acknowledge and shelve, and the past starts, for a control-room screen.

Routes: ``/`` (the page), ``/api/state``, ``/api/trend?drive=NAME``,
``/api/starts?drive=NAME``, ``POST /api/alarms/DRIVE/ALARM/ACTION`` (acknowledge,
shelve, unshelve, out_of_service, in_service; a JSON body with ``user`` and, to shelve,
``duration`` in s or null for one-shot) and ``/ws``, a websocket on which the page gets
each drive's newest state, at most twice a second. It listens where the config says
(127.0.0.1 by default) and has no login of its own: on a plant network, put it behind
the site's authenticating proxy.
"""

from __future__ import annotations

import asyncio
import json
import math
import time
import weakref
from importlib import resources

from aiohttp import WSMsgType, web

from ..files import json_ready
from .alarms import AlarmError

PUSH_INTERVAL = 0.5  # s between websocket updates


def drive_state(rt) -> dict:
    est = rt.latest
    stale = time.monotonic() - rt.last_wall > rt.cfg.stale_after
    out = {
        "drive": rt.cfg.name,
        "alarms": [a.as_dict() for a in rt.alarms.alarms.values()],
        "blocked": rt.alarms.blocked,
        "stale": stale,
        "counters": rt.assembler.counters.as_dict(),
    }
    if est is not None:
        f = est.forecast
        out.update(
            time=est.time,
            state=est.state,
            disc_temperature=est.disc_temperature,
            clutch_power=est.clutch_power,
            input_power=est.input_power,
            start=est.start,
            start_heat=est.start_heat,
            start_peak=est.start_peak
            if est.start_peak is not None and math.isfinite(est.start_peak)
            else None,
            forecast_peak=f.peak_disc_temperature if f else None,
            forecast_settled=f.settled if f else None,
            forecast_lockup=f.lockup if f else None,
            forecast_limit_time=f.limit_time if f else None,
            quality="stale" if stale else ("good" if est.good else "uncertain"),
            notes=est.notes,
        )
    return out


class Dashboard:
    def __init__(self, observer, listen: str):
        self.observer = observer
        host, _, port = listen.rpartition(":")
        self.host, self.port = host or "127.0.0.1", int(port)
        self.sockets: weakref.WeakSet = weakref.WeakSet()
        self.runner: web.AppRunner | None = None
        self.trends: dict[str, list[list[float | None]]] = {n: [] for n in observer.drives}
        for rt in observer.drives.values():
            rt.listeners.append(self._trend)

    def _trend(self, drive: str, est) -> None:
        points = self.trends[drive]
        if points and est.time - points[-1][0] < 1.0:  # one point a second
            return
        f = est.forecast
        points.append(
            [
                est.time,
                est.disc_temperature,
                f.peak_disc_temperature if f and f.settled else None,
                est.clutch_power / 1e3,
                est.input_power / 1e3,
            ]
        )
        del points[:-3600]  # the last hour

    def app(self) -> web.Application:
        app = web.Application()
        app.add_routes(
            [
                web.get("/", self.page),
                web.get("/api/state", self.state),
                web.get("/api/trend", self.trend),
                web.get("/api/starts", self.starts),
                web.post("/api/alarms/{drive}/{alarm}/{action}", self.act),
                web.get("/ws", self.websocket),
            ]
        )
        return app

    async def start(self) -> None:
        self.runner = web.AppRunner(self.app())
        await self.runner.setup()
        await web.TCPSite(self.runner, self.host, self.port).start()

    async def stop(self) -> None:
        for ws in list(self.sockets):
            await ws.close()
        if self.runner is not None:
            await self.runner.cleanup()

    def snapshot(self) -> dict:
        wall = time.time()
        return {
            "drives": [drive_state(rt) for rt in self.observer.drives.values()],
            "flood": self.observer.flood.count(wall),
            "flooding": self.observer.flood.flooding(wall),
        }

    @staticmethod
    def _json(data) -> web.Response:
        return web.json_response(json_ready(data), dumps=lambda d: json.dumps(d, allow_nan=False))

    async def page(self, request: web.Request) -> web.Response:
        html = (resources.files("cstsim") / "data" / "observe" / "dashboard.html").read_text()
        return web.Response(text=html, content_type="text/html")

    async def state(self, request: web.Request) -> web.Response:
        return self._json(self.snapshot())

    def _drive(self, request: web.Request):
        name = request.match_info.get("drive") or request.query.get("drive", "")
        if name not in self.observer.drives:
            raise web.HTTPNotFound(text=f"no drive {name!r}")
        return self.observer.drives[name]

    async def trend(self, request: web.Request) -> web.Response:
        rt = self._drive(request)
        return self._json({"drive": rt.cfg.name, "points": self.trends[rt.cfg.name]})

    async def starts(self, request: web.Request) -> web.Response:
        rt = self._drive(request)
        rows = self.observer.history.query(
            "SELECT idx, start, lockup, duration, heat_model, heat_static, "
            "peak_disc_temperature FROM starts WHERE drive = ? ORDER BY idx DESC LIMIT 50",
            (rt.cfg.name,),
        )
        keys = ("index", "start", "lockup", "duration", "heat", "heat_static", "peak")
        return self._json(
            {"drive": rt.cfg.name, "starts": [dict(zip(keys, r, strict=True)) for r in rows]}
        )

    async def act(self, request: web.Request) -> web.Response:
        rt = self._drive(request)
        try:
            body = await request.json() if request.can_read_body else {}
        except json.JSONDecodeError:
            raise web.HTTPBadRequest(text="the body must be JSON") from None
        user = str(body.get("user", "")).strip()[:64]
        if not user:
            raise web.HTTPBadRequest(text="an action needs the operator's name (user)")
        duration = body.get("duration")
        if duration is not None and not isinstance(duration, (int, float)):
            raise web.HTTPBadRequest(text="duration must be a number of seconds or null")
        try:
            result = rt.act(
                request.match_info["alarm"], request.match_info["action"], user, duration
            )
        except AlarmError as exc:
            raise web.HTTPBadRequest(text=str(exc)) from None
        self.observer.write()  # the journal entry at once
        await self.push()
        return self._json(result)

    async def websocket(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=20.0)
        await ws.prepare(request)
        self.sockets.add(ws)
        await ws.send_str(json.dumps(json_ready(self.snapshot()), allow_nan=False))
        async for msg in ws:  # the page only listens; anything it sends is ignored
            if msg.type == WSMsgType.ERROR:
                break
        return ws

    async def push(self) -> None:
        if not self.sockets:
            return
        text = json.dumps(json_ready(self.snapshot()), allow_nan=False)
        for ws in list(self.sockets):
            if not ws.closed:
                try:
                    await ws.send_str(text)
                except ConnectionError:
                    pass

    async def run_pushes(self) -> None:
        while True:
            await asyncio.sleep(PUSH_INTERVAL)
            await self.push()
