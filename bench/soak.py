"""Soak: the servo axis in realtime with no end (``duration:=-1``), recorded, as a cell runs it
for a shift: its nodes started as ``ros2 run`` starts them (composed in ``suite_container``,
the realtime default, or ``--processes``: one process per node), a ``move_axes`` goal every
``--move-every`` s (alternating between two targets, each result awaited), the resident
memory (RSS, psutil) of every node process sampled every ``--interval`` s, then SIGINT,
which ends the run in order. Checked at the end:

- every node process exits 0 and the bag is closed (metadata.yaml) and readable;
- every goal's result came back (accepted goals: SUCCEEDED or ABORTED with its message);
- the messages in the bag (all its .mcap files: a recorder that splits its bag writes
  several) equal what the nodes published, stream by stream;
- no node's RSS grows: least-squares slope after the warm-up (the first tenth) below
  ``--max-slope`` MB/h, and its growth from the first sample after the warm-up to the end
  below ``--max-growth`` MB.

    .venv/bin/python bench/soak.py [--minutes 10] [--interval 10] [--move-every 3] [--processes]
                                   [--split S] [--recorder-arg NAME:=VALUE ...]
    .venv/bin/python bench/run_all.py --only soak [--smoke]

``--split S`` splits the bag every S s of recorded time (``recording.max_bag_duration``, as
``ros2 bag record --max-bag-duration``); every file is then checked (closed, readable) and
their messages summed. ``--recorder-arg`` passes further ROS parameters to the recorder. Prints, in the bench format ``name: value unit (baseline: value, ratio: r)``
with the first sample after the warm-up as the baseline, each node's RSS, the goals, the
message counts and a verdict; exit 0 when every check holds. The short version runs in the
test suite (``test/nodes/test_soak.py``, 25 s). The config is servo_axis.yaml with its
realtime profile, its cycle reduced to standing at mid-stroke (the cell moves the axis) and
a 20 mm contour limit, as test/nodes/test_cell_interfaces.py runs it: a node stalled by a
loaded machine must not latch the drive's alarm for the rest of a long run.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(ROOT))

NODES = ("setpoint_generator", "axis_controller", "plant_integrator", "tcp_deviation_monitor", "recorder")
STREAMS = ("setpoint", "command", "state", "tcp_deviation")
#: the two targets the goals alternate between [m], and their feed [m/s]
TARGETS, FEED = (0.35, 0.45), 0.05


def line(name: str, value: float, unit: str, base: float, note: str = "") -> None:
    ratio = value / base if base else float("nan")
    print(f"{name}: {value:.4g} {unit} (baseline: {base:.4g} {unit}, ratio: {ratio:.3g}){note}", flush=True)


def slope_mb_per_h(ts: list[float], ys: list[float]) -> float:
    """Least-squares slope [MB/h] of RSS over time after the warm-up (the first tenth)."""
    import numpy as np
    t, y = np.asarray(ts), np.asarray(ys)
    keep = t >= t[0] + 0.1 * (t[-1] - t[0])
    t, y = t[keep], y[keep]
    if t.size < 3 or t[-1] == t[0]:
        return float("nan")
    return float(np.polyfit(t / 3600.0, y, 1)[0])


def soak_config(folder: Path) -> Path:
    """servo_axis.yaml and its realtime profile, copied into ``folder``: the cycle stands at
    mid-stroke, the contour limit is 20 mm."""
    edits = {"waypoints: [0.8, 0.4]": "waypoints: [0.4]",
             "following_error_limit: 2.0e-3": "following_error_limit: 2.0e-2"}
    (folder / "realtime").mkdir(parents=True, exist_ok=True)
    text = (ROOT / "config/servo_axis.yaml").read_text()
    for old, new in edits.items():
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    (folder / "servo_axis.yaml").write_text(text)
    (folder / "realtime/servo_axis.yaml").write_text((ROOT / "config/realtime/servo_axis.yaml").read_text())
    return folder / "servo_axis.yaml"


def executable(node: str) -> str:
    """The installed node executable (lib/feed_axis_sim/<node>), as ``ros2 run`` finds it."""
    from ament_index_python.packages import get_package_prefix
    return str(Path(get_package_prefix("feed_axis_sim")) / "lib/feed_axis_sim" / node)


def bag_counts(bag: Path) -> dict[str, int]:
    """Messages per topic base name over every .mcap of a bag folder (a split bag has several)."""
    from feed_axis_sim.bag.reader import ReadState, iter_mcap_raw
    counts: dict[str, int] = {}
    for f in sorted(bag.glob("*.mcap")):
        state = ReadState()
        for topic, _, _, _ in iter_mcap_raw(f, state):
            b = topic.rsplit("/", 1)[-1]
            counts[b] = counts.get(b, 0) + 1
        if not state.complete:
            raise RuntimeError(f"{f} is not closed: {state.error}")
    return counts


@dataclass
class Soak:
    """What a soak measured."""

    seconds: float
    exit_codes: dict[str, int] = field(default_factory=dict)
    goals_sent: int = 0
    goals_accepted: int = 0
    results: dict[str, int] = field(default_factory=dict)       # status name -> count
    unanswered: int = 0
    rss: dict[str, list[tuple[float, float]]] = field(default_factory=dict)   # node -> (t [s], MB)
    published: dict[str, int] = field(default_factory=dict)
    recorded: dict[str, int] = field(default_factory=dict)
    bag_files: int = 0
    loads: list[float] = field(default_factory=list)
    log_tail: str = ""


class _Cell:
    """The cell's side: an rclpy node with the move_axes client and a joint_states listener."""

    def __init__(self) -> None:
        import rclpy
        from feed_axis_sim.action import MoveAxes
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("soak_cell", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.joints = 0
        self.node.create_subscription(JointState, "joint_states", self._on_joints, 10)
        self.client = ActionClient(self.node, MoveAxes, "move_axes")
        self.MoveAxes = MoveAxes

    def _on_joints(self, _msg: Any) -> None:
        self.joints += 1

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.02, max(0.0, end - time.monotonic())))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.shutdown()


