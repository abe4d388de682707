"""What stands between the setpoint stream and the drive, as on a CNC: soft limits and
contour (following-error) monitoring.

Setpoint policy (every event is counted and reported, and the plant never sees NaN):

==========================================  ==============================================
input                                       policy
==========================================  ==============================================
non-finite position/velocity/acceleration   reject: hold the last valid position, v = a = 0
target outside the travel limits            clamp to the limit, v = a = 0
velocity beyond the axis's v_max            clamp the velocity to v_max
step faster than the axis's v_max           ramp: move toward it at v_max
==========================================  ==============================================

Following-error monitoring: when |x_ref - x_meas| exceeds ``following_error_limit``, or the
measured position leaves the travel by more than ``overtravel`` (the software limit
switch), the alarm latches and the axis brakes to standstill on a ramp of
``brake_deceleration`` from its measured speed, then holds (the drive stays in position
control, as a CNC's "stop on alarm"). A reset acknowledges it once the axis stands: the
CNC's reset with actual-value takeover, the setpoint taken where the axis stopped.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping, Protocol, TypeVar

from feed_axis_sim.params import ParameterError, build, spec

__all__ = ["LimitsParams", "SetpointGuard", "GuardedSetpoint", "FollowingErrorMonitor", "extrapolate",
           "DRIVE_FOLLOWING", "DRIVE_BRAKING", "DRIVE_HALTED"]

DRIVE_FOLLOWING, DRIVE_BRAKING, DRIVE_HALTED = 0, 1, 2


class KinematicRecord(Protocol):
    """A frozen dataclass record with per-axis ``position`` [m], ``velocity`` [m/s] and
    ``acceleration`` [m/s^2] (a :class:`feed_axis_sim.basics.records.SetpointSample`)."""

    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]

    @property
    def position(self) -> tuple[float, ...]:
        """Per-axis position [m]."""

    @property
    def velocity(self) -> tuple[float, ...]:
        """Per-axis velocity [m/s]."""

    @property
    def acceleration(self) -> tuple[float, ...]:
        """Per-axis acceleration [m/s^2]."""


Rec = TypeVar("Rec", bound=KinematicRecord)


def extrapolate(sp: Rec, tau: float, stop: bool = False) -> Rec:
    """The setpoint ``tau`` [s] after ``sp``, continuing the motion it describes:
    x + v tau + a tau^2 / 2, v + a tau. What a drive's setpoint interpolator does over missed
    fieldbus cycles, so that a late setpoint stream does not show as following error.

    Parameters
    ----------
    sp : KinematicRecord
        The last setpoint, per axis (m,) tuples.
    tau : float
        How far to continue [s].
    stop : bool
        At rest there (v = a = 0).

    Returns
    -------
    Rec
        A copy of ``sp`` with ``position`` (and ``velocity``, or v = a = 0 with ``stop``) replaced.
    """
    x = tuple(p + v * tau + 0.5 * a * tau * tau for p, v, a in zip(sp.position, sp.velocity, sp.acceleration))
    if stop:
        zero = tuple(0.0 for _ in x)
        return dataclasses.replace(sp, position=x, velocity=zero, acceleration=zero)
    v = tuple(v + a * tau for v, a in zip(sp.velocity, sp.acceleration))
    return dataclasses.replace(sp, position=x, velocity=v)


@dataclass(frozen=True, kw_only=True)
class LimitsParams:
    """Soft limits and contour monitoring of one axis (the ``limits`` section)."""

    travel_min: float = spec(unit="m", doc="lower software limit")
    travel_max: float = spec(unit="m", doc="upper software limit")
    v_max: float = spec(unit="m/s", positive=True, runtime=True, doc="maximum axis speed")
    following_error_limit: float = spec(unit="m", positive=True, runtime=True,
                                        doc="contour monitoring: alarm beyond this following error")
    overtravel: float = spec(0.002, unit="m", min=0.0, doc="software limit switch beyond the travel")
    brake_deceleration: float = spec(unit="m/s^2", positive=True, runtime=True,
                                     doc="braking ramp after an alarm")

    def __post_init__(self) -> None:
        if not self.travel_min < self.travel_max:
            raise ParameterError("limits.travel_max", f"travel limits reversed or empty: travel_min "
                                 f"{self.travel_min:g} m must be below travel_max {self.travel_max:g} m")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "LimitsParams":
        """The limits of the ``limits`` section (nested mapping); :class:`ParameterError` when invalid."""
        params: LimitsParams = build(cls, mapping, "limits.")
        return params


@dataclass(frozen=True)
class GuardedSetpoint:
    """The setpoint the drive gets: x [m], v [m/s], a [m/s^2], and what the guard did."""

    x: float
    v: float
    a: float
    event: str          # "" when the setpoint passed unchanged


class SetpointGuard:
    """Applies the setpoint policy of the module docstring, per control tick."""

    def __init__(self, limits: LimitsParams, T: float, x0: float) -> None:
        self.limits, self.T = limits, T
        self.x_last = min(max(x0, limits.travel_min), limits.travel_max)
        self.events: dict[str, int] = {}

    def _count(self, event: str) -> None:
        self.events[event] = self.events.get(event, 0) + 1

    def take_over(self, x: float) -> None:
        """Actual-value takeover: the guarded setpoint continues from ``x`` (where the axis
        stands), not from where the stream was when the alarm stopped following it."""
        self.x_last = min(max(x, self.limits.travel_min), self.limits.travel_max)

    def filter(self, x: float, v: float, a: float, ticks: int = 1) -> GuardedSetpoint:
        """The setpoint of this tick, ``ticks`` control periods after the last one filtered
        (more than 1 where realtime skipped states: the step allowed grows with the time)."""
        lim = self.limits
        event = ""
        if not (math.isfinite(x) and math.isfinite(v) and math.isfinite(a)):
            event = "setpoint not finite: rejected, last valid position held"
            x, v, a = self.x_last, 0.0, 0.0
        elif x < lim.travel_min or x > lim.travel_max:
            event = "setpoint outside the travel: clamped to the limit"
            x, v, a = min(max(x, lim.travel_min), lim.travel_max), 0.0, 0.0
        elif abs(v) > lim.v_max:
            # the feed-forward velocity of a wild sample would saturate the drive
            event = "setpoint speed beyond the axis speed: clamped to v_max"
            v = math.copysign(lim.v_max, v)
        step = x - self.x_last
        max_step = lim.v_max * self.T * ticks
        if abs(step) > max_step * (1.0 + 1e-9):
            event = event or "setpoint step beyond the axis speed: ramped at v_max"
            x = self.x_last + math.copysign(max_step, step)
            v, a = math.copysign(lim.v_max, step), 0.0
        if event:
            self._count(event)
        self.x_last = x
        return GuardedSetpoint(x, v, a, event)


class FollowingErrorMonitor:
    """Contour monitoring with a latched alarm and a braking ramp (see module docstring)."""

    def __init__(self, limits: LimitsParams, T: float) -> None:
        self.limits, self.T = limits, T
        self.state = DRIVE_FOLLOWING
        self.alarm = ""
        self._x = self._v = 0.0

    def check(self, x_ref: float, x_meas: float, v_meas: float) -> None:
        """Latch the alarm when the following error ``x_ref - x_meas`` [m] or the measured position
        ``x_meas`` [m] is out of bounds; the braking ramp starts from ``v_meas`` [m/s]."""
        if self.state != DRIVE_FOLLOWING:
            return
        lim = self.limits
        fe = x_ref - x_meas
        if abs(fe) > lim.following_error_limit:
            self.alarm = (f"following error {fe * 1e3:.3f} mm exceeds the limit "
                          f"{lim.following_error_limit * 1e3:.3f} mm: axis braked to standstill")
        elif x_meas < lim.travel_min - lim.overtravel or x_meas > lim.travel_max + lim.overtravel:
            self.alarm = (f"position {x_meas:.4f} m beyond the software limit switch "
                          f"[{lim.travel_min - lim.overtravel:.4f}, {lim.travel_max + lim.overtravel:.4f}] m: "
                          "axis braked to standstill")
        if self.alarm:
            self.state = DRIVE_BRAKING
            self._x, self._v = x_meas, v_meas

    def reset(self) -> str:
        """Acknowledge the alarm: following again. Refused (the reason returned) while the
        axis is still braking; '' when done (or when there was no alarm)."""
        if self.state == DRIVE_BRAKING:
            return "the axis is still braking"
        self.state, self.alarm = DRIVE_FOLLOWING, ""
        return ""

    def braking_setpoint(self) -> tuple[float, float, float]:
        """The next point of the braking ramp (x, v, a) from the speed at the alarm."""
        d = self.limits.brake_deceleration * self.T
        if abs(self._v) <= d:
            self._v = 0.0
            self.state = DRIVE_HALTED
            return self._x, 0.0, 0.0
        a = -math.copysign(self.limits.brake_deceleration, self._v)
        self._v += a * self.T
        self._x += self._v * self.T
        return self._x, self._v, a
