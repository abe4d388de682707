"""Comparison of two recorded runs: aligned by header stamp, topic by topic, the largest and
the RMS difference per signal (``topic.field[index]``) with an ``exceeds`` flag."""
from __future__ import annotations

import dataclasses
import heapq
import math
from collections import deque
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from feed_axis_sim.analysis.analyzer import PRIORITY, REORDER_WINDOW, SCHEMA, json_safe, topic_base
from feed_axis_sim.bag.reader import ReadState, iter_bag

__all__ = ["compare"]


_SKIP_FIELDS = {"header", "seq"}


def _layout(msg: Any) -> list[tuple[str, int]]:
    """Numeric fields of a message and their widths, in declaration order."""
    out = []
    names = [f.name for f in dataclasses.fields(msg)] if dataclasses.is_dataclass(msg) else list(vars(msg))
    for name in names:
        # ROS 2 constants are UPPER_CASE (rosbags keeps them as fields); fields are lower case
        if name in _SKIP_FIELDS or name.startswith("_") or name == "stamp_ns" or name.isupper():
            continue
        v = getattr(msg, name)
        if isinstance(v, (str, bytes)) or (isinstance(v, (list, tuple)) and v and isinstance(v[0], str)):
            continue
        if isinstance(v, (bool, int, float, np.generic)):
            out.append((name, 0))
        elif isinstance(v, (np.ndarray, list, tuple)) and len(v):      # an empty array carries no signal
            out.append((name, len(v)))
    return out


def _vector(msg: Any, layout: list[tuple[str, int]]) -> np.ndarray:
    parts = []
    for name, _ in layout:
        parts.append(np.atleast_1d(np.asarray(getattr(msg, name), dtype=float)))
    return np.concatenate(parts) if parts else np.zeros(0)


def _signal_names(base: str, layout: list[tuple[str, int]]) -> list[str]:
    names = []
    for name, w in layout:
        names += [f"{base}.{name}"] if w == 0 else [f"{base}.{name}[{j}]" for j in range(w)]
    return names


class _TimeOrdered:
    """A bag's stream topics in time order (the reorder window of the analysis)."""

    def __init__(self, path: Path, window: int = REORDER_WINDOW) -> None:
        self.state = ReadState()
        self.it = iter_bag(path, self.state)
        self.window = window

    def __iter__(self) -> Iterator[tuple[int, str, Any]]:
        heap: list[tuple[int, int, int, str, Any]] = []
        c = 0
        for topic, stamp, msg in self.it:
            b = topic_base(topic)
            if b not in PRIORITY or b == "run_status":       # events with wall times: not compared
                continue
            heapq.heappush(heap, (stamp, PRIORITY[b], c, b, msg))
            c += 1
            if len(heap) > self.window:
                s, _, _, bb, m = heapq.heappop(heap)
                yield s, bb, m
        while heap:
            s, _, _, bb, m = heapq.heappop(heap)
            yield s, bb, m


class _Diff:
    def __init__(self, names: list[str]) -> None:
        self.names = names
        w = len(names)
        self.n = 0
        self.max_abs = np.zeros(w)
        self.sq = np.zeros(w)
        self.lo = np.full(w, np.inf)
        self.hi = np.full(w, -np.inf)
        self.absmax = np.zeros(w)

    def add(self, a: np.ndarray, b: np.ndarray) -> None:
        """One pair of rows, shape (width,): |a - b| into the max and the sum of squares (NaN in both
        counts as equal, in one as an infinite difference), and both into the value ranges."""
        d = np.abs(a - b)
        d = np.where(np.isnan(d), np.where(np.isnan(a) & np.isnan(b), 0.0, np.inf), d)
        self.n += 1
        self.max_abs = np.maximum(self.max_abs, d)
        self.sq += d * d
        for x in (a, b):
            self.lo = np.fmin(self.lo, x)
            self.hi = np.fmax(self.hi, x)
            self.absmax = np.fmax(self.absmax, np.abs(x))


