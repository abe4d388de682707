"""The gantry's compiled plant step (ETD2RK of :class:`~.gantry_plant.GantryPlant`) and TCP kinematics.

The step of the binned linearisation is a few matrix-vector products of the 45-state model
(Φ x, hφ1 of the remainder, the remainder's 105x46 variation and 42x18 Coriolis term,
about 15 000 multiply-adds); in numpy its cost is call overhead. Compiled, with the
matrices stored transposed so that every product runs along contiguous memory, one kernel
serves the plant's own :meth:`~.gantry_plant.GantryPlant.step` / ``advance`` (the nodes, the
stages) and the compiled closed loop over R rows (:mod:`feed_axis_sim.sim.gantry_loop`): a
node, the batch run and every row compute the same bits.

The matrices of each configuration bin live in a :class:`GantryBinTable` (one per plant
step h), found by an open-addressing hash of the bin's five indices. A step whose bin is
not in the table returns :data:`STEP_NODE_MISSING` with the bin; the caller fills it and
calls again (the kernels are resumable). A bin's matrices are a function of the bin alone,
so what the table holds never changes a number.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from feed_axis_sim.models.ballscrew_step import STEP_DIVERGED, STEP_DONE, STEP_NODE_MISSING
from feed_axis_sim.typing import FloatArray, IntArray

__all__ = ["GantryBinTable", "STEP_DONE", "STEP_NODE_MISSING", "STEP_DIVERGED", "steps_row", "step_once",
           "tcp_parts", "remainder_of_bin", "slot_row", "GEO_FIELDS", "CONSTS_SIZE", "SLOT_SIZE"]

#: the geometry the TCP kinematics read, in the order of the ``geo`` array
GEO_FIELDS = ("c1", "c2", "H2", "h3", "h4")
#: consts of the step: bin size (5), a_gain (3), a_grav (3), speed envelope [m/s]
CONSTS_SIZE = 12
_N, _NV = 45, 21


#: offsets of a slot's entries in :attr:`GantryBinTable.data`: centre p (5), Φᵀ (45 x 45), Γ_uᵀ (3 x 45),
#: Γ_c (45), hφ1ᵀ and hφ2ᵀ of the velocity columns (21 x 45 each), ∂L/∂pᵀ (46 x 105), Hcᵀ (18 x 42)
_PC = 0
_PHI = _PC + 5
_GU = _PHI + _N * _N
_GC = _GU + 3 * _N
_P1 = _GC + _N
_P2 = _P1 + _NV * _N
_LP = _P2 + _NV * _N
_HC = _LP + (_N + 1) * 5 * _NV
#: per state column of ∂L/∂p, how many of its 105 rows (p-major) to sum: past the last non-zero
#: one every term is an exact zero (the g columns of L are zero; the accelerations vary only K and
#: the offset), so the step skips them and computes the same numbers
_LPN = _HC + (_NV - 3) * 2 * _NV
SLOT_SIZE = _LPN + _N


class GantryBinTable:
    """The ETD2 matrices of the bins a run visited, at one plant step h, for the compiled step.

    Per slot: the bin's indices (``keys``) and one row of ``data`` (offsets ``_PC`` ..): its
    centre p (5,), Φᵀ (45, 45), Γ_uᵀ (3, 45), Γ_c (45,), the velocity columns of hφ1 and hφ2
    transposed (21, 45), the variation ∂L/∂p stacked and transposed (46, 105) and the Coriolis
    coefficients transposed (18, 42), flattened: every product of the step runs along
    contiguous memory, and the kernels take few arguments (a call's cost in a node is its
    dispatch). ``index`` is the hash table of the slots (-1: empty). A full table of
    ``max_slots`` is cleared: its entries are functions of their bins, so refilling gives the
    same numbers.
    """

    def __init__(self, capacity: int = 64, max_slots: int = 1024) -> None:
        self.max_slots = max_slots
        self.count = 0
        self._alloc(capacity)

    def _alloc(self, cap: int) -> None:
        self.keys = np.zeros((cap, 5), dtype=np.int64)
        self.data = np.zeros((cap, SLOT_SIZE))
        self.index = np.full(4 * cap, -1, dtype=np.int64)

    @property
    def capacity(self) -> int:
        """Slots allocated."""
        return int(self.keys.shape[0])

    def arrays(self) -> tuple[IntArray, IntArray, FloatArray]:
        """index, keys, data: the kernels' arguments."""
        return self.index, self.keys, self.data

    def add(self, node: tuple[int, ...], pc: FloatArray, Phi: FloatArray, G_u: FloatArray, g_c: FloatArray,
            P1v: FloatArray, P2v: FloatArray, Lp: FloatArray, Hc: FloatArray) -> None:
        """Store a bin's matrices (the shapes of :meth:`GantryPlant._discretise` and its bin operator)."""
        if self.count >= self.capacity:
            if self.capacity >= self.max_slots:
                self.count = 0                        # full: start afresh (same numbers, refilled)
                self.index[:] = -1
            else:
                self._grow(min(2 * self.capacity, self.max_slots))
        s = self.count
        self.keys[s] = node
        self.data[s] = slot_row(pc, Phi, G_u, g_c, P1v, P2v, Lp, Hc)
        self.count += 1
        _insert(self.index, self.keys[s], s)

    def _grow(self, cap: int) -> None:
        keys, data, n = self.keys, self.data, self.count
        self._alloc(cap)
        self.keys[:n], self.data[:n] = keys[:n], data[:n]
        for s in range(n):
            _insert(self.index, self.keys[s], s)


