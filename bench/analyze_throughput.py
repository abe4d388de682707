"""Throughput and peak memory of ``analyze`` on long recordings, against a raw MCAP read.

    .venv/bin/python bench/analyze_throughput.py                  # 2 min and 10 min recordings
    .venv/bin/python bench/analyze_throughput.py --minutes 5 60    # up to one hour (slow)

Simulating an hour of the servo axis takes ~15 min, so the long recordings are synthetic but
made of real messages: the servo reference cycle (3.09 s, batch path) is simulated once,
each message serialised once, and the cycle is written back to back with its header stamps
and sequence numbers shifted (patched in the CDR bytes), through
:class:`feed_axis_sim.bag.writer.BagWriter` - a continuous 1 kHz run (setpoint, state, command,
tcp_deviation: 4 messages per ms) whose setpoint returns to its start every cycle.

Each analysis runs in a fresh child process; its peak resident set (``VmHWM``) is the
memory figure, so two lengths show whether memory grows with the recording. The baseline is
``mcap``'s own stream reader iterating the raw message records of the same file (no
decoding); ``--nonseeking`` adds ``mcap.reader.NonSeekingReader.iter_messages`` for files up
to 3M messages (its memory grows with the file: 1.1 GB for the 10 min one).
"""
from __future__ import annotations

import argparse
import json
import resource
import shutil
import struct
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SCRATCH = Path("/tmp/analysis_helper/bench")
_SEQ = struct.Struct("<Q")
_STAMP = struct.Struct("<iI")
SEQ_OFFSET = 20     # CDR: 4 encapsulation + stamp (8) + frame_id "" (4 + 1) -> align 8 -> 20


