"""The setpoint generator's ROS cell interfaces (realtime): the ``move_axes`` action
(feed_axis_sim/action/MoveAxes), ``joint_trajectory`` (trajectory_msgs/JointTrajectory), a
ros2_control command stream (sensor_msgs/JointState on ``command_topic``, default
``joint_commands``, as topic_based_ros2_control's TopicBasedSystem publishes) and the
``run_control`` service (feed_axis_sim/srv/RunControl). The motion and the arbitration
between inputs live in :mod:`feed_axis_sim.control.trajectory`; this module converts messages.

Joint names (``ros.joint_names``) map index by index onto the machine's axes; a message may
name a subset of the joints (the others keep their current setpoint) in any order.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
from feed_axis_sim.action import MoveAxes
from feed_axis_sim.msg import DriveCommand, TcpDeviation
from feed_axis_sim.srv import RunControl
from rclpy.action.server import ActionServer, CancelResponse, GoalResponse
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from feed_axis_sim.control.setpoint_mux import SetpointMux
from feed_axis_sim.control.trajectory import (MoveLimits, TrajectoryError, joint_index, plan_trajectory,
                                              validate_move_goal)
from feed_axis_sim.basics.records import SetpointSample, StatusSample
from feed_axis_sim.sim.machine import CycleSetpoints, Machine, TravelLimited
from feed_axis_sim.sim.runtime.alarm import drive_state_of
from feed_axis_sim.typing import FloatArray
from feed_axis_sim.basics.timebase import period_ns, seconds, stamp_of, to_ns

#: the streams the cell watches: best effort, latest values
LATEST = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)

#: node-level parameters of the cell interfaces (not part of a machine's parameter file)
CELL_PARAMETERS = {"command_topic": "joint_commands", "position_tolerance": 10.0e-6,
                   "settle_timeout": 3.0, "feedback_hz": 20.0}

__all__ = ["CELL_PARAMETERS", "CellInterfaces", "machine_limits", "joint_index", "trajectory_arrays",
           "command_positions", "to_seconds"]


def _positive_length(value: Any) -> str | None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    return None if ok else f"must be a finite length > 0 [m], got {value!r}"


def to_seconds(stamp_or_duration: Any) -> float:
    """[s] A builtin_interfaces Time or Duration."""
    return seconds(to_ns(stamp_or_duration.sec, stamp_or_duration.nanosec))


def machine_limits(machine: Machine, n_axes: int) -> MoveLimits:
    """Travel and path limits for moves: the machine's own (:class:`TravelLimited`), else (the
    stepper stage) within +-inf at 0.3 m/s."""
    if isinstance(machine, TravelLimited):
        return machine.move_limits(n_axes)
    return MoveLimits((-math.inf,) * n_axes, (math.inf,) * n_axes, 0.3, 2.0, 50.0, "jerk_limited")


def trajectory_arrays(msg: Any, joint_names: Sequence[str], current: FloatArray
                      ) -> tuple[FloatArray, FloatArray, FloatArray | None, FloatArray | None]:
    """(times from start [s], positions (n, m), velocities or None, accelerations or None) of a
    trajectory_msgs/JointTrajectory over all m axes; axes it does not name hold ``current``
    (velocity and acceleration 0)."""
    idx = joint_index(list(msg.joint_names), joint_names)
    k, m = len(idx), len(current)
    pts = list(msg.points)
    if not pts:
        raise TrajectoryError("the trajectory has no points")
    has_v = len(pts[0].velocities) > 0
    has_a = len(pts[0].accelerations) > 0
    T, P = np.empty(len(pts)), np.tile(np.asarray(current, float), (len(pts), 1))
    V = np.zeros((len(pts), m)) if has_v else None
    A = np.zeros((len(pts), m)) if has_a else None
    for n, p in enumerate(pts):
        if len(p.positions) != k:
            raise TrajectoryError(f"point {n} has {len(p.positions)} positions for {k} joints")
        if (len(p.velocities) > 0) != has_v or (has_v and len(p.velocities) != k):
            raise TrajectoryError(f"point {n}: velocities must be given for every joint of every point or none")
        if (len(p.accelerations) > 0) != has_a or (has_a and len(p.accelerations) != k):
            raise TrajectoryError(f"point {n}: accelerations must be given for every joint of every point or none")
        T[n] = to_seconds(p.time_from_start)
        P[n, idx] = np.asarray(p.positions, float)
        if V is not None:
            V[n, idx] = np.asarray(p.velocities, float)
        if A is not None:
            A[n, idx] = np.asarray(p.accelerations, float)
    return T, P, V, A


def command_positions(msg: Any, joint_names: Sequence[str], current: FloatArray) -> FloatArray:
    """Positions of a sensor_msgs/JointState command over all axes (unnamed ones keep ``current``)."""
    idx = joint_index(list(msg.name), joint_names)
    if len(msg.position) != len(idx):
        raise TrajectoryError(f"{len(msg.position)} positions for {len(idx)} joints")
    x = np.array(current, float)
    pos = np.asarray(msg.position, float)
    if not np.all(np.isfinite(pos)):
        raise TrajectoryError("non-finite command position")
    x[idx] = pos
    return x


@dataclass
class _Goal:
    """A move_axes goal while it runs: rclpy's goal handle, the future its execute awaits,
    its start [s of the generator's clock], axes, target [m] and the peaks so far [m]."""

    handle: Any
    future: Future[tuple[str, Any]]
    t0: float
    idx: list[int]
    target: FloatArray
    t_arrived: float | None = None
    peak_tcp: FloatArray = field(default_factory=lambda: np.zeros(3))
    peak_fe: FloatArray | None = None


class CellInterfaces:
    """The cell inputs of a realtime setpoint generator ``node`` (a SetpointGenerator): it asks
    :meth:`sample` for every setpoint and calls :meth:`start` when its run starts."""

    def __init__(self, node: Any) -> None:
        self.node, self.MoveAxes = node, MoveAxes
        self.hz = node.rates.setpoint_hz
        self.period_ns = period_ns(self.hz)
        s0 = node.stage.sample(0)
        self.axes = tuple(s0.axis_names)
        self.joint_names = tuple(node.cfg.ros.joint_names)
        if len(self.joint_names) != len(self.axes):
            node.get_logger().warning(f"ros.joint_names {self.joint_names} do not match the axes {self.axes}")
        self.tolerance = float(node.suite["position_tolerance"])
        self.settle_timeout = float(node.suite["settle_timeout"])
        lim = machine_limits(node.machine, len(self.axes))
        moves = node.stage.cycle.moves() if isinstance(node.stage, CycleSetpoints) else None
        self.mux = SetpointMux(self._cycle_at, np.array(s0.position), lim, moves, np.array(s0.position))
        self.goal: _Goal | None = None
        self.state: tuple[int, FloatArray] | None = None      # latest (stamp_ns, axis_position)
        self.fe = np.zeros(len(self.axes))
        self.drive_state = 0                          # 0 following, 1 alarm (the controller's run_status)
        self._cmd_sub: Any = None                     # the command stream, while a goal runs
        self.n_trajectories = self.n_commands = self.n_goals = 0
        self.refused = 0
        node.create_subscription(JointTrajectory, "joint_trajectory", self.on_trajectory, 10)
        node.create_subscription(JointState, str(node.suite["command_topic"]), self.on_command, 10)
        node.create_service(RunControl, "run_control", self.on_run_control)
        self.action = ActionServer(node, MoveAxes, "move_axes", self.execute,
                                   goal_callback=self.on_goal,
                                   cancel_callback=lambda _g: CancelResponse.ACCEPT)
        node.enable_runtime_node_parameter("position_tolerance", _positive_length, self.set_tolerance)

    # --- the stream ---------------------------------------------------------------------------
    def _cycle_at(self, tc: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        s = self.node.stage.sample(max(0, int(round(tc * self.hz))))
        return np.array(s.position), np.array(s.velocity), np.array(s.acceleration)

    def sample(self, j: int) -> SetpointSample:
        mux = self.mux
        if mux.source == "cycle" and mux.cycle_offset == 0.0:
            sp: SetpointSample = self.node.stage.sample(j)      # the configured cycle, untouched
            mux.last = (np.array(sp.position), np.array(sp.velocity), np.array(sp.acceleration))
        else:
            x, v, a = mux.sample(j / self.hz)
            sp = SetpointSample(j * self.period_ns, j, self.axes, tuple(float(e) for e in x),
                                tuple(float(e) for e in v), tuple(float(e) for e in a))
        return sp

    def start(self) -> None:
        """The run has started (every peer has matched): feedback timer and the inputs a goal
        watches, all best effort, latest values: joint_states (at rates.joint_states_hz) for
        the axes' positions, tcp_deviation for the goal's TCP peaks. Subscribing only now keeps
        them out of the start-up handshake, in which the monitor waits for its own subscribers
        (the recorder). The controller's command stream, for the following error it works on,
        is watched only while a goal runs (:meth:`watch_commands`)."""
        node = self.node
        node.create_subscription(JointState, "joint_states", self.on_joint_states, LATEST)
        node.create_subscription(TcpDeviation, "tcp_deviation", self.on_tcp, LATEST)
        node.create_timer(1.0 / float(node.suite["feedback_hz"]), self.on_feedback)

    def watch_commands(self, on: bool) -> None:
        """The 1 kHz command stream only during a goal: a reader of the controller's stream
        is one more its publish() must serve, and a dead one (this node killed) can block the
        critical path in Fast DDS's shared-memory transport for up to a second."""
        if on and self._cmd_sub is None:
            self.fe = np.zeros(len(self.axes))
            self._cmd_sub = self.node.create_subscription(DriveCommand, "command", self.on_drive_command, LATEST)
        elif not on and self._cmd_sub is not None:
            self.node.destroy_subscription(self._cmd_sub)
            self._cmd_sub = None

    def on_controller_status(self, message: str) -> None:
        """The controller's run_status on a drive-state change (realtime): an alarm, or its
        acknowledgement after RESET."""
        self.drive_state = drive_state_of(message, self.drive_state)

    # --- inputs --------------------------------------------------------------------------------
    def refuse(self, what: str, why: str, once: bool = False) -> None:
        self.refused += 1
        text = f"{what} refused: {why}"
        self.node.warn_once(text if once else None, text)

    #: why an input is refused while the drive is in alarm (move_axes, joint_trajectory, commands, START)
    IN_ALARM = "the drive is in alarm (see /diagnostics): run_control RESET first"

    def on_trajectory(self, msg: Any) -> None:
        node = self.node
        if not node.running:
            return self.refuse("joint_trajectory", "the run has not started")
        if self.drive_state:
            return self.refuse("joint_trajectory", self.IN_ALARM)
        t_now = node.now()
        try:
            T, P, V, A = trajectory_arrays(msg, self.joint_names, self.mux.last[0])
            stamp = to_seconds(msg.header.stamp)
            ros_now = seconds(node.get_clock().now().nanoseconds)
            origin = t_now - (ros_now - stamp) if stamp > 0 else t_now    # on the generator's clock
            T_abs = T + origin
            if self.mux.stopped:          # waits for START, then timed from START
                build = lambda t, cur: plan_trajectory(t, cur, T + t, P, V, A)  # noqa: E731
            else:
                build = lambda t, cur: plan_trajectory(t, cur, T_abs, P, V, A)  # noqa: E731
            status = self.mux.trajectory(build, t_now)
        except TrajectoryError as err:
            return self.refuse("joint_trajectory", str(err))
        self.n_trajectories += 1
        node.get_logger().info(f"joint_trajectory of {len(T)} points to {P[-1].tolist()} "
                               f"(ends at t = {T_abs[-1]:.3f} s): {status}")

    def on_command(self, msg: Any) -> None:
        node = self.node
        if not node.running:
            return self.refuse("command", "the run has not started", once=True)
        if self.drive_state:
            return self.refuse("command", self.IN_ALARM, once=True)
        try:
            x = command_positions(msg, self.joint_names, self.mux.last[0])
            stamp = to_seconds(msg.header.stamp)
            self.mux.command(x, stamp if stamp > 0 else None, node.now())
        except TrajectoryError as err:
            return self.refuse("command", str(err), once=True)
        self.n_commands += 1

    def on_joint_states(self, msg: Any) -> None:
        if len(msg.position) == len(self.axes):
            self.state = (stamp_of(msg),
                          np.asarray(msg.position, float))

    def on_drive_command(self, msg: Any) -> None:
        # The following error as the controller sees it (position setpoint - feedback at the
        # tick it computes), what a CNC reports: not skewed by how the setpoint and state
        # streams interleave elsewhere. A foreign command of another width is not ours.
        if len(msg.following_error) != len(self.axes):
            return
        self.fe = np.asarray(msg.following_error, float)
        g = self.goal
        if g is not None:
            a = np.abs(self.fe)
            g.peak_fe = a if g.peak_fe is None else np.maximum(g.peak_fe, a)

    def on_tcp(self, msg: Any) -> None:
        g = self.goal
        if g is not None:
            g.peak_tcp = np.maximum(g.peak_tcp, np.abs(np.asarray(msg.deviation, float)))

    def on_run_control(self, request: Any, response: Any) -> Any:
        node = self.node
        if not node.running:
            response.success, response.message = False, "the run has not started"
            return response
        t = node.now()
        kinds: dict[int, tuple[str, Callable[[float], str]]] = {
            0: ("START", self.mux.start), 1: ("STOP", self.mux.stop), 2: ("RESET", self.mux.reset)}
        if request.action not in kinds:
            response.success, response.message = False, f"unknown action {request.action} (START 0, STOP 1, RESET 2)"
            return response
        name, fn = kinds[request.action]
        if name == "START" and self.drive_state:
            # the drive acknowledges its alarm only once the setpoint stands within the
            # contour limit of the axis: a cycle started before would trip it again
            response.success, response.message = False, self.IN_ALARM
            return response
        if name == "RESET" and self.drive_state:
            # a drive alarm: the CNC's reset takes the setpoint over where the axes stand, and
            # the controller acknowledges the alarm once they stand there
            if self.state is None:
                response.success, response.message = False, "drive alarm, but no joint_states yet to take over"
                return response
            actual = self.state[1]
            fn = functools.partial(self.mux.take_over_actual, actual)
        if name in ("STOP", "RESET"):
            self.end_goal(False, f"the move was ended by run_control {name}", brake=False)
        response.success, response.message = True, fn(t)
        if name == "RESET":
            node.publish_status(StatusSample.RUNNING, response.message)     # the controller follows run_status
        node.get_logger().info(f"run_control {name}: {response.message}")
        return response

    def set_tolerance(self, value: float) -> None:
        self.tolerance = float(value)

    # --- the move action -----------------------------------------------------------------------
    def check_goal(self, g: Any) -> tuple[list[int], FloatArray]:
        """The axes and full target of MoveAxes goal ``g`` if it can run now, else
        TrajectoryError with the reason (:func:`~feed_axis_sim.control.trajectory.validate_move_goal`)."""
        return validate_move_goal(list(g.axis_names), list(g.target_position), float(g.feed), self.joint_names,
                                  self.axes, self.mux.last[0], self.mux.lim, running=bool(self.node.running),
                                  stopped=self.mux.stopped, in_alarm=bool(self.drive_state))

    def on_goal(self, goal: Any) -> Any:
        """The goal response: REJECT a goal that cannot run, its reason on the log and
        /diagnostics (a WARN), ACCEPT the others."""
        try:
            self.check_goal(goal)
        except TrajectoryError as err:
            self.refuse("move_axes goal", str(err))
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def execute(self, handle: Any) -> Any:
        node, g = self.node, handle.request
        fut: Future[tuple[str, Any]] = Future()
        try:
            # checked again: the run may have stopped or alarmed since the goal response
            idx, target = self.check_goal(g)
            t = node.now()
            chain = self.mux.move(target, float(g.feed), t)      # raises when refused
        except TrajectoryError as err:
            self.refuse("move_axes goal", str(err))
            handle.abort()
            return self.result(False, f"refused: {err}", None, None)
        self.end_goal(False, "preempted by a new goal", brake=False)
        self.watch_commands(True)
        self.n_goals += 1
        self.goal = _Goal(handle, fut, t, idx, chain.final)
        node.get_logger().info(f"move_axes: {[self.axes[i] for i in idx]} to {target[idx].tolist()} m at "
                               f"{float(g.feed):g} m/s ({chain.duration:.3f} s planned)")
        done = await fut
        assert done is not None         # end_goal sets the result
        status, result = done
        getattr(handle, status)()
        return result

    def result(self, success: bool, message: str, goal: _Goal | None, t: float | None) -> Any:
        """The MoveAxes result of ``goal`` ended at ``t`` [s] (None: refused before it started)."""
        r = self.MoveAxes.Result()
        r.success, r.message = success, message
        if goal is not None and t is not None:
            r.time_s = float(t - goal.t0)
            r.peak_tcp_deviation = goal.peak_tcp.astype(float)
            if self.state is not None:
                r.final_position = [float(self.state[1][i]) for i in goal.idx]
        return r

    def end_goal(self, success: bool, message: str, brake: bool = True, status: str | None = None) -> None:
        g = self.goal
        if g is None:
            return
        self.goal = None
        self.watch_commands(False)
        t = self.node.now()
        if brake:                       # else the caller takes over the stream
            self.mux.end_move(t)
        if g.peak_fe is not None:
            message += f"; peak following error {', '.join(f'{e * 1e6:.1f}' for e in g.peak_fe[g.idx])} um"
        self.node.get_logger().info(f"move_axes: {message}")
        if not g.future.done():
            g.future.set_result((status or ("succeed" if success else "abort"), self.result(success, message, g, t)))

    def on_feedback(self) -> None:
        g = self.goal
        if g is None:
            return
        t = self.node.now()
        if g.handle.is_cancel_requested:
            return self.end_goal(False, "cancelled", status="canceled")
        if self.drive_state:
            return self.end_goal(False, "drive alarm during the move (contour monitoring, see /diagnostics): "
                                 "run_control RESET acknowledges it", brake=False)
        fb = self.MoveAxes.Feedback()
        fb.progress = float(self.mux.move_progress(t))
        fb.following_error = [float(self.fe[i]) for i in g.idx]
        if self.state is not None:
            fb.position = [float(self.state[1][i]) for i in g.idx]
        g.handle.publish_feedback(fb)
        if not self.mux.finished(t) or self.state is None:
            return
        g.t_arrived = g.t_arrived if g.t_arrived is not None else t
        err = np.abs(g.target - self.state[1])
        if np.all(err[g.idx] <= self.tolerance):
            self.end_goal(True, f"arrived in {t - g.t0:.3f} s, within {self.tolerance * 1e6:g} um")
        elif t - g.t_arrived > self.settle_timeout:
            self.end_goal(False, f"the setpoint arrived but the axis did not settle within "
                          f"{self.tolerance * 1e6:g} um in {self.settle_timeout:g} s "
                          f"(error {err.max() * 1e6:.1f} um)")

    def run_ended(self) -> None:
        self.end_goal(False, "the run ended", brake=False)

    def diagnostic_values(self) -> dict[str, Any]:
        m = self.mux
        return {"setpoint_source": m.source, "stopped": m.stopped, "move_active": self.goal is not None,
                "trajectories": self.n_trajectories, "commands": self.n_commands, "goals": self.n_goals,
                "refused_inputs": self.refused, "position_tolerance_m": self.tolerance}
