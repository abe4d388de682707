"""Setpoint profiles: point-to-point moves and cycles of moves with dwells.

Every move maps the time since its start to ``(position, velocity, acceleration)`` relative
to its start point, exactly (closed form, no integration), so a setpoint stream sampled at
any rate is the same function of time in the batch run and in the node.

* :class:`Trapezoid`: trapezoidal velocity (bounded v, a).
* :class:`JerkLimited`: the trapezoid convolved with a moving average of width T_j = a/j:
  x_j(t) = (X(t) - X(t - T_j)) / T_j with X the antiderivative of the trapezoid position,
  which bounds the jerk by j and keeps distance, v_max and a_max.
* :class:`CubicStep`: the third-order polynomial step s = D (3τ² - 2τ³), τ = t/T, zero
  velocity at both ends, T from v_max and a_max.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, Mapping, Protocol

from feed_axis_sim.params import ParameterError, build, spec

__all__ = ["Move", "MoveBounds", "Trapezoid", "JerkLimited", "CubicStep", "Cycle", "CycleParams", "make_move"]

Sample = tuple[float, float, float]


class Move(Protocol):
    """A move over a signed ``distance`` [m] that takes ``duration`` [s]."""

    distance: float
    duration: float

    def sample(self, t: float) -> Sample:
        """``(x [m], v [m/s], a [m/s^2])`` at ``t`` [s] after the start, relative to the start point."""
        ...


class MoveBounds(Protocol):
    """The bounds :func:`make_move` reads: a :class:`CycleParams`, or a path's own bounds."""

    @property
    def v_max(self) -> float:
        """Speed bound [m/s]."""

    @property
    def a_max(self) -> float:
        """Acceleration bound [m/s^2]."""

    @property
    def j_max(self) -> float:
        """Jerk bound [m/s^3]."""


class Trapezoid:
    """Trapezoidal velocity profile over a signed distance D [m] with |v| <= v_max, |a| <= a_max."""

    def __init__(self, distance: float, v_max: float, a_max: float) -> None:
        self.distance = distance
        D = abs(distance)
        self._sgn = 1.0 if distance >= 0 else -1.0
        self.a = a_max
        if D * a_max < v_max * v_max:          # triangular: v_max never reached
            self.v = math.sqrt(D * a_max)
        else:
            self.v = v_max
        self.t_a = self.v / a_max if D > 0 else 0.0
        self.t_c = (D - self.v * self.t_a) / self.v if D > 0 else 0.0
        self.duration = 2 * self.t_a + self.t_c
        self._D = D
        # antiderivative constants at the phase boundaries
        ta, tc, v, a = self.t_a, self.t_c, self.v, a_max
        self._X1 = a * ta**3 / 6.0
        x1 = 0.5 * a * ta**2
        self._X2 = self._X1 + x1 * tc + 0.5 * v * tc**2
        self._x2 = x1 + v * tc
        self._X3 = self._X2 + self._x2 * ta + 0.5 * v * ta**2 - a * ta**3 / 6.0

    def sample(self, t: float) -> Sample:
        """``(x [m], v [m/s], a [m/s^2])`` at ``t`` [s] after the start, relative to the start point."""
        ta, tc, v, a, s = self.t_a, self.t_c, self.v, self.a, self._sgn
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t < ta:
            return s * 0.5 * a * t * t, s * a * t, s * a
        if t < ta + tc:
            return s * (0.5 * a * ta * ta + v * (t - ta)), s * v, 0.0
        if t < self.duration:
            r = t - ta - tc
            return s * (self._x2 + v * r - 0.5 * a * r * r), s * (v - a * r), -s * a
        return self.distance, 0.0, 0.0

    def antiderivative(self, t: float) -> float:
        """X(t) = ∫0^t x(s) ds (signed), with x = D beyond the end."""
        ta, tc, v, a, s = self.t_a, self.t_c, self.v, self.a, self._sgn
        if t <= 0.0:
            return 0.0
        if t < ta:
            return s * a * t**3 / 6.0
        if t < ta + tc:
            r = t - ta
            return s * (self._X1 + 0.5 * a * ta * ta * r + 0.5 * v * r * r)
        if t < self.duration:
            r = t - ta - tc
            return s * (self._X2 + self._x2 * r + 0.5 * v * r * r - a * r**3 / 6.0)
        return s * (self._X3 + self._D * (t - self.duration))


class JerkLimited:
    """Jerk-limited (S-curve) move: :class:`Trapezoid` smoothed over T_j = a_max / j_max."""

    def __init__(self, distance: float, v_max: float, a_max: float, j_max: float) -> None:
        self.distance = distance
        self._trap = Trapezoid(distance, v_max, a_max)
        self.T_j = a_max / j_max
        self.duration = self._trap.duration + self.T_j

    def sample(self, t: float) -> Sample:
        """``(x [m], v [m/s], a [m/s^2])`` at ``t`` [s] after the start, relative to the start point."""
        tr, Tj = self._trap, self.T_j
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= self.duration:
            return self.distance, 0.0, 0.0
        x = (tr.antiderivative(t) - tr.antiderivative(t - Tj)) / Tj
        v = (tr.sample(t)[0] - tr.sample(t - Tj)[0]) / Tj
        a = (tr.sample(t)[1] - tr.sample(t - Tj)[1]) / Tj
        return x, v, a


