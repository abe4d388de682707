"""Cell setpoints without ROS: Hermite interpolation, moves, command stream, arbitration."""
from __future__ import annotations

import numpy as np
import pytest

from feed_axis_sim.control.profiles import Cycle, CycleParams
from feed_axis_sim.control.setpoint_mux import SetpointMux
from feed_axis_sim.control.trajectory import (CommandFollower, HermiteTrajectory, LinearMove, MoveLimits,
                                              TrajectoryError, plan_trajectory)

LIM = MoveLimits((0.0,), (0.8,), 0.6, 4.0, 200.0, "jerk_limited")
Z = (np.array([0.4]), np.zeros(1), np.zeros(1))


def _grid(traj, t0, t1, dt=1e-4):
    ts = np.arange(t0, t1, dt)
    s = [traj.sample(t) for t in ts]
    return ts, np.array([x for x, _, _ in s]), np.array([v for _, v, _ in s]), np.array([a for _, _, a in s])


@pytest.mark.parametrize("with_acc", [False, True])
def test_hermite_hits_the_points_with_their_derivatives_at_their_times(with_acc):
    T = np.array([0.0, 0.3, 0.7, 1.0])
    P = np.array([[0.0], [0.05], [0.02], [0.1]])
    V = np.array([[0.0], [0.1], [-0.05], [0.0]])
    A = np.array([[0.0], [0.5], [0.3], [0.0]]) if with_acc else None
    tr = HermiteTrajectory(T, P, V, A)
    for k in range(1, len(T)):          # from the left of each knot
        x, v, a = tr.sample(T[k] - 1e-9)
        assert x[0] == pytest.approx(P[k, 0], abs=1e-9)
        assert v[0] == pytest.approx(V[k, 0], abs=1e-6)
        if with_acc and k < len(T) - 1:
            assert a[0] == pytest.approx(A[k, 0], abs=1e-4)
    # velocity is the derivative of position, acceleration that of velocity (checks the basis)
    ts, x, v, a = _grid(tr, 0.0, 1.0)
    assert np.allclose(np.gradient(x[:, 0], ts)[1:-1], v[1:-1, 0], atol=2e-4)
    if with_acc:
        assert np.allclose(np.gradient(v[:, 0], ts)[1:-1], a[1:-1, 0], atol=2e-2)   # jerk jumps at knots
        assert np.max(np.abs(np.diff(a[:, 0]))) < 0.05                               # continuous acceleration
    assert np.max(np.abs(np.diff(v[:, 0]))) < 1e-3           # continuous velocity
    assert tr.sample(2.0)[0][0] == 0.1 and tr.sample(2.0)[1][0] == 0.0


def test_positions_only_no_overshoot_continuous_velocity_zero_at_the_end():
    t_now = 0.0
    traj = plan_trajectory(t_now, Z, [0.5, 1.0, 1.5], np.array([[0.45], [0.5], [0.5]]), None, None)
    ts, x, v, _ = _grid(traj, 0.0, 1.6)
    assert x.min() >= 0.4 - 1e-12 and x.max() <= 0.5 + 1e-12      # monotone: no overshoot
    assert np.max(np.abs(np.diff(v[:, 0]))) < 1e-3
    for t, p in ((0.5, 0.45), (1.0, 0.5), (1.5, 0.5)):
        assert traj.sample(t)[0][0] == pytest.approx(p, abs=1e-12)
    assert traj.sample(1.5)[1][0] == 0.0


def test_plan_starts_from_the_current_setpoint_and_respects_the_timing():
    start = (np.array([0.4]), np.array([0.1]), np.zeros(1))
    traj = plan_trajectory(2.0, start, [2.5, 3.0], np.array([[0.5], [0.6]]), np.array([[0.2], [0.0]]), None)
    x, v, _ = traj.sample(2.0)
    assert x[0] == 0.4 and v[0] == pytest.approx(0.1)           # takes over without a jump
    assert traj.sample(2.5)[0][0] == pytest.approx(0.5)
    assert traj.end == 3.0 and traj.sample(3.2)[0][0] == 0.6
    # points already in the past are dropped; a trajectory wholly in the past is refused
    late = plan_trajectory(2.6, start, [2.5, 3.0], np.array([[0.5], [0.6]]), None, None)
    assert late.start == 2.6 and late.sample(3.0)[0][0] == pytest.approx(0.6)
    with pytest.raises(TrajectoryError, match="before it was received"):
        plan_trajectory(3.1, start, [2.5, 3.0], np.array([[0.5], [0.6]]), None, None)


@pytest.mark.parametrize("times, pos, why", [
    ([0.5, 0.5], [[0.5], [0.6]], "increase strictly"),
    ([0.5, 0.4], [[0.5], [0.6]], "increase strictly"),
    ([0.5, 1.0], [[0.5], [np.nan]], "non-finite"),
    ([np.inf], [[0.5]], "non-finite"),
    ([], np.zeros((0, 1)), "no points"),
])
def test_invalid_trajectories_are_refused(times, pos, why):
    with pytest.raises(TrajectoryError, match=why):
        plan_trajectory(0.0, Z, times, np.array(pos, float), None, None)


