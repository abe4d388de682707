"""Setpoints from a ROS cell: joint trajectories, point-to-point moves, command streams, and
the arbitration between them and the configured cycle (no rclpy; the node converts messages).

Every motion maps a time ``t`` [s] to ``(position, velocity, acceleration)``, each a numpy
array over the machine's axes, exactly (closed form), like the profiles of
:mod:`feed_axis_sim.control.profiles`.

* :class:`HermiteTrajectory`: piecewise Hermite interpolation through timed knots. Cubic when
  the knots carry positions and velocities, quintic when they also carry accelerations;
  knots with positions only get velocities estimated so that the curve is C1 and does not
  overshoot between knots (monotone slopes, Fritsch-Carlson), zero at the last knot.
* :class:`LinearMove`: a straight move in axis space at a path feed, rest to rest, with the
  path coordinate from :func:`feed_axis_sim.control.profiles.make_move` (jerk-limited or
  trapezoid), preceded by a braking ramp when it starts from a moving setpoint.
* :class:`StopRamp`: decelerate every axis to standstill at a constant deceleration.
* :class:`CommandFollower`: latest commanded position, velocity feed-forward from successive
  commands over their stamps.

Which of them drives the setpoint stream is :class:`feed_axis_sim.control.setpoint_mux.SetpointMux`.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np
import numpy.typing as npt

from feed_axis_sim.control.profiles import make_move
from feed_axis_sim.typing import FloatArray

__all__ = ["TrajectoryError", "MoveLimits", "Motion", "HermiteTrajectory", "Hold", "StopRamp", "LinearMove",
           "Chain", "GoalMove", "CommandFollower", "estimate_velocities", "plan_trajectory",
           "joint_index", "check_move_target", "validate_move_goal"]

Triple = tuple[FloatArray, FloatArray, FloatArray]
"""``(position [m], velocity [m/s], acceleration [m/s^2])``, each of shape (m,) over the axes."""


class Motion(Protocol):
    """A setpoint motion: ``sample(t)`` over the axes, ``duration`` [s], the ``final`` position (m,) [m]."""

    duration: float
    final: FloatArray

    def sample(self, t: float) -> Triple:
        """The setpoint ``t`` [s] after the motion's start."""
        ...


class TrajectoryError(ValueError):
    """Input refused (the message says why)."""


@dataclass(frozen=True)
class MoveLimits:
    """What a planned move may use, per axis of the machine (travel) and on the path."""

    travel_min: tuple[float, ...]
    travel_max: tuple[float, ...]
    v_max: float            # [m/s] the largest feed (a faster goal is refused)
    a_max: float            # [m/s^2] path acceleration, and the braking ramp
    j_max: float            # [m/s^3] path jerk (jerk_limited)
    profile: str = "jerk_limited"     # jerk_limited | trapezoid


def joint_index(names: Sequence[str], joint_names: Sequence[str], axis_names: Sequence[str] = ()) -> list[int]:
    """Axis indices of ``names`` (joint names, or the machine's axis names); refuses unknown
    and repeated names."""
    idx = []
    for n in names:
        if n in joint_names:
            i = list(joint_names).index(n)
        elif n in axis_names:
            i = list(axis_names).index(n)
        else:
            raise TrajectoryError(f"unknown joint '{n}' (this machine has {', '.join(joint_names)})")
        if i in idx:
            raise TrajectoryError(f"joint '{n}' given twice")
        idx.append(i)
    if not idx:
        raise TrajectoryError("no joint names")
    return idx


def check_move_target(target: npt.ArrayLike, feed: float, lim: MoveLimits) -> FloatArray:
    """``target`` (m,) [m] as an array when a move to it at path ``feed`` [m/s] can run within
    ``lim``, else TrajectoryError naming why: a non-finite target or feed, a feed that is not
    positive or above ``lim.v_max``, a target outside the travel."""
    x: FloatArray = np.asarray(target, float)
    if not np.all(np.isfinite(x)):
        raise TrajectoryError(f"non-finite target {x.tolist()}")
    if not math.isfinite(feed) or feed <= 0:
        raise TrajectoryError(f"the feed must be finite and > 0 m/s, got {feed!r}")
    if feed > lim.v_max:
        raise TrajectoryError(f"feed {feed:g} m/s is above the axis limit {lim.v_max:g} m/s (limits.v_max)")
    for i, xi in enumerate(x):
        lo, hi = lim.travel_min[i], lim.travel_max[i]
        if not lo <= xi <= hi:
            raise TrajectoryError(f"target {xi:g} m of axis {i} is outside the travel {lo:g} .. {hi:g} m")
    return x


