"""The gantry-modes study of seed paper 002: frequencies and TCP receptances per tool position
(Table 2, Figs. 7-9), with Table 2 by tracked branch (:mod:`feed_axis_sim.analysis.gantry_table2`)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from feed_axis_sim.analysis.gantry_modal import modes, tcp_frf
from feed_axis_sim.analysis.gantry_table2 import table2_residuals, unlisted_peaks
from feed_axis_sim.models.gantry_dynamics import GantryStructure
from feed_axis_sim.models.gantry_params import GantryParams
from feed_axis_sim.typing import FloatArray

__all__ = ["MODES_POSITIONS_MM", "ModesRow", "ModesResult", "gantry_modes", "format_modes"]

#: positions of Table 2 and of the sweeps along X (Fig. 8b, 9a) and Z (Fig. 8a, 9b) [mm]
MODES_POSITIONS_MM: tuple[tuple[float, float, float], ...] = (
    (0, 0, 0), (0, 0, 275), (0, 0, 550),
    (-425, 0, 0), (425, 0, 0), (0, -900, 0), (0, 900, 0),
    (-800, 0, 500), (-400, 0, 500), (0, 0, 500), (400, 0, 500), (800, 0, 500),
    (800, 0, 0), (800, 0, 275), (800, 0, 550),
)


@dataclass(frozen=True)
class ModesRow:
    """One tool position [mm] and its natural frequencies below f_max [Hz] (axes held)."""

    x_mm: float
    y_mm: float
    z_mm: float
    frequencies_hz: tuple[float, ...]     # the modes below f_max [Hz]


@dataclass(frozen=True)
class ModesResult:
    """The gantry-modes study: frequencies and TCP receptances per position, Table 2 by shape."""

    rows: tuple[ModesRow, ...]
    freqs_hz: FloatArray                          # FRF frequency grid (n,)
    frf_y: tuple[FloatArray, ...]                 # |H_yy| [m/N] per row (n,)
    frf_x: tuple[FloatArray, ...]                 # |H_xx| [m/N] per row (n,)
    table2: tuple[dict[str, Any], ...]            # the Table 2 comparison, by shape (table2_residuals)
    unlisted: tuple[dict[str, Any], ...]          # TCP-visible modes < 300 Hz Table 2 lacks (unlisted_peaks)


def gantry_modes(p: GantryParams | None = None,
                 positions_mm: Sequence[tuple[float, float, float]] = MODES_POSITIONS_MM,
                 f_max: float = 330.0, frf_grid: FloatArray | None = None) -> ModesResult:
    """Natural frequencies and TCP receptances at tool positions (Table 2, Figs. 7-9)."""
    p = p or GantryParams()
    S = GantryStructure(p)
    grid = np.linspace(20.0, 400.0, 381) if frf_grid is None else np.asarray(frf_grid)
    rows, fy, fx = [], [], []
    for pos in positions_mm:
        g = (pos[0] * 1e-3, pos[1] * 1e-3, pos[2] * 1e-3)
        f, _ = modes(p, g, structure=S)
        rows.append(ModesRow(float(pos[0]), float(pos[1]), float(pos[2]), tuple(float(v) for v in f[f < f_max])))
        fy.append(np.abs(tcp_frf(p, g, grid, "y", structure=S)))
        fx.append(np.abs(tcp_frf(p, g, grid, "x", structure=S)))
    return ModesResult(rows=tuple(rows), freqs_hz=grid, frf_y=tuple(fy), frf_x=tuple(fx),
                       table2=tuple(table2_residuals(p)), unlisted=tuple(unlisted_peaks(p)))


def format_modes(res: ModesResult) -> str:
    """Table 2 by tracked branch and the unlisted TCP-visible modes as text."""
    lines = ["Table 2 (Test column), each order one branch tracked by MAC (MAC to the previous position):"]
    for r in res.table2:
        mac = "   -" if math.isnan(r["mac"]) else f"{r['mac']:.2f}"
        lines.append(f"  z = {r['z_mm']:3.0f} mm  order {r['order']}: branch {r['branch']:2d} {r['model_hz']:7.2f} Hz  "
                     f"table {r['table_hz']:7.2f} Hz  {r['residual_pct']:+7.2f} %  MAC {mac}  [{r['shape']}]")
    lines.append("TCP-visible modes below 300 Hz that Table 2 does not list (modal compliance x / y / z [um/kN]):")
    for r in res.unlisted:
        lines.append(f"  z = {r['z_mm']:3.0f} mm  branch {r['branch']:2d} {r['f_hz']:7.2f} Hz  "
                     f"{r['compliance_x_um_per_kN']:6.3f} / {r['compliance_y_um_per_kN']:6.3f} / "
                     f"{r['compliance_z_um_per_kN']:6.3f}  [{r['shape']}]")
    return "\n".join(lines)
