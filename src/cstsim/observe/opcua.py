"""OPC UA: the observer's input (an asyncua client subscribed to a PLC's nodes), its own
server (the estimates as AnalogItemType variables), and the engineering units both use.

The client subscribes with the data change trigger StatusValueTimestamp, so that a PLC
that writes an unchanged value with a new source timestamp still delivers it (the
frames need every signal at every time), and with a queue, so that samples written
faster than the publishing interval all arrive. It watches its connection by reading
the server's state every ``watch_interval`` seconds and reconnects with exponential
backoff (with jitter) when a read fails or the subscription reports trouble. A PLC
that is reachable but writes nothing is not a link fault: the service reports the
drive's estimate as stale.
"""

from __future__ import annotations

import asyncio
import logging
import math
import random
import time
from collections.abc import Callable
from datetime import UTC, datetime

from asyncua import Client, Node, Server, ua
from asyncua.common.instantiate_util import instantiate

from .config import SignalSource
from .frames import BAD, GOOD, UNCERTAIN, Reading

log = logging.getLogger("cstsim.observe.opcua")

UNECE = "http://www.opcfoundation.org/UA/units/un/cefact"
# UNECE common codes of the units used here (OPC UA Part 8, EUInformation)
UNITS = {
    "degC": ("CEL", "°C"),
    "K": ("KEL", "K"),
    "W": ("WTT", "W"),
    "kW": ("KWT", "kW"),
    "J": ("JOU", "J"),
    "MJ": ("3B", "MJ"),
    "s": ("SEC", "s"),
    "rpm": ("RPM", "r/min"),
    "rad/s": ("2A", "rad/s"),
    "bar": ("BAR", "bar"),
    "Pa": ("PAL", "Pa"),
}


def eu_information(unit: str) -> ua.EUInformation:
    """The EUInformation of ``unit`` (UNECE code as UnitId, OPC UA Part 8, 5.6.3)."""
    code, shown = UNITS.get(unit, ("", unit))
    unit_id = 0
    for ch in code:
        unit_id = (unit_id << 8) | ord(ch)
    return ua.EUInformation(
        NamespaceUri=UNECE,
        UnitId=unit_id if code else -1,
        DisplayName=ua.LocalizedText(shown),
        Description=ua.LocalizedText(unit),
    )


def status_of(code: ua.StatusCode) -> tuple[str, str]:
    """(good/uncertain/bad, name) of a StatusCode."""
    name = code.name if hasattr(code, "name") else str(code)
    if code.is_good():
        return GOOD, name
    if code.is_uncertain():
        return UNCERTAIN, name
    return BAD, name


def epoch(ts: datetime | None) -> float | None:
    if ts is None:
        return None
    if ts.tzinfo is None:
        ts = ts.replace(tzinfo=UTC)
    return ts.timestamp()


# ---- the input ------------------------------------------------------------------------


class _Handler:
    def __init__(self, link: OpcUaInput):
        self.link = link

    def datachange_notification(self, node: Node, val, data) -> None:
        self.link.on_value(node, data.monitored_item.Value)

    def status_change_notification(self, status) -> None:
        self.link.broken = f"the subscription reports {status}"  # renew it