def test_linear_move_is_the_profile_along_the_path():
    mv = LinearMove([0.4], [0.5], 0.2, LIM)
    ts, x, v, a = _grid(mv, 0.0, mv.duration + 0.01, 1e-3)
    assert x[-1, 0] == pytest.approx(0.5) and np.max(np.abs(v)) == pytest.approx(0.2, rel=1e-3)
    assert np.max(np.abs(a)) <= 4.0 + 1e-9
    assert mv.progress(0.0) == 0.0 and mv.progress(mv.duration) == 1.0


def test_command_follower_feed_forward_from_stamps():
    c = CommandFollower([0.4])
    c.command([0.401], 10.00, 0.0)
    assert c.sample(0.0)[1][0] == 0.0
    c.command([0.402], 10.01, 0.01)
    assert c.sample(0.015)[1][0] == pytest.approx(0.1)
    assert c.sample(0.2)[1][0] == 0.0 and c.sample(0.2)[0][0] == 0.402       # stale: hold


def _mux():
    p = CycleParams(start=0.4, waypoints=(0.8, 0.4), v_max=0.5, a_max=4.0, j_max=200.0,
                    initial_dwell=0.2, dwell=0.5)
    cyc = Cycle(p)
    fn = lambda t: tuple(np.array([e]) for e in cyc.sample(t))      # noqa: E731
    return SetpointMux(fn, [0.4], LIM, cyc.moves(), [0.4]), cyc


def test_mux_priorities_stop_start_reset():
    mux, cyc = _mux()
    mux.sample(0.5)                                   # in the cycle's first move
    assert mux.source == "cycle"
    mux.trajectory(lambda t, cur: plan_trajectory(t, cur, [t + 0.5], np.array([[0.3]]), None, None), 0.5)
    assert mux.source == "trajectory"
    mv = mux.move([0.2], 0.3, 0.6)                    # a goal preempts the trajectory
    with pytest.raises(TrajectoryError, match="MoveAxes"):
        mux.command([0.5], None, 0.61)                # and is not preempted by a command
    mux.sample(0.6)                                   # a move starts at the first sample after its goal
    t_end = 0.6 + mv.duration
    assert mux.sample(t_end)[0][0] == pytest.approx(0.2)
    mux.end_move(t_end)
    mux.command([0.25], None, t_end + 0.1)            # the latest command wins afterwards
    assert mux.sample(t_end + 0.1)[0][0] == 0.25
    mux.stop(t_end + 0.2)
    assert mux.sample(t_end + 1.0)[0][0] == 0.25 and mux.stopped
    with pytest.raises(TrajectoryError, match="stopped"):
        mux.move([0.3], 0.1, t_end + 1.0)
    # START resumes the cycle: the interrupted move is completed to its target, then it goes on
    mux.start(t_end + 1.0)
    xs = [mux.sample(t_end + 1.0 + k * 1e-3)[0][0] for k in range(4000)]
    assert max(xs) == pytest.approx(0.8, abs=1e-9) and mux.source == "cycle"
    # RESET goes back to the cycle's start and stays there until START
    mux.reset(10.0)
    mux.sample(10.0)
    assert mux.sample(12.0)[0][0] == pytest.approx(0.4) and mux.stopped
    mux.start(12.0)
    assert mux.sample(12.0)[0][0] == pytest.approx(0.4)
    assert mux.sample(12.0 + 0.7)[0][0] == pytest.approx(cyc.sample(0.7)[0], abs=1e-9)


def test_actual_value_takeover_holds_where_the_axis_stands_until_start():
    mux, cyc = _mux()
    mux.sample(0.5)                                   # in the cycle's first move
    msg = mux.take_over_actual([0.4567], 0.5)
    assert "actual position" in msg and mux.stopped
    assert all(mux.sample(0.5 + k * 0.1)[0][0] == 0.4567 for k in range(10))
    assert mux.sample(1.0)[1][0] == 0.0
    mux.start(2.0)                                    # START resumes the cycle from there
    xs = [mux.sample(2.0 + k * 1e-3)[0][0] for k in range(4000)]
    assert xs[0] == pytest.approx(0.4567) and max(xs) == pytest.approx(0.8, abs=1e-9)


def test_move_refuses_targets_outside_the_travel():
    mux, _ = _mux()
    with pytest.raises(TrajectoryError, match="outside the travel"):
        mux.move([0.9], 0.1, 0.0)
    with pytest.raises(TrajectoryError, match="finite"):
        mux.move([np.nan], 0.1, 0.0)


