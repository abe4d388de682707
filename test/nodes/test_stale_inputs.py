"""Realtime: the consumers of a hung producer (SIGSTOP) detect its silence themselves
(100 ms without a sample), report it on run_status and go to the drive's safe state.

The node's own measure of the silence is asserted to be at least STALE_S (no early alarm);
how much longer it is (a blocked shared-memory delivery to the stopped process, up to 1 s
per stream in Fast DDS, and a loaded machine's timer lateness: docs/faults.md) and the time
from the stop to the report as the probe sees it are printed, not asserted: the trip at the
stale time itself is tested on an injected clock (test/sim/runtime/test_stale.py)."""
from __future__ import annotations

import os
import re
import signal
import time

import pytest

from feed_axis_sim.sim.runtime import STALE_S
from harness import HANG_S, Probe, launch_suite, node_pid

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("stalled, detector, text", [
    ("axis_controller", "plant_integrator", "no command for"),
    pytest.param("plant_integrator", "axis_controller", "state stale for", marks=pytest.mark.slow),   # make test-slow
], ids=["controller-stalls", "plant-stalls"])
def test_a_stalled_producer_is_detected_and_its_consumer_goes_safe(servo_config_path, stalled, detector, text):
    from feed_axis_sim.msg import RunStatus

    from feed_axis_sim.nodes.qos import status_qos
    proc = launch_suite(servo_config_path, "--mode", "realtime", "--processes", "--duration", "30")
    pid = None
    try:
        with Probe("stale_probe") as probe:
            events: list = []
            probe.subscribe(RunStatus, "run_status", lambda m: events.append((time.monotonic(), m)), status_qos())
            probe.wait_running(proc)
            probe.spin_for(1.0)
            pid = node_pid(proc.pid, stalled)
            t0 = time.monotonic()
            os.kill(pid, signal.SIGSTOP)

            def reported():
                return next(((t, m) for t, m in events if t > t0 and m.node == detector
                             and m.message.startswith(text)), None)
            probe.spin_until(lambda: reported() is not None, 10.0, period=0.005)
            found = reported()
            assert found is not None, [m.message for _, m in events]
            t, msg = found
            silence = float(re.search(r"for (\d+) ms", msg.message).group(1))
            print(f"{stalled} stopped: {detector} reported {silence:.0f} ms of silence (its own measure); "
                  f"stop to report seen by the probe {(t - t0) * 1e3:.0f} ms: {msg.message!r}")
            # never an early alarm: the silence the node measured is at least the stale time
            # (how much longer, on a loaded machine, is printed)
            assert silence >= STALE_S * 1e3
    finally:
        if pid is not None:
            os.kill(pid, signal.SIGCONT)
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=HANG_S)
        finally:
            if proc.poll() is None:     # hung: not left running into the next test's graph
                proc.kill()
