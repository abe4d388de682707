"""The gantry's elastic response to prescribed axis motion (seed paper 002, Section 5).

The paper's way of simulating the coupling: the axis coordinates g(t) follow the commanded
profile exactly and only the 18 elastic joint coordinates q are integrated
(:func:`simulate_prescribed`); the driven plant is :class:`feed_axis_sim.models.gantry_plant.GantryPlant`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg

from feed_axis_sim.models.gantry_dynamics import GantryStructure
from feed_axis_sim.models.gantry_params import GantryParams
from feed_axis_sim.typing import FloatArray

__all__ = ["simulate_prescribed", "PrescribedResult", "AxisMotion"]

#: t [s] -> axis positions [m], velocities [m/s], accelerations [m/s²], each (3,) in X, Y, Z
AxisMotion = Callable[[float], tuple[FloatArray, FloatArray, FloatArray]]


@dataclass(frozen=True)
class PrescribedResult:
    """Elastic response to prescribed axis motion."""

    t: FloatArray          # (n,) [s]
    g: FloatArray          # (n, 3) axis positions [m] (X, Y, Z)
    q: FloatArray          # (n, 18) joint deformations [m, rad]
    tcp_structural: FloatArray   # (n, 3) TCP deviation from the elastic DOFs [m]
    tcp_sag: FloatArray          # (n, 3) gravity sag of the TCP at g(t) minus at g(0) [m] (zeros if not asked)


def simulate_prescribed(p: GantryParams, motion: AxisMotion, t_end: float, h: float = 5e-4,
                        structure: GantryStructure | None = None, sag_step: float | None = None) -> PrescribedResult:
    """Integrate the 18 elastic equations with g(t) prescribed (the paper's way).

    M_qq q̈ + (C_qq(g, ġ) + D) q̇ + K_qq(g, g̈) q + b(g, g̈) = -M_qg(g) g̈  (+ weight if ``p.gravity``),

    b the exact-force offset of the guides (:meth:`GantryStructure.joint_offset`): the carriage
    forces are their Hertz forces at the quasi-static deflection, not the loaded-state
    stiffness times the whole deflection.
    Each step is integrated exactly with the matrices and the force frozen at the step's
    midpoint (second order in h; the matrices change by < 1e-3 per step).

    Parameters
    ----------
    p : GantryParams
    motion : AxisMotion
        t [s] -> (position [m], velocity [m/s], acceleration [m/s²]), each (3,).
    t_end : float
        Duration [s]; the result has round(t_end / h) + 1 samples.
    h : float
        Step [s].
    structure : GantryStructure, optional
        The equations of ``p`` (built if not given; pass a tabulated one for speed).
    sag_step : float, optional
        If given [s], the gravity sag at the current configuration (section 5.2, the static
        solution with the exact Hertz forces, :meth:`GantryStructure.gravity_sag`) is solved
        every ``sag_step`` and interpolated linearly in time: ``tcp_sag``, the TCP's sag at g(t)
        minus at g(0). It is a separate output: with ``p.gravity`` false the elastic q is the
        deflection from that static state, so structural + sag is the whole deviation.
    """
    S = structure or GantryStructure(p)
    c = S.joint_damping(p.damping)
    n = int(round(t_end / h))
    t = np.arange(n + 1, dtype=np.float64) * h
    q = np.zeros(36)
    g0, _, _ = motion(0.0)
    if p.gravity:   # start from the static deflection
        g0a = np.asarray(g0, dtype=float)
        K0 = S.joint_stiffness(g0a, np.zeros(3))
        q[:18] = np.linalg.solve(K0, S.gravity_force(g0a)[3:] - S.joint_offset(g0a, np.zeros(3), True))
    Q = np.zeros((n + 1, 18))
    G = np.zeros((n + 1, 3))
    TCP = np.zeros((n + 1, 3))
    Q[0], G[0] = q[:18], g0
    TCP[0] = S.A(3, np.asarray(g0)) @ q[:18]
    Aug = np.zeros((37, 37))
    Aug[0:18, 18:36] = np.eye(18)
    for k in range(n):
        gm, vm, am = (np.asarray(v, dtype=float) for v in motion(t[k] + 0.5 * h))
        Mf = S.mass(gm)
        M, Mqg = Mf[3:, 3:], Mf[3:, :3]
        blocks, b = S.joint_eval(gm, am, p.gravity)
        Kq = S.k_inertial(gm, am, p.gravity)[3:]
        for blk, Ki in zip(S.joint_slices, blocks):
            Kq[blk] += Ki
        Cq = S.coriolis(gm, vm)[3:] + np.diag(c)
        f = -Mqg @ am - b
        if p.gravity:
            f = f + S.gravity_force(gm)[3:]
        Minv = np.linalg.inv(M)
        Aug[18:36, 0:18] = -Minv @ Kq
        Aug[18:36, 18:36] = -Minv @ Cq
        Aug[18:36, 36] = Minv @ f
        Phi = scipy.linalg.expm(Aug * h)
        q = Phi[:36, :36] @ q + Phi[:36, 36]
        gk, _, _ = motion(t[k + 1])
        Q[k + 1], G[k + 1] = q[:18], gk
        TCP[k + 1] = S.A(3, np.asarray(gk, dtype=float)) @ q[:18]
    sag = np.zeros((n + 1, 3))
    if sag_step is not None:
        m = max(1, int(round(sag_step / h)))
        idx = np.unique(np.r_[np.arange(0, n + 1, m), n])
        qw: FloatArray | None = None     # the previous sag starts the next Newton solution
        tcp_w = []
        for k in idx:
            qw = S.gravity_sag(G[k], qw)
            tcp_w.append(S.A(3, G[k]) @ qw)
        vals = np.array(tcp_w) - tcp_w[0]
        sag = np.column_stack([np.interp(t, t[idx], vals[:, j]) for j in range(3)])
    return PrescribedResult(t=t, g=G, q=Q, tcp_structural=TCP, tcp_sag=sag)
