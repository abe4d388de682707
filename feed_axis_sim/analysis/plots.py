"""Figures of an analysed run (matplotlib, Agg): one Figure per topic of interest.

Each function draws from the decimated series of :class:`~feed_axis_sim.analysis.analyzer.Analysis`
(exact samples at every ``stride``-th tick, so the drawn data are the recorded values).
Conventions the tests rely on: in every axes the first line is the recorded signal named in
its legend; lengths are drawn in um, time in s.

    position          setpoint, feedback and load position per axis [m]
    following_error   setpoint - feedback per axis [um], with the settling band
    tcp_deviation     deviation X, Y, Z [um], with the tolerance
    drive             motor torque [N m] and current [A] per motor
    power             electrical power V i per motor [W]
    velocity          feedback (and setpoint) velocity per axis [mm/s]
    frf               |H|, phase and coherence of the FRF estimate (with ``frf``)
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Protocol

import matplotlib

matplotlib.use("Agg")      # files only, never a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from feed_axis_sim.typing import FloatArray  # noqa: E402

__all__ = ["make_figures", "save_figures", "AnalysedRun", "UM"]

UM = 1e6        # m -> um in the plots

Series = Mapping[str, FloatArray]
"""Decimated series by name (``state.t_s``, ``state.axis_position[0]``, ...), SI units."""
Result = Mapping[str, Any]
"""The JSON-able result of an analysed run (values of mixed types)."""


class AnalysedRun(Protocol):
    """What the figures read of an :class:`~feed_axis_sim.analysis.analyzer.Analysis`."""

    @property
    def series(self) -> Series:
        """The decimated series by name, SI units."""

    @property
    def result(self) -> Result:
        """The run's JSON-able result."""

    @property
    def frf(self) -> Result | None:
        """The frequency responses per axis, or None when not computed."""


def _indexed(series: Series, prefix: str) -> list[FloatArray]:
    out: list[FloatArray] = []
    j = 0
    while f"{prefix}[{j}]" in series:
        out.append(series[f"{prefix}[{j}]"])
        j += 1
    return out


def _fig(rows: int, title: str) -> tuple[Figure, list[Any]]:
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.6 * rows + 0.6), sharex=True, squeeze=False,
                             layout="constrained")
    fig.suptitle(title)
    return fig, [a for a in axes[:, 0]]


def _position(series: Series, res: Result) -> Figure | None:
    sp = _indexed(series, "setpoint.position")
    fb = _indexed(series, "state.axis_position")
    load = _indexed(series, "state.load_position")
    if not fb:
        return None
    t = series["state.t_s"]
    names = res.get("axes") or [f"axis {i}" for i in range(len(fb))]
    fig, axes = _fig(len(fb), f"{res.get('machine', '')}: setpoint and actual position")
    for i, ax in enumerate(axes):
        if i < len(sp):
            ax.plot(t, sp[i], label="setpoint", lw=1.2)
        ax.plot(t, fb[i], label="feedback", lw=0.9, ls="--")
        if i < len(load):
            ax.plot(t, load[i], label="load", lw=0.9, ls=":")
        ax.set_ylabel(f"{names[i] if i < len(names) else i} [m]")
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return fig


def _following(series: Series, res: Result) -> Figure | None:
    fe = _indexed(series, "following_error")
    if not fe:
        return None
    t = series["state.t_s"]
    band = res.get("moves", {}).get("band_m")
    fig, axes = _fig(len(fe), "following error (setpoint - feedback)")
    for i, ax in enumerate(axes):
        ax.plot(t, fe[i] * UM, label=f"following error [{i}]", lw=0.8)
        if band:
            ax.axhline(band * UM, color="k", lw=0.6, ls="--", label="settling band")
            ax.axhline(-band * UM, color="k", lw=0.6, ls="--")
        ax.set_ylabel("[um]")
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return fig


def _tcp(series: Series, res: Result) -> Figure | None:
    dev = _indexed(series, "tcp.deviation")
    if not dev:
        return None
    t = series["tcp.t_s"]
    tol = series.get("tcp.tolerance")
    fig, axes = _fig(len(dev), "TCP deviation (actual - nominal)")
    for i, ax in enumerate(axes):
        ax.plot(t, dev[i] * UM, label=f"deviation {'XYZ'[i] if i < 3 else i}", lw=0.8)
        if tol is not None and tol.size:
            ax.plot(t, tol * UM, color="r", lw=0.6, ls="--", label="tolerance")
            ax.plot(t, -tol * UM, color="r", lw=0.6, ls="--")
        ax.set_ylabel("[um]")
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return fig