def template() -> tuple[list[tuple[str, int, int, bytes]], int, dict[str, str], dict[str, str]]:
    """One reference cycle as (topic, stamp, seq, CDR bytes) in write order, its length [ns],
    the topics and the run description."""
    from feed_axis_sim.bag.typestore import typestore
    from feed_axis_sim.bag.writer import record_to_message, run_info
    from feed_axis_sim.params import load_run_config, to_plain
    from feed_axis_sim.sim.batch import bag_topics
    from feed_axis_sim.sim.machines import build_machine
    from feed_axis_sim.sim.schedule import run_batch

    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml")
    machine = build_machine(cfg)
    topics = bag_topics(machine)
    ts = typestore()
    out: list[tuple[str, int, int, bytes]] = []

    def sink(topic: str, rec) -> None:
        name = "/" + topic
        if name in topics:
            msg = record_to_message(ts, topics[name], rec)
            data = bytes(ts.serialize_cdr(msg, topics[name]))
            assert _SEQ.unpack_from(data, SEQ_OFFSET)[0] == rec.seq, "CDR layout changed"
            out.append((name, rec.stamp_ns, rec.seq, data))

    res = run_batch(machine, sink=sink, keep=False)
    period_ns = res.ticks * (1_000_000_000 // cfg.rates.control_hz)
    info = run_info(cfg.machine, "lockstep", {**cfg.sections, "duration": 0.0}, to_plain(cfg.rates),
                    ["bench/analyze_throughput.py"], cfg.source)
    return out, period_ns, topics, info


def write_bag(path: Path, minutes: float, tpl, period_ns: int, topics, info) -> tuple[int, float]:
    """A recording of ``minutes`` made of back-to-back cycles; (messages, seconds to write)."""
    from feed_axis_sim.bag.writer import BagWriter
    per_topic: dict[str, int] = {}
    for topic, _, _, _ in tpl:
        per_topic[topic] = per_topic.get(topic, 0) + 1
    cycles = max(1, round(minutes * 60e9 / period_ns))
    if path.exists():
        shutil.rmtree(path)
    t0 = time.perf_counter()
    n = 0
    with BagWriter(path, topics, {**info, "feed_axis_sim.parameters": info["feed_axis_sim.parameters"]}) as bag:
        for c in range(cycles):
            dt = c * period_ns
            for topic, stamp, seq, data in tpl:
                buf = bytearray(data)
                s = stamp + dt
                _STAMP.pack_into(buf, 4, s // 1_000_000_000, s % 1_000_000_000)
                _SEQ.pack_into(buf, SEQ_OFFSET, seq + c * per_topic[topic])
                bag.write_cdr(topic, s, buf)
                n += 1
    return n, time.perf_counter() - t0


def child(mode: str, bag: str) -> None:
    """Runs in a fresh process: time one pass, print JSON with the peak RSS."""
    from feed_axis_sim.analysis.analyzer import analyze   # imports are not the analysis's time
    from feed_axis_sim.bag.typestore import typestore
    typestore()
    t0 = time.perf_counter()
    if mode == "analyze":
        res = analyze(bag)
        n = sum(res["samples"].values())
        extra = {"following_error_peak_m": res["following_error"]["peak_m"],
                 "moves": res["moves"]["count"], "cycles": res["energy"]["cycles"]}
    elif mode == "raw":
        # mcap's stream reader over the raw records (no decoding): the floor of any analysis
        from mcap.records import Message
        from mcap.stream_reader import StreamReader
        n = 0
        with open(next(Path(bag).glob("*.mcap")), "rb") as fh:
            for rec in StreamReader(fh).records:
                if isinstance(rec, Message):
                    n += 1
        extra = {}
    else:
        # mcap's NonSeekingReader.iter_messages (schema/channel lookup per message)
        from mcap.reader import NonSeekingReader
        n = 0
        with open(next(Path(bag).glob("*.mcap")), "rb") as fh:
            for _ in NonSeekingReader(fh).iter_messages():
                n += 1
        extra = {}
    wall = time.perf_counter() - t0
    print(json.dumps({"messages": n, "wall_s": wall, "rate": n / wall, "peak_rss_mb": peak_rss_mb(), **extra}))


def peak_rss_mb() -> float:
    """Peak resident set of this process [MB]: VmHWM (reset by exec, unlike ru_maxrss, which
    Linux carries over from the forking parent)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # Linux: kB


def run_child(mode: str, bag: Path) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", mode, str(bag)], check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, nargs="+", default=[2.0, 10.0],
                    help="recording lengths [min] (simulated time at 1 kHz)")
    ap.add_argument("--keep", action="store_true", help="keep the bags in " + str(SCRATCH))
    ap.add_argument("--nonseeking", action="store_true",
                    help="also time mcap's NonSeekingReader (its memory grows with the file)")
    ap.add_argument("--child", nargs=2, metavar=("MODE", "BAG"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(*args.child)
        return 0
    SCRATCH.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tpl, period_ns, topics, info = template()
    print(f"template: one reference cycle, {len(tpl)} messages, {period_ns * 1e-9:.2f} s "
          f"(simulated and serialised in {time.perf_counter() - t0:.1f} s)")
    rows = []
    for minutes in args.minutes:
        bag = SCRATCH / f"synthetic_{minutes:g}min"
        n, w = write_bag(bag, minutes, tpl, period_ns, topics, info)
        size = next(bag.glob("*.mcap")).stat().st_size
        raw = run_child("raw", bag)
        ana = run_child("analyze", bag)
        ratio = ana["rate"] / raw["rate"]
        rows.append((minutes, n, ana, raw))
        print(f"{minutes:g} min recording: {n} messages, {size / 2**20:.0f} MiB, written in {w:.1f} s "
              f"({n / w:.0f} msg/s); analysed in {ana['wall_s']:.1f} s "
              f"(moves {ana['moves']}, cycles {ana['cycles']})")
        print(f"analyze_throughput: {ana['rate']:.0f} msg/s (baseline: raw mcap read of the same file, "
              f"{raw['rate']:.0f} msg/s, ratio {ratio:.2f})")
        print(f"analyze_peak_memory: {ana['peak_rss_mb']:.0f} MB (messages: {n}); "
              f"raw stream read {raw['peak_rss_mb']:.0f} MB")
        if args.nonseeking and n <= 3_000_000:     # its memory grows with the file: small ones only
            ns = run_child("nonseeking", bag)
            print(f"  mcap NonSeekingReader.iter_messages: {ns['rate']:.0f} msg/s, "
                  f"peak {ns['peak_rss_mb']:.0f} MB")
        if not args.keep:
            shutil.rmtree(bag)
    if len(rows) > 1:
        (_, n0, a0, _), (_, n1, a1, _) = rows[0], rows[-1]
        print(f"memory growth: {a1['peak_rss_mb'] - a0['peak_rss_mb']:+.1f} MB for {n1 / n0:.1f}x the messages")
    m, n, a, raw = rows[-1]
    hour = 3.6e6 * 4
    print(f"one hour at 1 kHz ({hour:.3g} messages) extrapolated from the {m:g} min run: "
          f"analyze {hour / a['rate'] / 60:.1f} min, raw read {hour / raw['rate'] / 60:.1f} min")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
