"""The observer's configuration file, checked whole: every problem at once, each as
``FILE: KEY: reason`` (docs/observer.md has the format).

```toml
[service]
history = "observer.db"          # SQLite file (WAL), or postgresql://user@host/db
batch_interval = "1 s"           # samples are written in one transaction this often
checkpoint_interval = "10 s"     # the estimator state is saved with the samples
retention = "90 d"               # samples older than this are deleted (starts are kept)

[server]                         # the observer's own OPC UA server (optional)
endpoint = "opc.tcp://127.0.0.1:4841/cstsim/"

[dashboard]                      # the web dashboard (optional)
listen = "127.0.0.1:8080"

[alarms]                         # defaults for every drive; [drive.alarms] overrides
high = "150 degC"
high_high = "180 degC"

[[drive]]
name = "CV-101"
params = "cst-example"           # built-in name or path of a parameter set
overrides = { "clutch.return_spring_force" = "18.4 kN" }
input = "opcua"                  # opcua, modbus or csv

[drive.opcua]
endpoint = "opc.tcp://127.0.0.1:4840/plc/"

[drive.signals]                  # the signals of the replay, each with its source
input_power = { node = "ns=2;s=CV101.P_in", unit = "kW" }
motor_speed = { node = "ns=2;s=CV101.n_motor", unit = "rpm" }
output_speed = { node = "ns=2;s=CV101.n_out", unit = "rpm" }
clutch_pressure = { node = "ns=2;s=CV101.p_clutch", unit = "bar" }
oil_temperature = { node = "ns=2;s=CV101.T_oil", unit = "degC" }
```
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ParameterError
from ..files import read_toml
from ..io.signals import REQUIRED, SIGNALS
from ..model.params import load_parameter_set
from ..model.units import UnitError, conversion, to_unit
from ..text import suggest

INPUTS = ("opcua", "modbus", "csv")
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


class ConfigError(ParameterError):
    """A configuration file the observer cannot run with; ``problems`` lists each."""


@dataclass(frozen=True)
class Scaling:
    """SI value = scale * raw + shift, as a log map's column (unit, nominal, offset)."""

    scale: float = 1.0
    shift: float = 0.0

    def __call__(self, raw: float) -> float:
        return self.scale * raw + self.shift

    def raw(self, si: float) -> float:
        """The raw value that gives ``si`` (for the PLC simulator)."""
        return (si - self.shift) / self.scale


@dataclass(frozen=True)
class SignalSource:
    signal: str
    address: str  # OPC UA node id, CSV column, or Modbus register
    scaling: Scaling
    unit: str = ""  # of the raw value, as written in the file
    registers: int = 2  # Modbus: 2 = a 32-bit float in two registers


@dataclass
class AlarmLimits:
    high: float = 150.0  # degC, separator disc temperature
    high_high: float = 180.0  # degC
    forecast: float | None = None  # degC: forecast peak over this (default high_high)
    sump_high: float = 90.0  # degC, oil (sump) temperature
    restart: float | None = None  # degC: a next start is blocked above this (default high)
    deadband: float = 3.0  # K
    on_delay: float = 2.0  # s
    off_delay: float = 10.0  # s
    max_shelve: float = 8 * 3600.0  # s


@dataclass
class DriveConfig:
    name: str
    params: str
    overrides: dict[str, object]
    input: str
    signals: dict[str, SignalSource]
    endpoint: str = ""  # OPC UA: opc.tcp://..., Modbus: host:port
    max_backoff: float = 30.0  # s, longest wait between reconnection attempts
    unit_id: int = 1  # Modbus
    poll_interval: float = 0.1  # s, Modbus
    csv_path: str = ""
    csv_map: str = ""
    speed: float = 1.0  # CSV playback speed: 1 = real time, 0 = as fast as possible
    csv_start: float = -math.inf  # s: the first log time played
    max_delay: float = 2.0
    max_hold: float = 5.0
    frozen_after: float = 30.0
    stale_after: float = 5.0  # s without any frame: the estimate is stale
    alarms: AlarmLimits = field(default_factory=AlarmLimits)


@dataclass
class ServiceConfig:
    source: str
    drives: list[DriveConfig]
    history: str = "observer.db"
    batch_interval: float = 1.0
    checkpoint_interval: float = 10.0
    retention: float = 90 * 86400.0
    server_endpoint: str = ""
    dashboard: str = ""  # host:port
    base_dir: Path = Path(".")


# ---------------------------------------------------------------------------------------


