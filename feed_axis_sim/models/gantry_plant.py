"""Three-axis gantry milling machine with axis coupling (seed paper 002, DX1200): the plant.

The structure is the paper's 18-DOF lumped model (beam m1, ram m2, headstock-spindle m3,
tool m4; per joint three translational and three angular springs), eqs. (1)-(4); the
equations are derived in :mod:`feed_axis_sim.models.gantry_dynamics`, the parameters are
:mod:`feed_axis_sim.models.gantry_params`. The three axis
coordinates g = (x2g, y1g, z3g) are not prescribed but driven: each axis is a
rigid-screw-equivalent servo drive (motor + screw inertia reflected to the axis,
armature circuit of a DC motor), so the plant's input is the three armature voltages::

    L di_j/dt = V_j - R i_j - k_e ω_j,    ω_j = ġ_j / h_j,    F_j = k_T i_j / h_j
    (m_d,j + M_gg) g̈_j + M_gq q̈ + ... = F_j - c_v,j ġ_j            (axis rows of eq. 4)
    M_qg g̈ + M_qq q̈ + (C + D) q̇ + K q = 0                           (eq. 4 with eq. 5)

with h_j = p_j / 2π and m_d,j = (J_motor + J_screw) / h_j². The axis feed force F_j acts on
g_j; the drive's axial compliance is the joint spring along that axis (k1y, k2x, k3z).

State (45) and input (3)::

    x = [x2g, y1g, z3g, q (18),  d/dt of those (21),  i_x, i_y, i_z]
    u = [V_x, V_y, V_z]

Joint damping, eq. (5): f_i = c_i q̇_i with c_i = (2ζ/ω_ref) K_ii (the diagonal of the
joint stiffness at the reference configuration), ζ and f_ref adjustable.

The guide loads of eqs. (8)-(10) need the axis accelerations; the plant takes them
quasi-statically from the drive forces, g̈_j ≈ F_j / (m_d,j + m_axis,j), so the joint
stiffness is a function of the state. In the prescribed-motion studies (as in the paper)
they are the commanded accelerations
(:mod:`feed_axis_sim.analysis.gantry_prescribed`).

Integrator (:meth:`GantryPlant.step`): exponential time differencing of second order
(ETD2RK, Cox & Matthews 2002), the same scheme as the ball-screw axis. The linear part
(M, K, D, the drive electrics) at a grid node of (x2g, z3g, g̈) is integrated exactly by
its matrix exponential, so the step is not limited by the joint modes (up to several
kHz); what varies within a node (K of the guide loads, Coriolis terms) is a small
remainder integrated to second order. The voltage is held over the step.
"""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from feed_axis_sim.models.base import DivergenceError, DriveSignals
from feed_axis_sim.models.gantry_dynamics import G_NAMES, Q_NAMES, GantryStructure
from feed_axis_sim.models.gantry_params import GantryDrives, GantryParams
from feed_axis_sim.models.gantry_step import (GEO_FIELDS, STEP_DIVERGED, STEP_NODE_MISSING,
                                              GantryBinTable, remainder_of_bin, slot_row, step_once, tcp_parts)
from feed_axis_sim.typing import FloatArray, IntArray

__all__ = ["GantryPlant", "STATE_NAMES", "INPUT_NAMES", "AXES", "phi_functions"]

AXES = ("x", "y", "z")
STATE_NAMES = G_NAMES + Q_NAMES + tuple(f"d{n}" for n in G_NAMES + Q_NAMES) + ("i_x", "i_y", "i_z")
INPUT_NAMES = ("V_x", "V_y", "V_z")