def validate_move_goal(axis_names: Sequence[str], targets: Sequence[float], feed: float,
                       joint_names: Sequence[str], axes: Sequence[str], current: npt.ArrayLike,
                       lim: MoveLimits, *, running: bool, stopped: bool, in_alarm: bool
                       ) -> tuple[list[int], FloatArray]:
    """Can a move_axes goal run now? (its axis indices, the full target (m,) [m]: the axes it
    does not name keep ``current``), else TrajectoryError with the reason, in the order a
    goal is refused: the run not started, the drive in alarm, a stopped run, unknown or
    repeated axes, a target count that does not match, a non-finite target or feed, a feed
    not positive or above ``lim.v_max``, a target outside the travel.

    Parameters
    ----------
    axis_names, targets, feed
        The goal: joint or axis names, their targets [m], the path feed [m/s].
    joint_names, axes
        The machine's joint names (``ros.joint_names``) and axis names, index by index.
    current : (m,) array
        [m] The current setpoint.
    lim : MoveLimits
        Travel and path limits.
    running, stopped, in_alarm
        The run has started; it is stopped (run_control STOP); the drive is in alarm.
    """
    if not running:
        raise TrajectoryError("the run has not started")
    if in_alarm:
        raise TrajectoryError("the drive is in alarm (see /diagnostics): run_control RESET first")
    if stopped:
        raise TrajectoryError("the run is stopped (send START first)")
    idx = joint_index(list(axis_names), joint_names, axes)
    if len(targets) != len(idx):
        raise TrajectoryError(f"{len(targets)} targets for {len(idx)} axes")
    target = np.array(current, float)
    target[idx] = np.asarray(list(targets), float)
    return idx, check_move_target(target, float(feed), lim)


# --- Hermite interpolation --------------------------------------------------------------------

def estimate_velocities(times: FloatArray, positions: FloatArray, v_start: FloatArray | None = None) -> FloatArray:
    """Knot velocities for position-only knots: monotone (no overshoot between knots),
    ``v_start`` at the first knot (0 if None), 0 at the last.

    Parameters
    ----------
    times : (n,) array
        Knot times [s], strictly increasing.
    positions : (n, m) array
        Knot positions [m] of the m axes.
    v_start : (m,) array, optional
        Velocity [m/s] at the first knot.

    Returns
    -------
    (n, m) array
        Knot velocities [m/s].
    """
    n, m = positions.shape
    v = np.zeros((n, m))
    if n < 2:
        return v
    h = np.diff(times)
    d = np.diff(positions, axis=0) / h[:, None]
    for k in range(1, n - 1):
        h0, h1 = h[k - 1], h[k]
        w1, w2 = 2 * h1 + h0, h1 + 2 * h0
        for i in range(m):
            a, b = d[k - 1, i], d[k, i]
            if a * b > 0:
                v[k, i] = (w1 + w2) / (w1 / a + w2 / b)     # weighted harmonic mean
    if v_start is not None:
        v[0] = v_start
    return v


