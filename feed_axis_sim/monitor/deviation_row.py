"""The TCP deviation monitor of one axis, compiled, for R rows at once: what
:meth:`~feed_axis_sim.monitor.deviation.DeviationMonitor.update` computes along X when Y and Z
are zero (a single-axis machine), number for number, inside a compiled closed loop.

Each row keeps its running statistics in a column of a state table (:data:`ROW_STATE`), so a
loop over R rows calls :func:`deviation_row` once per row and monitor tick.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from feed_axis_sim.monitor.deviation import PLAUSIBLE_M
from feed_axis_sim.typing import FloatArray

__all__ = ["ROW_FIELDS", "ROW_STATE", "deviation_row", "row_state"]

#: the monitor's outputs per monitor tick along X, in the order :func:`deviation_row` writes them
ROW_FIELDS = ("nominal", "actual", "following_part", "deviation", "structural_part", "peak", "rms", "breach")
#: the running state of a row: peak, sum of squares, updates, the last usable nominal, actual and
#: following part, whether there is one (1.0), and the updates whose inputs were not usable
ROW_STATE = ("peak", "sumsq", "n", "last_nominal", "last_actual", "last_following", "has_last", "held")
_PEAK, _SUMSQ, _N, _LNOM, _LACT, _LFOL, _HAS, _HELD = range(len(ROW_STATE))


def row_state(rows: int) -> FloatArray:
    """A fresh state table for ``rows`` rows, shape (len(ROW_STATE), rows): the statistics reset."""
    return np.zeros((len(ROW_STATE), rows))


@numba.njit(cache=True)
def _usable(v: float) -> bool:
    return math.isfinite(v) and abs(v) <= PLAUSIBLE_M


@numba.njit(cache=True)
def deviation_row(M: FloatArray, r: int, nom: float, act: float, fol: float, tol: float, out: FloatArray,
                  m: int) -> None:
    """One monitor update of row r along X.

    Parameters
    ----------
    M : ndarray (len(ROW_STATE), R)
        The rows' running state (:func:`row_state`), updated in column r.
    r : int
        The row.
    nom, act, fol : float
        Nominal and actual TCP and the following part [m]; inputs that are not usable (not
        finite, beyond ``PLAUSIBLE_M``) hold the last usable ones, as the monitor holds them.
    tol : float
        The tunnel half-width [m].
    out : ndarray (Nm, len(ROW_FIELDS), R)
        Row m, column r receives the reading (:data:`ROW_FIELDS`; breach 0.0 / 1.0).
    m : int
        The monitor tick.
    """
    if _usable(nom) and _usable(act) and _usable(fol):
        M[_LNOM, r], M[_LACT, r], M[_LFOL, r] = nom, act, fol
        M[_HAS, r] = 1.0
    else:
        M[_HELD, r] += 1.0
        if M[_HAS, r] == 0.0:
            held = act if _usable(act) else 0.0
            M[_LNOM, r], M[_LACT, r], M[_LFOL, r] = held, held, 0.0
            M[_HAS, r] = 1.0
        nom, act, fol = M[_LNOM, r], M[_LACT, r], M[_LFOL, r]
    dev = act - nom
    M[_N, r] += 1.0
    M[_PEAK, r] = max(M[_PEAK, r], abs(dev))
    M[_SUMSQ, r] += dev * dev
    out[m, 0, r], out[m, 1, r], out[m, 2, r] = nom, act, fol
    out[m, 3, r], out[m, 4, r] = dev, dev - fol
    out[m, 5, r], out[m, 6, r] = M[_PEAK, r], math.sqrt(M[_SUMSQ, r] / M[_N, r])
    out[m, 7, r] = 1.0 if abs(dev) > tol else 0.0