STATUS = {1: "accepted", 2: "executing", 3: "canceling", 4: "succeeded", 5: "canceled", 6: "aborted"}


def run_soak(seconds: float, workdir: Path, *, interval: float = 10.0, move_every: float = 3.0,
             processes: bool = False, recorder_args: tuple[str, ...] = (), start_timeout: float = 300.0,
             split_s: float = 0.0) -> Soak:
    """Start the suite with no end, move it for ``seconds``, stop it with SIGINT; what it did."""
    import psutil

    from feed_axis_sim.launcher import ros_environment
    cfg = soak_config(workdir / "config")
    files = ["--params-file", str(cfg), "--params-file", str(cfg.parent / "realtime/servo_axis.yaml")]
    common = ["-p", "clock_mode:=realtime", "-p", "duration:=-1", "-p", "record:=true",
              "-p", f"status_file:={workdir / 'status'}", "-p", f"startup_timeout:={start_timeout!r}"]
    if split_s:
        common += ["-p", f"recording.max_bag_duration:={float(split_s)!r}"]
    rec = ["-p", f"record_dir:={workdir / 'bags'}", "-p", "run_name:=soak"] + [
        a for r in recorder_args for a in ("-p", r)]
    env = ros_environment()
    procs: dict[str, subprocess.Popen[bytes]] = {}
    logs: dict[str, Path] = {}
    for n in (NODES if processes else ("suite_container",)):
        extra = rec if n in ("recorder", "suite_container") else []
        logs[n] = workdir / f"{n}.log"
        with open(logs[n], "wb") as log:
            procs[n] = subprocess.Popen([executable(n), "--ros-args", *files, *common, *extra], cwd=workdir,
                                        env=env, stdout=log, stderr=subprocess.STDOUT)
    out = Soak(seconds)
    cell = _Cell()
    try:
        deadline = time.monotonic() + start_timeout
        while (cell.joints < 10 or not cell.client.server_is_ready()) and time.monotonic() < deadline:
            if any(p.poll() is not None for p in procs.values()):
                break
            cell.spin(0.1)
        if cell.joints < 10 or not cell.client.server_is_ready():
            raise RuntimeError("the suite did not start: " + "; ".join(
                f"{n}: {p.poll()}" for n, p in procs.items()))
        ps = {n: psutil.Process(p.pid) for n, p in procs.items()}
        t0 = time.monotonic()
        next_sample, next_move, k = t0, t0, 0
        pending: Any = None            # (goal future | result future, phase)
        while time.monotonic() - t0 < seconds or pending is not None:
            now = time.monotonic()
            if any(p.poll() is not None for p in procs.values()):
                raise RuntimeError("a node ended during the soak: " + ", ".join(
                    f"{n} {p.poll()}" for n, p in procs.items() if p.poll() is not None))
            if now >= next_sample:
                next_sample += interval
                for n, p in ps.items():
                    out.rss.setdefault(n, []).append((now - t0, p.memory_info().rss / 1e6))
                out.loads.append(os.getloadavg()[0])
            if pending is None and now >= next_move and now - t0 < seconds:
                next_move = now + move_every
                goal = cell.MoveAxes.Goal(axis_names=["x"], target_position=[TARGETS[k % 2]], feed=FEED)
                k += 1
                out.goals_sent += 1
                pending = (cell.client.send_goal_async(goal), "goal", now)
            elif pending is not None:
                fut, phase, since = pending
                if fut.done():
                    if phase == "goal":
                        handle = fut.result()
                        if handle.accepted:
                            out.goals_accepted += 1
                            pending = (handle.get_result_async(), "result", now)
                        else:
                            out.results["rejected"] = out.results.get("rejected", 0) + 1
                            pending = None
                    else:
                        name = STATUS.get(fut.result().status, str(fut.result().status))
                        out.results[name] = out.results.get(name, 0) + 1
                        pending = None
                elif now - since > 60.0:         # a goal without an answer for a minute: lost
                    out.unanswered += 1
                    pending = None
            cell.spin(0.02)
    finally:
        cell.close()
        # SIGINT ends the run in order: the container (or the plant first, then the rest)
        order = ["suite_container"] if not processes else ["plant_integrator"] + [n for n in NODES
                                                                                  if n != "plant_integrator"]
        for n in order:
            if procs[n].poll() is None:
                procs[n].send_signal(signal.SIGINT)
        for n, p in procs.items():
            try:
                out.exit_codes[n] = p.wait(timeout=60)
            except subprocess.TimeoutExpired:
                p.kill()
                out.exit_codes[n] = p.wait()
        out.log_tail = "".join(f"--- {n}\n" + logs[n].read_text(errors="replace")[-1500:] for n in logs)
    for n in NODES:
        f = workdir / f"status.{n}.json"
        if f.exists():
            for stream, c in json.loads(f.read_text()).get("published", {}).items():
                out.published[stream] = out.published.get(stream, 0) + int(c)
    bag = workdir / "bags/soak"
    out.bag_files = len(list(bag.glob("*.mcap")))
    if (bag / "metadata.yaml").exists():
        out.recorded = bag_counts(bag)
    return out


