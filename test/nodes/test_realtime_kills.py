"""Realtime: SIGKILL of each node type in turn. The killed node's consumers detect its silence
themselves (100 ms without a sample), report it on run_status and go to the drive's safe
state; the launcher stops the run naming the node (exit 1), after giving the survivors
``DEATH_GRACE_S`` to get there; the bag is readable and holds the run up to the fault (up to
its last flushed chunk when the recorder itself was killed).

Wall-clock figures (kill to report, as the probe sees it) are printed, not asserted: the
machine is shared. Asserted: the detection, its naming, the safe state, the node's own
measure of the silence (at least STALE_S: no early alarm), the exit status and the bag."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from feed_axis_sim.sim.runtime import STALE_S
from harness import HANG_S, Probe, launch_suite, node_pid

pytestmark = [pytest.mark.ros, pytest.mark.usefixtures("own_domain")]    # it SIGKILLs DDS processes

#: killed node -> (the consumer that detects it, the start of its report)
DETECTORS = {
    "setpoint_generator": ("axis_controller", "setpoint stale for"),
    "axis_controller": ("plant_integrator", "no command for"),
    "plant_integrator": ("axis_controller", "state stale for"),
    "tcp_deviation_monitor": (None, None),      # only the recorder listens to it
    "recorder": (None, None),                   # listens only
}


def _silence_ms(text: str) -> float:
    return float(re.search(r"for (\d+) ms", text).group(1))


def _kill_during_a_realtime_run(config, tmp_path, node):
    """Start a recorded realtime run, SIGKILL ``node`` once it steps, watch run_status and
    the commands until the launcher exits. Returns (proc, stderr, t_kill, clock_at_kill_s,
    status events [(t, msg)], commands [(seq, voltages and speed setpoints)])."""
    from feed_axis_sim.msg import DriveCommand, RunStatus
    from rclpy.qos import qos_profile_sensor_data

    from feed_axis_sim.nodes.qos import status_qos
    proc = launch_suite(config, "--mode", "realtime", "--processes", "--duration", "30", "--record", str(tmp_path),
                        "--name", "run")
    events: list = []
    commands: list = []
    try:
        with Probe("kill_probe") as probe:
            probe.subscribe(RunStatus, "run_status", lambda m: events.append((time.monotonic(), m)), status_qos())
            probe.subscribe(DriveCommand, "command", lambda m: commands.append(
                (m.seq, tuple(m.voltage) + tuple(m.velocity))), qos_profile_sensor_data)
            probe.wait_running(proc)
            probe.spin_for(1.5)                 # a few flushed chunks into the run
            pid = node_pid(proc.pid, node)
            clock_at_kill = probe.clock[-1]
            t_kill = time.monotonic()
            os.kill(pid, signal.SIGKILL)
            probe.spin_until(lambda: False, 30.0, proc, period=0.005)      # until the launcher exits
    finally:
        if proc.poll() is None:
            proc.kill()
    _, err = proc.communicate(timeout=HANG_S)
    return proc, err, t_kill, clock_at_kill, events, commands


#: one kill per consumer's detection in make test, the others in the slow set (make test-slow, CI)
KILLED = [n if n in ("axis_controller", "plant_integrator") else pytest.param(n, marks=pytest.mark.slow)
          for n in DETECTORS]


@pytest.mark.parametrize("node", KILLED)
def test_a_killed_node_is_detected_by_its_consumers_and_the_run_stops_naming_it(servo_config_path, tmp_path, node):
    proc, err, t_kill, clock_at_kill, events, commands = _kill_during_a_realtime_run(servo_config_path, tmp_path, node)
    # the launcher: exit 1, the node named with its signal
    assert proc.returncode == 1, err
    assert f"node '{node}' exited with code -9" in err
    detector, text = DETECTORS[node]
    line = f"killed {node}:"
    if detector is not None:
        found = [(t, m) for t, m in events if t > t_kill and m.node == detector and m.message.startswith(text)]
        assert found, [(m.node, m.message) for te, m in events if te > t_kill]
        # the last report: a loaded machine may have given a short, spurious one before
        t_found, msg = found[-1]
        silence = _silence_ms(msg.message)
        # the node's own measure: at least the stale time (never an early alarm); how much
        # longer (a blocked shared-memory delivery to the dead process, up to 1 s per stream
        # in Fast DDS: docs/faults.md, and a loaded machine's timer lateness) is printed
        assert silence >= STALE_S * 1e3, msg.message
        line += (f" {detector} reported after {silence:.0f} ms of silence (its own measure); "
                 f"kill to report seen by the probe {(t_found - t_kill) * 1e3:.0f} ms: {msg.message!r}")
        last_seq = int(re.search(r"last seq (\d+)", msg.message).group(1))
        if node == "plant_integrator":
            # the controller's safe state: zero volts (zero speed) in every command after the last state
            after = [v for k, v in commands if k > last_seq]
            assert after and all(v and all(x == 0.0 for x in v) for v in after), after[-5:]
    else:
        line += " no consumer watches it; the launcher named it"
    print(line)
    # the bag: readable (a killed recorder's through `bag repair`: it never closed); the
    # streams in order, without duplicates, up to the fault
    from feed_axis_sim.bag.reader import read_run
    bag = tmp_path / "run"
    if node == "recorder":
        assert not (bag / "metadata.yaml").exists()
        rep = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "bag", "repair", str(bag)],
                             capture_output=True, text=True, timeout=120)
        assert rep.returncode == 0, rep.stderr
        bag = tmp_path / "run_repaired"
    run = read_run(bag)
    seq = [m.seq for m in run.messages["state"]]
    assert len(seq) > 10 and seq == sorted(set(seq))     # best effort: a loaded machine loses some
    last_state_s = run.messages["state"][-1].header.stamp.sec + 1e-9 * run.messages["state"][-1].header.stamp.nanosec
    # a recorder that was killed loses at most what it had not flushed (a chunk every 0.5 s,
    # on a loaded machine a little later); a living one records until it is stopped
    assert last_state_s >= clock_at_kill - 0.5 - 0.5, (last_state_s, clock_at_kill)
    print(f"  bag: {len(seq)} states up to {last_state_s:.3f} s sim time, killed at {clock_at_kill:.3f} s")
    if detector is not None and node != "recorder":
        # the detector's report and the safe state are in the bag too
        recorded = [m.message for m in run.messages["run_status"]]
        assert msg.message in recorded, recorded
        if node == "plant_integrator":      # zero volts after the last state
            after = [c for c in run.messages["command"] if c.seq > last_seq]
            assert after and all(len(c.voltage) + len(c.velocity) > 0 and np.all(np.asarray(c.voltage) == 0.0)
                                 and np.all(np.asarray(c.velocity) == 0.0) for c in after)
        if node == "axis_controller":
            k_report = next(m.cycles for m in run.messages["run_status"] if m.message == msg.message)
            after = [s for s in run.messages["state"] if s.seq > k_report]
            assert after
            if len(run.messages["command"][-1].velocity):
                # the realtime profile's drive closes the velocity loop: its safe state is zero
                # speed, the drive braking the motor itself
                assert "speed setpoint set to zero" in msg.message
                speeds = [abs(float(s.motor_speed[0])) for s in after]
                assert speeds[-1] <= speeds[0] + 1e-9, speeds
            else:                           # zero volts: no armature voltage, no power
                assert all(np.all(np.asarray(s.electrical_power) == 0.0) for s in after)
