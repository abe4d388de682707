"""The gantry studies' figures (matplotlib Agg): FRFs, coupling traces, Table 2 by tracked branch,
the coupling criterion and the Pareto front; :func:`draw_gantry_figures` writes the docs' PNGs."""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from feed_axis_sim.analysis.gantry_coupling import (COUPLING_WINDOWS_S, CouplingResult, coupling_corners,
                                                    coupling_criterion)
from feed_axis_sim.analysis.gantry_modes import ModesResult
from feed_axis_sim.analysis.gantry_pareto import pareto_front
from feed_axis_sim.analysis.gantry_table2 import table2_residuals
from feed_axis_sim.models.gantry_params import GantryParams

__all__ = ["plot_modes", "plot_coupling", "plot_table2", "plot_criterion", "plot_pareto", "draw_gantry_figures"]

# --- plots ----------------------------------------------------------------------------------

def plot_modes(res: ModesResult, path: str) -> None:
    """FRFs |H_yy| of the TCP at the positions (Figs. 7-8)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for row, hy, hx in zip(res.rows, res.frf_y, res.frf_x):
        lab = f"x={row.x_mm:.0f} y={row.y_mm:.0f} z={row.z_mm:.0f} mm"
        axs[0].semilogy(res.freqs_hz, hy, lw=0.8, label=lab)
        axs[1].semilogy(res.freqs_hz, hx, lw=0.8, label=lab)
    axs[0].set_ylabel("|H_yy| TCP [m/N]")
    axs[1].set_ylabel("|H_xx| TCP [m/N]")
    axs[1].set_xlabel("frequency [Hz]")
    axs[0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_coupling(res: CouplingResult, path: str) -> None:
    """Per move: the TCP deviation traces (whole, and the gravity-sag part dashed) with the
    acceleration/braking windows shaded (Figs. 10-11), and beside them the peak-to-peak of each
    cross-axis direction per window (the amplitudes Fig. 13's measurement is compared by)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(res.traces_um)
    fig, axs = plt.subplots(n, 2, figsize=(11, 2.0 * n), squeeze=False,
                            gridspec_kw={"width_ratios": (3, 1)})
    rows = {r.moving: r for r in res.rows}
    labels = ("acc", "brake", "rev acc", "rev brake")
    for (ax, bx), (mv, d) in zip(axs, res.traces_um.items()):
        for a_, b_ in COUPLING_WINDOWS_S:
            ax.axvspan(a_, b_, color="0.9", lw=0)
        cross = [c for c in "xyz" if c not in mv]
        for k, c in enumerate(cross):
            j = "xyz".index(c)
            ax.plot(res.t, d[:, j], lw=0.8, color=f"C{k}", label=f"{c}")
            ax.plot(res.t, res.sag_um[mv][:, j], lw=0.8, ls="--", color=f"C{k}")
            w = rows[mv].windows_um[c]
            bx.bar(np.arange(4) + 0.4 * k - 0.2 * (len(cross) - 1), w, width=0.4, color=f"C{k}", label=c)
        ax.set_ylabel(f"{mv.upper()} move\n[µm]")
        ax.legend(fontsize=7, loc="upper right")
        bx.set_xticks(range(4), labels, fontsize=7)
        bx.set_ylabel("p2p [µm]", fontsize=7)
    axs[-1, 0].set_xlabel("t [s] (dashed: gravity sag at the current configuration)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_table2(rows: Sequence[dict[str, Any]], path: str) -> None:
    """Table 2 by tracked branch (:func:`table2_residuals`): model against test per order and
    position, the error [%] beside it with the 5.5 % bar (the paper's own model's worst, 5.14 %)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(7.5, 3.0), gridspec_kw={"width_ratios": (3, 2)})
    labels = [f"{r['order']}@{r['z_mm']:.0f}" for r in rows]
    xs = np.arange(len(rows))
    ax.bar(xs - 0.2, [r["table_hz"] for r in rows], width=0.4, color="0.6", label="test (Table 2)")
    ax.bar(xs + 0.2, [r["model_hz"] for r in rows], width=0.4, color="C0", label="model")
    ax.set_xticks(xs, labels, fontsize=6, rotation=90)
    ax.set_ylabel("frequency [Hz]", fontsize=7)
    ax.set_xlabel("order@z [mm]", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=6)
    err = [r["residual_pct"] for r in rows]
    bx.barh(xs, err, color=["C0" if abs(e) <= 5.5 else "C3" for e in err])
    bx.axvline(5.5, color="k", lw=0.6, ls="--")
    bx.axvline(-5.5, color="k", lw=0.6, ls="--")
    bx.set_yticks(xs, labels, fontsize=6)
    bx.invert_yaxis()
    bx.set_xlabel("error [%] (bar: 5.5 %)", fontsize=7)
    bx.tick_params(labelsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_criterion(rows: Sequence[dict[str, Any]], path: str) -> None:
    """The coupling criterion (:func:`coupling_criterion`): per check its worst value over the
    start positions and damping, on a log axis, with its band."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 3.2))
    ys = np.arange(len(rows))
    for y, r in zip(ys, rows):
        lo, hi = r["band"]
        ax.plot([lo, min(hi, 1e3)], [y, y], color="0.75", lw=5, solid_capstyle="butt")
        ax.plot([r["worst"]], [y], "o", color="C0" if r["met"] else "C3", ms=4)
    ax.set_xscale("log")
    ax.set_yticks(ys, [r["check"] for r in rows], fontsize=6)
    ax.invert_yaxis()
    ax.set_xlabel("worst over x0 = 300-500 mm, zeta = 0.003-0.02 (grey: band; red: outside)", fontsize=7)
    ax.tick_params(labelsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_pareto(points: Sequence[dict[str, Any]], path: str) -> None:
    """Table 2 error against coupling error of the searched sets, the front and its knee marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    front, knee = pareto_front(points)
    fig, ax = plt.subplots(figsize=(5.0, 3.5))
    ax.plot([p["table2_pct"] for p in points], [p["coupling_violation"] for p in points], ".", color="0.6",
            label="searched sets")
    ax.plot([p["table2_pct"] for p in front], [p["coupling_violation"] for p in front], "-o", color="C0", ms=4,
            label="front")
    ax.plot([knee["table2_pct"]], [knee["coupling_violation"]], "*", color="C3", ms=12, label="knee")
    ax.axvline(5.5, color="k", lw=0.6, ls="--")
    ax.set_xlabel("largest Table 2 error [%]", fontsize=8)
    ax.set_ylabel("largest ln-distance outside a coupling band", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def draw_gantry_figures(p: GantryParams, out_dir: str,
                        corners: dict[tuple[float, float], CouplingResult] | None = None) -> list[str]:
    """The docs' Table 2 and coupling-criterion figures of ``p``: ``gantry_table2.png`` and
    ``gantry_coupling_criterion.png`` in ``out_dir`` (each < 200 kB); the paths written.

    ``corners`` (:func:`coupling_corners`) if already computed; otherwise computed here (five
    coupling studies, ~1-3 min).
    """
    import os
    os.makedirs(out_dir, exist_ok=True)
    t2 = os.path.join(out_dir, "gantry_table2.png")
    plot_table2(table2_residuals(p), t2)
    cc = os.path.join(out_dir, "gantry_coupling_criterion.png")
    plot_criterion(coupling_criterion(corners if corners is not None else coupling_corners(p)), cc)
    return [t2, cc]