def compare(bag_a: str | Path, bag_b: str | Path, tolerance: float | None = None, *,
            absolute: bool = False, missing: float = 0.0) -> dict[str, Any]:
    """Align two runs by header stamp and report, per signal, the largest and RMS difference.

    Parameters
    ----------
    bag_a, bag_b : path
        The runs (bag folders or .mcap files).
    tolerance : float, optional
        Allowed difference. Relative (default): a signal exceeds when its largest
        difference is above ``tolerance`` times its scale (the larger range of the two
        runs; the largest magnitude if both are constant; 1 if that is zero). Default 1e-9,
        the project's lockstep-equals-batch criterion.
    absolute : bool
        Take ``tolerance`` in the signal's own SI unit instead.
    missing : float
        Share of a topic's samples that may be in one run only (default 0). A realtime run
        against its lockstep run: the ticks the plant caught up late were never published.

    Returns
    -------
    dict
        ``exceeds`` (any signal beyond the tolerance, or samples present in only one run),
        ``signals`` (``topic.field[index]`` -> ``max_abs``, ``rms``, ``scale``, ``max_rel``,
        ``exceeds``), ``topics`` (matched / only_a / only_b counts), ``worst`` (top 10).
    """
    tol = 1e-9 if tolerance is None else float(tolerance)
    sa, sb = _TimeOrdered(Path(bag_a)), _TimeOrdered(Path(bag_b))
    ia, ib = iter(sa), iter(sb)
    pend: dict[str, tuple[deque[tuple[int, Any]], deque[tuple[int, Any]]]] = {}
    diffs: dict[str, _Diff] = {}
    layouts: dict[str, list[tuple[str, int]]] = {}
    counts: dict[str, dict[str, int]] = {}
    mismatch: set[str] = set()
    only: set[str] = set()          # fields one run's definitions lack: reported, not compared

    def topic(b: str) -> tuple[deque[tuple[int, Any]], deque[tuple[int, Any]]]:
        if b not in pend:
            pend[b] = (deque(), deque())
            counts[b] = {"matched": 0, "only_a": 0, "only_b": 0}
        return pend[b]

    def arrive(side: int, stamp: int, b: str, msg: Any) -> None:
        mine, other = topic(b)[side], topic(b)[1 - side]
        while other and other[0][0] < stamp:        # the other run has no sample at that stamp
            other.popleft()
            counts[b]["only_b" if side == 0 else "only_a"] += 1
        if other and other[0][0] == stamp:
            _, omsg = other.popleft()
            ma, mb = (msg, omsg) if side == 0 else (omsg, msg)
            if b not in layouts:
                # fields of both runs' definitions (a bag of an older .msg lacks the new ones)
                la, lb = _layout(ma), _layout(mb)
                layouts[b] = [f for f in la if f in lb]
                only.update(f"{b}.{n} (only in {'A' if (n, w) in la else 'B'})"
                            for n, w in la + lb if (n, w) not in layouts[b])
                diffs[b] = _Diff(_signal_names(b, layouts[b]))
            va, vb = _vector(ma, layouts[b]), _vector(mb, layouts[b])
            if va.shape != vb.shape or va.shape != diffs[b].max_abs.shape:
                mismatch.add(f"{b} (array lengths changed)")
            else:
                diffs[b].add(va, vb)
            counts[b]["matched"] += 1
        else:
            mine.append((stamp, msg))

    na = nb = None
    na = next(ia, None)
    nb = next(ib, None)
    while na is not None or nb is not None:
        # advance the run that is behind in time, so the pending queues stay short
        if na is not None and (nb is None or na[0] <= nb[0]):
            arrive(0, *na)
            na = next(ia, None)
        elif nb is not None:
            arrive(1, *nb)
            nb = next(ib, None)
    for b, (qa, qb) in pend.items():
        counts[b]["only_a"] += len(qa)
        counts[b]["only_b"] += len(qb)

    signals: dict[str, Any] = {}
    for b, d in diffs.items():
        rng = np.where(np.isfinite(d.hi - d.lo), d.hi - d.lo, 0.0)
        scale = np.where(rng > 0, rng, np.where(d.absmax > 0, d.absmax, 1.0))
        for j, name in enumerate(d.names):
            mx = float(d.max_abs[j])
            rel = mx / float(scale[j])
            limit = tol if absolute else tol * float(scale[j])
            signals[name] = {"max_abs": mx, "rms": math.sqrt(d.sq[j] / max(d.n, 1)),
                             "scale": float(scale[j]), "max_rel": rel, "exceeds": bool(mx > limit)}
    samples_differ = any(c["only_a"] + c["only_b"] > missing * (c["matched"] + c["only_a"] + c["only_b"])
                         for c in counts.values())
    exceeds = samples_differ or bool(mismatch) or any(s["exceeds"] for s in signals.values())
    worst = sorted(signals.items(), key=lambda kv: -(kv[1]["max_abs"] if absolute else kv[1]["max_rel"]))[:10]
    out: dict[str, Any] = json_safe({
        "schema": SCHEMA, "bag_a": str(bag_a), "bag_b": str(bag_b),
        "tolerance": tol, "relative": not absolute,
        "exceeds": exceeds, "samples_differ": samples_differ,
        "layout_mismatch": sorted(mismatch), "fields_not_compared": sorted(only),
        "truncated": {"a": not sa.state.complete, "b": not sb.state.complete},
        "topics": counts, "signals": signals,
        "worst": [{"signal": k, **v} for k, v in worst if v["max_abs"] > 0],
    })
    return out
