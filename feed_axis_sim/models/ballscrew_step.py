"""The ball-screw axis's compiled plant step (ETD2RK, :class:`~.ballscrew_axis.BallScrewAxis`):
the node tables of the linear part and the numba kernels over them, one axis or R rows.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from feed_axis_sim.typing import BoolArray, FloatArray, IntArray

__all__ = ["StepTables", "etd2_step", "steps_row", "STEP_DONE", "STEP_NODE_MISSING", "STEP_DIVERGED"]


# --- the compiled step --------------------------------------------------------------------------
# The step is a few hundred flops; in numpy its cost is call overhead (~15 us). Compiled with
# numba it takes about a microsecond, and the loops fix the order of the sums, so a node, the
# batch run and every row of a study compute the same bits.

@dataclass(frozen=True)
class StepTables:
    """The arrays of the compiled step at one plant step (see :meth:`BallScrewAxis.step_tables`):
    grid spacing [m], first node, which nodes are filled, Φ, Γ_u, hφ1 B, hφ2 B and (k23T, k0A)
    per node, the step's constants, the friction table and the speed envelope [rad/s]."""

    grid: float
    lo: int
    filled: BoolArray
    Phi: FloatArray
    g_u: FloatArray
    G1: FloatArray
    G2: FloatArray
    kn: FloatArray
    consts: FloatArray
    tab_w: FloatArray
    tab_T: FloatArray
    speed_limit: float


class _NodeTable:
    """The ETD2 matrices of one plant step at the grid nodes lo .. lo + n - 1 (filled as the nut reaches them)."""

    def __init__(self, lo: int, n: int) -> None:
        self.lo = lo
        self.filled = np.zeros(n, dtype=np.bool_)
        self.Phi = np.zeros((n, 13, 13))
        self.g_u = np.zeros((n, 13))
        self.G1 = np.zeros((n, 13, 4))
        self.G2 = np.zeros((n, 13, 4))
        self.kn = np.zeros((n, 2))

    def grown(self, node: int) -> "_NodeTable":
        """A table that also covers ``node`` (and eight nodes beyond), this one's entries kept."""
        hi = self.lo + self.filled.size
        lo, new_hi = min(self.lo, node - 8), max(hi, node + 9)
        t = _NodeTable(lo, new_hi - lo)
        s = slice(self.lo - lo, hi - lo)
        t.filled[s], t.Phi[s], t.g_u[s], t.G1[s], t.G2[s], t.kn[s] = (self.filled, self.Phi, self.g_u, self.G1,
                                                                       self.G2, self.kn)
        return t


#: status of :func:`_etd2_rows`
STEP_DONE, STEP_NODE_MISSING, STEP_DIVERGED = 0, 1, 2


@numba.njit(cache=True)
def _friction_nb(w: float, c: FloatArray, tab_w: FloatArray, tab_T: FloatArray) -> float:
    model = c[6]
    if model == 0.0:
        return 0.0
    T_c, T_s, w_s, delta, b_v, w_eps = c[7], c[8], c[9], c[10], c[11], c[12]
    if model == 1.0:
        a = abs(w) / w_s
        hump = math.exp(-(a * a if delta == 2.0 else a ** delta))
        return float((T_c + (T_s - T_c) * hump) * math.tanh(w / w_eps) + b_v * w)
    return float(math.tanh(w / w_eps) * np.interp(abs(w), tab_w, tab_T) + b_v * w)


@numba.njit(cache=True)
def _remainder_nb(x: FloatArray, k23n: float, k0n: float, c: FloatArray, tab_w: FloatArray, tab_T: FloatArray,
                  out: FloatArray) -> None:
    """Forces on (θ2, θ3, x0, x2) not in the linear part at the node: K(x2) - K(node),
    friction, and the force -∂V/∂x2 = -½ (dk23T/dx2 Δ23T² + dk0A/dx2 x0²) that makes the
    nut-dependent stiffness conservative (dk/dx2 = -slope k² for k = 1 / (c + L_n slope))."""
    L_n = c[0] + x[4]
    k23 = 1.0 / (c[1] + L_n * c[2])
    k0 = 1.0 / (c[3] + L_n * c[4])
    b = c[5]
    d23 = x[1] - x[2]
    f23 = (k23 - k23n) * (d23 + b * (x[7] - x[8]))
    out[0] = -f23
    out[1] = f23 - _friction_nb(x[8], c, tab_w, tab_T)
    out[2] = -(k0 - k0n) * (x[3] + b * x[9])
    out[3] = 0.5 * (c[2] * k23 * k23 * d23 * d23 + c[4] * k0 * k0 * x[3] * x[3])


