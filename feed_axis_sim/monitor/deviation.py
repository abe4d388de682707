"""TCP deviation: actual tool point vs nominal from the setpoints, with running peak and RMS.

The deviation ``actual - nominal`` splits into a following part (where the drives' own
feedback puts the tool, minus the nominal) and a structural part (elastic deformation
between that feedback and the tool). Used by the schedule and by the monitor node alike.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


from feed_axis_sim.params import build, spec

__all__ = ["MonitorParams", "DeviationMonitor", "DeviationReading", "PLAUSIBLE_M"]

#: no feed axis travels a kilometre: a nominal beyond this is a wild setpoint, not a position
#: (and its square would overflow the running RMS)
PLAUSIBLE_M = 1.0e3


@dataclass(frozen=True, kw_only=True)
class MonitorParams:
    tolerance: float = spec(50.0e-6, unit="m", positive=True, runtime=True,
                            doc="tolerance tunnel half-width per direction")

    @classmethod
    def from_mapping(cls, mapping: dict) -> "MonitorParams":
        return build(cls, mapping, "monitor.")


@dataclass(frozen=True)
class DeviationReading:
    """One monitor update; its fields are those of the TcpDeviation message (less header, seq)."""

    nominal: tuple[float, float, float]
    actual: tuple[float, float, float]
    deviation: tuple[float, float, float]
    following_part: tuple[float, float, float]
    structural_part: tuple[float, float, float]
    peak: tuple[float, float, float]
    rms: tuple[float, float, float]
    tolerance: float
    breach: bool


class DeviationMonitor:
    """Running statistics of the TCP deviation in X, Y, Z."""

    def __init__(self, params: MonitorParams) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        self._peak = [0.0, 0.0, 0.0]
        self._sumsq = [0.0, 0.0, 0.0]
        self._n = 0
        self._last: tuple | None = None
        self.held = 0           # updates whose inputs were not usable

    def update(self, nominal, actual, following_part) -> DeviationReading:
        """All arguments are 3-sequences [m]; structural part = deviation - following part.

        An input that is not finite or beyond ``PLAUSIBLE_M`` (a wild setpoint or state)
        holds the last usable inputs (none yet: zero deviation at the actual position, or
        the origin), as the setpoint guard holds the axis: peak and RMS are never poisoned."""
        inputs = tuple(tuple(float(v) for v in a) for a in (nominal, actual, following_part))
        if all(math.isfinite(v) and abs(v) <= PLAUSIBLE_M for a in inputs for v in a):
            self._last = inputs
        else:
            self.held += 1
            if self._last is None:
                act = inputs[1] if all(math.isfinite(v) and abs(v) <= PLAUSIBLE_M for v in inputs[1]) \
                    else (0.0, 0.0, 0.0)
                self._last = (act, act, (0.0, 0.0, 0.0))
            inputs = self._last
        nominal, actual, following_part = inputs
        dev = tuple(float(a) - float(n) for a, n in zip(actual, nominal))
        fol = tuple(float(f) for f in following_part)
        struct = tuple(d - f for d, f in zip(dev, fol))
        self._n += 1
        for i in range(3):
            self._peak[i] = max(self._peak[i], abs(dev[i]))
            self._sumsq[i] += dev[i] * dev[i]
        tol = self.params.tolerance
        return DeviationReading(
            nominal=tuple(float(v) for v in nominal), actual=tuple(float(v) for v in actual),
            deviation=dev, following_part=fol, structural_part=struct,
            peak=tuple(self._peak), rms=tuple(math.sqrt(s / self._n) for s in self._sumsq),
            tolerance=tol, breach=any(abs(d) > tol for d in dev))