class OpcUaInput:
    """The readings of one drive's nodes, over reconnects."""

    def __init__(
        self,
        endpoint: str,
        sources: dict[str, SignalSource],
        *,
        publishing_interval: float = 0.1,
        watch_interval: float = 1.0,
        timeout: float = 2.0,
        backoff: tuple[float, float] = (0.5, 30.0),
    ):
        self.endpoint = endpoint
        self.sources = sources
        self.by_node = {ua.NodeId.from_string(s.address): s for s in sources.values()}
        self.publishing_interval = publishing_interval
        self.watch_interval = watch_interval
        self.timeout = timeout
        self.backoff = backoff
        self.emit: Callable[[list[Reading]], None] | None = None
        self.connected = False
        self.connects = 0  # successful connections
        self.failures = 0  # failed attempts and lost connections
        self.last_error = ""
        self.quiet = 0.0  # wall time of the last notification
        self.broken = ""  # why the subscription must be renewed
        self.events: list[tuple[float, str, str]] = []  # (wall time, kind, message)
        self.done = False

    @property
    def signals(self) -> tuple[str, ...]:
        return tuple(self.sources)

    def on_value(self, node: Node, dv: ua.DataValue) -> None:
        self.quiet = time.monotonic()
        src = self.by_node.get(node.nodeid)
        if src is None or self.emit is None:
            return
        status, name = status_of(dv.StatusCode)
        t = epoch(dv.SourceTimestamp) or epoch(dv.ServerTimestamp) or time.time()
        value = dv.Value.Value if dv.Value is not None else None
        si = math.nan
        if status != BAD and not (isinstance(value, (int, float)) and math.isfinite(value)):
            status, name = BAD, f"not a finite number: {value!r}"
        elif status != BAD and isinstance(value, (int, float)):
            si = src.scaling(float(value))
        self.emit([Reading(src.signal, si, t, status, name)])

    def _event(self, kind: str, message: str) -> None:
        (log.warning if kind != "connected" else log.info)("%s: %s", self.endpoint, message)
        self.events.append((time.time(), kind, message))
        del self.events[:-200]

    async def run(self, emit: Callable[[list[Reading]], None], after: float = -math.inf) -> None:
        """Read until cancelled: connect, subscribe, watch; on any failure reconnect
        after a backoff that doubles up to its maximum (with jitter)."""
        self.emit = emit
        delay = self.backoff[0]
        while True:
            try:
                await self._session()
                delay = self.backoff[0]  # a session that ran: the next attempt soon
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # every failure of the link is reported, and retried
                self.failures += 1
                self.last_error = f"{type(exc).__name__}: {exc}".rstrip(": ")
                kind = "lost" if self.connected else "unreachable"
                self._event(kind, f"{kind}: {self.last_error}; retrying in {delay:.1f} s")
            self.connected = False
            await asyncio.sleep(delay * random.uniform(0.8, 1.2))
            delay = min(2 * delay, self.backoff[1])

    async def _session(self) -> None:
        client = Client(self.endpoint, timeout=self.timeout)
        await client.connect()
        try:
            sub = await client.create_subscription(
                int(self.publishing_interval * 1000), _Handler(self)
            )
            await sub.create_monitored_items(
                [self._request(k, n) for k, n in enumerate(self.by_node, 1)]
            )
            self.connected, self.broken = True, ""
            self.connects += 1
            self.quiet = time.monotonic()
            self._event("connected", f"connected, {len(self.by_node)} nodes subscribed")
            state = client.get_node(ua.NodeId(ua.ObjectIds.Server_ServerStatus_State))
            while True:
                await asyncio.sleep(self.watch_interval)
                await asyncio.wait_for(state.read_value(), self.timeout)
                if self.broken:
                    raise ConnectionError(self.broken)
        finally:
            try:
                await asyncio.wait_for(client.disconnect(), self.timeout)
            except Exception:  # the server is gone already: nothing to close
                client.disconnect_socket()

    def _request(self, handle: int, node: ua.NodeId) -> ua.MonitoredItemCreateRequest:
        params = ua.MonitoringParameters()
        params.ClientHandle = handle
        params.SamplingInterval = 0.0
        params.QueueSize = 100
        params.DiscardOldest = True
        params.Filter = ua.DataChangeFilter(Trigger=ua.DataChangeTrigger.StatusValueTimestamp)
        req = ua.MonitoredItemCreateRequest()
        req.ItemToMonitor = ua.ReadValueId(NodeId=node, AttributeId=ua.AttributeIds.Value)
        req.MonitoringMode = ua.MonitoringMode.Reporting
        req.RequestedParameters = params
        return req


# ---- the observer's own server --------------------------------------------------------

# what the server publishes per drive: (browse name, unit, EU range, estimate -> value)
PUBLISHED: list[tuple[str, str, tuple[float, float]]] = [
    ("DiscTemperature", "degC", (0.0, 400.0)),
    ("ForecastPeakTemperature", "degC", (0.0, 400.0)),
    ("TimeToLimit", "s", (0.0, 3600.0)),
    ("StartHeat", "MJ", (0.0, 200.0)),
    ("StartPeakTemperature", "degC", (0.0, 400.0)),
    ("ClutchPower", "kW", (0.0, 5000.0)),
]


def published_values(est) -> dict[str, float | None]:
    f = est.forecast
    return {
        "DiscTemperature": est.disc_temperature,
        "ForecastPeakTemperature": f.peak_disc_temperature if f else None,
        "TimeToLimit": (f.limit_time - est.time) if f and f.limit_time is not None else None,
        "StartHeat": est.start_heat / 1e6 if est.start_heat is not None else None,
        "StartPeakTemperature": est.start_peak
        if est.start_peak is not None and math.isfinite(est.start_peak)
        else None,
        "ClutchPower": est.clutch_power / 1e3,
    }