def phi_functions(Z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """φ0(Z) = e^Z, φ1(Z) = Z⁻¹(e^Z - I), φ2(Z) = Z⁻²(e^Z - I - Z) of a square matrix.

    Scaling and modified squaring (Skaflestad & Wright, Appl. Numer. Math. 59 (2009) 783):
    the balanced Z is scaled by 2^-s to norm <= 1/4, φ2 summed by its Taylor series to
    order 8 (truncation < 1e-13 relative), φ1 = I + Zφ2, φ0 = I + Zφ1, then s doublings

        φ2(2Z) = (φ1(Z)² + 2 φ2(Z)) / 4,   φ1(2Z) = (φ0(Z) + I) φ1(Z) / 2,   φ0(2Z) = φ0(Z)².

    A diagonal similarity (scipy.linalg.matrix_balance) first evens out the units of the
    states (µm deformations, A currents), which keeps s small and the result accurate.
    """
    n = Z.shape[0]
    Zb, (sc, perm) = scipy.linalg.matrix_balance(Z, permute=False, separate=True)
    nrm = float(np.max(np.sum(np.abs(Zb), axis=0)))
    s = max(0, int(math.ceil(math.log2(nrm / 0.25)))) if nrm > 0.25 else 0
    Zs = Zb / 2.0**s
    eye = np.eye(n)
    order = 8
    P2 = eye / math.factorial(order + 2)
    for k in range(order - 1, -1, -1):
        P2 = Zs @ P2 + eye / math.factorial(k + 2)
    P1 = eye + Zs @ P2
    P0 = eye + Zs @ P1
    for _ in range(s):
        P2 = 0.25 * (P1 @ P1 + 2.0 * P2)
        P1 = 0.5 * (P0 @ P1 + P1)
        P0 = P0 @ P0
    # undo the balancing: Zb = D⁻¹ Z D  ->  f(Z) = D f(Zb) D⁻¹
    P0, P1, P2 = (sc[:, None] * P / sc[None, :] for P in (P0, P1, P2))
    return P0, P1, P2


@dataclass(frozen=True)
class _BinOperator:
    """The velocity rows of the model at a bin centre and their first-order variation."""

    p: FloatArray        # (5,) bin centre (x2g, z3g, a_x, a_y, a_z)
    L: FloatArray        # (21, 46) z̈ = L [x; 1] at the centre (Coriolis excluded)
    Lp: FloatArray       # (5*21, 46) ∂L/∂p_j (secant over the bin), stacked
    Hc: FloatArray       # (2*21, 18) M⁻¹ H_x, M⁻¹ H_z: Coriolis z̈ = -2 Σ ġ_j M⁻¹ H_j q̇


class GantryPlant:
    """The driven gantry: parameters plus pure functions of (state, input).

    Parameters
    ----------
    params : GantryParams
    drives : GantryDrives
    grid_position : float
        Bin width [m] in x2g and z3g of the exactly discretised linear part.
    grid_accel : float
        Bin width [m/s²] of the axis accelerations that set the guide loads.
    cache_size : int
        Number of bin operators kept (least recently used dropped); the compiled step keeps
        the discretisations of up to 1024 bins per step size (:class:`~.gantry_step.GantryBinTable`).

    Integrator (:meth:`step`): exponential time differencing of second order (ETD2RK, Cox &
    Matthews 2002). The configuration p = (x2g, z3g, g̈) is binned; per bin the velocity
    rows of the model are linearised, z̈ ≈ (L(p_n) + Σ_j (p_j - p_n,j) ∂L/∂p_j) [x; 1]
    minus the Coriolis term, with ∂L/∂p_j the secant over the bin. The part L(p_n) (with
    the drive electrics) is integrated exactly with e^{Ah}, hφ1(Ah), hφ2(Ah) of the 45-state
    matrix (:func:`phi_functions`, computed once per bin and step size); the first-order
    variation and the Coriolis term form the remainder, evaluated twice per step with two
    small matrix products. The voltage is held over the step. :meth:`derivatives` is the
    full model (exact M(g)⁻¹, K(g, g̈) of the tabulated Hertz guides) for reference solvers.
    """

    state_names = STATE_NAMES
    input_names = INPUT_NAMES

    def __init__(self, params: GantryParams, drives: GantryDrives, grid_position: float = 0.02,
                 grid_accel: float = 0.5, cache_size: int = 512) -> None:
        self.p = params
        self.drives = drives
        self.S = GantryStructure(params, tabulated=True)
        self.c_q = GantryStructure(params).joint_damping(params.damping)
        d = [drives.axis(j) for j in range(3)]
        self.h_s = np.array([a.h for a in d])
        self.m_d = np.array([a.m_reflected for a in d])
        self.kT = np.array([a.k_T for a in d])
        self.ke = np.array([a.k_e for a in d])
        self.R = np.array([a.R for a in d])
        self.La = np.array([a.L for a in d])
        self.c_v = np.array([a.c_v for a in d])
        M0 = self.S.mass(np.zeros(3))
        self.m_axis = np.diag(M0)[:3] + self.m_d    # everything each drive accelerates
        self.D = np.concatenate([self.c_v, self.c_q])
        self._Fi: FloatArray = self.kT / self.h_s               # feed force per ampere [N/A]
        self._a_gain: FloatArray = self._Fi / self.m_axis
        self._a_grav: FloatArray = (self.S.gravity_force(np.zeros(3))[0:3] / self.m_axis if params.gravity
                        else np.zeros(3))
        self.grid_position, self.grid_accel = grid_position, grid_accel
        self._bin_size = np.array([grid_position, grid_position, grid_accel, grid_accel, grid_accel])
        self._ops: OrderedDict[tuple[int, ...], _BinOperator] = OrderedDict()
        self._tables: dict[float, GantryBinTable] = {}
        self._cache_size = cache_size
        self._v_limit = 100.0       # [m/s] envelope for divergence detection
        self._step_consts = np.concatenate([self._bin_size, self._a_gain,
                                            self._a_grav, [self._v_limit]])
        self._geo = np.array([getattr(params.geometry, f) for f in GEO_FIELDS])
        self._A4 = tuple(np.ascontiguousarray(m[3]) for m in (self.S.A0, self.S.Ax, self.S.Az))
        # electrics rows of A and B (constant)
        self._A_el = np.zeros((3, 45))
        self._A_el[:, 21:24] = -np.diag(self.ke / self.h_s / self.La)
        self._A_el[:, 42:45] = -np.diag(self.R / self.La)
        self._B = np.zeros((45, 3))
        self._B[42:45] = np.diag(1.0 / self.La)

    # --- model equations -------------------------------------------------------------------
    def initial_state(self) -> FloatArray:
        """x(0) (45,): at rest at (x_initial, y_initial, z_initial); with ``gravity`` in the static
        sag under the weight, the Z drive's current holding it."""
        x = np.zeros(45)
        p = self.p
        x[0:3] = (p.x_initial, p.y_initial, p.z_initial)
        if p.gravity:
            g = x[0:3]
            K = self.S.joint_stiffness(g, np.zeros(3))
            x[3:21] = np.linalg.solve(K, self.S.gravity_force(g)[3:] - self.S.joint_offset(g, np.zeros(3), True))
            # the Z drive holds the weight: current for (m3 + m4) g
            x[44] = -self.S.gravity_force(g)[2] * self.h_s[2] / self.kT[2]
        return x

    def drive_force(self, x: FloatArray) -> FloatArray:
        """Axis feed forces F_j = k_T i_j / h_j [N] (3,) at state x (45,)."""
        F: FloatArray = self._Fi * x[42:45]
        return F

    def axis_accel_estimate(self, x: FloatArray) -> FloatArray:
        """Quasi-static axis accelerations for the guide loads [m/s²] (3,) at state x (45,): F_j / m_axis,j (+ weight)."""
        a: FloatArray = self._a_gain * x[42:45]
        if self.p.gravity:
            a = a + self._a_grav
        return a

    def derivatives(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """ẋ = f(x, u) (45,) of the full model (configuration- and load-dependent M, C, K).

        x (45,) the state, u (3,) the armature voltages [V]; exact M(g)⁻¹ and K(g, g̈) of the
        guides (the reference for the integrator's binned linearisation).
        """
        g, q, gd, qd, i = x[0:3], x[3:21], x[21:24], x[24:42], x[42:45]
        a = self.axis_accel_estimate(x)
        S = self.S
        rhs = -self.D * x[21:42] - S.inertial_force(g, a, gd, q, qd, self.p.gravity)
        blocks, b = S.joint_eval(g, a, self.p.gravity)
        for c, Ki in zip(S.cols, blocks):
            rhs[3 + c] -= Ki @ q[c]
        rhs[3:] -= b
        rhs[0:3] += self._Fi * i
        if self.p.gravity:
            rhs += S.gravity_force(g)
        M = S.mass(g)
        M[(0, 1, 2), (0, 1, 2)] += self.m_d
        zdd = np.linalg.solve(M, rhs)
        di = (np.asarray(u, dtype=float) - self.R * i - self.ke * gd / self.h_s) / self.La
        return np.concatenate([x[21:42], zdd, di])

    # --- integrator ------------------------------------------------------------------------
    def _p(self, x: FloatArray) -> FloatArray:
        """Configuration (x2g, z3g [m], a_x, a_y, a_z [m/s²]) (5,) that sets M, K."""
        return np.concatenate([x[0:3:2], self.axis_accel_estimate(x)])

    def _node(self, x: FloatArray) -> tuple[int, ...]:
        """Index of the configuration bin whose centre is nearest to x's configuration."""
        return tuple(int(v) for v in np.floor(self._p(x) / self._bin_size + 0.5))

    def _velocity_operator(self, pv: FloatArray) -> tuple[FloatArray, FloatArray]:
        """L (21, 46) with z̈ = L [x; 1] (Coriolis excluded) and M⁻¹ (21, 21) at p."""
        g = np.array([pv[0], 0.0, pv[1]])
        a = pv[2:5]
        M = self.S.mass(g)
        M[(0, 1, 2), (0, 1, 2)] += self.m_d
        Minv = np.asarray(np.linalg.inv(M), dtype=np.float64)
        L = np.zeros((21, 46))
        L[:, 3:21] = -Minv @ self.S.k_full(g, a, self.p.gravity)
        L[:, 21:42] = -Minv * self.D[None, :]
        L[:, 42:45] = Minv[:, 0:3] * self._Fi[None, :]
        L[:, 45] = -Minv[:, 3:] @ self.S.joint_offset(g, a, self.p.gravity)
        if self.p.gravity:
            L[:, 45] += Minv @ self.S.gravity_force(g)
        return L, Minv

    def bin_operator(self, node: tuple[int, ...]) -> _BinOperator:
        """The linearisation of the velocity rows over a configuration bin (cached)."""
        op = self._ops.get(node)
        if op is not None:
            self._ops.move_to_end(node)
            return op
        pn = np.asarray(node, dtype=float) * self._bin_size
        L0, Minv = self._velocity_operator(pn)
        Lp = np.zeros((5, 21, 46))
        for j in range(2):          # positions: M and K change
            dp = np.zeros(5)
            dp[j] = 0.5 * self._bin_size[j]
            Lp[j] = (self._velocity_operator(pn + dp)[0] - self._velocity_operator(pn - dp)[0]) / (2.0 * dp[j])
        g = np.array([pn[0], 0.0, pn[1]])
        for j in range(3):          # accelerations: only K (guide loads, inertial terms)
            da = np.zeros(3)
            da[j] = 0.5 * self.grid_accel
            dK = self.S.k_full(g, pn[2:5] + da, self.p.gravity) - self.S.k_full(g, pn[2:5] - da, self.p.gravity)
            Lp[2 + j, :, 3:21] = -Minv @ dK / (2.0 * da[j])
            db = (self.S.joint_offset(g, pn[2:5] + da, self.p.gravity)
                  - self.S.joint_offset(g, pn[2:5] - da, self.p.gravity))
            Lp[2 + j, :, 45] = -Minv[:, 3:] @ db / (2.0 * da[j])
        Hc = np.concatenate([Minv @ self.S._H("x", g), Minv @ self.S._H("z", g)], axis=0)
        op = _BinOperator(p=pn, L=L0, Lp=Lp.reshape(5 * 21, 46), Hc=Hc)
        self._ops[node] = op
        if len(self._ops) > self._cache_size:
            self._ops.popitem(last=False)
        return op

    def linear_part(self, node: tuple[int, ...]) -> tuple[FloatArray, FloatArray, FloatArray]:
        """A (45, 45), B (45, 3), c (45,) of ẋ = A x + B u + c frozen at a bin centre (Coriolis excluded)."""
        op = self.bin_operator(node)
        A = np.zeros((45, 45))
        A[0:21, 21:42] = np.eye(21)
        A[21:42] = op.L[:, 0:45]
        A[42:45] = self._A_el
        c = np.zeros(45)
        c[21:42] = op.L[:, 45]
        return A, self._B.copy(), c

    def _discretise(self, node: tuple[int, ...], h: float) -> tuple[FloatArray, ...]:
        """e^{Ah} (45, 45), hφ1 B (45, 3), hφ1 c (45,), and the velocity columns (45, 21) of hφ1 and
        hφ2 of a bin for step h [s]."""
        A, B, c = self.linear_part(node)
        P0, P1, P2 = phi_functions(A * h)
        P1 = P1 * h
        P2 = P2 * h
        return P0, P1 @ B, P1 @ c, np.ascontiguousarray(P1[:, 21:42]), np.ascontiguousarray(P2[:, 21:42])

    def bin_table(self, h: float) -> GantryBinTable:
        """The compiled step's table of the bins visited at plant step h [s] (filled by :meth:`fill_bin`)."""
        t = self._tables.get(h)
        if t is None:
            t = self._tables[h] = GantryBinTable()
        return t

    def fill_bin(self, node: tuple[int, ...], h: float) -> None:
        """Put bin ``node``'s matrices at step h into :meth:`bin_table` (the step kernels asked for it)."""
        op = self.bin_operator(node)
        Phi, G_u, g_c, P1v, P2v = self._discretise(node, h)
        self.bin_table(h).add(node, op.p, Phi, G_u, g_c, P1v, P2v, op.Lp, op.Hc)

    def _remainder(self, x: FloatArray, op: _BinOperator) -> FloatArray:
        """z̈(x) - L(p_n)[x; 1] (21,): first-order variation over the bin and Coriolis (the compiled
        step's remainder, on this bin alone)."""
        out = np.empty(21)
        z45, z21 = np.zeros((45, 45)), np.zeros((45, 21))
        d = slot_row(op.p, z45, np.zeros((45, 3)), np.zeros(45), z21, z21, op.Lp, op.Hc)
        remainder_of_bin(np.asarray(x, dtype=np.float64), self._step_consts, d, out)
        return out

    def run_steps(self, X: FloatArray, U: FloatArray, h: float, n: int, done: IntArray, energy: FloatArray) -> None:
        """The remaining of n plant steps (``done[0]`` taken) of X (45, 1) with U (3, 1) held, in place,
        the motoring energy added to ``energy`` (3, 1); missing bins filled as the steps reach them.

        Raises
        ------
        DivergenceError
            If an axis speed leaves ±100 m/s or the state is not finite (X holds that state).
        """
        info, node = np.zeros(1, dtype=np.int64), np.zeros(5, dtype=np.int64)
        while True:
            t = self.bin_table(h)
            status = step_once(X, U, h, n, done, energy, self._step_consts, *t.arrays(), info, node)
            if status == STEP_NODE_MISSING:
                self.fill_bin(tuple(int(v) for v in node), h)
                continue
            if status == STEP_DIVERGED:
                raise DivergenceError(self.divergence_message(X[:, 0]))
            return

    def divergence_message(self, x: FloatArray) -> str:
        """What a diverged state x (45,) says, and what to change."""
        return (f"gantry diverged (axis speeds {x[21:24]} m/s): lower the velocity-loop "
                "gains or kv, or shorten the plant step")

    def advance(self, x: FloatArray, u: FloatArray, h: float, n: int) -> tuple[FloatArray, FloatArray]:
        """n steps of h with the voltages u (3,) [V] held (one control period of the plant stage).

        Returns the state (45,) and the motoring energy of the steps per motor (3,) [J]: the
        integral of max(V i, 0), trapezoidal at the plant step (regenerated energy dissipated)."""
        X = np.array(x, dtype=np.float64).reshape(45, 1)
        E = np.zeros((3, 1))
        self.run_steps(X, np.asarray(u, dtype=np.float64).reshape(3, 1), h, n, np.zeros(1, dtype=np.int64), E)
        return X[:, 0].copy(), E[:, 0].copy()

    def step(self, x: FloatArray, u: FloatArray, h: float) -> FloatArray:
        """x(t + h) (45,) from x (45,) with the voltages u (3,) [V] held over h [s]: ETD2RK, exact
        for the linear part of the bin (the compiled step, :mod:`.gantry_step`).

        Raises
        ------
        DivergenceError
            If an axis speed leaves ±100 m/s or the state is not finite.
        """
        return self.advance(x, u, h, 1)[0]

    # --- outputs -----------------------------------------------------------------------------
    def load_positions(self, x: FloatArray) -> FloatArray:
        """Actual positions of the driven bodies along their axes [m] (3,): ram X, beam Y, headstock Z."""
        g, q = x[0:3], x[3:21]
        return np.array([g[0] + self.S.A(1, g)[0] @ q, g[1] + self.S.A(0, g)[1] @ q,
                         g[2] + self.S.A(2, g)[2] @ q])

    def electrical_power(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """V_j i_j per axis drive [W] (3,) at state x (45,) and voltages u (3,) [V]."""
        return np.asarray(u, dtype=float) * x[42:45]

    def signals(self, x: FloatArray, u: FloatArray) -> DriveSignals:
        """The drives' measured signals (each (3,), axis order X, Y, Z) at state x and voltages u [V]."""
        i = x[42:45]
        w = x[21:24] / self.h_s
        return DriveSignals(
            axis_position=x[0:3].copy(),          # motor encoder (rigid screw): g
            axis_velocity=x[21:24].copy(),
            motor_speed=w,
            motor_current=i.copy(),
            motor_torque=self.kT * i,
            load_position=self.load_positions(x),
            electrical_power=np.asarray(u, dtype=float) * i,
        )

    def tcp_nominal(self, g: FloatArray) -> FloatArray:
        """Nominal TCP [m] (3,) from the axis coordinates g (3,) [m]."""
        return self.S.tcp_nominal(np.asarray(g, dtype=float))

    def tcp_actual(self, x: FloatArray) -> FloatArray:
        """Actual TCP [m] (3,) at state x (45,): nominal plus the elastic displacement A4(g) q."""
        actual: FloatArray = self.tcp_parts(x, np.asarray(x[0:3], dtype=np.float64))[1]
        return actual

    def tcp_parts(self, x: FloatArray, g_cmd: FloatArray) -> FloatArray:
        """(3, 3) [m]: the nominal TCP of the commanded axes g_cmd (3,), the actual TCP at state x
        (45,) and the following part (the nominal TCP at the actual axes minus the commanded
        one): the monitor's inputs, from the compiled kinematics the batch loop also runs."""
        out = np.empty((3, 3))
        A0, Ax, Az = self._A4
        tcp_parts(np.asarray(x, dtype=np.float64), np.asarray(g_cmd, dtype=np.float64), self._geo, A0, Ax, Az, out)
        return out

    def tcp_kinematics(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The arrays of :func:`~.gantry_step.tcp_parts`: geometry and A4 = A0 + x2g Ax + z3g Az (3, 18) each."""
        return self._geo, self._A4[0], self._A4[1], self._A4[2]

    def step_consts(self) -> FloatArray:
        """The compiled step's constants (bin size, acceleration estimate, speed envelope)."""
        return self._step_consts

    def tcp_deviation(self, x: FloatArray, g_cmd: FloatArray) -> dict[str, FloatArray]:
        """TCP deviation [m] at state x (45,) from the TCP of the commanded axes g_cmd (3,) [m], by part (each (3,)).

        ``following``: nominal TCP at the actual axis coordinates minus at the commanded
        ones (the axes' following error); ``structural``: A4(g) q (elastic joints);
        ``total`` = following + structural.
        """
        g = x[0:3]
        fol = self.S.tcp_nominal(g) - self.S.tcp_nominal(np.asarray(g_cmd, dtype=float))
        st = self.S.A(3, g) @ x[3:21]
        return {"following": fol, "structural": st, "total": fol + st}
