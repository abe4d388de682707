"""Garbage published into a running realtime suite (a foreign writer on its topics): malformed
setpoints, states and commands (NaN/inf/huge values, wrong lengths, unknown axis names or
channels, the wrong machine, empty messages, duplicated, old and wild sequence numbers).

The suite keeps running and finishes its run (exit 0); each consumer reports what it dropped
on /diagnostics; the bag holds the suite's own streams without a single non-finite value
(the recorder stores what was on the wire, so the garbage is there too, marked by its
frame_id; the property-based tests of test_fuzz_messages.py cover the same paths without DDS)."""
from __future__ import annotations

import json
import math
import random
import time

import numpy as np
import pytest

from harness import HANG_S, Probe, START_TIMEOUT_S, launch_suite

pytestmark = pytest.mark.ros

FUZZ_FRAME = "fuzz"
WILD = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0.4, 1e-320]


def _garbage(rng: random.Random, k: int, period_ns: int, origin_ns: int):
    """(topic, message) number k: a cycle over the kinds of malformed message."""
    import feed_axis_sim.msg as fam
    v = lambda: rng.choice(WILD)                        # noqa: E731
    seq = rng.choice([0, 1, k, 10**9, 2**63, 2**64 - 1])
    kind = k % 12
    if kind == 0:
        m = fam.AxisSetpoint(axis_names=["y"], position=[0.4], velocity=[0.0], acceleration=[0.0])
    elif kind == 1:
        m = fam.AxisSetpoint(axis_names=["x"], position=[], velocity=[0.1, 0.2], acceleration=[])
    elif kind == 2:
        m = fam.AxisSetpoint(axis_names=["x"], position=[v()], velocity=[v()], acceleration=[v()])
    elif kind == 3:
        m = fam.AxisSetpoint()                                           # empty
    elif kind == 4:
        m = fam.PlantState(machine="gantry", x=[0.0] * 13)
    elif kind == 5:
        m = fam.PlantState(machine="servo_axis", x=[v()] * 13, axis_position=[v()], axis_velocity=[0.0],
                           motor_speed=[0.0], motor_current=[0.0], motor_torque=[0.0], load_position=[0.4],
                           electrical_power=[0.0], energy_motoring=[0.0])
    elif kind == 6:
        m = fam.PlantState(machine="servo_axis", x=[0.0] * 3)
    elif kind == 7:
        m = fam.PlantState()
    elif kind == 8:
        # the realtime profile's drive closes the velocity loop: its commands are speeds
        m = fam.DriveCommand(channel_names=["omega_a"], velocity=[v()])
    elif kind == 9:
        m = fam.DriveCommand(channel_names=["V_a", "V_b"], voltage=[1.0, 2.0])
    elif kind == 10:
        m = fam.DriveCommand(channel_names=["bogus"], voltage=[1.0], drive_state=77)
    else:
        m = fam.DriveCommand()
    m.header.frame_id = FUZZ_FRAME
    # mostly the stamp of its seq at the run's rate from its tick 0 (as the suite stamps, on ROS
    # time), so that the other checks see it
    ns = origin_ns + seq * period_ns
    stamp = divmod(ns, 1_000_000_000) if ns < 2**31 * 10**9 and k % 5 else rng.choice([(0, 7), (2**31 - 1, 5)])
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.seq = seq
    topic = {"AxisSetpoint": "setpoint", "PlantState": "state", "DriveCommand": "command"}[type(m).__name__]
    return topic, m


def _floats(msg) -> list[float]:
    """Every float of a deserialised (rosbags) message, arrays included."""
    import dataclasses
    out = []
    for f in dataclasses.fields(msg):
        val = getattr(msg, f.name)
        if isinstance(val, float):
            out.append(val)
        elif isinstance(val, np.ndarray) and val.dtype.kind == "f":
            out.extend(val.ravel().tolist())
    return out


