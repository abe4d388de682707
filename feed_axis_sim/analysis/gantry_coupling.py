"""The gantry's axis-coupling study (seed paper 002, Figs. 10-11, 13) and its criterion.

* :func:`gantry_coupling` -> rows ``{moving, dev_um: {x, y, z}, ...}``: peak-to-peak of the
  TCP deviation (dynamic + gravity sag) per direction and per acceleration/braking window
  for the paper's speed profile; :func:`coupling_verdict` sets them against the paper.
* :func:`coupling_corners` runs it over the start positions and damping, :func:`coupling_criterion`
  checks every pair, ordering and ratio of the criterion there.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from feed_axis_sim.analysis.gantry_prescribed import AxisMotion, simulate_prescribed
from feed_axis_sim.control.gantry_profiles import PaperSpeedProfile
from feed_axis_sim.models.gantry_dynamics import GantryStructure
from feed_axis_sim.models.gantry_params import GantryParams
from feed_axis_sim.typing import FloatArray

__all__ = ["PAPER_COUPLING_UM", "COUPLING_WINDOWS_S", "COUPLING_BANDS_UM", "COUPLING_UNREACHABLE", "CouplingRow",
           "CouplingResult", "gantry_coupling", "coupling_verdict", "format_coupling", "COUPLING_CORNERS",
           "coupling_corners", "coupling_criterion", "format_criterion"]

#: Figs. 10-11 (text of Section 5): cross-axis TCP deviations [µm] the paper reports
PAPER_COUPLING_UM: dict[str, dict[str, float]] = {
    "x": {"y": 30.0, "z": 3.0}, "y": {"z": 38.0, "x": 2.8}, "z": {"y": 25.0, "x": 2.5},
    "xy": {"z": 40.0}, "xz": {"y": 52.0}, "yz": {"x": 0.0},
}


#: the acceleration and braking windows of the paper's profile [s] (Section 5): accelerate, brake,
#: reverse accelerate, reverse brake
COUPLING_WINDOWS_S: tuple[tuple[float, float], ...] = ((0.5, 0.6), (0.9, 1.0), (1.5, 1.6), (1.9, 2.0))

#: acceptance bands of the coupling study [µm] per (move, direction): the dominant pairs within 1.5x
#: of the paper (Section 5.1-5.2), the small ones "a few µm" (0.8-9 µm; the paper's Y-Z -> X "so
#: small that can be ignored")
COUPLING_BANDS_UM: dict[tuple[str, str], tuple[float, float]] = {
    ("y", "z"): (38.0 / 1.5, 38.0 * 1.5), ("z", "y"): (25.0 / 1.5, 25.0 * 1.5), ("xy", "z"): (40.0 / 1.5, 40.0 * 1.5),
    ("x", "z"): (0.8, 9.0), ("y", "x"): (0.8, 9.0), ("z", "x"): (0.8, 9.0), ("yz", "x"): (0.8, 9.0),
}
#: the pairs the paper reports that no consistent model reaches (docs/gantry.md, "Coupling")
COUPLING_UNREACHABLE: dict[tuple[str, str], str] = {
    ("x", "y"): "X -> Y and Y -> X both run through the beam yaw (TCP y = x2g φ1z, TCP x = -y_TCP φ1z under the "
                "yaw moment (m2+m3+m4) x2g ÿ1g; appendix A.1, A.4, A.12): their ratio is the lever ratio, about 1 "
                "whatever the yaw stiffness, not the paper's 30 / 2.8 = 10.7",
    ("xz", "y"): "the paper's 52 µm is about X -> Y + Z -> Y (30 + 25) and inherits the X -> Y gap (lever identity of "
                 "A.1, A.4, A.12)",
}


@dataclass(frozen=True)
class CouplingRow:
    """One move of the coupling study: the TCP deviation's peak-to-peak per direction [µm]."""

    moving: str                       # "x", "y", "z", "xy", "xz", "yz"
    dev_um: dict[str, float]          # peak-to-peak of the whole TCP deviation (dynamic + sag) per direction [µm]
    dynamic_um: dict[str, float]      # peak-to-peak of the dynamic (elastic) part A4(g) q [µm]
    sag_um: dict[str, float]          # peak-to-peak of the gravity sag at the current configuration [µm]
    windows_um: dict[str, tuple[float, ...]]   # peak-to-peak of dev in each of COUPLING_WINDOWS_S [µm]