def _drive(series: Series, res: Result) -> Figure | None:
    trq = _indexed(series, "state.motor_torque")
    cur = _indexed(series, "state.motor_current")
    if not trq and not cur:
        return None
    t = series["state.t_s"]
    fig, axes = _fig(2, "motor torque and current")
    for j, x in enumerate(trq):
        axes[0].plot(t, x, label=f"torque [{j}]", lw=0.8)
    for j, x in enumerate(cur):
        axes[1].plot(t, x, label=f"current [{j}]", lw=0.8)
    axes[0].set_ylabel("torque [N m]")
    axes[1].set_ylabel("current [A]")
    for ax in axes:
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return fig


def _power(series: Series, res: Result) -> Figure | None:
    pw = _indexed(series, "state.electrical_power")
    if not pw:
        return None
    t = series["state.t_s"]
    e = res.get("energy", {}).get("motoring_J")
    fig, axes = _fig(1, "electrical power V i" + (f" (motoring energy {e:.4g} J)" if e is not None else ""))
    for j, x in enumerate(pw):
        axes[0].plot(t, x, label=f"power [{j}]", lw=0.8)
    axes[0].axhline(0.0, color="k", lw=0.5)
    axes[0].set_ylabel("[W]")
    axes[0].set_xlabel("time [s]")
    axes[0].legend(loc="best", fontsize=8)
    axes[0].grid(True, alpha=0.3)
    return fig


def _velocity(series: Series, res: Result) -> Figure | None:
    v = _indexed(series, "state.axis_velocity")
    if not v:
        return None
    vs = _indexed(series, "setpoint.velocity")
    t = series["state.t_s"]
    fig, axes = _fig(len(v), "velocity")
    for i, ax in enumerate(axes):
        ax.plot(t, v[i] * 1e3, label=f"feedback velocity [{i}]", lw=0.8)
        if i < len(vs):
            ax.plot(t, vs[i] * 1e3, label="setpoint velocity", lw=0.8, ls="--")
        ax.set_ylabel("[mm/s]")
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return fig


def _frf(frf: Result | None) -> Figure | None:
    if not frf or not frf.get("axes"):
        return None
    axes_data = [a for a in frf["axes"] if a.get("segments")]
    if not axes_data:
        return None
    fig, axes = _fig(3, f"FRF setpoint -> load position (H1, {axes_data[0]['segments']} segments)")
    for a in axes_data:
        f = np.asarray(a["f_hz"])
        axes[0].semilogy(f[1:], np.asarray(a["magnitude"])[1:], label=f"|H| axis {a['axis']}", lw=0.9)
        axes[1].plot(f[1:], np.asarray(a["phase_deg"])[1:], lw=0.9)
        axes[2].plot(f[1:], np.asarray(a["coherence"])[1:], lw=0.9)
    axes[0].set_ylabel("|H| [-]")
    axes[1].set_ylabel("phase [deg]")
    axes[2].set_ylabel("coherence [-]")
    axes[2].set_ylim(0, 1.05)
    axes[2].set_xlabel("frequency [Hz]")
    axes[0].legend(loc="best", fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig


def make_figures(analysis: AnalysedRun) -> dict[str, Figure]:
    """Name -> Figure for an :class:`~feed_axis_sim.analysis.analyzer.Analysis` (the caller closes them)."""
    s, res = analysis.series, analysis.result
    figs = {
        "position": _position(s, res),
        "following_error": _following(s, res),
        "tcp_deviation": _tcp(s, res),
        "drive": _drive(s, res),
        "power": _power(s, res),
        "velocity": _velocity(s, res),
        "frf": _frf(analysis.frf),
    }
    return {k: f for k, f in figs.items() if f is not None}


def save_figures(figs: dict[str, Figure], plot_dir: str | Path) -> list[Path]:
    """Write each figure as ``<plot_dir>/<name>.png``; return the paths."""
    d = Path(plot_dir)
    d.mkdir(parents=True, exist_ok=True)
    out = []
    for name, fig in figs.items():
        p = d / f"{name}.png"
        fig.savefig(p, dpi=100)
        out.append(p)
    return out