class _Problems:
    def __init__(self, src: str):
        self.src = src
        self.items: list[str] = []

    def add(self, key: str, reason: str) -> None:
        self.items.append(f"{self.src}: {key}: {reason}")

    def unknown(self, table: Mapping, known, where: str) -> None:
        for key in table:
            if key not in known:
                self.add(
                    f"{where}{key}",
                    f"unknown key{suggest(key, list(known))}; known: {', '.join(known)}",
                )


def _time(p: _Problems, table: Mapping, key: str, where: str, default: float) -> float:
    if key not in table:
        return default
    try:
        value = to_unit(table[key], "s")
    except UnitError as exc:
        p.add(f"{where}{key}", str(exc))
        return default
    if not (math.isfinite(value) and value >= 0):
        p.add(f"{where}{key}", f"must be a time >= 0 s, got {table[key]!r}")
        return default
    return value


def _temperature(p: _Problems, table: Mapping, key: str, where: str, default, difference=False):
    if key not in table:
        return default
    value = table[key]
    try:
        if difference and isinstance(value, str) and value.strip().endswith("K"):
            x = float(value.strip()[:-1])
        else:
            x = to_unit(value, "degC" if not difference else "K")
    except (UnitError, ValueError) as exc:
        p.add(f"{where}{key}", str(exc))
        return default
    return x


def _str(p: _Problems, table: Mapping, key: str, where: str, default: str = "") -> str:
    value = table.get(key, default)
    if not isinstance(value, str):
        p.add(f"{where}{key}", f"must be a string, got {value!r}")
        return default
    return value


def _scaling(p: _Problems, spec: Mapping, key: str, si: str) -> Scaling:
    unit = spec.get("unit", "")
    if not isinstance(unit, str):
        p.add(key, f"unit must be a string such as 'kW', got {unit!r}")
        return Scaling()
    try:
        offset = 0.0
        if "offset" in spec:
            offset = to_unit(spec["offset"], si if si != "degC" else "K")
        if "nominal" in spec:
            nominal = to_unit(spec["nominal"], si)
            if not math.isfinite(nominal) or nominal == 0:
                p.add(key, f"nominal must be finite and non-zero, got {spec['nominal']!r}")
                return Scaling()
            a, b = conversion(unit.strip(), "") if unit.strip() else (1.0, 0.0)
            return Scaling(a * nominal, b * nominal + offset)
        a, b = conversion(unit.strip(), si) if unit.strip() else (1.0, 0.0)
        return Scaling(a, b + offset)
    except UnitError as exc:
        p.add(key, str(exc))
        return Scaling()


ADDRESS_KEYS = {"opcua": "node", "modbus": "register", "csv": "column"}


def _signals(p: _Problems, table: object, kind: str, where: str) -> dict[str, SignalSource]:
    if kind == "csv" and table is None:
        return {}  # a CSV drive may use the log's own map
    if not isinstance(table, Mapping):
        p.add(where.rstrip("."), "a table of the drive's signals is required")
        return {}
    addr = ADDRESS_KEYS.get(kind, "node")
    keys = (addr, "unit", "nominal", "offset") + (("registers",) if kind == "modbus" else ())
    out = {}
    for name, spec in table.items():
        key = f"{where}{name}"
        if name not in SIGNALS:
            p.add(key, f"unknown signal{suggest(name, list(SIGNALS))}; known: {', '.join(SIGNALS)}")
            continue
        if isinstance(spec, str):
            spec = {addr: spec}
        if not isinstance(spec, Mapping):
            p.add(key, f"expected {{ {addr} = ..., unit = ... }}, got {spec!r}")
            continue
        p.unknown(spec, keys, f"{key}.")
        address = spec.get(addr)
        if kind == "modbus" and isinstance(address, int) and not isinstance(address, bool):
            address = str(address)
        if not isinstance(address, str) or not address.strip():
            p.add(key, f"'{addr}' is required")
            continue
        registers = spec.get("registers", 2)
        if registers not in (1, 2):
            p.add(f"{key}.registers", "must be 1 (a 16-bit integer) or 2 (a 32-bit float)")
        out[name] = SignalSource(
            name,
            address.strip(),
            _scaling(p, spec, key, SIGNALS[name][0]),
            spec.get("unit", ""),
            registers if registers in (1, 2) else 2,
        )
    for name in REQUIRED:
        if (
            name not in out
            and name in SIGNALS
            and not any(i.startswith(f"{p.src}: {where}{name}") for i in p.items)
        ):
            p.add(f"{where}{name}", "missing: the estimator needs it")
    return out


ALARM_KEYS = (
    "high",
    "high_high",
    "forecast",
    "sump_high",
    "restart",
    "deadband",
    "on_delay",
    "off_delay",
    "max_shelve",
)