@numba.njit(cache=True)
def etd2_step(x: FloatArray, V: float, Phi: FloatArray, g_u: FloatArray, G1: FloatArray, G2: FloatArray,
               k23n: float, k0n: float, c: FloatArray, tab_w: FloatArray, tab_T: FloatArray,
               n0: FloatArray, n1: FloatArray, a: FloatArray) -> None:
    """ETD2RK step (Cox & Matthews 2002) in place: a = Φx + Γ_u V + hφ1 B n(x);
    x+ = a + hφ2 B (n(a) - n(x)), with n the remainder forces on (θ2, θ3, x0, x2)."""
    n = x.shape[0]
    _remainder_nb(x, k23n, k0n, c, tab_w, tab_T, n0)
    for i in range(n):
        s = g_u[i] * V
        for j in range(n):
            s += Phi[i, j] * x[j]
        for j in range(4):
            s += G1[i, j] * n0[j]
        a[i] = s
    _remainder_nb(a, k23n, k0n, c, tab_w, tab_T, n1)
    for i in range(n):
        s = a[i]
        for j in range(4):
            s += G2[i, j] * (n1[j] - n0[j])
        x[i] = s


@numba.njit(cache=True)
def steps_row(X: FloatArray, r: int, v: float, h: float, n_steps: int, done: IntArray, energy: FloatArray,
              grid: float, lo: int, filled: BoolArray, Phi: FloatArray, g_u: FloatArray, G1: FloatArray,
              G2: FloatArray, kn: FloatArray, c: FloatArray, tab_w: FloatArray, tab_T: FloatArray,
              speed_limit: float, rec: FloatArray, off: int, trace: IntArray, info: IntArray,
              x: FloatArray, a: FloatArray, n0: FloatArray, n1: FloatArray) -> int:
    """Row r's remaining steps (``done[r]`` of ``n_steps`` taken) with the voltage v held,
    each at the grid node of its nut position before the step, in place in X (n, R); the
    motoring energy (trapezoidal max(v i, 0)) added to ``energy[r]``; after each step the
    components ``trace`` into ``rec[off + step, :, r]``. x, a (n,), n0, n1 (4,) are scratch.

    Returns STEP_DONE; STEP_NODE_MISSING with the node in info[0] when the row reaches a node
    whose matrices are not in the table (resumable); STEP_DIVERGED when it left its envelope."""
    n = X.shape[0]
    for i in range(n):
        x[i] = X[i, r]
    e = energy[r]
    p0 = max(v * x[12], 0.0)
    status = STEP_DONE
    while done[r] < n_steps:
        if not (math.isfinite(x[4]) and math.isfinite(x[6])):
            break
        i = int(np.rint(x[4] / grid)) - lo
        if i < 0 or i >= filled.shape[0] or not filled[i]:
            info[0] = i + lo
            status = STEP_NODE_MISSING
            break
        etd2_step(x, v, Phi[i], g_u[i], G1[i], G2[i], kn[i, 0], kn[i, 1], c, tab_w, tab_T, n0, n1, a)
        for j in range(trace.shape[0]):
            rec[off + done[r], j, r] = x[trace[j]]
        done[r] += 1
        p1 = max(v * x[12], 0.0)
        e += 0.5 * h * (p0 + p1)
        p0 = p1
    for i in range(n):
        X[i, r] = x[i]
    energy[r] = e
    if status == STEP_NODE_MISSING:
        return status
    if not (abs(x[6]) < speed_limit and math.isfinite(x[12]) and math.isfinite(x[4])):
        return STEP_DIVERGED
    return STEP_DONE


@numba.njit(cache=True)
def _etd2_rows(X: FloatArray, V: FloatArray, h: float, n_steps: int, done: IntArray, energy: FloatArray,
               grid: float, lo: int, filled: BoolArray, Phi: FloatArray, g_u: FloatArray, G1: FloatArray,
               G2: FloatArray, kn: FloatArray, c: FloatArray, tab_w: FloatArray, tab_T: FloatArray,
               speed_limit: float, samples: FloatArray, trace: IntArray, info: IntArray) -> int:
    """Each row's remaining steps (:func:`steps_row`), the rows in order.

    Returns STEP_DONE; STEP_NODE_MISSING with the node in info[0] when a row reaches a node whose
    matrices are not in the table (the rows are resumable); STEP_DIVERGED with the row in info[0]."""
    n = X.shape[0]
    x = np.empty(n)
    a = np.empty(n)
    n0 = np.empty(4)
    n1 = np.empty(4)
    for r in range(X.shape[1]):
        if done[r] >= n_steps:
            continue
        status = steps_row(X, r, V[r], h, n_steps, done, energy, grid, lo, filled, Phi, g_u, G1, G2, kn, c, tab_w,
                           tab_T, speed_limit, samples, 0, trace, info, x, a, n0, n1)
        if status == STEP_DIVERGED:
            info[0] = r
        if status != STEP_DONE:
            return status
    return STEP_DONE