class HermiteTrajectory:
    """Hermite interpolation through knots ``times`` (n,), ``positions`` (n, m), ``velocities``
    (n, m), optional ``accelerations`` (n, m): cubic without, quintic with. Before the first
    knot the first position holds, after the last the last (velocity and acceleration 0)."""

    def __init__(self, times: npt.ArrayLike, positions: npt.ArrayLike, velocities: npt.ArrayLike,
                 accelerations: npt.ArrayLike | None = None) -> None:
        self.t: FloatArray = np.asarray(times, dtype=float)
        self.p: FloatArray = np.atleast_2d(np.asarray(positions, dtype=float))
        self.v: FloatArray = np.atleast_2d(np.asarray(velocities, dtype=float))
        self.a: FloatArray | None = None if accelerations is None else np.atleast_2d(np.asarray(accelerations, dtype=float))
        if self.t.ndim != 1 or len(self.t) < 1 or self.p.shape[0] != len(self.t) or self.v.shape != self.p.shape \
                or (self.a is not None and self.a.shape != self.p.shape):
            raise TrajectoryError("knot arrays do not match")
        if not (np.all(np.isfinite(self.t)) and np.all(np.isfinite(self.p)) and np.all(np.isfinite(self.v))
                and (self.a is None or np.all(np.isfinite(self.a)))):
            raise TrajectoryError("non-finite knot value")
        if np.any(np.diff(self.t) <= 0):
            raise TrajectoryError("knot times must increase strictly")
        self.start, self.end = float(self.t[0]), float(self.t[-1])
        self.duration = self.end - self.start
        self.final = self.p[-1].copy()

    def sample(self, t: float) -> Triple:
        """The setpoint at ``t`` [s] (the knots' clock)."""
        m = self.p.shape[1]
        if t <= self.start:
            return self.p[0].copy(), (self.v[0].copy() if t == self.start else np.zeros(m)), np.zeros(m)
        if t >= self.end:
            return self.final.copy(), np.zeros(m), np.zeros(m)
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        h = self.t[k + 1] - self.t[k]
        s = (t - self.t[k]) / h
        p0, p1, v0, v1 = self.p[k], self.p[k + 1], self.v[k] * h, self.v[k + 1] * h
        if self.a is None:
            h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
            d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
            e00, e10, e01, e11 = 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2
            x = h00 * p0 + h10 * v0 + h01 * p1 + h11 * v1
            dx = d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1
            ddx = e00 * p0 + e10 * v0 + e01 * p1 + e11 * v1
            return x, dx / h, ddx / h**2
        a0, a1 = self.a[k] * h * h, self.a[k + 1] * h * h
        s2, s3, s4, s5 = s * s, s**3, s**4, s**5
        H = [1 - 10 * s3 + 15 * s4 - 6 * s5, s - 6 * s3 + 8 * s4 - 3 * s5, 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5,
             0.5 * s3 - s4 + 0.5 * s5, -4 * s3 + 7 * s4 - 3 * s5, 10 * s3 - 15 * s4 + 6 * s5]
        D = [-30 * s2 + 60 * s3 - 30 * s4, 1 - 18 * s2 + 32 * s3 - 15 * s4, s - 4.5 * s2 + 6 * s3 - 2.5 * s4,
             1.5 * s2 - 4 * s3 + 2.5 * s4, -12 * s2 + 28 * s3 - 15 * s4, 30 * s2 - 60 * s3 + 30 * s4]
        E = [-60 * s + 180 * s2 - 120 * s3, -36 * s + 96 * s2 - 60 * s3, 1 - 9 * s + 18 * s2 - 10 * s3,
             3 * s - 12 * s2 + 10 * s3, -24 * s + 84 * s2 - 60 * s3, 60 * s - 180 * s2 + 120 * s3]
        c = (p0, v0, a0, a1, v1, p1)
        zero = np.zeros(m)      # 0.0 + y == y: the same sums as from the integer 0
        x = sum((Hi * ci for Hi, ci in zip(H, c)), zero)
        dx = sum((Di * ci for Di, ci in zip(D, c)), zero)
        ddx = sum((Ei * ci for Ei, ci in zip(E, c)), zero)
        return x, dx / h, ddx / h**2


