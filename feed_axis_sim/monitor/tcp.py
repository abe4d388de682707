"""Nominal vs actual TCP of the gantry (seed paper 002), split into following and structural parts.

Pure numpy over time series; the kinematics come from the plant
(:class:`feed_axis_sim.models.gantry_plant.GantryPlant`): nominal TCP from the axis coordinates
g, actual TCP = nominal + A4(g) q (elastic joints, lever arms of
:mod:`feed_axis_sim.models.gantry_dynamics`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from feed_axis_sim.typing import FloatArray

__all__ = ["TcpDeviation", "TcpKinematics", "tcp_deviation_series", "peaks", "tunnel_check"]


class TcpKinematics(Protocol):
    """What :func:`tcp_deviation_series` needs of a plant (the gantry's ``GantryPlant``)."""

    def tcp_deviation(self, x: FloatArray, g_cmd: FloatArray) -> dict[str, FloatArray]:
        """``following``, ``structural``, ``total`` (3,) [m] at state x and commanded axes g_cmd (3,) [m]."""
        ...


@dataclass(frozen=True)
class TcpDeviation:
    """TCP deviation time series, each (n, 3) [m] in X, Y, Z."""

    following: FloatArray     # nominal TCP at the actual g minus at the commanded g
    structural: FloatArray    # A4(g) q
    total: FloatArray         # following + structural


def tcp_deviation_series(plant: TcpKinematics, states: FloatArray, g_cmd: FloatArray) -> TcpDeviation:
    """Deviation of the actual from the commanded TCP for states (n, 45) and commands (n, 3) [m].

    Pairs (state, command) row by row; a single state (45,) and command (3,) give n = 1.
    """
    X = np.atleast_2d(states)
    G = np.atleast_2d(g_cmd)
    fol = np.empty((len(X), 3))
    st = np.empty((len(X), 3))
    for k, (x, gc) in enumerate(zip(X, G)):
        d = plant.tcp_deviation(x, gc)
        fol[k], st[k] = d["following"], d["structural"]
    return TcpDeviation(following=fol, structural=st, total=fol + st)


def peaks(dev: FloatArray) -> dict[str, FloatArray]:
    """Peak-to-peak, maximum |.| and RMS per direction (3,) [m] of a deviation series (n, 3) [m].

    A non-finite sample makes the statistics of its direction NaN: a series with a hole in it
    has no peak (the running :class:`~feed_axis_sim.monitor.deviation.DeviationMonitor` holds
    its inputs instead).
    """
    d = np.atleast_2d(dev)
    return {"peak_to_peak": d.max(axis=0) - d.min(axis=0), "max_abs": np.abs(d).max(axis=0),
            "rms": np.sqrt(np.mean(d * d, axis=0))}


def tunnel_check(dev: FloatArray, tolerance: float | FloatArray) -> dict[str, object]:
    """Whether a deviation series (n, 3) [m] stays inside a tolerance tunnel.

    ``tolerance`` is a radius [m] (spherical tunnel) or per-direction half widths (3,) [m];
    on the boundary is inside. Returns ``ok``, the index of the first violation (-1 if none)
    and the worst ratio |dev| / tolerance. A non-finite sample is a violation (it cannot be
    shown inside) and makes the worst ratio NaN.
    """
    d = np.atleast_2d(dev)
    tol = np.asarray(tolerance, dtype=float)
    if tol.ndim == 0:
        ratio = np.linalg.norm(d, axis=1) / float(tol)
    else:
        ratio = np.max(np.abs(d) / tol[None, :], axis=1)
    bad = np.nonzero(~(ratio <= 1.0))[0]      # NaN compares false: not inside
    return {"ok": bad.size == 0, "first_violation": int(bad[0]) if bad.size else -1,
            "worst_ratio": float(ratio.max()) if ratio.size else 0.0}
