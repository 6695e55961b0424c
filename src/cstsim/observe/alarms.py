"""Alarms in the style of ISA-18.2 and OPC UA Part 9 (Alarms and Conditions), written
here: asyncua has no server-side alarms.

Each alarm watches one value against a limit:

* it becomes **active** when the value has stood at or above the limit for
  ``on_delay`` seconds, and **returns to normal** when it has stood below the limit
  less the ``deadband`` for ``off_delay`` seconds (times of the samples);
* an operator **acknowledges** it; the states are ISA-18.2's: ``normal``,
  ``unack_active`` (new), ``ack_active``, ``unack_rtn`` (back to normal before anyone
  acknowledged it);
* it may be **shelved** for a time no longer than ``max_shelve`` or until it returns to
  normal (one-shot), after which it comes back by itself; or taken **out of service**
  (maintenance). A shelved or out-of-service alarm is still evaluated, but not
  annunciated;
* every change of state, and who made it, is a :class:`Change` for the journal.

The alarms of a drive (:func:`drive_alarms`): separator temperature high and high-high,
forecast peak over the limit, sump (oil) temperature high, and "start blocked: cooling"
(the discs too hot for another start: their temperature plus the last start's rise
would pass the high-high limit).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from ..errors import CstError
from .config import AlarmLimits

PRIORITIES = ("low", "medium", "high", "urgent")
FLOOD_WINDOW = 600.0  # s: ISA-18.2 / EEMUA 191: more than 10 alarms in 10 min is a flood
FLOOD_COUNT = 10


class AlarmError(CstError, ValueError):
    """An operator action the alarm refuses (shelving too long, unknown alarm)."""


@dataclass
class Change:
    drive: str
    alarm: str
    t: float | None  # sample time, for changes the process made
    state: str  # the new state, or the action: acknowledged, shelved, unshelved, ...
    message: str
    user: str = ""


@dataclass
class Alarm:
    drive: str
    name: str
    text: str  # what it means, for the operator
    priority: str
    limit: float
    unit: str = "degC"
    deadband: float = 3.0
    on_delay: float = 2.0
    off_delay: float = 10.0
    max_shelve: float = 8 * 3600.0
    active: bool = False
    acked: bool = True
    value: float = math.nan
    since: float | None = None  # when the state last changed (sample time)
    _above: float | None = None  # since when the value stands at or above the limit
    _below: float | None = None  # since when it stands below the limit less the deadband
    shelved_until: float | None = None  # wall time; inf: one-shot
    out_of_service: bool = False

    @property
    def state(self) -> str:
        if self.active:
            return "ack_active" if self.acked else "unack_active"
        return "normal" if self.acked else "unack_rtn"

    @property
    def shelved(self) -> bool:
        return self.shelved_until is not None

    @property
    def annunciated(self) -> bool:
        return self.state != "normal" and not self.shelved and not self.out_of_service

    def update(self, t: float, value: float | None, wall: float) -> list[Change]:
        """The value at sample time ``t``; the changes it makes."""
        out = self._unshelve_if_due(wall)
        if value is None or not math.isfinite(value):
            self._above = self._below = None  # no verdict without a value
            return out
        self.value = value
        if value >= self.limit:
            self._below = None
            self._above = t if self._above is None else self._above
            if not self.active and t - self._above >= self.on_delay:
                self.active, self.acked, self.since = True, False, t
                out.append(
                    self._change(
                        t, f"{self.text}: {value:.1f} {self.unit} >= {self.limit:g} {self.unit}"
                    )
                )
        elif value < self.limit - self.deadband:
            self._above = None
            self._below = t if self._below is None else self._below
            if self.active and t - self._below >= self.off_delay:
                self.active, self.since = False, t
                out.append(
                    self._change(t, f"{self.text}: back to normal ({value:.1f} {self.unit})")
                )
                if self.shelved_until == math.inf:  # a one-shot shelve ends here
                    self.shelved_until = None
                    out.append(
                        Change(
                            self.drive,
                            self.name,
                            t,
                            "unshelved",
                            "one-shot shelve ended: back to normal",
                        )
                    )
        else:
            self._above = None  # inside the deadband: as it is
        return out

    def acknowledge(self, user: str = "") -> Change | None:
        if self.acked:
            return None
        self.acked = True
        return Change(
            self.drive, self.name, None, "acknowledged", f"acknowledged in state {self.state}", user
        )

    def shelve(self, wall: float, duration: float | None, user: str = "") -> Change:
        """Shelve for ``duration`` seconds (at most ``max_shelve``), or until the alarm
        returns to normal (``duration`` None: one-shot)."""
        if duration is not None and not (0 < duration <= self.max_shelve):
            raise AlarmError(
                f"{self.drive}/{self.name}: shelving for {duration:g} s is refused: the most "
                f"is {self.max_shelve:g} s"
            )
        self.shelved_until = math.inf if duration is None else wall + duration
        how = "until it returns to normal" if duration is None else f"for {duration:g} s"
        return Change(self.drive, self.name, None, "shelved", f"shelved {how}", user)

    def unshelve(self, user: str = "") -> Change | None:
        if self.shelved_until is None:
            return None
        self.shelved_until = None
        return Change(self.drive, self.name, None, "unshelved", "unshelved", user)

    def set_out_of_service(self, on: bool, user: str = "") -> Change:
        self.out_of_service = on
        return Change(
            self.drive,
            self.name,
            None,
            "out_of_service" if on else "in_service",
            "taken out of service" if on else "back in service",
            user,
        )

    def _unshelve_if_due(self, wall: float) -> list[Change]:
        if self.shelved_until is not None and wall >= self.shelved_until:
            self.shelved_until = None
            return [Change(self.drive, self.name, None, "unshelved", "shelve time over")]
        return []

    def _change(self, t: float, message: str) -> Change:
        return Change(self.drive, self.name, t, self.state, message)

    def as_dict(self) -> dict:
        return {
            "drive": self.drive,
            "name": self.name,
            "text": self.text,
            "priority": self.priority,
            "limit": self.limit,
            "unit": self.unit,
            "state": self.state,
            "value": self.value if math.isfinite(self.value) else None,
            "since": self.since,
            "shelved": self.shelved,
            "shelved_until": None if self.shelved_until in (None, math.inf) else self.shelved_until,
            "one_shot": self.shelved_until == math.inf,
            "out_of_service": self.out_of_service,
            "annunciated": self.annunciated,
        }

    def snapshot(self) -> dict:
        keep = (
            "active",
            "acked",
            "value",
            "since",
            "_above",
            "_below",
            "shelved_until",
            "out_of_service",
        )
        return {k: getattr(self, k) for k in keep}

    def restore(self, d: dict) -> None:
        for k, v in d.items():
            setattr(self, k, v)


@dataclass
class DriveAlarms:
    drive: str
    limits: AlarmLimits
    alarms: dict[str, Alarm] = field(default_factory=dict)
    blocked: bool = False

    def __post_init__(self) -> None:
        a, d = self.limits, self.drive

        def alarm(name: str, text: str, priority: str, limit: float, unit: str = "degC"):
            return Alarm(
                d,
                name,
                text,
                priority,
                limit,
                unit,
                a.deadband,
                a.on_delay,
                a.off_delay,
                a.max_shelve,
            )

        forecast = a.forecast if a.forecast is not None else a.high_high
        for made in (
            alarm("high", "separator temperature high", "medium", a.high),
            alarm("high_high", "separator temperature high-high", "high", a.high_high),
            alarm("forecast", "forecast peak over the limit", "high", forecast),
            alarm("sump_high", "sump temperature high", "low", a.sump_high),
            # the margin of a next start to the high-high limit, active at or above 0 K
            alarm("start_blocked", "start blocked: cooling", "medium", 0.0, "K"),
        ):
            self.alarms[made.name] = made

    def evaluate(self, est, oil: float | None, rise: float | None, wall: float) -> list[Change]:
        """The changes after estimate ``est``; ``rise`` is the last start's temperature rise."""
        f = est.forecast
        values = {
            "high": est.disc_temperature,
            "high_high": est.disc_temperature,
            "forecast": f.peak_disc_temperature if f is not None and f.settled else None,
            "sump_high": oil,
            "start_blocked": self._block_margin(est, rise),
        }
        out: list[Change] = []
        for name, alarm in self.alarms.items():
            out += alarm.update(est.time, values[name], wall)
        self.blocked = self.alarms["start_blocked"].active
        return out

    def _block_margin(self, est, rise: float | None) -> float | None:
        """How far a next start would go past the limit [K] (the discs' temperature now
        plus the last start's rise, against high-high, or the restart limit); None while
        a start is under way."""
        if est.state == "slipping":
            return None
        a = self.limits
        margin = -math.inf
        if rise is not None and math.isfinite(rise):
            margin = est.disc_temperature + rise - a.high_high
        if a.restart is not None:
            margin = max(margin, est.disc_temperature - a.restart)
        return margin if math.isfinite(margin) else -1e9

    def get(self, name: str) -> Alarm:
        if name not in self.alarms:
            raise AlarmError(f"{self.drive}: no alarm {name!r}; known: {', '.join(self.alarms)}")
        return self.alarms[name]


class Flood:
    """Alarms annunciated per 10 minutes across the site (ISA-18.2: more than 10 is a
    flood). Only the times within the window are kept: those older are dropped as new
    ones come, whether or not anyone asks for the count (a service without the
    dashboard), so that the list holds at most the alarms of 10 minutes."""

    def __init__(self) -> None:
        self.times: deque[float] = deque()

    def add(self, wall: float) -> None:
        self.times.append(wall)
        self._drop(wall)

    def _drop(self, wall: float) -> None:
        while self.times and self.times[0] <= wall - FLOOD_WINDOW:
            self.times.popleft()

    def count(self, wall: float) -> int:
        self._drop(wall)
        return len(self.times)

    def flooding(self, wall: float) -> bool:
        return self.count(wall) > FLOOD_COUNT
