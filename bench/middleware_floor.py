"""The middleware floor of a lockstep cycle: the suite's graph in bare rclpy, doing no work.

The same five processes, hops, QoS and message types as the servo-axis suite in lockstep:
"plant" publishes state k (and /clock every 10 ticks), "controller" answers each state with
a command once it holds setpoint k, "generator" publishes setpoints up to LOOKAHEAD ahead of
/clock, "monitor" answers each state with a deviation, "recorder" takes all four streams
raw. Nobody integrates, controls or writes, so the cycle time is what DDS and rclpy cost.

    python bench/middleware_floor.py [--cycles 3000] [--no-recorder]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

from feed_axis_sim.sim.runtime.lookahead import LOOKAHEAD

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
#: /clock every this many ticks, as the servo axis's plant publishes it
CLOCK_EVERY = 10


def _qos():
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


def _spin(node, until, timeout=120.0):
    from rclpy.experimental import EventsExecutor
    ex = EventsExecutor()
    ex.add_node(node)
    t_end = time.monotonic() + timeout
    while not until() and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.05)


def _state_msg():
    from feed_axis_sim.msg import PlantState
    return PlantState(machine="servo_axis", x=[0.1] * 13, axis_position=[0.0], axis_velocity=[0.0],
                      motor_speed=[0.0], motor_current=[0.0], motor_torque=[0.0], load_position=[0.0],
                      electrical_power=[0.0], energy_motoring=[0.0])


def role(name: str, cycles: int, peers: int) -> None:
    import rclpy
    from feed_axis_sim.msg import AxisSetpoint, DriveCommand, PlantState, TcpDeviation
    from rosgraph_msgs.msg import Clock
    rclpy.init()
    node = rclpy.create_node(f"floor_{name}")
    q = _qos()
    st = {"k": 0, "sp": set(), "pending": [], "done": False}
    if name == "plant":
        pub = node.create_publisher(PlantState, "state", q)
        clk = node.create_publisher(Clock, "/clock", q)
        msg = _state_msg()

        def on_cmd(m):
            st["k"] += 1
            if st["k"] >= cycles:
                st["done"] = True
                return
            msg.seq = st["k"]
            pub.publish(msg)
            if st["k"] % CLOCK_EVERY == 0:
                c = Clock()
                c.clock.nanosec = st["k"]
                clk.publish(c)
        node.create_subscription(DriveCommand, "command", on_cmd, q)
        _spin(node, lambda: pub.get_subscription_count() >= peers and node.count_publishers("command") >= 1
              and node.count_publishers("setpoint") >= 1)
        time.sleep(1.0)
        t0 = time.perf_counter()
        clk.publish(Clock())
        pub.publish(msg)
        _spin(node, lambda: st["done"])
        dt = time.perf_counter() - t0
        print(f"middleware_floor_cycle: {dt / cycles * 1e6:.1f} us", flush=True)
    elif name in ("controller", "monitor"):
        out_type, topic = (DriveCommand, "command") if name == "controller" else (TcpDeviation, "tcp_deviation")
        pub = node.create_publisher(out_type, topic, q)
        out = out_type()

        def flush():
            while st["pending"] and st["pending"][0] in st["sp"]:
                k = st["pending"].pop(0)
                out.seq = k
                pub.publish(out)

        def on_state(m):
            st["pending"].append(m.seq)
            flush()

        def on_sp(m):
            st["sp"].add(m.seq)
            flush()
        node.create_subscription(PlantState, "state", on_state, q)
        node.create_subscription(AxisSetpoint, "setpoint", on_sp, q)
        _spin(node, lambda: False)
    elif name == "generator":
        pub = node.create_publisher(AxisSetpoint, "setpoint", q)
        sp = AxisSetpoint(axis_names=["x"], position=[0.0], velocity=[0.0], acceleration=[0.0])

        def ahead(k):
            while st["k"] < min(cycles, k + LOOKAHEAD + CLOCK_EVERY):
                sp.seq = st["k"]
                pub.publish(sp)
                st["k"] += 1
        node.create_subscription(Clock, "/clock", lambda c: ahead(c.clock.nanosec), q)
        _spin(node, lambda: False)
    elif name == "recorder":
        for t, tp in (("state", PlantState), ("setpoint", AxisSetpoint), ("command", DriveCommand),
                      ("tcp_deviation", TcpDeviation)):
            node.create_subscription(tp, t, lambda data: None, q, raw=True)
        _spin(node, lambda: False)
    rclpy.shutdown()


def measure(cycles: int = 3000, recorder: bool = True) -> float:
    """Run the bare graph in fresh processes; returns the cycle time [s]."""
    me = [sys.executable, __file__, "--cycles", str(cycles)]
    names = ["controller", "generator", "monitor"] + (["recorder"] if recorder else [])
    peers = 2 + int(recorder)
    helpers = [subprocess.Popen(me + ["--role", n, "--peers", str(peers)]) for n in names]
    try:
        out = subprocess.run(me + ["--role", "plant", "--peers", str(peers)], capture_output=True, text=True,
                             timeout=300)
    finally:
        for h in helpers:
            h.kill()
            h.wait()
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("middleware_floor_cycle")][-1]
    return float(line.split(":")[1].split("us")[0]) * 1e-6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--role", default="")
    ap.add_argument("--cycles", type=int, default=3000)
    ap.add_argument("--peers", type=int, default=3)
    ap.add_argument("--no-recorder", action="store_true")
    a = ap.parse_args()
    if a.role:
        role(a.role, a.cycles, a.peers)
    else:
        t = measure(a.cycles, not a.no_recorder)
        print(f"middleware_floor_cycle: {t * 1e6:.1f} us ({1e-3 / t:.2f} x real time at 1 kHz)")


if __name__ == "__main__":
    main()