def slot_row(pc: FloatArray, Phi: FloatArray, G_u: FloatArray, g_c: FloatArray, P1v: FloatArray, P2v: FloatArray,
             Lp: FloatArray, Hc: FloatArray) -> FloatArray:
    """A bin's entries as one row of :attr:`GantryBinTable.data` (SLOT_SIZE,)."""
    LpT = np.asarray(Lp).T
    rows = [LpT[k].nonzero()[0] for k in range(_N)]
    ends = np.array([r[-1] + 1 if r.size else 0 for r in rows], dtype=np.float64)
    return np.concatenate([np.ravel(pc), Phi.T.ravel(), G_u.T.ravel(), np.ravel(g_c), P1v.T.ravel(), P2v.T.ravel(),
                           LpT.ravel(), Hc.T.ravel(), ends])


@numba.njit(cache=True)
def _hash(node: IntArray, mask: int) -> int:
    h = 1469598103934665603
    for i in range(5):
        h = (h ^ (node[i] & 0xFFFFFFFF)) * 1099511628211
    return int(h & mask)


@numba.njit(cache=True)
def _insert(index: IntArray, node: IntArray, slot: int) -> None:
    mask = index.shape[0] - 1
    i = _hash(node, mask)
    while index[i] >= 0:
        i = (i + 1) & mask
    index[i] = slot


@numba.njit(cache=True)
def _find(index: IntArray, keys: IntArray, node: IntArray) -> int:
    """The slot of ``node`` (5,), or -1."""
    mask = index.shape[0] - 1
    i = _hash(node, mask)
    while True:
        s: int = index[i]
        if s < 0:
            return -1
        if (keys[s, 0] == node[0] and keys[s, 1] == node[1] and keys[s, 2] == node[2] and keys[s, 3] == node[3]
                and keys[s, 4] == node[4]):
            return s
        i = (i + 1) & mask


@numba.njit(cache=True)
def _config(x: FloatArray, c: FloatArray, p: FloatArray) -> None:
    """The configuration (x2g, z3g, quasi-static axis accelerations) of state x into p (5,)."""
    p[0], p[1] = x[0], x[2]
    for j in range(3):
        p[2 + j] = c[5 + j] * x[42 + j] + c[8 + j]


