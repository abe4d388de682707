"""A sweep's summary (text, JSON) and its plots (matplotlib, Agg).

Plots, one PNG per metric (the first :data:`MAX_PLOTS` metrics, or those of ``--metrics``):

* one varied parameter: the metric against it (every row a point; a line through the grid);
* two grid parameters (and no random axis): a heat map of the metric over both;
* otherwise: the metric against each varied parameter, a scatter (the Monte Carlo's spread).

Rows that are not ok are left out of the plots and listed in the summary.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from feed_axis_sim.typing import FloatArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from feed_axis_sim.sweep.plan import SweepPlan
    from feed_axis_sim.sweep.runner import SweepOutcome
    from feed_axis_sim.sweep.space import GridAxis

__all__ = ["metric_columns", "summary", "format_summary", "plot_sweep", "MAX_PLOTS"]

MAX_PLOTS = 8
#: metrics the terminal summary shows (those that vary across the rows)
MAX_SHOWN = 12
_FIXED = ("variant", "status", "error", "wall_s")


def metric_columns(table: Sequence[dict[str, Any]], names: Sequence[str]) -> list[str]:
    """The table's metric columns (not the variant, the parameters, status, error, wall_s)."""
    if not table:
        return []
    return [c for c in table[0] if c not in _FIXED and c not in names]


def _numeric(table: Sequence[dict[str, Any]], col: str) -> bool:
    vals = [r[col] for r in table if r.get(col) is not None]
    return bool(vals) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


def summary(outcome: SweepOutcome, plan: SweepPlan) -> dict[str, Any]:
    """JSON-able summary: counts, rate, engine, files, and per numeric metric its min, median,
    max over the ok rows with the variant at the min (for ``kv``: the optimal kv per group)."""
    table = outcome.table
    ok = [r for r in table if r["status"] == "ok"]
    metrics: dict[str, Any] = {}
    for c in metric_columns(table, plan.space.names):
        if not _numeric(ok, c):
            continue
        pairs = [(r[c], r) for r in ok if r.get(c) is not None and math.isfinite(r[c])]
        if not pairs:
            continue
        v = np.array([p[0] for p in pairs], dtype=float)
        at = pairs[int(np.argmin(v))][1]
        metrics[c] = {"min": float(v.min()), "median": float(np.median(v)), "max": float(v.max()),
                      "min_at": {"variant": at["variant"], **{n: at[n] for n in plan.space.names}}}
    out: dict[str, Any] = {
        "out": str(outcome.out), "machine": plan.cfg.machine, "kind": plan.kind, "study": plan.study,
        "parameters": list(plan.space.names), "variants": outcome.total, "ran": outcome.ran,
        "rows": len(table), "counts": outcome.counts, "complete": outcome.complete,
        "interrupted": outcome.interrupted, "wall_time_s": outcome.wall_time_s,
        "variants_per_s": outcome.ran / outcome.wall_time_s if outcome.wall_time_s > 0 else None,
        "engine": {"scheduler": outcome.engine.scheduler, "local": outcome.engine.local,
                   "workers": outcome.engine.workers, "threads": outcome.engine.threads},
        "files": outcome.files, "metrics": metrics,
        "failed": [{"variant": r["variant"], "status": r["status"], "error": r["error"]}
                   for r in table if r["status"] != "ok"][:20],
    }
    if plan.kind == "kv":
        out["optimal_kv_per_min"] = _kv_optima(ok, plan)
    return out


def _kv_optima(ok: Sequence[dict[str, Any]], plan: SweepPlan) -> list[dict[str, Any]]:
    from feed_axis_sim.sweep.tasks import KV_PARAMETER
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in ok:
        groups.setdefault(plan.group_key({n: r[n] for n in plan.space.names}), []).append(r)
    out: list[dict[str, Any]] = []
    for g in groups.values():
        if "cost" not in g[0]:
            continue
        best = min(g, key=lambda r: r["cost"] if r["cost"] is not None and math.isfinite(r["cost"]) else math.inf)
        out.append({**{n: best[n] for n in plan.space.names if n != KV_PARAMETER},
                    "kv_per_min": best[KV_PARAMETER], "cost": best["cost"]})
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.5g}"
    return str(v)