class CubicStep:
    """Third-order polynomial step s(τ) = D (3τ² - 2τ³), τ = t / T."""

    def __init__(self, distance: float, v_max: float, a_max: float) -> None:
        self.distance = distance
        D = abs(distance)
        # peak velocity 1.5 D/T, peak acceleration 6 D/T²
        self.duration = max(1.5 * D / v_max, math.sqrt(6.0 * D / a_max)) if D > 0 else 0.0

    def sample(self, t: float) -> Sample:
        """``(x [m], v [m/s], a [m/s^2])`` at ``t`` [s] after the start, relative to the start point."""
        T, D = self.duration, self.distance
        if t <= 0.0 or T == 0.0:
            return 0.0, 0.0, 0.0
        if t >= T:
            return D, 0.0, 0.0
        tau = t / T
        return (D * (3 * tau**2 - 2 * tau**3), D * (6 * tau - 6 * tau**2) / T,
                D * (6 - 12 * tau) / T**2)


@dataclass(frozen=True, kw_only=True)
class CycleParams:
    """A cycle: start, dwell, then to each waypoint in turn with a dwell after each."""

    profile: str = spec("jerk_limited", choices=("trapezoid", "jerk_limited", "cubic"),
                        doc="move shape")
    start: float = spec(0.0, unit="m", doc="start position")
    waypoints: tuple[float, ...] = spec((), unit="m", doc="targets in order")
    v_max: float = spec(unit="m/s", positive=True, doc="feed (rapid traverse)")
    a_max: float = spec(unit="m/s^2", positive=True, doc="acceleration limit")
    j_max: float = spec(1.0e3, unit="m/s^3", positive=True, doc="jerk limit (jerk_limited)")
    initial_dwell: float = spec(0.0, unit="s", min=0.0, doc="standstill before the first move")
    dwell: float = spec(0.0, unit="s", min=0.0, doc="standstill after each move")
    repeat: int = spec(1, min=1, doc="how often the waypoint list is run")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], prefix: str = "setpoint.") -> "CycleParams":
        """The cycle of the ``setpoint`` section (nested mapping); :class:`ParameterError` when invalid."""
        params: CycleParams = build(cls, mapping, prefix)
        return params


def make_move(profile: str, distance: float, p: MoveBounds) -> Move:
    """The move of shape ``profile`` over the signed ``distance`` [m] within the bounds ``p``.

    Parameters
    ----------
    profile : {"trapezoid", "jerk_limited", "cubic"}
    distance : float
        Signed distance [m].
    p : MoveBounds
        ``v_max`` [m/s], ``a_max`` [m/s^2], ``j_max`` [m/s^3] (read by "jerk_limited" only).

    Raises
    ------
    ParameterError
        An unknown ``profile``.
    """
    if profile == "trapezoid":
        return Trapezoid(distance, p.v_max, p.a_max)
    if profile == "jerk_limited":
        return JerkLimited(distance, p.v_max, p.a_max, p.j_max)
    if profile == "cubic":
        return CubicStep(distance, p.v_max, p.a_max)
    raise ParameterError("setpoint.profile", f"unknown profile '{profile}'")


class Cycle:
    """Piecewise setpoint function of time built from :class:`CycleParams`."""

    def __init__(self, p: CycleParams) -> None:
        self.params = p
        self._starts: list[float] = []     # move start times
        self._moves: list[Move] = []
        self._origins: list[float] = []
        t, x = p.initial_dwell, p.start
        for _ in range(p.repeat):
            for target in p.waypoints:
                m = make_move(p.profile, target - x, p)
                self._starts.append(t)
                self._moves.append(m)
                self._origins.append(x)
                t += m.duration + p.dwell
                x = target
        self.duration = t
        self.end = x

    def sample(self, t: float) -> Sample:
        """``(x [m], v [m/s], a [m/s^2])`` at the cycle time ``t`` [s] (absolute position)."""
        i = bisect.bisect_right(self._starts, t) - 1
        if i < 0:
            return self.params.start, 0.0, 0.0
        xr, v, a = self._moves[i].sample(t - self._starts[i])
        return self._origins[i] + xr, v, a

    def moves(self) -> list[tuple[float, float, float, float]]:
        """``(t_start [s], duration [s], from [m], to [m])`` of each move, in order."""
        return [(s, m.duration, o, o + m.distance)
                for s, m, o in zip(self._starts, self._moves, self._origins)]
