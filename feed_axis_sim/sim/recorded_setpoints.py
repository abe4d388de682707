"""Setpoints replayed from a recorded bag instead of the machine's own generator (``--setpoints-from``)."""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, TypeVar

import numpy as np

from feed_axis_sim.basics.records import SetpointSample
from feed_axis_sim.sim.stages import stamp_ns
from feed_axis_sim.basics.timebase import seconds, to_ns

__all__ = ["RecordedSetpointStage", "own_or_recorded", "recorded_stage", "run_duration"]

Stage = TypeVar("Stage")
Triple = tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]


class RecordedSetpointStage:
    """Setpoints taken from a recorded bag instead of the generator (``--setpoints-from``).

    A bag with a setpoint stream of this machine's type: sample j is its j-th setpoint (by
    seq), with its recorded stamp and values, so replaying the setpoints of a lockstep run
    into a new lockstep run reproduces that run. A bag with a ``trajectory_msgs/JointTrajectory``
    instead (e.g. another machine's or a cell's recording): its first trajectory, joints
    mapped to the axes by ``ros.joint_names``, interpolated at the setpoint rate (cubic
    Hermite through the points' positions and velocities, velocity 0 where none is given).
    """

    def __init__(self, bag: str, record_cls: type, rate_hz: int, joint_names: tuple[str, ...]) -> None:
        from feed_axis_sim.bag.errors import BagError
        from feed_axis_sim.bag.reader import iter_messages, topic_types
        from feed_axis_sim.bag.record_fields import message_to_record
        types = topic_types(bag)
        self.rate_hz = rate_hz
        self.samples: list[Any] = []
        self.trajectory: _JointTrajectoryProfile | None = None
        sp_topics = [t for t in types if t.rsplit("/", 1)[-1] == "setpoint"]
        traj_topics = [t for t, ty in types.items() if ty == "trajectory_msgs/msg/JointTrajectory"]
        if sp_topics:
            self.samples = [message_to_record(msg, record_cls) for _, _, msg in iter_messages(bag, sp_topics[:1])]
            self.samples.sort(key=lambda r: r.seq)
        elif traj_topics and record_cls is SetpointSample:
            msg = next(iter_messages(bag, traj_topics[:1]))[2]
            self.trajectory = _JointTrajectoryProfile(msg, joint_names)
        if not self.samples and self.trajectory is None:
            raise BagError(f"bag '{bag}' holds no setpoint stream of this machine's type and no JointTrajectory")

    @property
    def duration(self) -> float:
        """[s] The replayed setpoints' length: the trajectory's last point, or the samples at the setpoint rate."""
        if self.trajectory is not None:
            return self.trajectory.duration
        return len(self.samples) / self.rate_hz

    def sample(self, j: int) -> Any:
        """Setpoint sample j: a record of the machine's setpoint type."""
        if self.trajectory is not None:
            ns = stamp_ns(j, self.rate_hz)
            x, v, a = self.trajectory.sample(seconds(ns))
            return SetpointSample(ns, j, self.trajectory.axes, x, v, a)
        # past the recording's end the last setpoint is held (the axis stays where it was sent)
        last = self.samples[min(j, len(self.samples) - 1)]
        if j < len(self.samples):
            return last
        return dataclasses.replace(last, stamp_ns=stamp_ns(j, self.rate_hz), seq=j)


class _JointTrajectoryProfile:
    """A JointTrajectory as position/velocity/acceleration functions of time (per axis)."""

    def __init__(self, msg: Any, joint_names: tuple[str, ...]) -> None:
        from scipy.interpolate import CubicHermiteSpline
        from feed_axis_sim.bag.errors import BagError
        names = list(msg.joint_names)
        missing = [j for j in joint_names if j not in names]
        if missing:
            raise BagError(f"the JointTrajectory has no joint {missing[0]!r} (ros.joint_names: {list(joint_names)})")
        cols = [names.index(j) for j in joint_names]
        t = np.array([seconds(to_ns(p.time_from_start.sec, p.time_from_start.nanosec)) for p in msg.points])
        X = np.array([[p.positions[c] for c in cols] for p in msg.points], dtype=float)
        V = np.array([[p.velocities[c] if len(p.velocities) else 0.0 for c in cols] for p in msg.points], dtype=float)
        if len(t) < 2 or np.any(np.diff(t) <= 0) or not (np.all(np.isfinite(X)) and np.all(np.isfinite(V))):
            raise BagError("the JointTrajectory needs two or more finite points at increasing times")
        self.axes = tuple(joint_names)
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self.x, self.spline = X, CubicHermiteSpline(t, X, V, axis=0)
        self.duration = self.t1

    def sample(self, t: float) -> Triple:
        """Position [m], velocity [m/s] and acceleration [m/s²] per axis at time t [s] (held past the ends)."""
        tc = min(max(t, self.t0), self.t1)
        x = self.spline(tc)
        if t != tc:
            return tuple(x.tolist()), (0.0,) * len(self.axes), (0.0,) * len(self.axes)
        return tuple(x.tolist()), tuple(self.spline(tc, 1).tolist()), tuple(self.spline(tc, 2).tolist())



def recorded_stage(machine: Any) -> RecordedSetpointStage:
    """The setpoints of the bag the run replays (``cfg.setpoints_from``), for ``machine``'s setpoint type."""
    return RecordedSetpointStage(machine.cfg.setpoints_from, machine.setpoint_type[1],
                                 machine.cfg.rates.setpoint_hz, machine.cfg.ros.joint_names)


def own_or_recorded(machine: Any, own: Callable[[], Stage]) -> Stage | RecordedSetpointStage:
    """The machine's own setpoint stage, or the recorded one when the run replays a bag."""
    if machine.cfg.setpoints_from:
        return recorded_stage(machine)
    return own()



def run_duration(machine: Any, own: float) -> float:
    """[s] The run's length: ``cfg.duration`` when set (> 0; math.inf for a run with no end,
    ``duration`` < 0), else that of the bag the run replays, else ``own`` (the machine's own
    setpoints' length)."""
    cfg = machine.cfg
    if cfg.duration < 0:
        return math.inf
    if cfg.duration > 0:
        return float(cfg.duration)
    if cfg.setpoints_from:
        return recorded_stage(machine).duration
    return own