def plan_trajectory(t_now: float, start: Triple, point_times: Sequence[float], positions: npt.ArrayLike,
                    velocities: npt.ArrayLike | None, accelerations: npt.ArrayLike | None) -> HermiteTrajectory:
    """The trajectory that takes over at ``t_now`` from the setpoint ``start`` (x, v, a over all
    axes): a knot at ``t_now`` on the current setpoint, then the points (times on the same
    clock as ``t_now``) that still lie ahead. A point exactly at ``t_now`` replaces the start
    knot. Refused: no points, non-increasing times, non-finite values, a trajectory that
    ends before ``t_now``, accelerations without velocities.

    Parameters
    ----------
    t_now : float
        Time of the take-over [s].
    start : Triple
        The current setpoint, each of shape (m,).
    point_times : (n,) sequence
        Times of the points [s], on the clock of ``t_now``.
    positions, velocities, accelerations : (n, m) arrays
        Positions [m], velocities [m/s] (None: estimated), accelerations [m/s^2] (None: cubic).

    Raises
    ------
    TrajectoryError
        Refused, the message says why.
    """
    T = np.asarray(point_times, dtype=float)
    P = np.atleast_2d(np.asarray(positions, dtype=float))
    if len(T) == 0:
        raise TrajectoryError("the trajectory has no points")
    if not np.all(np.isfinite(T)) or not np.all(np.isfinite(P)):
        raise TrajectoryError("non-finite time or position")
    if np.any(np.diff(T) <= 0):
        raise TrajectoryError("time_from_start must increase strictly from point to point")
    if accelerations is not None and velocities is None:
        raise TrajectoryError("accelerations given without velocities")
    for name, arr in (("velocity", velocities), ("acceleration", accelerations)):
        if arr is not None and not np.all(np.isfinite(np.asarray(arr, dtype=float))):
            raise TrajectoryError(f"non-finite {name}")
    if T[-1] < t_now:
        raise TrajectoryError(f"the trajectory ended {t_now - T[-1]:.3f} s before it was received")
    keep = T >= t_now
    T, P = T[keep], P[keep]
    V = None if velocities is None else np.atleast_2d(np.asarray(velocities, dtype=float))[keep]
    A = None if accelerations is None else np.atleast_2d(np.asarray(accelerations, dtype=float))[keep]
    x0, v0, a0 = (np.asarray(s, dtype=float) for s in start)
    if T[0] > t_now:
        T = np.concatenate([[t_now], T])
        P = np.vstack([x0, P])
        if V is not None:
            V = np.vstack([v0, V])
        if A is not None:
            A = np.vstack([a0, A])
    if V is None:
        V = estimate_velocities(T, P, v0 if T[0] == t_now and np.allclose(P[0], x0) else None)
    return HermiteTrajectory(T, P, V, A)


# --- moves ------------------------------------------------------------------------------------

class Hold:
    """Stand still at ``x``."""

    def __init__(self, x: npt.ArrayLike) -> None:
        self.final: FloatArray = np.array(x, dtype=float)
        self.duration = 0.0

    def sample(self, t: float) -> Triple:
        """``x`` at rest, at any ``t`` [s]."""
        z = np.zeros_like(self.final)
        return self.final.copy(), z, z.copy()


class StopRamp:
    """Each axis from (x0, v0) to standstill at deceleration ``decel``, then holds."""

    def __init__(self, x0: npt.ArrayLike, v0: npt.ArrayLike, decel: float) -> None:
        self.x0: FloatArray = np.array(x0, float)
        self.v0: FloatArray = np.array(v0, float)
        self.dec = float(decel)
        self.t_stop: FloatArray = np.abs(self.v0) / self.dec
        self.duration = float(self.t_stop.max()) if self.t_stop.size else 0.0
        self.final: FloatArray = self.x0 + 0.5 * self.v0 * self.t_stop

    def sample(self, t: float) -> Triple:
        """The setpoint ``t`` [s] after the ramp's start (a standstill after ``duration``)."""
        tt = np.minimum(max(t, 0.0), self.t_stop)
        sg = np.sign(self.v0)
        x = self.x0 + self.v0 * tt - 0.5 * sg * self.dec * tt * tt
        moving = max(t, 0.0) < self.t_stop
        v = np.where(moving, self.v0 - sg * self.dec * tt, 0.0)
        a = np.where(moving, -sg * self.dec, 0.0)
        return x, v, a