@dataclass(frozen=True)
class CouplingResult:
    """The coupling study: its rows, start position [mm] and the deviation traces [µm]."""

    rows: tuple[CouplingRow, ...]
    start_mm: tuple[float, float, float]
    t: FloatArray                     # (n,) [s]
    traces_um: dict[str, FloatArray]  # moving -> (n, 3) whole TCP deviation (dynamic + sag) [µm]
    sag_um: dict[str, FloatArray]     # moving -> (n, 3) the gravity-sag part [µm]


def _motion(moving: str, start: tuple[float, float, float], v: float) -> AxisMotion:
    """The paper's speed profile (peak speed v [m/s]) on the axes in ``moving`` from ``start`` [m]."""
    prof = {ax: PaperSpeedProfile(v=v, start=start["xyz".index(ax)]) for ax in moving}

    def f(t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        pos, vel, acc = list(start), [0.0] * 3, [0.0] * 3
        for ax, pr in prof.items():
            j = "xyz".index(ax)
            pos[j], vel[j], acc[j] = pr.sample(t)
        return np.array(pos), np.array(vel), np.array(acc)
    return f


def _p2p(d: FloatArray) -> dict[str, float]:
    pp = d.max(axis=0) - d.min(axis=0)
    return {"x": float(pp[0]), "y": float(pp[1]), "z": float(pp[2])}


def gantry_coupling(p: GantryParams | None = None, moves: Sequence[str] = ("x", "y", "z", "xy", "xz", "yz"),
                    start_mm: tuple[float, float, float] = (400.0, 0.0, 0.0), v: float = 0.3,
                    t_end: float = 3.0, h: float = 1e-3, sag: bool = True) -> CouplingResult:
    """TCP deviation from single- and two-axis moves with the paper's profile (Figs. 10-11, 13).

    The axes follow the profile exactly (prescribed motion, as the paper's simulation).
    The deviation is the dynamic structural part A4(g) q (guides by their exact Hertz
    forces, eqs. 6-10) plus the gravity sag at the current configuration (section 5.2,
    "the static deformation error"; ``sag``), each reported as peak-to-peak per direction,
    the whole also per acceleration/braking window (:data:`COUPLING_WINDOWS_S`, Fig. 13's
    view). The default start is x = 400 mm (the paper does not state it; at x = 0 the
    model is mirror-symmetric and the X deviations of Y and Z moves vanish exactly).
    """
    p = p or GantryParams()
    # the guide stiffness of every step from the carriage tables (bilinear, < 0.1 % median error):
    # three Newton carriage solutions per step would double the study's time
    S = GantryStructure(p, tabulated=True)
    start = (start_mm[0] * 1e-3, start_mm[1] * 1e-3, start_mm[2] * 1e-3)
    rows, traces, sags = [], {}, {}
    t = None
    for mv in moves:
        r = simulate_prescribed(p, _motion(mv, start, v), t_end, h, structure=S,
                                sag_step=0.01 if sag else None)
        dyn = r.tcp_structural * 1e6
        sg = r.tcp_sag * 1e6
        d = dyn + sg
        traces[mv], sags[mv] = d, sg
        t = r.t
        win = {c: tuple(float(np.ptp(d[(t >= a) & (t <= b), j])) for a, b in COUPLING_WINDOWS_S)
               for j, c in enumerate("xyz")}
        rows.append(CouplingRow(moving=mv, dev_um=_p2p(d), dynamic_um=_p2p(dyn), sag_um=_p2p(sg), windows_um=win))
    return CouplingResult(rows=tuple(rows), start_mm=(float(start_mm[0]), float(start_mm[1]), float(start_mm[2])),
                          t=t if t is not None else np.zeros(0), traces_um=traces, sag_um=sags)


def coupling_verdict(res: CouplingResult) -> list[dict[str, Any]]:
    """Per cross-axis pair: model and paper [µm], band, inside or not, and why (docs/gantry.md)."""
    dev = {r.moving: r.dev_um for r in res.rows}
    out = []
    for (mv, c), band in COUPLING_BANDS_UM.items():
        if mv not in dev:
            continue
        val = dev[mv][c]
        paper = PAPER_COUPLING_UM.get(mv, {}).get(c, math.nan)
        inside = band[0] <= val <= band[1]
        out.append({"pair": f"{mv.upper()} -> {c.upper()}", "model_um": val, "paper_um": paper,
                    "band_um": band, "inside": inside,
                    "why": "within the band" if inside else ("above" if val > band[1] else "below") + " the band"})
    for (mv, c), why in COUPLING_UNREACHABLE.items():
        if mv not in dev:
            continue
        paper = PAPER_COUPLING_UM[mv][c]
        val = dev[mv][c]
        out.append({"pair": f"{mv.upper()} -> {c.upper()}", "model_um": val, "paper_um": paper,
                    "band_um": (paper / 1.5, paper * 1.5), "inside": paper / 1.5 <= val <= paper * 1.5, "why": why})
    if "x" in dev and "y" in dev:
        r = dev["x"]["y"] / dev["y"]["x"]
        out.append({"pair": "X -> Y / Y -> X", "model_um": r, "paper_um": 30.0 / 2.8, "band_um": (0.5, 2.0),
                    "inside": 0.5 <= r <= 2.0, "why": "lever identity of the beam yaw (A.1, A.4, A.12): about 1"})
    return out


#: the points over which the coupling criterion must hold: (start x0 [mm], damping ζ of eq. 5);
#: the nominal point first, then the corners of x0 = 300-500 mm and ζ = 0.003-0.02
COUPLING_CORNERS: tuple[tuple[float, float], ...] = ((400.0, 0.003), (300.0, 0.003), (300.0, 0.02),
                                                     (500.0, 0.003), (500.0, 0.02))


def coupling_corners(p: GantryParams, corners: Sequence[tuple[float, float]] = COUPLING_CORNERS,
                     h: float = 2e-3, moves: Sequence[str] = ("x", "y", "z", "xy", "xz", "yz")
                     ) -> dict[tuple[float, float], CouplingResult]:
    """The coupling study (:func:`gantry_coupling`, step ``h``) at each (x0 [mm], ζ) of ``corners``."""
    out = {}
    for x0, zeta in corners:
        pz = dataclasses.replace(p, damping=dataclasses.replace(p.damping, zeta=zeta))
        out[(x0, zeta)] = gantry_coupling(pz, moves=moves, start_mm=(x0, 0.0, 0.0), h=h)
    return out


def _signed_distance(v: float, lo: float, hi: float) -> float:
    """ln-distance of v outside [lo, hi]: positive outside, negative inside (minus the margin to the nearer edge)."""
    if v <= 0.0:
        return math.inf
    return max(math.log(lo / v), math.log(v / hi) if math.isfinite(hi) else -math.inf)


def _interval_violation(v: float, lo: float, hi: float) -> float:
    """ln-distance of v outside [lo, hi] (0 inside)."""
    return max(0.0, _signed_distance(v, lo, hi))


def coupling_criterion(results: dict[tuple[float, float], CouplingResult]) -> list[dict[str, Any]]:
    """The coupling criterion at every point of ``results`` (:func:`coupling_corners`), one row per check.

    Checks (docs/gantry.md, "Coupling"): the pairs of :data:`COUPLING_BANDS_UM` in band (the
    dominant Y -> Z, Z -> Y, X-Y -> Z within 1.5x of the paper, the small X -> Z, Y -> X, Z -> X,
    Y-Z -> X 0.8-9 µm); for a Y move Z ≥ 5 x X, for a Z move Y ≥ 5 x X; Y -> Z / Z -> Y above 1;
    X -> Y / Y -> X 0.5-2 (the lever identity); X-Y -> Z within 25 % of Y -> Z + X -> Z (near,
    not equal to, the superposition). Each row: ``check``, ``worst`` (the value at the point
    farthest outside, or nearest an edge when inside everywhere), ``at`` (that point), ``band``,
    ``met`` (at every point), ``violation`` (the largest ln-distance outside the band, 0 when met).
    """
    checks: dict[str, tuple[tuple[float, float], Any]] = {
        f"{mv.upper()} -> {c.upper()} [um]": (band, lambda d, mv=mv, c=c: d[mv][c])
        for (mv, c), band in COUPLING_BANDS_UM.items()}
    checks["Y move: Z / X"] = ((5.0, math.inf), lambda d: d["y"]["z"] / d["y"]["x"])
    checks["Z move: Y / X"] = ((5.0, math.inf), lambda d: d["z"]["y"] / d["z"]["x"])
    checks["Y -> Z / Z -> Y"] = ((1.0, math.inf), lambda d: d["y"]["z"] / d["z"]["y"])
    checks["X -> Y / Y -> X"] = ((0.5, 2.0), lambda d: d["x"]["y"] / d["y"]["x"])
    checks["X-Y -> Z / (Y -> Z + X -> Z)"] = ((0.75, 1.25), lambda d: d["xy"]["z"] / (d["y"]["z"] + d["x"]["z"]))
    out = []
    for name, ((lo, hi), fn) in checks.items():
        worst, at, s_max = math.nan, None, -math.inf
        for pt, res in results.items():
            d = {r.moving: r.dev_um for r in res.rows}
            try:
                v = float(fn(d))
            except (KeyError, ZeroDivisionError):
                continue
            s = _signed_distance(v, lo, hi)
            if s > s_max:
                worst, at, s_max = v, pt, s
        if at is None:
            continue
        out.append({"check": name, "worst": worst, "at": at, "band": (lo, hi), "met": s_max <= 0.0,
                    "violation": max(0.0, s_max)})
    return out


def format_criterion(rows: list[dict[str, Any]]) -> str:
    """The coupling criterion as text (:func:`coupling_criterion`)."""
    lines = ["coupling criterion over x0 [mm], zeta (worst point):"]
    for r in rows:
        lo, hi = r["band"]
        lines.append(f"  {r['check']:30s} worst {r['worst']:7.2f} at {r['at']}  band {lo:g}-{hi:g}  "
                     f"{'met' if r['met'] else 'NOT met'}")
    return "\n".join(lines)


def format_coupling(res: CouplingResult) -> str:
    """The coupling study as text: whole / dynamic / sag peak-to-peak, the four windows, the verdict."""
    lines = [f"start x, y, z = {res.start_mm} mm; peak-to-peak [um]: whole (dynamic + sag) | dynamic | sag | "
             "windows accel / brake / reverse accel / reverse brake"]
    for r in res.rows:
        for c in "xyz":
            if c in r.moving:
                continue
            w = " / ".join(f"{v:.2f}" for v in r.windows_um[c])
            lines.append(f"  {r.moving.upper():3s} -> {c.upper()}: {r.dev_um[c]:7.2f} | {r.dynamic_um[c]:7.2f} | "
                         f"{r.sag_um[c]:6.2f} | {w}")
    lines.append("against the paper (Section 5):")
    for v in coupling_verdict(res):
        lines.append(f"  {v['pair']:16s} model {v['model_um']:7.2f}  paper {v['paper_um']:6.2f}  band "
                     f"{v['band_um'][0]:.2f}-{v['band_um'][1]:.2f}  {'in' if v['inside'] else 'OUT'}: {v['why']}")
    return "\n".join(lines)