def test_move_progress_is_zero_while_braking_then_the_fraction_of_the_path():
    mux, _ = _mux()
    mux.sample(0.5)                                   # moving in the cycle's first move
    assert mux.move_progress(0.5) == 1.0              # no move running
    v0 = mux.last[1][0]
    assert v0 > 0
    goal = mux.move([0.2], 0.3, 0.5)
    mux.sample(0.5)                                   # the goal starts at this sample
    assert goal.ramp_s == pytest.approx(v0 / LIM.a_max)
    assert mux.move_progress(0.5 + 0.5 * goal.ramp_s) == 0.0
    start, target = goal.linear.start[0], 0.2
    ts = np.linspace(0.5 + goal.ramp_s, 0.5 + goal.duration, 50)
    prog = [mux.move_progress(t) for t in ts]
    x = [mux.sample(t)[0][0] for t in ts]
    assert np.all(np.diff(prog) >= 0) and prog[0] == 0.0 and prog[-1] == 1.0
    assert np.allclose(prog, (np.array(x) - start) / (target - start), atol=1e-12)
    mux.end_move(0.5 + goal.duration)
    assert mux.move_progress(0.5 + goal.duration + 0.1) == 1.0      # holding, no move


@pytest.mark.parametrize("kind", ["trajectory", "command"])
def test_an_input_received_while_stopped_waits_for_start(kind):
    mux, _ = _mux()
    mux.stop(0.0)
    x_hold = mux.sample(1.0)[0][0]
    if kind == "trajectory":
        said = mux.trajectory(lambda t, cur: plan_trajectory(t, cur, [t + 0.5], np.array([[0.3]]), None, None), 1.0)
    else:
        said = mux.command([0.25], None, 1.0)
    assert said == "waiting for START"
    assert mux.sample(1.2)[0][0] == x_hold and mux.stopped              # nothing runs while stopped
    assert mux.start(2.0) == f"started: the waiting {kind}"
    assert mux.source == kind
    if kind == "trajectory":                          # planned from the setpoint at START
        assert mux.sample(2.0)[0][0] == pytest.approx(x_hold)
        assert mux.sample(2.5)[0][0] == pytest.approx(0.3)
    else:
        assert mux.sample(2.0)[0][0] == 0.25


LIM2 = MoveLimits((0.0, -0.1), (0.8, 0.1), 0.6, 4.0, 200.0, "jerk_limited")


@pytest.mark.parametrize("names, targets, feed, state, why", [
    (["x"], [0.5], 0.1, {"running": False}, "has not started"),
    (["x"], [0.5], 0.1, {"in_alarm": True}, "in alarm"),
    (["x"], [0.5], 0.1, {"stopped": True}, "stopped"),
    (["q"], [0.5], 0.1, {}, "unknown joint 'q'"),
    (["x", "x"], [0.5, 0.5], 0.1, {}, "given twice"),
    ([], [], 0.1, {}, "no joint names"),
    (["x"], [0.5, 0.6], 0.1, {}, "2 targets for 1 axes"),
    (["x"], [0.9], 0.1, {}, "outside the travel 0 .. 0.8"),
    (["y"], [-0.2], 0.1, {}, "axis 1 is outside the travel"),
    (["x"], [float("nan")], 0.1, {}, "non-finite target"),
    (["x"], [0.5], 0.0, {}, "finite and > 0"),
    (["x"], [0.5], -0.1, {}, "finite and > 0"),
    (["x"], [0.5], float("nan"), {}, "finite and > 0"),
    (["x"], [0.5], float("inf"), {}, "finite and > 0"),
    (["x"], [0.5], 0.61, {}, "above the axis limit 0.6 m/s"),
], ids=["not-running", "alarm", "stopped", "unknown-axis", "repeated-axis", "no-axis", "count", "travel",
        "travel-axis-1", "nan-target", "zero-feed", "negative-feed", "nan-feed", "inf-feed", "feed-above-limit"])
def test_a_move_goal_that_cannot_run_is_refused_with_its_reason(names, targets, feed, state, why):
    from feed_axis_sim.control.trajectory import validate_move_goal
    kw = {"running": True, "stopped": False, "in_alarm": False, **state}
    with pytest.raises(TrajectoryError, match=why.replace(".", r"\.").replace("(", r"\(")):
        validate_move_goal(names, targets, feed, ("x", "y"), ("x", "y"), [0.4, 0.0], LIM2, **kw)


def test_a_move_goal_that_can_run_gives_its_axes_and_the_full_target():
    from feed_axis_sim.control.trajectory import validate_move_goal
    idx, target = validate_move_goal(["y"], [0.05], 0.6, ("x", "y"), ("ax", "ay"), [0.4, 0.0], LIM2,
                                     running=True, stopped=False, in_alarm=False)
    assert idx == [1] and target.tolist() == [0.4, 0.05]
    idx, _ = validate_move_goal(["ax"], [0.0], 0.1, ("x", "y"), ("ax", "ay"), [0.4, 0.0], LIM2,
                                running=True, stopped=False, in_alarm=False)     # an axis name
    assert idx == [0]