@numba.njit(cache=True)
def _remainder(x: FloatArray, d: FloatArray, c: FloatArray, p: FloatArray, y: FloatArray, cv: FloatArray,
               out: FloatArray) -> None:
    """z̈(x) - L(p_n)[x; 1] (21,) into ``out``: first-order variation over the bin of the slot row
    d and Coriolis. p (5,), y (105,), cv (42,) are scratch."""
    _config(x, c, p)
    m = 5 * _NV
    base = _LP + _N * m
    for i in range(m):
        y[i] = d[base + i]                         # the column of the constant 1
    for k in range(_N):
        xk = x[k]
        base = _LP + k * m
        for i in range(int(d[_LPN + k])):
            y[i] += d[base + i] * xk
    for i in range(2 * _NV):
        cv[i] = 0.0
    for q in range(_NV - 3):
        vq = x[24 + q]
        base = _HC + q * 2 * _NV
        for i in range(2 * _NV):
            cv[i] += d[base + i] * vq
    for i in range(_NV):
        out[i] = 0.0
    for j in range(5):
        dp = p[j] - d[_PC + j]
        for i in range(_NV):
            out[i] += dp * y[j * _NV + i]
    for i in range(_NV):
        out[i] -= 2.0 * (x[21] * cv[i] + x[23] * cv[_NV + i])


@numba.njit(cache=True)
def remainder_of_bin(x: FloatArray, c: FloatArray, d: FloatArray, out: FloatArray) -> None:
    """The step's remainder (21,) at x (45,) in the bin of the slot row d (:func:`slot_row`; a
    reference for tests of the linearisation)."""
    _remainder(x, d, c, np.empty(5), np.empty(5 * _NV), np.empty(2 * _NV), out)


@numba.njit(cache=True)
def _etd2(x: FloatArray, u0: float, u1: float, u2: float, d: FloatArray, c: FloatArray,
          a: FloatArray, n0: FloatArray, n1: FloatArray, p: FloatArray, y: FloatArray, cv: FloatArray) -> None:
    """ETD2RK in place on x (45,) in the bin of slot row d: a = Φx + Γ_u u + Γ_c + hφ1 n(x),
    x+ = a + hφ2 (n(a) - n(x))."""
    _remainder(x, d, c, p, y, cv, n0)
    for i in range(_N):
        a[i] = d[_GC + i] + d[_GU + i] * u0 + d[_GU + _N + i] * u1 + d[_GU + 2 * _N + i] * u2
    for j in range(_N):
        xj = x[j]
        base = _PHI + j * _N
        for i in range(_N):
            a[i] += d[base + i] * xj
    for q in range(_NV):
        nq = n0[q]
        base = _P1 + q * _N
        for i in range(_N):
            a[i] += d[base + i] * nq
    _remainder(a, d, c, p, y, cv, n1)
    for i in range(_N):
        x[i] = a[i]
    for q in range(_NV):
        dq = n1[q] - n0[q]
        base = _P2 + q * _N
        for i in range(_N):
            x[i] += d[base + i] * dq


