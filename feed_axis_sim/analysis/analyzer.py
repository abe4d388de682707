"""The streaming analysis of a run: one pass over a bag (or over a batch run's records), in
bounded memory, to the JSON-able dict of metrics an engineer wants (keys in ``docs/analysis.md``).

:func:`analyze` reads a bag once; :func:`analyze_records` computes the same dict from a batch
run's records (``simulate(...).records``) through the same code: messages and records are
both "objects with the message field names", merged into the same time order and cut into
the same column blocks (:mod:`feed_axis_sim.bag.columns`), so the metrics of a bag and of the
batch run that wrote it are equal to the bit; :func:`analyze_columns` feeds a compiled batch
run's columns into the same blocks, without a record per sample. The engine that folds the
blocks into the metrics is :mod:`feed_axis_sim.analysis.block_analysis`.

The stream is read straight from the ``.mcap`` with ``mcap``'s non-seeking stream reader,
so a recording whose writer was killed (no summary, no footer, no metadata.yaml) is still
analysed up to its last complete chunk; the result then says ``"truncated": true``.
Messages stay raw CDR until a block of one topic is full. Running statistics and decimated
arrays (for the plots) are kept, never every message.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from feed_axis_sim.analysis.run_info import RunInfo, bag_run_info, config_run_info
from feed_axis_sim.analysis.block_analysis import (BLOCK, MAX_LISTED_MOVES, PRIORITY, REORDER_WINDOW, SCHEMA,
                                                   _Analyzer, topic_base)
from feed_axis_sim.analysis.streaming import PLOT_POINTS, SeqTracker
from feed_axis_sim.bag.columns import ColumnBlock
from feed_axis_sim.bag.errors import BagError
from feed_axis_sim.bag.reader import ReadState, iter_payloads
from feed_axis_sim.basics.timebase import NS_PER_S

__all__ = ["Analysis", "TopicColumns", "analyze", "analyze_run", "analyze_records", "analyze_columns", "json_safe",
           "topic_base", "SCHEMA", "BLOCK", "REORDER_WINDOW", "PRIORITY", "MAX_LISTED_MOVES"]


@dataclass
class Analysis:
    """Result of :func:`analyze_run`: the JSON-able ``result`` and the decimated ``series``
    (numpy arrays for the plots: ``state.*`` at the state ticks, ``tcp.*`` at the monitor ticks)."""

    result: dict[str, Any]
    series: dict[str, np.ndarray]
    frf: dict[str, Any] | None = None


def _run(source: Iterable[tuple[str, int, int, Any, str]], info: RunInfo, **kw: Any) -> _Analyzer:
    an = _Analyzer(info, **kw)
    feed = an.feed
    for topic, stamp, seq, payload, node in source:
        feed(topic, stamp, seq, payload, node)
    an.finish()
    return an


def _frf_result(an: _Analyzer) -> dict[str, Any] | None:
    if not an.frf_request:
        return None
    if an.welch is None:
        return {"error": "no setpoint/state pairs to estimate from", "segments": 0}
    out: dict[str, Any] = {"input": "setpoint position (held at the state ticks)",
                           "output": "state.load_position", "estimator": "H1, Welch, Hann, 50 % overlap, linear detrend",
                           "axes": []}
    for i, w in enumerate(an.welch):
        f, H, coh = w.result()
        out["nperseg"] = w.nperseg
        out["fs_hz"] = w.fs
        ax = {"axis": i, "segments": w.segments}
        if w.segments:
            ax.update({"f_hz": f.tolist(), "magnitude": np.abs(H).tolist(),
                       "phase_deg": np.degrees(np.angle(H)).tolist(), "coherence": coh.tolist()})
        out["axes"].append(ax)
    return out


def json_safe(v: Any) -> Any:
    """The result with NaN / inf replaced by None (strict JSON) and numpy scalars as Python ones."""
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def analyze_run(bag_path: str | Path, *, settle_band: float | None = None, frf: int | bool = False,
                plot_points: int = PLOT_POINTS) -> Analysis:
    """Stream a bag once: the result dict and the decimated series for plots.

    Parameters
    ----------
    bag_path : path
        Bag folder (metadata.yaml + one .mcap) or the .mcap file itself.
    settle_band : float, optional
        Band [m] for the settling time; default the run's ``monitor.tolerance``, else 10 um.
    frf : bool or int
        Estimate the FRF setpoint position -> load position; an int sets ``nperseg``.
    plot_points : int
        Points kept per plotted signal.
    """
    path = Path(bag_path)
    info = bag_run_info(path)
    state = ReadState()
    try:
        an = _run(iter_payloads(path, state), info, settle_band=settle_band, frf=frf, plot_points=plot_points)
    except BagError:
        raise
    except (KeyError, AttributeError, TypeError, ValueError) as err:      # a foreign bag, or foreign samples in it
        raise BagError(f"cannot analyse '{path}': {type(err).__name__}: {err}") from err
    res = an.result()
    res = {"bag": str(path), "complete": state.complete, "truncated": not state.complete,
           "read_error": state.error or None, **res}
    fr = _frf_result(an)
    res["frf"] = fr
    res = json_safe(res)
    series = {**an.dec_state.arrays(), **an.dec_tcp.arrays()}
    return Analysis(res, series, fr)


def analyze_records(records: Mapping[str, Sequence[Any]], info: RunInfo | Any, *,
                    settle_band: float | None = None, frf: int | bool = False,
                    plot_points: int = PLOT_POINTS) -> Analysis:
    """The same analysis over a batch run's records (``simulate(...).records``).

    ``info`` is a :class:`RunInfo` or the RunConfig of the run. The records are merged into
    the order a bag is read in (by stamp, setpoint first at equal stamps), so the metrics
    equal those of the run's bag.
    """
    if not isinstance(info, RunInfo):
        info = config_run_info(info)
    items = []
    for topic, recs in records.items():
        b = topic_base(topic)
        if b not in PRIORITY:
            continue
        for r in recs:
            items.append((r.stamp_ns, PRIORITY[b], r.seq, b, r))
    items.sort(key=lambda x: x[:3])
    an = _run(((f"/{it[3]}", it[0], int(it[2]), it[4], str(getattr(it[4], "node", ""))) for it in items),
              info, settle_band=settle_band, frf=frf, plot_points=plot_points)
    res = {"bag": None, "complete": True, "truncated": False, "read_error": None, **an.result()}
    fr = _frf_result(an)
    res["frf"] = fr
    res = json_safe(res)
    return Analysis(res, {**an.dec_state.arrays(), **an.dec_tcp.arrays()}, fr)


@dataclass(frozen=True)
class TopicColumns:
    """One topic of a batch run as columns: stamps [ns] (seq 0 .. n - 1 one period apart),
    the first record (for the fields read from it) and the analysed fields, float64
    (n,) or (n, width), the values :func:`~feed_axis_sim.bag.columns.columns_of` gives of the records."""

    stamps: np.ndarray
    first: Any
    cols: Mapping[str, np.ndarray]

    def block(self, lo: int, hi: int) -> ColumnBlock:
        """Messages lo .. hi - 1 as a column block."""
        t = self.stamps[lo:hi]
        cols = {name: c[lo:hi] for name, c in self.cols.items()}
        cols["header.stamp.sec"], cols["header.stamp.nanosec"] = t // NS_PER_S, t % NS_PER_S
        return ColumnBlock(cols=cols, first=self.first, n=hi - lo)


def analyze_columns(columns: Mapping[str, TopicColumns], info: RunInfo | Any, *,
                    settle_band: float | None = None, frf: int | bool = False,
                    plot_points: int = PLOT_POINTS) -> Analysis:
    """The same analysis over a compiled batch run's columns, without a record per sample.

    The blocks are cut as :func:`analyze_records` and :func:`analyze` cut them (``BLOCK``
    messages of a topic; the setpoints up to a state block's last stamp before it), so the
    result equals theirs to the bit.
    """
    if not isinstance(info, RunInfo):
        info = config_run_info(info)
    an = _Analyzer(info, settle_band=settle_band, frf=frf, plot_points=plot_points)
    for b, tc in columns.items():
        key = f"/{b}"
        an.topics.setdefault(b, key)
        tracker = an.seq[key] = SeqTracker()
        tracker.add_run(0, len(tc.stamps))
        an.counts[b] = len(tc.stamps)
    sp, st = columns.get("setpoint"), columns.get("state")
    n_sp = 0 if sp is None else len(sp.stamps)
    j = 0
    n_st = 0 if st is None else len(st.stamps)
    for lo in range(0, max(n_st, *(len(c.stamps) for c in columns.values())), an.block):
        if st is not None and lo < n_st:
            hi = min(n_st, lo + an.block)
            if sp is not None:
                j1 = int(np.searchsorted(sp.stamps, st.stamps[hi - 1], side="right"))
                for a in range(j, j1, an.block):
                    an._block_setpoint(sp.block(a, min(j1, a + an.block)))
                j = j1
            an._block_state(st.block(lo, hi))
        for b in ("command", "tcp_deviation"):
            other = columns.get(b)
            if other is not None and lo < len(other.stamps):
                getattr(an, f"_block_{b}")(other.block(lo, min(len(other.stamps), lo + an.block)))
    if sp is not None:
        for a in range(j, n_sp, an.block):
            an._block_setpoint(sp.block(a, min(n_sp, a + an.block)))
    an.finish()
    res = {"bag": None, "complete": True, "truncated": False, "read_error": None, **an.result()}
    fr = _frf_result(an)
    res["frf"] = fr
    res = json_safe(res)
    return Analysis(res, {**an.dec_state.arrays(), **an.dec_tcp.arrays()}, fr)


def analyze(bag_path: str | Path, *, plot_dir: str | Path | None = None, report: str | Path | None = None,
            frf: int | bool = False, settle_band: float | None = None) -> dict[str, Any]:
    """Analyse a recorded run: metrics (JSON-able dict), optionally PNG plots and an HTML report.

    Parameters
    ----------
    bag_path : path
        Bag folder or .mcap file; a recording whose writer was killed is read up to its
        last complete chunk.
    plot_dir : path, optional
        Write the PNG figures there (``plots`` lists them).
    report : path, optional
        Write one self-contained HTML page (figures embedded) there.
    frf : bool or int
        Estimate the FRF setpoint position -> load position (H1, Welch); an int sets nperseg.
    settle_band : float, optional
        Settling band [m]; default the run's ``monitor.tolerance``.

    Returns
    -------
    dict
        Keys documented in ``docs/analysis.md`` (``schema`` names the version).
    """
    a = analyze_run(bag_path, settle_band=settle_band, frf=frf)
    res = a.result
    figs = None
    if plot_dir is not None or report is not None:
        from feed_axis_sim.analysis.plots import make_figures, save_figures
        figs = make_figures(a)
        if plot_dir is not None:
            res["plots"] = [str(p) for p in save_figures(figs, plot_dir)]
    if report is not None:
        from feed_axis_sim.analysis.report import write_report
        res["report"] = str(write_report(report, res, figs or {}))
    if figs:
        import matplotlib.pyplot as plt
        for f in figs.values():
            plt.close(f)
    return res