class Chain:
    """Motions one after the other (each starts where the previous ended)."""

    def __init__(self, parts: Sequence[Motion]) -> None:
        self.parts: list[Motion] = [p for p in parts if p.duration > 0] or list(parts[-1:])
        self.starts: list[float] = np.cumsum([0.0] + [p.duration for p in self.parts[:-1]]).tolist()
        self.duration = float(sum(p.duration for p in self.parts))
        self.final: FloatArray = self.parts[-1].final

    def sample(self, t: float) -> Triple:
        """The setpoint ``t`` [s] after the first part's start."""
        i = max(0, bisect.bisect_right(self.starts, t) - 1)
        return self.parts[i].sample(t - self.starts[i])


class GoalMove(Chain):
    """A move goal: the braking ramp from the current setpoint, then the straight move."""

    def __init__(self, ramp: StopRamp, linear: LinearMove) -> None:
        super().__init__([ramp, linear])
        self.linear = linear
        self.ramp_s = ramp.duration     # [s] the straight move starts this long after the goal

    def progress(self, t: float) -> float:
        """Fraction of the path done, 0..1, ``t`` [s] after the goal's start."""
        return self.linear.progress(t - self.ramp_s)


class LinearMove:
    """Rest-to-rest straight move from ``start`` to ``target`` at path feed ``feed``:
    x(t) = start + u s(t), u the unit direction, s from the profile over the path length."""

    def __init__(self, start: npt.ArrayLike, target: npt.ArrayLike, feed: float, lim: MoveLimits) -> None:
        self.start: FloatArray = np.array(start, float)
        self.final: FloatArray = np.array(target, float)
        d = self.final - self.start
        self.length = float(np.linalg.norm(d))
        self.u: FloatArray = d / self.length if self.length > 0 else np.zeros_like(d)
        self.feed = feed
        profile = lim.profile if lim.profile in ("jerk_limited", "trapezoid") else "jerk_limited"
        self.move = make_move(profile, self.length, _PathLimits(feed, lim.a_max, lim.j_max))
        self.duration = self.move.duration if self.length > 0 else 0.0

    def progress(self, t: float) -> float:
        """Fraction of the path done, 0..1, ``t`` [s] after the start."""
        if self.length == 0 or t >= self.duration:
            return 1.0
        return min(1.0, max(0.0, self.move.sample(t)[0] / self.length))

    def sample(self, t: float) -> Triple:
        """The setpoint ``t`` [s] after the start."""
        if self.length == 0:
            z = np.zeros_like(self.start)
            return self.start.copy(), z, z.copy()
        s, v, a = self.move.sample(t)
        return self.start + self.u * s, self.u * v, self.u * a


@dataclass(frozen=True)
class _PathLimits:       # the path's bounds, for make_move
    v_max: float
    a_max: float
    j_max: float


# --- command stream ---------------------------------------------------------------------------

class CommandFollower:
    """Position setpoints from a command stream (ros2_control's TopicBasedSystem): the latest
    position holds; the velocity feed-forward is the difference of the last two commands over
    their stamps (0 without stamps, or when the stream has been silent for ``stale`` times
    its last interval, at least 50 ms)."""

    def __init__(self, x0: npt.ArrayLike) -> None:
        self.final: FloatArray = np.array(x0, float)
        self.vel: FloatArray = np.zeros_like(self.final)
        self.duration = math.inf
        self._stamp: float | None = None
        self._dt = 0.0
        self._t_recv = -math.inf
        self.stale = 3.0

    def command(self, x: npt.ArrayLike, stamp: float | None, t_recv: float) -> None:
        """Take the commanded position ``x`` (m,) [m], stamped ``stamp`` [s] (None: unstamped),
        received at ``t_recv`` [s]."""
        xc: FloatArray = np.array(x, float)
        if stamp and self._stamp and stamp > self._stamp:
            self._dt = stamp - self._stamp
            self.vel = (xc - self.final) / self._dt
        else:
            self.vel = np.zeros_like(xc)
        self.final, self._stamp, self._t_recv = xc, stamp or None, t_recv

    def sample(self, t: float) -> Triple:
        """The latest command with its feed-forward velocity at ``t`` [s] (acceleration 0)."""
        fresh = t - self._t_recv <= max(self.stale * self._dt, 0.05)
        v = self.vel.copy() if fresh else np.zeros_like(self.final)
        return self.final.copy(), v, np.zeros_like(self.final)
