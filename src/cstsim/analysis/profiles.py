"""Start profiles: the ring-speed reference of a CST start as a time table.

The ring-speed PI of the thesis (Ch. 5) follows a reference that falls from the free
ring speed (belt at rest, motor at speed) to zero. With the motor at constant speed the
belt speed rises as the ring speed falls (Eq. 3.1), so a profile is written here as the
fraction of the belt's full speed reached, ``b(t)``, from 0 to 1:

    omega_ring,ref(t) = omega_ring,free * (1 - b(t))

from ``controller.ramp_start`` on. The shapes:

* ``linear``: b rises at a constant rate over ``controller.ramp_time`` T;
* ``s-curve``: b = (1 - cos(pi u)) / 2, u = (t - t_start) / T: no jump of acceleration
  at either end (these two, with the pre-tension, are the C core's own ramp,
  ``controller.ramp_shape``, which this module asks the core for);
* ``spline``: a monotone cubic (PCHIP) through K knots at equal spacing of u, whose
  heights follow from K + 1 positive increments (so that b can only rise).

A pre-tension phase may come first: b rises linearly to ``pretension_speed`` over
``pretension_time`` (the belt creeps and takes up its slack), then the main ramp takes
it from there to 1 over T."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import ENUMS, ring_speed_reference
from ..errors import ParameterError

SHAPES = ("linear", "s-curve", "spline")
TABLE_POINTS = 201  # points of the main ramp's table (the core interpolates linearly)


@dataclass(frozen=True)
class Profile:
    """A start's ring-speed reference: shape, timing and pre-tension."""

    shape: str = "linear"
    ramp_start: float = 0.0  # s: when the controller takes over
    ramp_time: float = 60.0  # s: the main ramp, T
    pretension_speed: float = 0.0  # fraction of the belt's full speed held
    pretension_time: float = 0.0  # s
    increments: tuple[float, ...] = ()  # spline: K + 1 positive increments

    def __post_init__(self) -> None:
        problems = []
        if self.shape not in SHAPES:
            problems.append(f"profile.shape must be one of {', '.join(SHAPES)}")
        if not (np.isfinite(self.ramp_time) and self.ramp_time > 0):
            problems.append(f"the ramp time must be > 0 s (got {self.ramp_time:g})")
        if not 0 <= self.pretension_speed < 1:
            problems.append("profile.pretension_speed must be in [0, 1) of the full speed")
        if not self.pretension_time >= 0:
            problems.append("profile.pretension_time must be >= 0 s")
        if self.pretension_speed > 0 and self.pretension_time <= 0:
            problems.append("a pre-tension speed needs a pre-tension time > 0 s")
        if self.shape == "spline" and (
            len(self.increments) < 2 or not all(d > 0 for d in self.increments)
        ):
            problems.append("a spline profile needs K + 1 >= 2 positive increments")
        if problems:
            raise ParameterError(problems)

    @property
    def needs_table(self) -> bool:
        """Whether the core's own ramp (controller.ramp_shape, pretension_speed and
        pretension_time) cannot draw it: a spline."""
        return self.shape == "spline"

    @property
    def end(self) -> float:
        """When the reference reaches zero (the belt's full speed). [s]"""
        return self.ramp_start + self.pretension_time + self.ramp_time

    def belt_fraction(self, t) -> np.ndarray:
        """b(t): the fraction of the belt's full speed the reference asks for; the core's
        own ramp for the linear and S-curve shapes."""
        t = np.asarray(t, dtype=float)
        p, tp = self.pretension_speed, self.pretension_time
        if not self.needs_table:
            code = ENUMS["controller.ramp_shape"][self.shape]
            w = ring_speed_reference(t, 1.0, self.ramp_start, self.ramp_time, p, tp, code)
            return (1.0 - w).reshape(t.shape)
        b = np.zeros_like(t)
        if tp > 0:
            pre = (t > self.ramp_start) & (t <= self.ramp_start + tp)
            b[pre] = p * (t[pre] - self.ramp_start) / tp
        t1 = self.ramp_start + tp
        u = np.clip((t - t1) / self.ramp_time, 0.0, 1.0)
        main = t > t1
        b[main] = p + (1.0 - p) * self._shape(u[main])
        return b

    def _shape(self, u: np.ndarray) -> np.ndarray:
        """The spline's main ramp, b from 0 to 1 as u runs from 0 to 1."""
        from scipy.interpolate import PchipInterpolator

        d = np.asarray(self.increments, dtype=float)
        heights = np.concatenate(([0.0], np.cumsum(d) / d.sum()))
        knots = np.linspace(0.0, 1.0, len(heights))
        return np.clip(PchipInterpolator(knots, heights)(u), 0.0, 1.0)

    def table(self, ring_free: float) -> tuple[np.ndarray, np.ndarray]:
        """(time, ring-speed reference) for the core's input table."""
        t1 = self.ramp_start + self.pretension_time
        parts = [np.array([self.ramp_start])]
        if self.pretension_time > 0:
            parts.append(np.array([t1]))
        parts.append(t1 + np.linspace(0.0, self.ramp_time, TABLE_POINTS)[1:])
        t = np.concatenate(parts)
        return t, ring_free * (1.0 - self.belt_fraction(t))