class ObserverServer:
    """The estimates, forecasts and alarm states as OPC UA variables, so that a SCADA
    system reads the observer like any other device: per drive an object
    ``Drives/<name>`` with AnalogItemType variables (EngineeringUnits, EURange), their
    StatusCode (Good, or Uncertain with the reason in the State text) and the
    sample's source timestamp."""

    NAMESPACE = "urn:cstsim:observer"

    def __init__(self, endpoint: str, drives: list[str]):
        self.endpoint = endpoint
        self.drive_names = drives
        self.server = Server()
        self.nodes: dict[str, dict[str, Node]] = {}
        self.idx = 0

    async def start(self) -> None:
        s = self.server
        await s.init()
        s.set_endpoint(self.endpoint)
        s.set_server_name("cstsim observer")
        self.idx = await s.register_namespace(self.NAMESPACE)
        folder = await s.nodes.objects.add_folder(self.idx, "Drives")
        analog = s.get_node(ua.NodeId(ua.ObjectIds.AnalogItemType))
        for name in self.drive_names:
            obj = await folder.add_object(ua.NodeId(f"{name}", self.idx), name)
            nodes: dict[str, Node] = {}
            for bname, unit, (lo, hi) in PUBLISHED:
                nid = ua.NodeId(f"{name}.{bname}", self.idx)
                (var,) = (
                    await instantiate(
                        obj,
                        analog,
                        nodeid=nid,
                        bname=f"{self.idx}:{bname}",
                        dname=ua.LocalizedText(bname),
                    )
                )[:1]
                await var.write_value(
                    ua.DataValue(
                        ua.Variant(math.nan, ua.VariantType.Double),
                        StatusCode=ua.StatusCode(ua.StatusCodes.BadWaitingForInitialData),
                    )
                )
                await self._properties(var, unit, lo, hi)
                nodes[bname] = var
            for bname in ("State", "Quality", "Alarms"):
                nodes[bname] = await obj.add_variable(
                    ua.NodeId(f"{name}.{bname}", self.idx), bname, "", ua.VariantType.String
                )
            nodes["StartBlocked"] = await obj.add_variable(
                ua.NodeId(f"{name}.StartBlocked", self.idx),
                "StartBlocked",
                False,
                ua.VariantType.Boolean,
            )
            self.nodes[name] = nodes
        await s.start()

    async def _properties(self, var: Node, unit: str, lo: float, hi: float) -> None:
        children = {(await c.read_browse_name()).Name: c for c in await var.get_properties()}
        rng = ua.Range(Low=lo, High=hi)
        if "EURange" in children:
            await children["EURange"].write_value(ua.Variant(rng, ua.VariantType.ExtensionObject))
        else:
            await var.add_property(0, "EURange", rng)
        eu = eu_information(unit)
        if "EngineeringUnits" in children:
            await children["EngineeringUnits"].write_value(
                ua.Variant(eu, ua.VariantType.ExtensionObject)
            )
        else:
            await var.add_property(0, "EngineeringUnits", eu)

    async def publish(self, drive: str, est, state: str, alarms: str = "", blocked=False) -> None:
        nodes = self.nodes[drive]
        ts = datetime.fromtimestamp(est.time, UTC)
        good = ua.StatusCode(ua.StatusCodes.Good)
        uncertain = ua.StatusCode(ua.StatusCodes.UncertainLastUsableValue)
        for bname, value in published_values(est).items():
            if value is None or not math.isfinite(value):
                code = ua.StatusCode(ua.StatusCodes.BadNoData)
                value = math.nan
            else:
                code = good if est.good else uncertain
            await self.server.write_attribute_value(
                nodes[bname].nodeid,
                ua.DataValue(
                    ua.Variant(float(value), ua.VariantType.Double),
                    StatusCode=code,
                    SourceTimestamp=ts,
                    ServerTimestamp=datetime.now(UTC),
                ),
            )
        for bname, text in (
            ("State", state),
            ("Quality", "; ".join(est.notes) or "good"),
            ("Alarms", alarms),
        ):
            await self.server.write_attribute_value(
                nodes[bname].nodeid,
                ua.DataValue(ua.Variant(text, ua.VariantType.String), SourceTimestamp=ts),
            )
        await self.server.write_attribute_value(
            nodes["StartBlocked"].nodeid,
            ua.DataValue(ua.Variant(bool(blocked), ua.VariantType.Boolean), SourceTimestamp=ts),
        )

    async def mark_stale(self, drive: str, reason: str) -> None:
        """The drive's values kept, their StatusCode Uncertain: the link has gone quiet."""
        nodes = self.nodes[drive]
        code = ua.StatusCode(ua.StatusCodes.UncertainLastUsableValue)
        for bname, _, _ in PUBLISHED:
            dv = await nodes[bname].read_data_value()
            if dv.StatusCode.is_good():
                await self.server.write_attribute_value(
                    nodes[bname].nodeid,
                    ua.DataValue(
                        dv.Value,
                        StatusCode=code,
                        SourceTimestamp=dv.SourceTimestamp,
                        ServerTimestamp=datetime.now(UTC),
                    ),
                )
        await self.server.write_attribute_value(
            nodes["Quality"].nodeid, ua.DataValue(ua.Variant(reason, ua.VariantType.String))
        )

    async def stop(self) -> None:
        await self.server.stop()