def _alarms(p: _Problems, table: object, where: str, base: AlarmLimits) -> AlarmLimits:
    if table is None:
        return AlarmLimits(**base.__dict__)
    if not isinstance(table, Mapping):
        p.add(where.rstrip("."), "must be a table")
        return AlarmLimits(**base.__dict__)
    p.unknown(table, ALARM_KEYS, where)
    a = AlarmLimits(**base.__dict__)
    for key in ("high", "high_high", "forecast", "sump_high", "restart"):
        setattr(a, key, _temperature(p, table, key, where, getattr(a, key)))
    a.deadband = _temperature(p, table, "deadband", where, a.deadband, difference=True)
    for key in ("on_delay", "off_delay", "max_shelve"):
        setattr(a, key, _time(p, table, key, where, getattr(a, key)))
    if a.high_high < a.high:
        p.add(f"{where}high_high", f"must not be below high ({a.high_high:g} < {a.high:g} degC)")
    return a


DRIVE_KEYS = (
    "name",
    "params",
    "overrides",
    "input",
    "signals",
    "opcua",
    "modbus",
    "csv",
    "alarms",
    "max_delay",
    "max_hold",
    "frozen_after",
    "stale_after",
)


def _drive(p: _Problems, d: object, k: int, base: AlarmLimits, base_dir: Path, names: set):
    where = f"drive[{k}]."
    if not isinstance(d, Mapping):
        p.add(f"drive[{k}]", "must be a table ([[drive]])")
        return None
    p.unknown(d, DRIVE_KEYS, where)
    name = _str(p, d, "name", where)
    if not NAME.match(name):
        p.add(f"{where}name", f"a name of letters, digits, '_', '.', '-' is required, got {name!r}")
    elif name in names:
        p.add(f"{where}name", f"{name!r} is used by another drive")
    names.add(name)
    where = f"drive.{name}." if NAME.match(name) else where
    kind = _str(p, d, "input", where, "opcua")
    if kind not in INPUTS:
        p.add(f"{where}input", f"must be one of {', '.join(INPUTS)}{suggest(kind, INPUTS)}")
    params = _str(p, d, "params", where, "cst-example")
    overrides = d.get("overrides", {})
    if not isinstance(overrides, Mapping):
        p.add(f"{where}overrides", "must be a table of parameter values")
        overrides = {}
    try:
        ref = params if not params.endswith(".toml") else str(base_dir / params)
        load_parameter_set(ref).with_overrides(dict(overrides), f"{p.src}: {where}overrides")
        params = ref
    except ParameterError as exc:
        for line in exc.problems:
            p.add(f"{where}params", line)
    cfg = DriveConfig(name, params, dict(overrides), kind, {})
    cfg.signals = _signals(p, d.get("signals"), kind, f"{where}signals.")
    _link(p, d, cfg, where, base_dir)
    for key in ("max_delay", "max_hold", "frozen_after", "stale_after"):
        setattr(cfg, key, _time(p, d, key, where, getattr(cfg, key)))
    cfg.alarms = _alarms(p, d.get("alarms"), f"{where}alarms.", base)
    return cfg


def _link(p: _Problems, d: Mapping, cfg: DriveConfig, where: str, base_dir: Path) -> None:
    """The drive's input link: [drive.opcua], [drive.modbus] or [drive.csv]."""
    kind = cfg.input
    table = d.get(kind, {})
    if not isinstance(table, Mapping):
        p.add(f"{where}{kind}", "must be a table")
        return
    w = f"{where}{kind}."
    if kind == "opcua":
        p.unknown(table, ("endpoint", "max_backoff"), w)
        cfg.endpoint = _str(p, table, "endpoint", w)
        cfg.max_backoff = _time(p, table, "max_backoff", w, cfg.max_backoff)
        if cfg.max_backoff < 0.1:
            p.add(f"{w}max_backoff", "must be at least 0.1 s")
        if not cfg.endpoint.startswith("opc.tcp://"):
            p.add(f"{w}endpoint", f"an opc.tcp:// address is required, got {cfg.endpoint!r}")
    elif kind == "modbus":
        p.unknown(table, ("endpoint", "unit_id", "poll_interval", "max_backoff"), w)
        cfg.endpoint = _str(p, table, "endpoint", w)
        cfg.max_backoff = _time(p, table, "max_backoff", w, cfg.max_backoff)
        if not re.match(r"^[\w.-]+:\d+$", cfg.endpoint):
            p.add(f"{w}endpoint", f"HOST:PORT is required, got {cfg.endpoint!r}")
        cfg.unit_id = table.get("unit_id", 1)
        if (
            isinstance(cfg.unit_id, bool)
            or not isinstance(cfg.unit_id, int)
            or not (0 <= cfg.unit_id <= 247)
        ):
            p.add(f"{w}unit_id", f"must be a whole number 0 .. 247, got {cfg.unit_id!r}")
        for name, src in cfg.signals.items():
            if not src.address.isdigit() or int(src.address) > 65535:
                p.add(f"{where}signals.{name}.register", f"must be 0 .. 65535, got {src.address!r}")
        cfg.poll_interval = _time(p, table, "poll_interval", w, 0.1) or 0.1
    elif kind == "csv":
        p.unknown(table, ("path", "map", "speed", "start"), w)
        cfg.csv_start = _time(p, table, "start", w, -math.inf) if "start" in table else -math.inf
        path = _str(p, table, "path", w)
        if not path:
            p.add(f"{w}path", "the log file is required")
        elif not (base_dir / path).is_file():
            p.add(f"{w}path", f"no such file: {base_dir / path}")
        cfg.csv_path = str(base_dir / path) if path else ""
        m = _str(p, table, "map", w)
        cfg.csv_map = str(base_dir / m) if m else ""
        speed = table.get("speed", 1.0)
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) or speed < 0:
            p.add(f"{w}speed", f"must be a number >= 0 (0: as fast as possible), got {speed!r}")
        else:
            cfg.speed = float(speed)


