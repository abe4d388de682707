"""Soak: the servo-axis suite in realtime for N minutes (default 30), recorded, sampled every
``--interval`` s: the resident memory (RSS) of each node process (/proc; the realtime profile
runs composed, so that is the one ``suite_container`` process) and the loop statistics each
node reports on /diagnostics over the last second (``window_*``: period mean, p99, max,
overruns). With ``--split S`` the recorder splits its bag every S s of recorded time
(``recording.max_bag_duration``) and the soak checks every file on its own (its summary,
read by mcap's ROS 2 decoder) and that the files' messages add up to what the recorder
took and, per stream, to what its node published. Not in CI, not in ``make bench``'s default set:

    .venv/bin/python bench/soak.py [--minutes 30] [--interval 20] [--split 60] [--smoke]
    .venv/bin/python bench/run_all.py --only soak [--smoke]

Prints, in the bench format ``name: value unit (baseline: value, ratio: r)`` with the first
sample (once every loop runs) as the baseline: each node's RSS at the end and its growth (least-squares slope after
the first tenth of the run, the warm-up: JIT caches, DDS discovery, the first bag chunks),
each loop's p99 and max over the run's windows, and a verdict: no growth when every node's
RSS slope is below ``--max-slope`` MB/h. A realtime run on a shared machine is perturbed by
whatever else runs; the load average is printed with every sample.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(ROOT))

LOOP_NODES = ("plant_integrator", "axis_controller", "setpoint_generator")


def line(name: str, value: float, unit: str, base: float, note: str = "") -> None:
    ratio = value / base if base else float("nan")
    print(f"{name}: {value:.4g} {unit} (baseline: {base:.4g} {unit}, ratio: {ratio:.3g}){note}", flush=True)


def rss_mb(pid: int) -> float:
    try:
        for ln in Path(f"/proc/{pid}/status").read_text().splitlines():
            if ln.startswith("VmRSS:"):
                return int(ln.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def node_pids(launcher_pid: int) -> dict[str, int]:
    out = subprocess.run(["pgrep", "-a", "-P", str(launcher_pid)], capture_output=True, text=True).stdout
    pids = {}
    for ln in out.splitlines():
        pid, cmd = ln.split(" ", 1)
        for part in cmd.split():
            if part.startswith("feed_axis_sim.nodes."):
                pids[part.rsplit(".", 1)[-1]] = int(pid)
    return pids


def slope_mb_per_h(ts: list[float], ys: list[float]) -> float:
    """Least-squares slope [MB/h] of RSS over time after the warm-up (the first tenth)."""
    import numpy as np
    t, y = np.asarray(ts), np.asarray(ys)
    keep = t >= t[0] + 0.1 * (t[-1] - t[0])
    t, y = t[keep], y[keep]
    if t.size < 3 or t[-1] == t[0]:
        return float("nan")
    return float(np.polyfit(t / 3600.0, y, 1)[0])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--interval", type=float, default=20.0, help="seconds between samples")
    ap.add_argument("--max-slope", type=float, default=10.0, help="RSS growth threshold [MB/h] for the verdict")
    ap.add_argument("--split", type=float, default=0.0, help="split the bag every SPLIT s of recorded time (0: no split)")
    ap.add_argument("--smoke", action="store_true", help="1 minute, samples every 10 s (checks the script)")
    a = ap.parse_args()
    if a.smoke:
        a.minutes, a.interval = 1.0, 10.0
    duration = a.minutes * 60.0

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    with tempfile.TemporaryDirectory(prefix="soak_") as bagdir:
        proc = subprocess.Popen([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(ROOT / "config/servo_axis.yaml"),
                                 "--mode", "realtime", "--duration", str(duration), "--record", bagdir,
                                 "--name", "soak", "--json",
                                 *(["--set", f"recording.max_bag_duration={a.split}"] if a.split else [])], cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        rclpy.init()
        node = rclpy.create_node("soak_probe")
        latest: dict[str, dict[str, str]] = {}

        def on_diag(msg: DiagnosticArray) -> None:
            for st in msg.status:
                latest[st.name.rsplit("/", 1)[-1]] = {kv.key: kv.value for kv in st.values}

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 50)
        samples: list[dict[str, Any]] = []
        windows: dict[str, list[dict[str, float]]] = {n: [] for n in LOOP_NODES}
        seen_window: dict[str, str] = {}
        t0 = None
        next_sample = time.monotonic() + 5.0
        try:
            while proc.poll() is None:
                rclpy.spin_once(node, timeout_sec=0.1)
                for n in LOOP_NODES:          # every new 1 s window each node reported
                    d = latest.get(n)
                    if d and "window_cycles" in d and d.get("cycles") != seen_window.get(n):
                        seen_window[n] = d.get("cycles", "")
                        if float(d["window_cycles"]) > 0:
                            windows[n].append({k[7:]: float(v) for k, v in d.items() if k.startswith("window_")})
                now = time.monotonic()
                if now < next_sample:
                    continue
                next_sample = now + a.interval
                pids = node_pids(proc.pid)
                if not pids or not all(windows[n] for n in LOOP_NODES):
                    next_sample = now + 1.0       # the first sample once every loop runs
                    continue
                t0 = t0 if t0 is not None else now
                s: dict[str, Any] = {"t": now - t0, "rss": {n: rss_mb(p) for n, p in pids.items()}, "load": os.getloadavg()[0]}
                for n in LOOP_NODES:
                    if windows[n]:
                        w = windows[n][-1]
                        s[n] = w
                samples.append(s)
                loops = ", ".join(f"{n.split('_')[0]} p99 {s[n]['period_p99_s'] * 1e3:.2f} max {s[n]['period_max_s'] * 1e3:.1f} ms"
                                  for n in LOOP_NODES if n in s)
                print(f"# t={s['t']:6.0f} s  load {s['load']:.1f}  rss MB " +
                      ", ".join(f"{n} {v:.1f}" for n, v in s["rss"].items()) + f"  |  {loops}", flush=True)
        finally:
            node.destroy_node()
            rclpy.shutdown()
        out, err = proc.communicate(timeout=120)
        bag_mb = sum(f.stat().st_size for f in Path(bagdir).rglob("*") if f.is_file()) / 1e6
        files = split_check(Path(bagdir) / "soak", json.loads(out)) if proc.returncode == 0 and a.split else ""
    if proc.returncode != 0:
        print(f"soak run failed ({proc.returncode}): {err[-2000:]}", flush=True)
        return 1
    summary = json.loads(out)
    if len(samples) < 2:
        print("soak: too few samples", flush=True)
        return 1
    first, last = samples[0], samples[-1]
    verdict_ok, worst = True, ""
    for n in sorted(last["rss"]):
        ts = [s["t"] for s in samples if n in s["rss"]]
        ys = [s["rss"][n] for s in samples if n in s["rss"]]
        slope = slope_mb_per_h(ts, ys)
        line(f"soak_{n}_rss", last["rss"][n], "MB", first["rss"][n],
             note=f"  [slope {slope:+.2f} MB/h after warm-up; {len(ys)} samples over {ts[-1] - ts[0]:.0f} s]")
        if not slope < a.max_slope:
            verdict_ok, worst = False, worst or f"{n} {slope:+.1f} MB/h"
    import numpy as np
    for n in LOOP_NODES:
        ws = windows[n]
        if not ws:
            continue
        p99 = np.array([w["period_p99_s"] for w in ws]) * 1e3
        mx = np.array([w["period_max_s"] for w in ws]) * 1e3
        over = int(sum(w["overruns"] for w in ws))
        cyc = int(sum(w["cycles"] for w in ws))
        line(f"soak_{n}_p99_last", p99[-1], "ms", p99[0],
             note=f"  [1 s windows: p99 median {np.median(p99):.2f}, worst {p99.max():.2f} ms; max median "
             f"{np.median(mx):.1f}, worst {mx.max():.1f} ms; overruns {over} of {cyc} ({over / max(cyc, 1):.1%})]")
        run = summary.get("nodes", {}).get(n, {}).get("loop")
        if run:
            line(f"soak_{n}_mean", run["period_mean_s"] * 1e3, "ms", 1.0,
                 note=f"  [whole run: p99 {run['period_p99_s'] * 1e3:.2f} ms, max {run['period_max_s'] * 1e3:.1f} ms, "
                 f"overruns {run['overruns']} of {run['cycles']}; baseline: the period]")
    loads = [s["load"] for s in samples]
    rec = summary.get("nodes", {}).get("recorder", {})
    print(f"soak_bag: {bag_mb:.0f} MB, lost {sum(rec.get('lost', {}).values())} of "
          f"{sum(rec.get('expected', {}).values())} expected messages; load average {min(loads):.1f}-{max(loads):.1f} "
          f"(2 cores shared); simulated {summary['sim_time_s']:.0f} s", flush=True)
    if files:
        print(files, flush=True)
        verdict_ok = verdict_ok and not files.startswith("soak_split: FAILED")
    print(f"soak_verdict: {'no growth' if verdict_ok else 'GROWTH: ' + worst} (threshold {a.max_slope:g} MB/h)",
          flush=True)
    return 0 if verdict_ok else 2


def split_check(bag: Path, summary: dict[str, Any]) -> str:
    """Every file of a split bag read alone; their messages against the recorder's and the
    producers' counts. One line: ``soak_split: ...``."""
    import yaml
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    per_topic: dict[str, int] = {}
    sizes = []
    for name in meta["relative_file_paths"]:
        with open(bag / name, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            if reader.get_summary() is None:
                return f"soak_split: FAILED, {name} has no summary"
            for _, ch, _, _ in reader.iter_decoded_messages():
                per_topic[ch.topic] = per_topic.get(ch.topic, 0) + 1
        sizes.append((bag / name).stat().st_size / 1e6)
    nodes = summary.get("nodes", {})
    recorded = nodes.get("recorder", {}).get("messages", {})
    published = {f"/{t}": n for r in nodes.values() for t, n in r.get("published", {}).items()}
    short = {t: (per_topic.get(t, 0), n) for t, n in published.items() if t in recorded and per_topic.get(t, 0) != n}
    ok = sum(per_topic.values()) == meta["message_count"] == sum(recorded.values()) and not short
    return (f"soak_split: {'ok' if ok else 'FAILED'}, {len(sizes)} files ({min(sizes):.0f}-{max(sizes):.0f} MB), "
            f"{sum(per_topic.values())} messages decoded file by file, metadata {meta['message_count']}, "
            f"recorder {sum(recorded.values())}; streams short of their producer's count: {short or 'none'}")


if __name__ == "__main__":
    raise SystemExit(main())
