"""Realtime on an external /clock (use_sim_time), as a cell simulator or `ros2 bag play --clock`
drives it: simulated time follows that clock, not the wall clock."""
from __future__ import annotations

import json
import time

import pytest

from harness import HANG_S, Probe, START_TIMEOUT_S, launch_suite, stop

pytestmark = pytest.mark.ros


def test_an_external_clock_at_half_speed_drives_a_realtime_run(servo_config_path):
    """The run's tick 0 is on the external clock's timebase (a bag's time, far from the
    machine's monotonic clock) and the run ends only once that clock has passed tick 0 plus
    the run's duration, however fast the wall clock went meanwhile. The streams are stamped
    on that clock: t0 + seq x period, t0 the RUNNING's stamp, a reading of the external clock."""
    from feed_axis_sim.msg import PlantState, RunStatus
    from rclpy.qos import qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock

    from feed_axis_sim.nodes.qos import status_qos
    from feed_axis_sim.basics.records import StatusSample
    proc = launch_suite(servo_config_path, "--mode", "realtime", "--processes", "--use-sim-time",
                        "--duration", "1.0", "--json")
    origins: list[float] = []
    t0_stamps: list[int] = []
    states: list[tuple[int, int]] = []          # (seq, stamp [ns])
    t_sim = 100.0                                       # a bag's time: far from zero
    try:
        with Probe("external_clock") as probe:
            def on_status(m) -> None:
                if m.node == "plant_integrator" and m.state == StatusSample.RUNNING and m.origin_s > 0:
                    origins.append(m.origin_s)
                    t0_stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
            probe.subscribe(RunStatus, "run_status", on_status, status_qos())
            probe.subscribe(PlantState, "state", lambda m: states.append(
                (m.seq, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)), qos_profile_sensor_data)
            pub = probe.node.create_publisher(Clock, "/clock", 10)
            t0 = time.monotonic()
            while proc.poll() is None and time.monotonic() < t0 + START_TIMEOUT_S:
                t_sim = 100.0 + 0.5 * (time.monotonic() - t0)      # half the wall clock's speed
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = int(t_sim), int(round((t_sim % 1.0) * 1e9)) % 1_000_000_000
                pub.publish(msg)
                probe.spin_once(0.0)
                time.sleep(0.001)
    finally:
        stop(proc)
    out, err = proc.communicate(timeout=HANG_S)
    assert proc.returncode == 0, err
    s = json.loads(out)
    assert s["sim_time_s"] == pytest.approx(1.0)
    assert origins, "no RUNNING with the plant's tick 0"
    # tick 0 is a reading of the external clock, and the run took 1 s of it
    assert 100.0 < origins[0] <= t_sim and t_sim >= origins[0] + 1.0, (origins[0], t_sim)
    # the stamps are the external clock's: tick 0 at its reading, state k k periods later
    period_ns = round(1e9 / s["control_rate_hz"])
    assert t0_stamps and abs(t0_stamps[0] * 1e-9 - origins[0]) < 1e-6, (t0_stamps[:1], origins[0])
    assert states and all(stamp == t0_stamps[0] + seq * period_ns for seq, stamp in states), states[:3]
    assert all(100e9 < stamp <= t_sim * 1e9 + period_ns for _, stamp in states)
    print(f"\nexternal /clock at 0.5x: {s['sim_time_s']:.3f} s simulated from t = {origins[0]:.3f} s "
          f"of the external clock, plant period mean {s['loop']['period_mean_s'] * 1e3:.3f} ms (ROS time)")