@numba.njit(cache=True)
def steps_row(X: FloatArray, r: int, U: FloatArray, h: float, n_steps: int, done: IntArray, energy: FloatArray,
              c: FloatArray, index: IntArray, keys: IntArray, data: FloatArray, info: IntArray, x: FloatArray, a: FloatArray, n0: FloatArray, n1: FloatArray, p: FloatArray, y: FloatArray,
              cv: FloatArray, node: IntArray) -> int:
    """Row r's remaining steps (``done[r]`` of ``n_steps`` taken) with the voltages U[:, r] held,
    each in the bin of its state before the step, in place in X (45, R); the motoring energy of
    each motor (trapezoidal max(V i, 0)) added to ``energy[:, r]``. The rest are scratch.

    Returns STEP_DONE; STEP_NODE_MISSING with the bin in ``node`` when the row reaches a bin
    that is not in the table (resumable); STEP_DIVERGED when an axis speed left the envelope
    or the state is not finite (the state after that step kept)."""
    for i in range(_N):
        x[i] = X[i, r]
    u0, u1, u2 = U[0, r], U[1, r], U[2, r]
    e0, e1, e2 = energy[0, r], energy[1, r], energy[2, r]
    p0, p1, p2 = max(u0 * x[42], 0.0), max(u1 * x[43], 0.0), max(u2 * x[44], 0.0)
    status = STEP_DONE
    while done[r] < n_steps:
        _config(x, c, p)
        for j in range(5):
            if not math.isfinite(p[j]):
                status = STEP_DIVERGED
                break
            node[j] = int(math.floor(p[j] / c[j] + 0.5))
        if status == STEP_DIVERGED:
            break
        s = _find(index, keys, node)
        if s < 0:
            status = STEP_NODE_MISSING
            break
        _etd2(x, u0, u1, u2, data[s], c, a, n0, n1, p, y, cv)
        done[r] += 1
        q0, q1, q2 = max(u0 * x[42], 0.0), max(u1 * x[43], 0.0), max(u2 * x[44], 0.0)
        e0 += 0.5 * h * (p0 + q0)
        e1 += 0.5 * h * (p1 + q1)
        e2 += 0.5 * h * (p2 + q2)
        p0, p1, p2 = q0, q1, q2
        lim, tot = c[11], 0.0
        for i in range(_N):
            tot += x[i]
        if not (abs(x[21]) < lim and abs(x[22]) < lim and abs(x[23]) < lim and math.isfinite(tot)):
            status = STEP_DIVERGED
            break
    for i in range(_N):
        X[i, r] = x[i]
    energy[0, r], energy[1, r], energy[2, r] = e0, e1, e2
    info[0] = status
    return status


@numba.njit(cache=True)
def step_once(X: FloatArray, U: FloatArray, h: float, n_steps: int, done: IntArray, energy: FloatArray,
              c: FloatArray, index: IntArray, keys: IntArray, data: FloatArray, info: IntArray, node: IntArray) -> int:
    """:func:`steps_row` of one row (X (45, 1), U (3, 1), energy (3, 1)) with its own scratch."""
    return steps_row(X, 0, U, h, n_steps, done, energy, c, index, keys, data, info, np.empty(_N), np.empty(_N), np.empty(_NV), np.empty(_NV), np.empty(5), np.empty(5 * _NV),
                     np.empty(2 * _NV), node)


@numba.njit(cache=True)
def tcp_parts(x: FloatArray, g_cmd: FloatArray, geo: FloatArray, A0: FloatArray, Ax: FloatArray, Az: FloatArray,
              out: FloatArray) -> None:
    """Nominal TCP of the commanded axes g_cmd (3,), actual TCP of state x (45,) and the
    following part (nominal TCP at the actual axes minus at the commanded ones) into out (3, 3)
    [m]: the actual TCP is the nominal at the axes g plus the elastic displacement A4(g) q,
    A4(g) = A0 + x2g Ax + z3g Az (each (3, 18)); ``geo`` holds :data:`GEO_FIELDS`."""
    c1, c2, H2, h3, h4 = geo[0], geo[1], geo[2], geo[3], geo[4]
    ny = -c1 - c2
    g0, g1, g2 = x[0], x[1], x[2]
    out[0, 0], out[0, 1], out[0, 2] = g_cmd[0], ny + g_cmd[1], H2 + (g_cmd[2] - h3) - h4
    out[2, 0], out[2, 1], out[2, 2] = g0, ny + g1, H2 + (g2 - h3) - h4      # nominal at the actual axes
    for i in range(3):
        s = 0.0
        for q in range(18):
            s += (A0[i, q] + g0 * Ax[i, q] + g2 * Az[i, q]) * x[3 + q]
        out[1, i] = out[2, i] + s
        out[2, i] -= out[0, i]
