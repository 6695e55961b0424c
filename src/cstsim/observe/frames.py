"""Frames from readings: the samples of single signals, as a PLC link delivers them,
put together into one frame per time for the estimator.

A reading is one signal's value at one source time, with its status. The rules:

* **Bad is never used.** A Bad reading counts as arrived (its frame need not wait for
  it) but its value is dropped; the frame holds the signal's last Good value, for at
  most ``max_hold`` seconds, and says so in its notes (the estimate is Uncertain). A
  required signal with nothing usable drops the frame, and that is reported.
* **Uncertain** readings are used, with a note.
* **Out of order**: frames are emitted in time order. A frame waits until every signal
  has arrived for its time, or until a frame ``max_delay`` seconds newer has begun
  (then what is missing is held, with a note); a complete frame waits until one
  ``reorder_window`` seconds newer has begun (0 by default: at once). A reading older
  than a newer one is counted as reordered and used if its frame is still open.
* **Late**: a reading for a time already emitted is counted and dropped (the model
  cannot go back); the last frame's readings sent again (the first notification of a
  new subscription) are counted as repeated, quietly.
* **Frozen**: a signal whose value has not changed at all for ``frozen_after`` seconds
  is used, with a note: a live sensor has noise; a frozen one is a stuck input card or
  a PLC holding its last value.
* **Stale**: the service calls :meth:`FrameAssembler.expire` with the current time, so
  that a link that stops delivering still closes its open frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .estimator import Sample

GOOD, UNCERTAIN, BAD = "good", "uncertain", "bad"


@dataclass(frozen=True)
class Reading:
    signal: str
    value: float  # SI (temperatures in degC)
    time: float  # s, the source time
    status: str = GOOD  # good, uncertain or bad
    status_text: str = ""  # the link's own word for it (an OPC UA status code name)


@dataclass
class Event:
    time: float
    kind: str  # late, bad, recovered, dropped, frozen, unfrozen, reordered
    signal: str
    message: str


@dataclass
class _Held:
    value: float
    time: float  # source time of the value
    changed: float  # source time the value last changed


@dataclass
class Counters:
    readings: int = 0
    frames: int = 0
    late: int = 0
    repeated: int = 0
    reordered: int = 0
    bad: int = 0
    uncertain: int = 0
    held: int = 0
    dropped_frames: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class FrameAssembler:
    signals: tuple[str, ...]  # every signal of the drive
    required: tuple[str, ...]  # signals without which a frame is of no use
    max_delay: float = 2.0  # s a frame waits for its missing signals
    max_hold: float = 5.0  # s a signal's last Good value may stand in for it
    frozen_after: float = 30.0  # s without any change: frozen
    # s a complete frame waits for older ones that may still come (0: emitted at once,
    # and a whole frame that comes after a newer one is late)
    reorder_window: float = 0.0
    counters: Counters = field(default_factory=Counters)
    events: list[Event] = field(default_factory=list)  # taken and cleared by the service
    last_emitted: float = -math.inf
    _open: dict[float, dict[str, Reading]] = field(default_factory=dict)
    _good: dict[str, _Held] = field(default_factory=dict)
    _bad: dict[str, Reading] = field(default_factory=dict)
    _frozen: set[str] = field(default_factory=set)
    _last_frame: dict[str, tuple[float]] = field(default_factory=dict)  # signal -> (its time,)

    def add(self, r: Reading) -> list[Sample]:
        """Take one reading; the frames it completes, oldest first."""
        c = self.counters
        c.readings += 1
        if r.signal not in self.signals:
            return []
        if r.time == self.last_emitted and r.time in self._last_frame.get(r.signal, ()):
            c.repeated += 1  # the current value sent again (a new subscription's first)
            return []
        if r.time <= self.last_emitted:
            c.late += 1
            self._event(
                r.time,
                "late",
                r.signal,
                f"{r.signal}: a sample for t = {r.time:.3f} "
                "s came after that time was processed: dropped",
            )
            return []
        if self._open and r.time < max(self._open):
            c.reordered += 1
        if r.status == BAD:
            c.bad += 1
            if r.signal not in self._bad:
                self._event(
                    r.time,
                    "bad",
                    r.signal,
                    f"{r.signal}: Bad status ({r.status_text or 'bad'}): its values are not used",
                )
            self._bad[r.signal] = r
        elif r.signal in self._bad:
            del self._bad[r.signal]
            self._event(r.time, "recovered", r.signal, f"{r.signal}: Good again")
        self._open.setdefault(r.time, {})[r.signal] = r
        return self._ready()

    def expire(self, now: float) -> list[Sample]:
        """Close the frames older than ``now - max_delay`` (the link went quiet)."""
        out = []
        for t in sorted(self._open):
            if t > now - self.max_delay:
                break
            out += self._emit(t)
        return out

    def _ready(self) -> list[Sample]:
        out = []
        while self._open:
            t = min(self._open)
            complete = len(self._open[t]) == len(self.signals)
            waited = max(self._open) - t
            if waited < (self.reorder_window if complete else self.max_delay):
                break
            out += self._emit(t)
        return out

    def _emit(self, t: float) -> list[Sample]:
        got = self._open.pop(t)
        self.last_emitted = t
        self._last_frame = {name: (t,) for name in got}
        values: dict[str, float] = {}
        notes: list[str] = []
        missing: list[str] = []
        for name in self.signals:
            r = got.get(name)
            if r is not None and r.status != BAD:
                self._take(name, r, notes)
                values[name] = r.value
                continue
            held = self._good.get(name)
            if held is not None and t - held.time <= self.max_hold:
                self.counters.held += 1
                why = f"Bad status ({r.status_text or 'bad'})" if r is not None else "no sample"
                notes.append(f"{name}: {why}: its value of t = {held.time:.3f} s is held")
                values[name] = held.value
            elif name in self.required:
                missing.append(name)
            else:
                notes.append(f"{name}: no sample, none Good within {self.max_hold:g} s: left out")
        if missing:
            self.counters.dropped_frames += 1
            self._event(
                t,
                "dropped",
                ",".join(missing),
                f"no usable {', '.join(missing)} "
                f"for t = {t:.3f} s (none Good within {self.max_hold:g} s): frame dropped",
            )
            return []
        self.counters.frames += 1
        return [Sample(t, values, notes)]

    def _take(self, name: str, r: Reading, notes: list[str]) -> None:
        if r.status == UNCERTAIN:
            self.counters.uncertain += 1
            notes.append(f"{name}: Uncertain status ({r.status_text or 'uncertain'})")
        held = self._good.get(name)
        if held is None or r.value != held.value:
            self._good[name] = _Held(r.value, r.time, r.time)
            if name in self._frozen:
                self._frozen.discard(name)
                self._event(r.time, "unfrozen", name, f"{name}: changing again")
            return
        held.time = r.time
        if r.time - held.changed >= self.frozen_after:
            notes.append(
                f"{name}: frozen at {r.value:.6g} since t = {held.changed:.3f} s (a stuck input?)"
            )
            if name not in self._frozen:
                self._frozen.add(name)
                self._event(
                    r.time,
                    "frozen",
                    name,
                    f"{name}: unchanged for {r.time - held.changed:.0f} s: frozen?",
                )

    def _event(self, t: float, kind: str, signal: str, message: str) -> None:
        self.events.append(Event(t, kind, signal, message))
        del self.events[:-1000]  # bounded, if nobody takes them
