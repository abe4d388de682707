"""The arbitration of a machine's setpoint stream between the configured cycle and the inputs
of a ROS cell (a trajectory, a MoveAxes goal, a command stream), plus STOP / START / RESET
(no rclpy; the node converts messages). The motions are :mod:`feed_axis_sim.control.trajectory`'s.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import numpy.typing as npt

from feed_axis_sim.control.trajectory import (Chain, CommandFollower, GoalMove, HermiteTrajectory, Hold,
                                              LinearMove, Motion, MoveLimits, StopRamp, Triple, TrajectoryError,
                                              check_move_target)
from feed_axis_sim.typing import FloatArray

__all__ = ["SetpointMux"]


class SetpointMux:
    """Which source drives the setpoint stream, and STOP / START / RESET.

    Sources: the configured ``cycle`` (until something else takes over), a ``trajectory``, a
    ``move`` (an action goal), the ``command`` stream, or ``hold`` (standing still). The most
    recent input wins, except that a running move is not preempted by a trajectory or a
    command (both are refused while it runs); a new move preempts the previous move.
    When a trajectory or a move ends, the setpoint holds its end (it does not jump back to
    the cycle). Every take-over starts from the current setpoint: a trajectory from its
    position and velocity, a move after a braking ramp to standstill.

    STOP: brakes the setpoint to standstill at ``a_max`` and holds (the drive stays in
    position control); inputs received while stopped wait (the latest is kept) and a move
    is refused. START: runs the waiting input, else resumes the cycle where it was
    interrupted: an interrupted cycle move is completed from the held position to its
    target, then the cycle continues. RESET: drops every input, moves back to the cycle's
    start and stops there; START then runs the cycle from its beginning.
    """

    def __init__(self, cycle_fn: Callable[[float], Triple], x0: npt.ArrayLike, lim: MoveLimits,
                 cycle_moves: list[tuple[float, float, float, float]] | None = None,
                 cycle_start: npt.ArrayLike | None = None) -> None:
        self.cycle_fn, self.lim = cycle_fn, lim
        self.cycle_moves = cycle_moves
        self.cycle_start = np.array(x0 if cycle_start is None else cycle_start, float)
        self.source = "cycle"
        self.motion: Motion | None = None     # the active motion (not the cycle)
        self.t0 = 0.0                 # its start time
        self.cycle_offset = 0.0       # cycle time = t - cycle_offset
        self.cycle_paused: float | None = None     # cycle time where it was interrupted
        self.stopped = False
        self.pending: tuple[str, Callable[[float], str]] | None = None     # (kind, run it at t)
        x_0: FloatArray = np.array(x0, float)
        self.last: Triple = (x_0, np.zeros(len(x_0)), np.zeros(len(x_0)))
        self.commands: CommandFollower | None = None
        self.events: list[str] = []   # what happened, for the log
        self._lazy = False
        self._resume_at = 0.0         # cycle time where a resume joins the cycle

    # sampling
    def sample(self, t: float) -> Triple:
        """The setpoint at ``t`` [s] (the node's clock) from the source that drives it."""
        if self.source == "cycle" or self.motion is None:
            out = self.cycle_fn(t - self.cycle_offset)
        else:
            if self._lazy:
                self.t0, self._lazy = max(self.t0, t), False
            out = self.motion.sample(t - self.t0)
            if self.source == "resume" and t - self.t0 >= self.motion.duration:
                self.source, self.cycle_offset = "cycle", t - self._resume_at
                out = self.cycle_fn(self._resume_at)
        x, v, a = out
        self.last = (np.asarray(x, float), np.asarray(v, float), np.asarray(a, float))
        return self.last

    def finished(self, t: float) -> bool:
        """Has the active trajectory or move arrived (its setpoint at the end)?"""
        return self.motion is not None and t - self.t0 >= self.motion.duration

    def _take_over(self, source: str, motion: Motion, t: float) -> None:
        if self.source in ("cycle",) and self.cycle_paused is None:
            self.cycle_paused = t - self.cycle_offset
        if self.source == "resume":
            self.cycle_paused = self._resume_at
        # trajectories and commands run on absolute time; a move, hold or resume starts at the
        # first sample after the take-over (a stall in between must not jump into the motion)
        self.source, self.motion = source, motion
        self.t0, self._lazy = (0.0, False) if source in ("trajectory", "command") else (t, True)

    # inputs
    def trajectory(self, build: Callable[[float, Triple], HermiteTrajectory], t: float) -> str:
        """Run the trajectory that ``build(t_now, current setpoint)`` plans. Returns what was
        done ("running", "waiting"); raises TrajectoryError when refused."""
        if self.source == "move":
            raise TrajectoryError("a MoveAxes goal is running (it has priority)")
        if self.stopped:
            self.pending = ("trajectory", lambda t_start: self.trajectory(build, t_start))
            return "waiting for START"
        self._take_over("trajectory", build(t, self.last), t)
        return "running"

    def command(self, x: npt.ArrayLike, stamp: float | None, t: float) -> str:
        """Follow the commanded position ``x`` (m,) [m] stamped ``stamp`` [s], received at ``t`` [s].
        Returns what was done ("running", "waiting"); raises TrajectoryError while a move runs."""
        if self.source == "move":
            raise TrajectoryError("a MoveAxes goal is running (it has priority)")
        if self.stopped:
            self.pending = ("command", lambda t_start: self.command(x, stamp, t_start))
            return "waiting for START"
        if self.source != "command" or self.commands is None:
            self.commands = CommandFollower(self.last[0])
            self._take_over("command", self.commands, t)
        self.commands.command(x, stamp, t)
        return "running"

    def move(self, target: npt.ArrayLike, feed: float, t: float) -> GoalMove:
        """Move to ``target`` (m,) [m] at the path feed ``feed`` [m/s] (at most v_max), from ``t`` [s].

        Returns
        -------
        GoalMove
            The planned motion (its ``duration`` [s] and ``final`` position).

        Raises
        ------
        TrajectoryError
            Stopped, a non-finite target or feed, a feed not positive or above v_max, a
            target outside the travel (:func:`check_move_target`).
        """
        if self.stopped:
            raise TrajectoryError("the run is stopped (send START first)")
        x_target = check_move_target(target, feed, self.lim)
        ramp = StopRamp(self.last[0], self.last[1], self.lim.a_max)
        goal = GoalMove(ramp, LinearMove(ramp.final, x_target, feed, self.lim))
        self._take_over("move", goal, t)
        return goal

    def move_progress(self, t: float) -> float:
        """Fraction of the running move's path done at ``t`` [s], 0..1 (1 without a move)."""
        if self.source != "move" or not isinstance(self.motion, GoalMove):
            return 1.0
        return self.motion.progress(t - self.t0)

    def end_move(self, t: float) -> None:
        """The goal ended (arrived, cancelled, aborted): hold where the setpoint is going."""
        if self.source == "move":
            self._hold(t, brake=not self.finished(t))

    def _hold(self, t: float, brake: bool = True) -> None:
        x, v, _ = self.last
        motion = StopRamp(x, v, self.lim.a_max) if brake and np.any(v != 0) else Hold(x)
        self._take_over("hold", motion, t)

    # run control
    def stop(self, t: float) -> str:
        """STOP at ``t`` [s]; returns what was done."""
        self.pending = None
        self._hold(t)
        self.stopped = True
        return "stopped: the setpoint brakes to standstill and holds"

    def start(self, t: float) -> str:
        """START at ``t`` [s]; returns what was done."""
        if not self.stopped:
            return "already running"
        self.stopped = False
        if self.pending is not None:
            kind, run = self.pending
            self.pending = None
            run(t)
            return f"started: the waiting {kind}"
        self._resume_cycle(t)
        return "started: the cycle resumes"

    def reset(self, t: float) -> str:
        """RESET at ``t`` [s]; returns what was done."""
        self.pending = None
        x, v, _ = self.last
        ramp = StopRamp(x, v, self.lim.a_max)
        back = LinearMove(ramp.final, self.cycle_start, self.lim.v_max, self.lim)
        self._take_over("hold", Chain([ramp, back]), t)
        self.cycle_paused = 0.0
        self.stopped = True
        return "reset: back to the cycle's start, stopped (START runs the cycle)"

    def take_over_actual(self, x_actual: npt.ArrayLike, t: float) -> str:
        """The CNC's reset after a drive alarm: the setpoint jumps to where the axes stand
        (actual-value takeover, ``x_actual`` (m,) [m]) and holds, stopped until START (which
        resumes the cycle from there, as after STOP)."""
        self.pending = None
        x: FloatArray = np.array(x_actual, float)
        self.last = (x, np.zeros(len(x)), np.zeros(len(x)))
        self._take_over("hold", Hold(self.last[0]), t)
        self.stopped = True
        return "reset: alarm acknowledged, the setpoint taken over at the actual position, stopped (START resumes)"

    def _resume_cycle(self, t: float) -> None:
        tc = self.cycle_paused if self.cycle_paused is not None else t - self.cycle_offset
        resume_at = tc
        for (ts, dur, _frm, _to) in self.cycle_moves or []:
            if ts <= tc < ts + dur:
                resume_at = ts + dur
                break
        x_target = np.asarray(self.cycle_fn(resume_at)[0], float)   # at rest: a move's end or a dwell
        ramp = StopRamp(self.last[0], self.last[1], self.lim.a_max)
        back = LinearMove(ramp.final, x_target, self.lim.v_max, self.lim)
        self._resume_at = resume_at
        self.cycle_paused = None
        self._take_over("resume", Chain([ramp, back]), t)
        self.cycle_paused = None
