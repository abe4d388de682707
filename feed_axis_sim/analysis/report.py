"""One self-contained HTML page of an analysed run: tables of the metrics, figures inlined
as base64 PNG (no external files, no scripts), so it can be mailed or archived as it is."""
from __future__ import annotations

import base64
import html
import io
from pathlib import Path
from typing import Any, Mapping

__all__ = ["write_report", "render_report"]

_CSS = """body{font-family:sans-serif;margin:2em;max-width:70em}table{border-collapse:collapse;margin:0.5em 0 1.5em}
td,th{border:1px solid #bbb;padding:2px 8px;text-align:right}th{background:#eee}td:first-child,th:first-child{text-align:left}
img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}.warn{color:#a00}"""


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x) for x in v)
    return html.escape(str(v))


def _table(rows: list[tuple[str, Any]], head: tuple[str, str] = ("quantity", "value")) -> str:
    body = "".join(f"<tr><td>{html.escape(k)}</td><td>{_fmt(v)}</td></tr>" for k, v in rows)
    return f"<table><tr><th>{head[0]}</th><th>{head[1]}</th></tr>{body}</table>"


def _section(title: str, data: Mapping[str, Any] | None, skip: tuple[str, ...] = ()) -> str:
    if not data:
        return ""
    rows = [(k, v) for k, v in data.items() if k not in skip and not isinstance(v, dict)]
    return f"<h2>{html.escape(title)}</h2>" + _table(rows)


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def render_report(result: Mapping[str, Any], figures: Mapping[str, Any] | None = None) -> str:
    """The HTML text for ``result`` (of :func:`~feed_axis_sim.analysis.analyzer.analyze`) and figures."""
    r = result
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>run analysis: "
             f"{html.escape(str(r.get('bag')))}</title><style>{_CSS}</style></head><body>",
             f"<h1>Run analysis: {html.escape(str(r.get('machine', '')))}</h1>",
             _table([("bag", r.get("bag")), ("clock mode", r.get("clock_mode")),
                     ("axes", r.get("axes")), ("simulated time [s]", r.get("sim_time_s")),
                     ("complete (footer read)", r.get("complete")), ("read error", r.get("read_error")),
                     ("schema", r.get("schema"))])]
    if r.get("truncated"):
        parts.append("<p class='warn'>The recording has no footer (writer killed?): analysed up to "
                     "its last complete chunk.</p>")
    parts.append("<h2>Samples</h2>" + _table(list((r.get("samples") or {}).items()), ("topic", "messages")))
    parts.append(_section("Following error [m] (per axis)", r.get("following_error")))
    mv = r.get("moves") or {}
    parts.append(_section("Moves", mv, skip=("list",)))
    if mv.get("list"):
        cols = ["axis", "start_s", "end_s", "distance_m", "settle_time_s", "settle_after_end_s",
                "energy_motoring_J", "following_error_peak_m"]
        head = "".join(f"<th>{c}</th>" for c in cols)
        body = "".join("<tr>" + "".join(f"<td>{_fmt(m.get(c))}</td>" for c in cols) + "</tr>"
                       for m in mv["list"][:200])
        parts.append(f"<table><tr>{head}</tr>{body}</table>")
    parts.append(_section("TCP deviation (X, Y, Z)", r.get("tcp_deviation")))
    parts.append(_section("Energy (motoring intervals only)", r.get("energy")))
    parts.append(_section("Drive", r.get("drive")))
    msgs = r.get("messages") or {}
    if msgs:
        cols = ["received", "first_seq", "last_seq", "missing", "gaps", "largest_gap", "duplicates",
                "out_of_order", "expected", "missing_at_end"]
        head = "<th>topic</th>" + "".join(f"<th>{c}</th>" for c in cols)
        body = "".join(f"<tr><td>{html.escape(t)}</td>" + "".join(f"<td>{_fmt(v.get(c))}</td>" for c in cols)
                       + "</tr>" for t, v in msgs.items())
        parts.append(f"<h2>Messages (loss from sequence numbers)</h2><table><tr>{head}</tr>{body}</table>")
    if r.get("loop"):
        parts.append(_section("Loop timing (realtime)", r["loop"]))
    fr = r.get("frf")
    if fr:
        parts.append(_section("FRF estimate", {k: v for k, v in fr.items() if k != "axes"}))
    for name, fig in (figures or {}).items():
        parts.append(f"<h2>{html.escape(name.replace('_', ' '))}</h2>"
                     f"<img alt='{html.escape(name)}' src='data:image/png;base64,{_png(fig)}'>")
    parts.append("</body></html>")
    return "\n".join(p for p in parts if p)


def write_report(path: str | Path, result: Mapping[str, Any], figures: Mapping[str, Any] | None = None) -> Path:
    """Write the page to ``path`` (folders created); return the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(render_report(result, figures), encoding="utf-8")
    return p