def format_summary(s: dict[str, Any], plan: SweepPlan) -> str:
    """The summary as the terminal shows it."""
    what = f"--study {s['study']}" + (" (vectorised kv rows)" if s["kind"] == "kv" else "") if s["study"] else "--run"
    eng = s["engine"]
    where = (f"a local cluster of {eng['workers']} workers" if eng["local"]
             else f"{eng['workers']} workers at {eng['scheduler']}")
    counts = ", ".join(f"{n} {k}" for k, n in sorted(s["counts"].items(), key=lambda kv: kv[0] != "ok"))
    rate = f", {s['variants_per_s']:.3g} variants/s" if s["variants_per_s"] else ""
    lines = [f"sweep {s['machine']} {what}: {s['rows']} of {s['variants']} variants ({counts or 'none run'}) "
             f"in {s['wall_time_s']:.1f} s wall on {where}{rate}"]
    if s["interrupted"]:
        lines.append(f"  interrupted: the {s['rows']} rows done are kept; --resume {s['out']} runs the rest")
    elif not s["complete"]:
        lines.append(f"  incomplete: --resume {s['out']} runs the missing variants")
    for g in plan.space.grid:
        vals = g.values
        lines.append(f"  grid     {g.name}: {len(vals)} values, {_fmt(vals[0])} .. {_fmt(vals[-1])}")
    for r in plan.space.random:
        lines.append(f"  random   {r.name}: {r.spec}, {plan.space.samples} samples, seed {plan.space.seed}")
    varying = {k: m for k, m in s["metrics"].items() if m["max"] != m["min"]}
    shown = dict(list(varying.items())[:MAX_SHOWN])
    if shown:
        w = max(len(k) for k in shown)
        lines.append(f"  {'metric':{w}s}  {'min':>11s}  {'median':>11s}  {'max':>11s}   min at")
        for k, m in shown.items():
            at = ", ".join(f"{n}={_fmt(v)}" for n, v in m["min_at"].items() if n != "variant")
            lines.append(f"  {k:{w}s}  {m['min']:11.5g}  {m['median']:11.5g}  {m['max']:11.5g}   {at}")
    rest = len(s["metrics"]) - len(shown)
    if rest:
        lines.append(f"  ({rest} more metric columns{', constant' if len(varying) == len(shown) else ''}: "
                     "the table has them all)")
    for o in s.get("optimal_kv_per_min", []):
        group = ", ".join(f"{n}={_fmt(v)}" for n, v in o.items() if n not in ("kv_per_min", "cost"))
        lines.append(f"  optimal kv (min cost C){' at ' + group if group else ''}: {_fmt(o['kv_per_min'])} 1/min "
                     f"(C = {_fmt(o['cost'])})")
    for f in s["failed"]:
        lines.append(f"  variant {f['variant']}: {f['status']}: {f['error']}")
    files = s["files"]
    if files:
        lines.append(f"  table    {files.get('parquet')}, {files.get('csv')}")
    if s.get("plots"):
        lines.append(f"  plots    {', '.join(s['plots'])}")
    return "\n".join(lines)


def plot_sweep(table: Sequence[dict[str, Any]], plan: SweepPlan, out_dir: str | Path,
               metrics: Sequence[str] | None = None) -> list[str]:
    """The plots that fit the sweep (see the module docstring); returns their paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ok = [r for r in table if r["status"] == "ok"]
    names = list(plan.space.names)
    cols = [c for c in (metrics or metric_columns(table, names))
            if _numeric(ok, c) and len({r[c] for r in ok if r.get(c) is not None}) > 1][:MAX_PLOTS]
    num_names = [n for n in names if _numeric(ok, n)]
    if not ok or not cols or not num_names:
        return []
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[str] = []
    grid2 = len(plan.space.grid) == 2 and not plan.space.random and all(a.name in num_names for a in plan.space.grid)
    for c in cols:
        fig: Figure
        if grid2:
            fig = _heat_map(ok, plan.space.grid[0], plan.space.grid[1], c)
        else:
            fig, axes = plt.subplots(1, len(num_names), figsize=(5 * len(num_names), 4), squeeze=False)
            for ax, n in zip(axes[0], num_names):
                pts = sorted((r[n], r[c]) for r in ok if r.get(c) is not None)
                x, y = [p[0] for p in pts], [p[1] for p in pts]
                if len(names) == 1 and not plan.space.random:
                    ax.plot(x, y, "o-", color="tab:blue", ms=4)
                else:
                    ax.plot(x, y, "o", color="tab:blue", ms=3, alpha=0.6)
                ax.set_xlabel(n)
                ax.set_ylabel(c)
                ax.grid(alpha=0.3)
            fig.suptitle(f"{plan.cfg.machine}: {c} ({len(ok)} variants)")
        path = out / f"{_safe(c)}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(str(path))
    return paths


def _heat_map(ok: Sequence[dict[str, Any]], ax0: GridAxis, ax1: GridAxis, col: str) -> Figure:
    import matplotlib.pyplot as plt
    x, y = sorted(set(ax0.values)), sorted(set(ax1.values))
    z = np.full((len(y), len(x)), np.nan)
    ix = {v: i for i, v in enumerate(x)}
    iy = {v: i for i, v in enumerate(y)}
    for r in ok:
        if r.get(col) is not None and r[ax0.name] in ix and r[ax1.name] in iy:
            z[iy[r[ax1.name]], ix[r[ax0.name]]] = r[col]
    fig, ax = plt.subplots(figsize=(7, 5))
    m = ax.pcolormesh(_edges(x), _edges(y), z, shading="flat", cmap="viridis")
    fig.colorbar(m, ax=ax, label=col)
    ax.set_xlabel(ax0.name)
    ax.set_ylabel(ax1.name)
    ax.set_title(f"{col} over {ax0.name} x {ax1.name}")
    return fig


def _edges(v: Sequence[float]) -> FloatArray:
    a = np.asarray(v, dtype=float)
    if a.size == 1:
        return np.array([a[0] - 0.5, a[0] + 0.5])
    mid = 0.5 * (a[1:] + a[:-1])
    return np.concatenate([[a[0] - (mid[0] - a[0])], mid, [a[-1] + (a[-1] - mid[-1])]])


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in name)
