"""What a network does to the realtime loop: the servo axis's realtime profile with the loop
split over two hosts (network namespaces joined by a veth link, test/hosts/hostnet.py), against
the same two launches on one host.

Host a runs the plant and the recorder, host b the controller, the generator and the monitor
(``feed-axis-sim launch ... --nodes``), so every state crosses the link to the controller and
every command crosses back. Baseline: both launches in one namespace (DDS over its loopback).
DDS over UDP only in both (the namespaces share /dev/shm). Figures per run: commands in their
slot, the round trip state k -> command k (median and p99) as a tap on the plant's host
receives them, the plant's loop p99. Needs root and iproute2 (else one line says why).

    .venv/bin/python bench/multi_host.py [--duration S] [--smoke]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test" / "hosts"))
from hostnet import Host, Hosts, remove_stale, unavailable  # noqa: E402

ON_PLANT = "plant_integrator,recorder"
ON_CNC = "axis_controller,setpoint_generator,tcp_deviation_monitor"


def env(me: Host, peer: Host | None) -> dict[str, str]:
    e = {**os.environ, "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    e.pop("ROS_STATIC_PEERS", None)
    if peer is not None:
        e["ROS_STATIC_PEERS"] = peer.address
    return e


def run(plant_host: Host, cnc_host: Host, duration: float, out: Path, name: str) -> tuple[dict, Path]:
    """The two launches (the same command line, each its --nodes); the plant host's summary
    and the bag."""
    common = [sys.executable, "-m", "feed_axis_sim.cli", "launch", str(ROOT / "config" / "servo_axis.yaml"),
              "--mode", "realtime", "--duration", str(duration), "--record", str(out), "--name", name, "--json",
              "--timeout", str(duration + 240)]
    apart = plant_host is not cnc_host
    taps = out / f"{name}_taps.json"
    tap = plant_host.popen(sys.executable, __file__, "--probe", str(taps), "--duration", str(duration + 240),
                           env=env(plant_host, cnc_host if apart else None))
    procs = [h.popen(*common, "--nodes", nodes, env=env(h, peer if apart else None), stdout=subprocess.PIPE,
                     stderr=subprocess.PIPE, text=True)
             for h, peer, nodes in ((plant_host, cnc_host, ON_PLANT), (cnc_host, plant_host, ON_CNC))]
    results = [p.communicate(timeout=duration + 300) for p in procs]
    for p, (_, err) in zip(procs, results):
        if p.returncode:
            raise SystemExit(f"multi_host: launch failed ({p.returncode}): {err[-2000:]}")
    tap.wait(timeout=60)
    return json.loads(results[0][0]), taps


def probe(out: str, limit: float) -> int:
    """A tap on the plant's host: by seq, the time the plant wrote each state (the sample's
    source timestamp, the plant host's clock) and the time each command reached this host's
    DDS reader (the reception timestamp, the same clock), written to ``out`` as JSON once the
    streams have been silent for 3 s (or after ``limit`` s). DDS's own stamps: how late the
    tap's Python callbacks run does not enter."""
    import time

    import rclpy
    from rclpy.qos import qos_profile_sensor_data

    from feed_axis_sim.msg import DriveCommand, PlantState
    rclpy.init()
    node = rclpy.create_node("multi_host_probe")
    seen: dict[str, dict[int, int]] = {"state": {}, "command": {}}
    last = [time.monotonic()]

    def tap(topic: str, stamp: str):  # type: ignore[no-untyped-def]
        def cb(msg, info) -> None:  # type: ignore[no-untyped-def]
            seen[topic].setdefault(int(msg.seq), int(info[stamp]))
            last[0] = time.monotonic()
        return cb
    node.create_subscription(PlantState, "state", tap("state", "source_timestamp"), qos_profile_sensor_data)
    node.create_subscription(DriveCommand, "command", tap("command", "received_timestamp"), qos_profile_sensor_data)
    end = time.monotonic() + limit
    while time.monotonic() < end and not (seen["command"] and time.monotonic() - last[0] > 3.0):
        rclpy.spin_once(node, timeout_sec=0.05)
    Path(out).write_text(json.dumps(seen))
    node.destroy_node()
    rclpy.shutdown()
    return 0


def round_trip(taps: Path) -> np.ndarray:
    """[s] Arrival of command k at the plant's host minus the plant's writing state k."""
    seen = json.loads(taps.read_text())
    state, cmd = seen["state"], seen["command"]
    return np.array([(cmd[k] - state[k]) * 1e-9 for k in cmd if k in state])


def line(name: str, value: float, unit: str, base: float, note: str = "") -> None:
    ratio = value / base if base else float("nan")
    print(f"{name}: {value:.4g} {unit} (baseline: {base:.4g} {unit}, ratio: {ratio:.3g}){note}", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--smoke", action="store_true", help="3 s runs (the figures mean nothing)")
    ap.add_argument("--probe", metavar="OUT", help=argparse.SUPPRESS)      # the tap, run inside a host
    a = ap.parse_args()
    if a.probe:
        return probe(a.probe, a.duration)
    duration = 3.0 if a.smoke else a.duration
    why = unavailable()
    if why:
        print(f"multi_host: skipped ({why})", flush=True)
        return 0
    remove_stale()
    hosts = Hosts(2, tag="bench")
    try:
        figs = {}
        with tempfile.TemporaryDirectory() as d:
            for tag, (p, c) in (("one_host", (hosts[0], hosts[0])), ("two_hosts", (hosts[0], hosts[1]))):
                s, taps = run(p, c, duration, Path(d), tag)
                lp = s["loop"]
                rtt = round_trip(taps)
                figs[tag] = {"slots": 100.0 * lp["slots_hit"] / max(1, lp["slots_hit"] + lp["slots_missed"]),
                             "missed": lp["slots_missed"], "late": lp.get("late_commands"),
                             "rtt50": float(np.median(rtt)) * 1e3, "rtt99": float(np.quantile(rtt, 0.99)) * 1e3,
                             "p99": lp["period_p99_s"] * 1e3, "hz": s["control_rate_hz"],
                             "d": lp["command_delay_ticks"], "link_mb": hosts[0].veth_bytes() / 1e6}
        one, two = figs["one_host"], figs["two_hosts"]
        load = os.getloadavg()[0]
        note = (f"{two['hz']} Hz, d = {two['d']}, {duration:g} s; plant + recorder on host a, controller, "
                f"generator, monitor on host b (veth, UDP); baseline: the same launches on one host; load {load:.1f}")
        line("multi_host_commands_in_slot", two["slots"], "%", one["slots"],
             f"  [{note}; missed {two['missed']} (one host: {one['missed']}), late {two['late']}; "
             "target >= 99 % on an idle machine]")
        line("multi_host_round_trip_p50", two["rtt50"], "ms", one["rtt50"],
             "  [state k -> command k at the plant's host; the slot is one period, "
             f"{1e3 / two['hz']:.0f} ms, x d]")
        line("multi_host_round_trip_p99", two["rtt99"], "ms", one["rtt99"])
        line("multi_host_plant_p99", two["p99"], "ms", one["p99"], f"  [link: {two['link_mb']:.1f} MB both ways]")
    finally:
        hosts.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