def verdict(s: Soak, max_slope: float, max_growth: float) -> list[str]:
    """What failed ([] when every check holds); prints the figures."""
    failed: list[str] = []
    for n, samples in sorted(s.rss.items()):
        ts, ys = [t for t, _ in samples], [y for _, y in samples]
        warm = next((i for i, t in enumerate(ts) if t >= 0.1 * ts[-1]), 0)
        growth = ys[-1] - ys[warm]
        slope = slope_mb_per_h(ts, ys)
        line(f"soak_{n}_rss", ys[-1], "MB", ys[warm],
             note=f"  [growth {growth:+.2f} MB after warm-up, slope {slope:+.2f} MB/h; {len(ys)} samples over "
                  f"{ts[-1] - ts[0]:.0f} s]")
        if growth > max_growth or (len(ys) >= 10 and not slope < max_slope):
            failed.append(f"{n} RSS grows ({growth:+.1f} MB, {slope:+.1f} MB/h)")
    answered = sum(s.results.values())
    print(f"soak_goals: {s.goals_sent} sent, {s.goals_accepted} accepted, results {s.results}, "
          f"{s.unanswered} without an answer", flush=True)
    if s.unanswered or answered != s.goals_sent or not s.results.get("succeeded"):
        failed.append(f"goals: {s.goals_sent} sent, {answered} answered, results {s.results}")
    for stream in STREAMS:
        pub, rec = s.published.get(stream, 0), s.recorded.get(stream, 0)
        print(f"soak_{stream}: recorded {rec} of {pub} published", flush=True)
        if pub == 0 or rec != pub:
            failed.append(f"{stream}: recorded {rec} of {pub} published")
    print(f"soak_bag: {s.bag_files} file(s), {sum(s.recorded.values())} messages; exit codes {s.exit_codes}; "
          f"load average {min(s.loads, default=0):.1f}-{max(s.loads, default=0):.1f} (2 cores shared)", flush=True)
    if any(s.exit_codes.values()):
        failed.append(f"exit codes {s.exit_codes}")
    if not s.recorded:
        failed.append("the bag was not closed (no metadata.yaml)")
    return failed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--interval", type=float, default=10.0, help="seconds between RSS samples")
    ap.add_argument("--move-every", type=float, default=3.0, help="seconds between move_axes goals")
    ap.add_argument("--processes", action="store_true", help="a process per node (default: composed)")
    ap.add_argument("--recorder-arg", action="append", default=[], metavar="NAME:=VALUE",
                    help="a ROS parameter of the recorder (e.g. a bag split), repeatable")
    ap.add_argument("--split", type=float, default=0.0, help="split the bag every SPLIT s of recorded time (0: none)")
    ap.add_argument("--max-slope", type=float, default=10.0, help="RSS slope threshold [MB/h]")
    ap.add_argument("--max-growth", type=float, default=20.0, help="RSS growth threshold after warm-up [MB]")
    ap.add_argument("--smoke", action="store_true", help="1 minute, samples every 5 s (checks the script)")
    a = ap.parse_args()
    if a.smoke:
        a.minutes, a.interval = 1.0, 5.0
    with tempfile.TemporaryDirectory(prefix="soak_") as d:
        s = run_soak(a.minutes * 60.0, Path(d), interval=a.interval, move_every=a.move_every,
                     processes=a.processes, recorder_args=tuple(a.recorder_arg), split_s=a.split)
        failed = verdict(s, a.max_slope, a.max_growth)
        if failed:
            print(s.log_tail, flush=True)
    print(f"soak_verdict: {'ok' if not failed else 'FAILED: ' + '; '.join(failed)}", flush=True)
    return 0 if not failed else 2


if __name__ == "__main__":
    raise SystemExit(main())
