"""Bounded-memory statistics of long streams: loss accounting from sequence numbers, a
decimator for plots, and running peak / RMS / range per column."""
from __future__ import annotations

from collections import deque
from typing import Any, Mapping

import numpy as np

__all__ = ["SeqTracker", "Decimator", "RunningStats", "PLOT_POINTS"]

#: points kept per plotted signal (stride-doubling decimation)
PLOT_POINTS = 10_000


class SeqTracker:
    """Loss accounting of one stream from its sequence numbers, in arrival order.

    ``missing`` = sequence numbers between the first and the last one that never arrived,
    ``gaps`` = forward jumps by more than one, ``duplicates`` = a number seen before (within
    the last ``window`` numbers), ``out_of_order`` = a new number below the largest so far.
    """

    def __init__(self, window: int = 8192) -> None:
        self.window = window
        self.received = 0
        self.unique = 0
        self.first: int | None = None
        self.low: int | None = None
        self.high: int | None = None
        self.gaps = 0
        self.largest_gap = 0
        self.duplicates = 0
        self.out_of_order = 0
        self._recent: set[int] = set()
        self._order: deque[int] = deque()

    def add(self, seq: int) -> None:
        """Account for one arrived sequence number."""
        self.received += 1
        if seq in self._recent:
            self.duplicates += 1
            return
        if self.high is None:
            self.first = self.low = self.high = seq
        elif seq < self.high:
            self.out_of_order += 1
            self.low = seq if self.low is None else min(self.low, seq)
        else:
            if seq > self.high + 1:
                self.gaps += 1
                self.largest_gap = max(self.largest_gap, seq - self.high - 1)
            self.high = seq
        self.unique += 1
        self._recent.add(seq)
        self._order.append(seq)
        if len(self._order) > self.window:          # bounded memory
            self._recent.discard(self._order.popleft())

    def add_run(self, lo: int, hi: int) -> None:
        """Account for the numbers lo .. hi - 1 arrived in order (as :meth:`add` of each)."""
        for seq in range(lo, min(hi, lo + 1)):
            self.add(seq)                   # the first: gaps and order against what came before
        lo += 1
        if hi <= lo:
            return
        if self.high is not None and lo <= self.high:
            for seq in range(lo, hi):       # not a plain continuation: one by one
                self.add(seq)
            return
        self.received += hi - lo
        self.unique += hi - lo
        self.high = hi - 1
        keep = range(max(lo, hi - self.window), hi)
        self._order.extend(keep)
        self._recent.update(keep)
        while len(self._order) > self.window:
            self._recent.discard(self._order.popleft())

    def result(self, expected: int | None = None) -> dict[str, Any]:
        """The counts as a JSON-able dict; with ``expected`` (the number the stream should hold,
        seq 0 .. expected - 1) also ``missing_at_end``, the numbers after the last one received."""
        span = 0 if self.high is None or self.low is None else self.high - self.low + 1
        out = {"received": self.received, "first_seq": self.low, "last_seq": self.high,
               "missing": span - self.unique, "gaps": self.gaps, "largest_gap": self.largest_gap,
               "duplicates": self.duplicates, "out_of_order": self.out_of_order,
               "expected": expected,
               "missing_at_end": None if expected is None or self.high is None
               else max(0, expected - 1 - self.high)}
        return out


class Decimator:
    """Keeps at most ``capacity`` rows of a stream: every ``stride``-th sample, the stride
    doubling when the buffer fills (the kept samples are exact values at indices
    0, stride, 2 stride, ...). Memory is bounded whatever the length of the run."""

    def __init__(self, capacity: int = PLOT_POINTS) -> None:
        self.capacity = max(2, capacity)
        self.stride = 1
        self.count = 0
        self._cols: dict[str, list[np.ndarray]] = {}
        self._rows = 0

    def feed(self, cols: Mapping[str, np.ndarray]) -> None:
        """The next rows of the stream, columns by name of equal length (n,) or (n, width)."""
        n = len(next(iter(cols.values())))
        idx = np.arange(self.count, self.count + n)
        keep = np.flatnonzero(idx % self.stride == 0)
        self.count += n
        for k, v in cols.items():
            self._cols.setdefault(k, []).append(np.asarray(v)[keep])
        self._rows += keep.size
        while self._rows > self.capacity:
            self.stride *= 2
            self._compact()

    def _compact(self) -> None:
        rows = 0
        for k, parts in self._cols.items():
            arr = np.concatenate(parts)
            # kept indices are multiples of the old stride; keep the multiples of the new one
            arr = arr[::2]
            self._cols[k] = [arr]
            rows = arr.shape[0]
        self._rows = rows

    def arrays(self) -> dict[str, np.ndarray]:
        """The kept rows per column, at the stream indices 0, stride, 2 stride, ..."""
        return {k: np.concatenate(v) if v else np.zeros(0) for k, v in self._cols.items()}



class RunningStats:
    """Peak |x|, min, max, sum of squares and count per column."""

    def __init__(self) -> None:
        self.n = 0
        self.peak: np.ndarray | None = None
        self.lo: np.ndarray | None = None
        self.hi: np.ndarray | None = None
        self.sq: np.ndarray | None = None

    def feed(self, x: np.ndarray) -> None:
        """The next rows x, shape (n,) or (n, ...) flattened to (n, width); a new width restarts the statistics."""
        if x.shape[0] == 0:
            return
        x = x.reshape(x.shape[0], -1)
        a, lo, hi, sq = np.abs(x).max(axis=0), x.min(axis=0), x.max(axis=0), (x * x).sum(axis=0)
        if self.peak is None or self.lo is None or self.hi is None or self.sq is None \
                or self.peak.shape != a.shape:
            if self.peak is not None:           # a width change: keep the new width
                self.n = 0
            self.peak, self.lo, self.hi, self.sq = a, lo, hi, sq
        else:
            self.peak = np.maximum(self.peak, a)
            self.lo = np.minimum(self.lo, lo)
            self.hi = np.maximum(self.hi, hi)
            self.sq = self.sq + sq
        self.n += x.shape[0]

    def peak_list(self) -> list[float]:
        """Peak |x| per column ([] before any data)."""
        return [] if self.peak is None else self.peak.tolist()

    def rms_list(self) -> list[float]:
        """RMS per column ([] before any data)."""
        return [] if self.sq is None else np.sqrt(self.sq / max(self.n, 1)).tolist()

    def p2p_list(self) -> list[float]:
        """Peak-to-peak range max - min per column ([] before any data)."""
        return [] if self.hi is None else (self.hi - self.lo).tolist()

