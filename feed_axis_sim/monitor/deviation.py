"""TCP deviation: actual tool point vs nominal from the setpoints, with running peak and RMS.

The deviation ``actual - nominal`` splits into a following part (where the drives' own
feedback puts the tool, minus the nominal) and a structural part (elastic deformation
between that feedback and the tool). Used by the schedule and by the monitor node alike.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

from feed_axis_sim.params import build, spec

__all__ = ["MonitorParams", "DeviationMonitor", "DeviationReading", "PLAUSIBLE_M", "Vec3"]

#: a point or displacement in machine X, Y, Z [m]
Vec3 = tuple[float, float, float]

#: no feed axis travels a kilometre: a nominal beyond this is a wild setpoint, not a position
#: (and its square would overflow the running RMS)
PLAUSIBLE_M = 1.0e3


@dataclass(frozen=True, kw_only=True)
class MonitorParams:
    """The ``monitor.*`` section of a machine's parameter file."""

    tolerance: float = spec(50.0e-6, unit="m", positive=True, runtime=True,
                            doc="tolerance tunnel half-width per direction")
    in_position: float = spec(10.0e-6, unit="m", positive=True,
                              doc="in-position window of a move's end (a CNC's exact-stop window): the band "
                                  "`analyze` counts a move settled in; move_axes' position_tolerance")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> MonitorParams:
        """The monitor parameters from the nested mapping under ``monitor.``, validated."""
        out: MonitorParams = build(cls, mapping, "monitor.")
        return out


@dataclass(frozen=True)
class DeviationReading:
    """One monitor update; its fields are those of the TcpDeviation message (less header, seq)."""

    nominal: Vec3           # [m]
    actual: Vec3            # [m]
    deviation: Vec3         # actual - nominal [m]
    following_part: Vec3    # [m]
    structural_part: Vec3   # deviation - following part [m]
    peak: Vec3              # max |deviation| since the reset, per direction [m]
    rms: Vec3               # RMS of the deviation since the reset, per direction [m]
    tolerance: float        # tunnel half-width per direction [m]
    breach: bool            # |deviation| > tolerance in some direction


def _vec3(a: Iterable[float]) -> Vec3:
    x, y, z = (float(v) for v in a)
    return (x, y, z)


def _usable(a: Vec3) -> bool:
    return all(math.isfinite(v) and abs(v) <= PLAUSIBLE_M for v in a)


class DeviationMonitor:
    """Running statistics of the TCP deviation in X, Y, Z.

    Peak and RMS run over every update since :meth:`reset`, held updates included (they
    repeat the last usable deviation); ``held`` counts the updates whose inputs were not usable.
    """

    def __init__(self, params: MonitorParams) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Start the statistics afresh: peaks, RMS sums, the last usable deviation and ``held``."""
        self._peak = [0.0, 0.0, 0.0]
        self._sumsq = [0.0, 0.0, 0.0]
        self._n = 0
        self._last: tuple[Vec3, Vec3, Vec3] | None = None
        self.held = 0           # updates whose inputs were not usable

    def update(self, nominal: Iterable[float], actual: Iterable[float],
               following_part: Iterable[float]) -> DeviationReading:
        """One update from the nominal and actual TCP and the following part, each (3,) [m].

        The structural part is deviation - following part. An input that is not finite or
        beyond ``PLAUSIBLE_M`` (a wild setpoint or state) holds the last usable inputs (none
        yet: zero deviation at the actual position, or the origin), as the setpoint guard
        holds the axis: peak and RMS are never poisoned."""
        inputs = (_vec3(nominal), _vec3(actual), _vec3(following_part))
        if all(_usable(a) for a in inputs):
            self._last = inputs
        else:
            self.held += 1
            if self._last is None:
                act = inputs[1] if _usable(inputs[1]) else (0.0, 0.0, 0.0)
                self._last = (act, act, (0.0, 0.0, 0.0))
            inputs = self._last
        nom, act, fol = inputs
        dev = (act[0] - nom[0], act[1] - nom[1], act[2] - nom[2])
        struct = (dev[0] - fol[0], dev[1] - fol[1], dev[2] - fol[2])
        self._n += 1
        for i in range(3):
            self._peak[i] = max(self._peak[i], abs(dev[i]))
            self._sumsq[i] += dev[i] * dev[i]
        tol = self.params.tolerance
        n = self._n
        return DeviationReading(
            nominal=nom, actual=act, deviation=dev, following_part=fol, structural_part=struct,
            peak=_vec3(self._peak), rms=_vec3(math.sqrt(s / n) for s in self._sumsq),
            tolerance=tol, breach=any(abs(d) > tol for d in dev))
