"""What closing an MCAP chunk costs the recorder, against writing the messages it holds.

The recorder writes each message as it arrives (``BagWriter.write_cdr``) and closes the open
chunk every flush interval (``BagWriter.flush``: mcap writes the chunk and one message index
entry per message, in Python). This writes the servo axis's realtime streams (250 Hz:
setpoint, command, state, tcp_deviation, at the sizes a recorded run's messages have) for
``--chunks`` flush intervals of 0.5 s and prints the flush's cost per chunk and per message,
the baseline being the write of the same messages.

    python bench/bag_flush.py [--chunks 40]
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from feed_axis_sim.bag.writer import BagWriter

#: topic -> (message type, CDR bytes of a recorded servo-axis message)
STREAMS = {"/setpoint": ("feed_axis_sim/msg/AxisSetpoint", 84), "/command": ("feed_axis_sim/msg/DriveCommand", 84),
           "/state": ("feed_axis_sim/msg/PlantState", 284), "/tcp_deviation": ("feed_axis_sim/msg/TcpDeviation", 205)}
PERIOD_NS = 4_000_000           # the servo axis's realtime profile, 250 Hz
PERIODS_PER_CHUNK = 125         # 0.5 s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chunks", type=int, default=40)
    a = ap.parse_args()
    payload = {t: bytes(n) for t, (_, n) in STREAMS.items()}
    writes, flushes = [], []
    with tempfile.TemporaryDirectory() as d:
        w = BagWriter(Path(d) / "b", {t: m for t, (m, _) in STREAMS.items()}, {}, flush_interval=1e9)
        t = 0
        for _ in range(a.chunks):
            t0 = time.perf_counter_ns()
            for _ in range(PERIODS_PER_CHUNK):
                t += PERIOD_NS
                for topic, data in payload.items():
                    w.write_cdr(topic, t, data)
            writes.append(time.perf_counter_ns() - t0)
            t0 = time.perf_counter_ns()
            w.flush()
            flushes.append(time.perf_counter_ns() - t0)
        w.close()
    n = PERIODS_PER_CHUNK * len(STREAMS)
    flush_us, write_us = statistics.median(flushes) / 1e3, statistics.median(writes) / 1e3
    print(f"bag_flush_per_chunk: {flush_us:.4g} us (baseline: {write_us:.4g} us, ratio: {flush_us / write_us:.3g})"
          f"  [median of {a.chunks} chunks of {n} messages (0.5 s of the servo axis at 250 Hz), max "
          f"{max(flushes) / 1e3:.0f} us; baseline: writing those messages]", flush=True)
    print(f"bag_flush_per_message: {flush_us / n:.4g} us (baseline: {write_us / n:.4g} us, "
          f"ratio: {flush_us / write_us:.3g})  [flush / messages in the chunk; baseline: write_cdr]", flush=True)


if __name__ == "__main__":
    main()