def test_garbage_on_the_suites_topics_is_dropped_reported_and_never_recorded_as_a_suite_signal(
        servo_config_path, tmp_path):
    import feed_axis_sim.msg as fam
    from diagnostic_msgs.msg import DiagnosticArray
    proc = launch_suite(servo_config_path, "--mode", "realtime", "--duration", "7", "--record", str(tmp_path),
                        "--name", "fz", "--json")
    # the realtime run's rate: the shipped file with its realtime profile
    from feed_axis_sim.params import load_run_config, realtime_profile
    rates = load_run_config(servo_config_path, [realtime_profile(servo_config_path)]).rates
    assert rates.setpoint_hz == rates.control_hz
    period_ns = 1_000_000_000 // rates.control_hz
    rejected: dict[str, dict[str, str]] = {}
    sent = {"setpoint": 0, "state": 0, "command": 0}
    try:
        with Probe("garbage_probe") as probe:
            pubs = {"setpoint": probe.node.create_publisher(fam.AxisSetpoint, "setpoint", 10),
                    "state": probe.node.create_publisher(fam.PlantState, "state", 10),
                    "command": probe.node.create_publisher(fam.DriveCommand, "command", 10)}

            def on_diag(msg):
                for st in msg.status:
                    vals = {kv.key: kv.value for kv in st.values if kv.key.startswith("rejected")}
                    if vals:
                        rejected[st.name.rsplit("/", 1)[-1]] = vals
            probe.subscribe(DiagnosticArray, "/diagnostics", on_diag, 50)
            probe.wait_running(proc)
            assert probe.origin_ns is not None
            rng, k = random.Random(8), 0
            t_end = time.monotonic() + 3.0
            while time.monotonic() < t_end:           # ~200 garbage messages a second
                topic, msg = _garbage(rng, k, period_ns, probe.origin_ns)
                pubs[topic].publish(msg)
                sent[topic] += 1
                k += 1
                probe.spin_once(0.005)
            probe.spin_until(lambda: False, START_TIMEOUT_S, proc)      # until the run ends
    finally:
        if proc.poll() is None:
            proc.kill()
    out, err = proc.communicate(timeout=HANG_S)
    # the suite kept running to the end of its run
    assert proc.returncode == 0, err
    summary = json.loads(out)
    assert summary["sim_time_s"] == pytest.approx(7.0)
    # each consumer said what it dropped, by topic and kind
    print("sent", sent, "rejected (from /diagnostics):", json.dumps(rejected, indent=1))
    ctrl, mon, plant = (rejected.get(n, {}) for n in ("axis_controller", "tcp_deviation_monitor", "plant_integrator"))
    for kinds, who in ((("rejected setpoint (unknown axis names)", "rejected setpoint (wrong length)",
                         "rejected state (wrong machine)", "rejected state (wrong length)",
                         "rejected state (not finite)", "rejected state (stamp not of its seq)",
                         "rejected state (duplicated or out of order)", "rejected state (from the future)",
                         "rejected setpoint (from the future)"), (ctrl, mon)),
                       (("rejected command (unknown channels)", "rejected command (from the future)"), (plant,))):
        for key in kinds:
            for vals in who:
                assert int(vals.get(key, 0)) > 0, (key, vals)
    # the bag: no non-finite value in any message the suite wrote; the garbage is there as sent
    from feed_axis_sim.bag.reader import read_run
    run = read_run(tmp_path / "fz")
    own = {t: [m for m in msgs if getattr(getattr(m, "header", None), "frame_id", "") != FUZZ_FRAME]
           for t, msgs in run.messages.items() if t != "run_status"}
    foreign = sum(len(msgs) for msgs in run.messages.values()) - sum(len(v) for v in own.values()) \
        - len(run.messages.get("run_status", []))
    assert len(own["state"]) > 100 and len(own["command"]) > 100 and len(own["tcp_deviation"]) > 100
    for topic, msgs in own.items():
        bad = [m.seq for m in msgs if not all(math.isfinite(x) for x in _floats(m))]
        assert not bad, (topic, bad[:5])
    assert foreign > 0          # the recorder stores what was on the wire, garbage included
