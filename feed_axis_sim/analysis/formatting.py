"""Text summaries for a terminal (the CLI without --json) of an analysis and of a comparison."""
from __future__ import annotations

from typing import Any, Mapping

__all__ = ["format_analysis", "format_comparison"]


def _um(v: list[float | None] | None) -> str:
    return ", ".join("-" if x is None else f"{x * 1e6:.2f}" for x in (v or [])) or "-"


def format_analysis(res: Mapping[str, Any]) -> str:
    """A few lines for a terminal: the headline metrics of :func:`analyze`."""
    fe, mv, en, dr = res["following_error"], res["moves"], res["energy"], res["drive"]
    lines = [f"{res.get('machine') or '?'} ({res.get('clock_mode') or '?'}): {res.get('sim_time_s') or 0:.3f} s, "
             f"axes {', '.join(res.get('axes') or []) or '-'}, bag {res.get('bag')}"
             + ("  [TRUNCATED: no footer, read to the last complete chunk]" if res.get("truncated") else ""),
             f"  following error        peak {_um(fe['peak_m'])} um, RMS {_um(fe['rms_m'])} um, "
             f"standstill peak {_um(fe['standstill_peak_m'])} um",
             f"  moves                  {mv['count']} (band {mv['band_m'] * 1e6:.1f} um), settling max "
             + ", ".join("-" if x is None else f"{x * 1e3:.1f}" for x in mv["settle_time_max_s"]) + " ms"
             + (f", unsettled {mv['unsettled']}" if any(mv["unsettled"]) else "")]
    tcp = res.get("tcp_deviation")
    if tcp:
        lines.append(f"  TCP deviation (x,y,z)  peak {_um(tcp['peak_m'])} um, p2p {_um(tcp['p2p_m'])} um, "
                     f"over tolerance {', '.join(f'{x:.3f}' for x in tcp['time_over_tolerance_s'])} s")
    per = f", {en['per_cycle_mean_J']:.4g} J per cycle ({en['cycles']})" if en.get("cycles") else ""
    lines.append(f"  energy (motoring)      {en['motoring_J']:.4g} J{per}")
    lines.append(f"  torque peak / RMS      {', '.join(f'{x:.3g}' for x in dr['torque_peak_Nm'])} / "
                 f"{', '.join(f'{x:.3g}' for x in dr['torque_rms_Nm'])} N m; current peak "
                 f"{', '.join(f'{x:.3g}' for x in dr['current_peak_A'])} A")
    lost = {k: v for k, v in res["messages"].items()
            if v["missing"] or v["duplicates"] or v["out_of_order"] or v.get("missing_at_end")}
    lines.append("  messages               " + ("no loss" if not lost else "; ".join(
        f"{k}: missing {v['missing']}, dup {v['duplicates']}, late {v['out_of_order']}"
        + (f", cut at end {v['missing_at_end']}" if v.get("missing_at_end") else "") for k, v in lost.items())))
    if res.get("loop"):
        lp = res["loop"]
        lines.append("  loop (realtime)        " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                                         for k, v in lp.items() if not isinstance(v, dict)))
    if res.get("frf"):
        for ax in res["frf"].get("axes", []):
            lines.append(f"  FRF axis {ax['axis']}             {ax['segments']} segments of "
                         f"{res['frf'].get('nperseg')} samples")
    for key in ("plots", "report"):
        if res.get(key):
            lines.append(f"  {key:<22} {res[key] if key == 'report' else ', '.join(res[key])}")
    return "\n".join(lines)


def format_comparison(res: Mapping[str, Any]) -> str:
    """A few lines for a terminal: verdict and the worst signals of :func:`compare`."""
    kind = "relative to the signal's range" if res["relative"] else "absolute"
    lines = [f"compare {res['bag_a']} vs {res['bag_b']}: "
             + ("EXCEEDS" if res["exceeds"] else "within") + f" tolerance {res['tolerance']:g} ({kind})"]
    for t, c in res["topics"].items():
        if c["only_a"] or c["only_b"]:
            lines.append(f"  {t}: {c['matched']} matched, {c['only_a']} only in A, {c['only_b']} only in B")
    for w in res["worst"]:
        lines.append(f"  {w['signal']:<32} max {w['max_abs']:.4g}  RMS {w['rms']:.4g}  "
                     f"(rel {w['max_rel']:.3g})" + ("  EXCEEDS" if w["exceeds"] else ""))
    if not res["worst"]:
        lines.append("  every compared signal is identical")
    for f in res.get("fields_not_compared", []):
        lines.append(f"  not compared: {f}")
    for f in res.get("layout_mismatch", []):
        lines.append(f"  layout mismatch: {f}")
    return "\n".join(lines)