SERVICE_KEYS = ("history", "batch_interval", "checkpoint_interval", "retention")


BUILTIN = ("plc-sim", "replay")  # shipped configurations (cstsim/data/observe)


def resolve_config(ref: str | Path) -> tuple[Path, Path | None]:
    """(the file, where its history goes) for a config file or a shipped name: a shipped
    configuration keeps its history in the current folder, not in the package."""
    path = Path(ref)
    if path.is_file() or str(ref) not in BUILTIN:
        return path, None
    from ..files import data_dir

    return data_dir() / "observe" / f"{ref}.toml", Path.cwd()


def load_config(ref: str | Path) -> ServiceConfig:
    """Read and check the observer's configuration file (or a shipped one by name:
    ``plc-sim``, ``replay``); raise :class:`ConfigError` listing every problem."""
    path, history_dir = resolve_config(ref)
    if not path.is_file():
        raise ConfigError(f"{ref}: no such file (shipped configurations: {', '.join(BUILTIN)})")
    src = str(path)
    doc = read_toml(path, error=ConfigError)
    base_dir = Path(path).resolve().parent
    p = _Problems(src)
    p.unknown(doc, ("service", "server", "dashboard", "alarms", "drive"), "")
    service = doc.get("service", {})
    if not isinstance(service, Mapping):
        p.add("service", "must be a table")
        service = {}
    p.unknown(service, SERVICE_KEYS, "service.")
    cfg = ServiceConfig(src, [], base_dir=base_dir)
    history = _str(p, service, "history", "service.", "observer.db")
    is_url = "://" in history
    cfg.history = history if is_url else str((history_dir or base_dir) / history)
    if is_url and not history.startswith(("postgresql://", "postgres://", "sqlite:///")):
        p.add(
            "service.history", f"a file name, sqlite:///PATH or postgresql://... , got {history!r}"
        )
    for key in SERVICE_KEYS[1:]:
        setattr(cfg, key, _time(p, service, key, "service.", getattr(cfg, key)))
    if cfg.batch_interval <= 0:
        p.add("service.batch_interval", "must be > 0 s")
    server = doc.get("server")
    if isinstance(server, Mapping):
        p.unknown(server, ("endpoint",), "server.")
        cfg.server_endpoint = _str(p, server, "endpoint", "server.")
        if not cfg.server_endpoint.startswith("opc.tcp://"):
            p.add(
                "server.endpoint", f"an opc.tcp:// address is required, got {cfg.server_endpoint!r}"
            )
    dash = doc.get("dashboard")
    if isinstance(dash, Mapping):
        p.unknown(dash, ("listen",), "dashboard.")
        cfg.dashboard = _str(p, dash, "listen", "dashboard.", "127.0.0.1:8080")
        if not re.match(r"^[\w.-]+:\d+$", cfg.dashboard):
            p.add("dashboard.listen", f"HOST:PORT is required, got {cfg.dashboard!r}")
    base = _alarms(p, doc.get("alarms"), "alarms.", AlarmLimits())
    drives = doc.get("drive")
    if not isinstance(drives, list) or not drives:
        p.add("drive", "at least one [[drive]] is required")
        drives = []
    names: set[str] = set()
    for k, d in enumerate(drives):
        drive = _drive(p, d, k, base, base_dir, names)
        if drive is not None:
            cfg.drives.append(drive)
    if p.items:
        raise ConfigError(p.items)
    return cfg
