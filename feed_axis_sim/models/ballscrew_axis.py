"""Ball-screw servo axis of a horizontal machining centre: the 6-DOF lumped model of seed paper 000.

Degrees of freedom, eq. (16)::

    q = {θ1, θ2, θ3, x0, x2, x3}
        θ1 motor shaft [rad], θ2 ball-screw end [rad], θ3 ball screw at the nut [rad],
        x0 axial displacement of the screw on its support [m], x2 ball nut [m], x3 slide [m]

State vector (13)::

    x = [q (6), dq/dt (6), i_a]      i_a armature (torque-generating) current [A]

Input ``u = [V_a]``, the armature voltage [V] (the velocity controller's output).

Equations, with the paper's numbers:

* DC-motor electrics, eq. (1):  V_a = R i_a + L di_a/dt + k_e dθ1/dt,  T_M = k_T i_a
* M q'' + B q' + K(s) q = F,  eq. (15), F = {T_M, 0, -T_f, 0, 0, 0} eq. (17);
  K from eqs. (2)-(14) (eq. 18); M = diag(J_M, J_END, J_BS, m_BS, m_BN, m_S);
  series stiffnesses eqs. (3), (5), (9); screw-nut kinematics x1 = x0 + h θ3, h = p/2π,
  eqs. (10)-(12). Eq. (14) carries a typo (k12A for k23A); eq. (18) is used as printed.
* Structural damping B = b K, eq. (19), b = 2ζ/ω1, eq. (21), ω1 the first non-zero
  natural frequency with the nut at mid-stroke.
* The threaded shaft's torsional and axial stiffness depend on where the nut is: the
  load path from the fixed bearing to the nut has the length  L_n = L_a + x2,  so
  k_BS^T = G I_p / L_n  and  k_BS^A = E A / L_n  follow the nut during a move.
* Friction torque T_f(dθ3/dt) on the screw (hypothesis iii of the paper), see
  :mod:`feed_axis_sim.models.friction`.

Integration (:meth:`BallScrewAxis.advance`, one axis or R rows of states at once, shape
(13,) or (13, R)): exponential time differencing of second order
(ETD2RK, Cox & Matthews 2002). The linear part (electrics, M, B, K at a grid node of the
nut position) is integrated exactly through its matrix exponential; friction and the
stiffness change between the grid node and the actual nut position form a small
nonlinear remainder integrated to second order. The voltage is held over the step, as the
drive holds it.
"""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import scipy.linalg

from feed_axis_sim.models.ballscrew_step import (STEP_DIVERGED, STEP_DONE, STEP_NODE_MISSING, StepTables,
                                                 _etd2_rows, _NodeTable, etd2_step)
from feed_axis_sim.models.base import DivergenceError, DriveSignals
from feed_axis_sim.models.friction import stribeck
from feed_axis_sim.params import ParameterError, build, spec
from feed_axis_sim.typing import FloatArray

__all__ = [
    "MotorParams", "DrivelineParams", "ScrewParams", "FrictionParams", "BallScrewAxisParams",
    "BallScrewAxis", "StepTables", "etd2_step", "STEP_DONE", "STEP_NODE_MISSING", "STEP_DIVERGED", "forget_tables",
    "STATE_NAMES", "DOF_NAMES", "SPRING_NAMES",
]

DOF_NAMES = ("theta1", "theta2", "theta3", "x0", "x2", "x3")
STATE_NAMES = DOF_NAMES + tuple(f"d{n}" for n in DOF_NAMES) + ("i_a",)
#: the five springs of Fig. 9, in the paper's notation
SPRING_NAMES = ("d12T", "d23T", "d0A", "d12A", "d23A")


@dataclass(frozen=True, kw_only=True)
class MotorParams:
    """DC-equivalent motor, eq. (1). A 3-phase PMSM maps onto it power-consistently:
    R = 3 R_ph, L = 3 L_D, k_e = k_T (SI), so copper losses and L/R stay those of the catalogue."""

    R: float = spec(unit="ohm", positive=True, doc="armature resistance")
    L: float = spec(unit="H", positive=True, doc="armature inductance")
    k_T: float = spec(unit="N m/A", positive=True, doc="torque constant")
    k_e: float = spec(unit="V s/rad", positive=True, doc="back-EMF constant")
    J_rotor: float = spec(unit="kg m^2", positive=True, doc="rotor inertia")
    k_M_T: float = spec(unit="N m/rad", positive=True, doc="motor shaft torsional stiffness")
    i_max: float = spec(unit="A", positive=True, doc="current limit of the drive (reported)")


@dataclass(frozen=True, kw_only=True)
class DrivelineParams:
    """Elastic joint and ball-screw end journal (Fig. 4)."""

    k_EJ_T: float = spec(unit="N m/rad", positive=True, doc="elastic joint torsional stiffness")
    J_EJ: float = spec(unit="kg m^2", min=0.0, doc="elastic joint inertia (half to each side)")
    d_end: float = spec(unit="m", positive=True, doc="screw end journal diameter")
    l_end: float = spec(unit="m", positive=True, doc="screw end journal length")


@dataclass(frozen=True, kw_only=True)
class ScrewParams:
    """Ball screw, bearing pack, support, nut and slide (Figs. 2, 5)."""

    p: float = spec(unit="m", positive=True, doc="lead")
    d_r: float = spec(unit="m", positive=True, doc="root diameter of the threaded shaft")
    length: float = spec(unit="m", positive=True, doc="total screw length (mass, inertia)")
    L_a: float = spec(unit="m", positive=True, doc="fixed bearing to nut with the slide at x3 = 0")
    stroke: float = spec(unit="m", positive=True, doc="usable stroke from x3 = 0")
    E: float = spec(unit="Pa", positive=True, doc="Young's modulus of the screw")
    G: float = spec(unit="Pa", positive=True, doc="shear modulus of the screw")
    rho: float = spec(unit="kg/m^3", positive=True, doc="density of the screw")
    k_S_A: float = spec(unit="N/m", positive=True, doc="axial stiffness of the metal support (identified)")
    k_B_A: float = spec(unit="N/m", positive=True, doc="axial stiffness of the bearing pack")
    k_12_A: float = spec(unit="N/m", positive=True, doc="screw-nut axial stiffness")
    k_23_A: float = spec(unit="N/m", positive=True, doc="nut flange to slide axial stiffness")
    m_BN: float = spec(unit="kg", positive=True, doc="ball nut mass")
    m_S: float = spec(unit="kg", positive=True, doc="slide mass")

    def __post_init__(self) -> None:
        if self.L_a + self.stroke > self.length:
            raise ParameterError("plant.screw.stroke", f"L_a + stroke = {self.L_a + self.stroke:g} m "
                                 f"exceeds the screw length {self.length:g} m")


@dataclass(frozen=True, kw_only=True)
class FrictionParams:
    """Screw friction torque vs screw speed (Fig. 6): Stribeck curve or a CSV table."""

    model: str = spec("stribeck", choices=("stribeck", "table", "none"), doc="friction model")
    T_c: float = spec(0.0, unit="N m", min=0.0, doc="Coulomb torque")
    T_s: float = spec(0.0, unit="N m", min=0.0, doc="static (breakaway) torque")
    omega_s: float = spec(1.0, unit="rad/s", positive=True, doc="Stribeck speed")
    delta: float = spec(2.0, positive=True, doc="Stribeck exponent")
    b_v: float = spec(0.0, unit="N m s/rad", min=0.0, doc="viscous coefficient")
    omega_eps: float = spec(0.2, unit="rad/s", positive=True,
                            doc="regularisation speed through zero (no stick-slip chatter)")
    table_csv: str = spec("", doc="CSV of speed [rad/s], torque [N m] (model: table)")


@dataclass(frozen=True, kw_only=True)
class BallScrewAxisParams:
    """The ``plant.*`` section of the servo axis: motor, driveline, screw, friction and damping."""

    motor: MotorParams
    driveline: DrivelineParams
    screw: ScrewParams
    friction: FrictionParams = FrictionParams()
    zeta: float = spec(0.03, positive=True, max=1.0, doc="modal damping ratio at the first mode, eq. (21)")
    position_feedback: str = spec("motor_encoder", choices=("motor_encoder", "linear_scale"),
                                  doc="what the position loop measures")
    x3_initial: float = spec(0.0, unit="m", doc="slide position at t = 0")

    @classmethod
    def from_mapping(cls, plant: dict[str, Any]) -> "BallScrewAxisParams":
        """Build from the nested ``plant`` mapping of the parameter file, validated."""
        params: BallScrewAxisParams = build(cls, plant, "plant.")
        return params

    # --- derived quantities (SI) -------------------------------------------------------------
    @property
    def h(self) -> float:
        """Screw transmission ratio h = p / 2π [m/rad], eq. (11)."""
        return self.screw.p / (2.0 * math.pi)

    def nut_distance(self, x2: float) -> float:
        """Load-path length from the fixed bearing to the nut [m]."""
        return self.screw.L_a + x2

    def stiffnesses(self, x2: float) -> dict[str, float]:
        """Series stiffnesses of eqs. (3), (5), (9) with the nut at x2."""
        s, d = self.screw, self.driveline
        I_p = math.pi * s.d_r**4 / 32.0
        A = math.pi * s.d_r**2 / 4.0
        L_n = self.nut_distance(x2)
        k_END_T = s.G * math.pi * d.d_end**4 / 32.0 / d.l_end
        k_BS_T = s.G * I_p / L_n
        k_BS_A = s.E * A / L_n
        return {
            "k12T": 1.0 / (1.0 / self.motor.k_M_T + 1.0 / d.k_EJ_T),                  # eq. (3)
            "k23T": 1.0 / (1.0 / k_END_T + 1.0 / k_BS_T),                              # eq. (5)
            "k0A": 1.0 / (1.0 / s.k_S_A + 1.0 / s.k_B_A + 1.0 / k_BS_A),               # eq. (9)
            "k12A": s.k_12_A,
            "k23A": s.k_23_A,
        }

    @property
    def masses(self) -> np.ndarray:
        """diag(M): J_M, J_END, J_BS, m_BS, m_BN, m_S (eq. 18), half the joint on each side."""
        s, d = self.screw, self.driveline
        A = math.pi * s.d_r**2 / 4.0
        m_BS = s.rho * A * s.length
        J_BS = 0.5 * m_BS * (s.d_r / 2.0) ** 2
        J_END = s.rho * math.pi * d.d_end**4 / 32.0 * d.l_end + 0.5 * d.J_EJ
        J_M = self.motor.J_rotor + 0.5 * d.J_EJ
        return np.array([J_M, J_END, J_BS, m_BS, s.m_BN, s.m_S])


def stiffness_matrix(k: dict[str, float], h: float) -> np.ndarray:
    """K of eq. (18) for the DOF order of eq. (16)."""
    k12T, k23T, k0A, k12A, k23A = k["k12T"], k["k23T"], k["k0A"], k["k12A"], k["k23A"]
    return np.array([
        [k12T, -k12T, 0.0, 0.0, 0.0, 0.0],
        [-k12T, k12T + k23T, -k23T, 0.0, 0.0, 0.0],
        [0.0, -k23T, k23T + h * h * k12A, h * k12A, -h * k12A, 0.0],
        [0.0, 0.0, h * k12A, k0A + k12A, -k12A, 0.0],
        [0.0, 0.0, -h * k12A, -k12A, k12A + k23A, -k23A],
        [0.0, 0.0, 0.0, 0.0, -k23A, k23A],
    ])


def spring_deformation_matrix(h: float) -> np.ndarray:
    """D with Δ = D q for the five springs of Fig. 9 (Δ12T, Δ23T, Δ0A, Δ12A, Δ23A)."""
    return np.array([
        [1.0, -1.0, 0.0, 0.0, 0.0, 0.0],     # θ1 - θ2
        [0.0, 1.0, -1.0, 0.0, 0.0, 0.0],     # θ2 - θ3
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],      # x0
        [0.0, 0.0, h, 1.0, -1.0, 0.0],       # x1 - x2 = x0 + hθ3 - x2, eq. (10)
        [0.0, 0.0, 0.0, 0.0, 1.0, -1.0],     # x2 - x3
    ])


class BallScrewAxis:
    """The plant: parameters plus pure functions of (state, input); see the module docstring.

    Parameters
    ----------
    params : BallScrewAxisParams
    grid_step : float
        Spacing [m] of the nut positions at which the linear part is discretised exactly.
    """

    state_names: tuple[str, ...] = STATE_NAMES
    input_names: tuple[str, ...] = ("V_a",)

    def __init__(self, params: BallScrewAxisParams, grid_step: float = 0.005) -> None:
        self.p = params
        self.h_screw = params.h
        self.M = params.masses
        self._Minv = 1.0 / self.M
        self.grid_step = grid_step
        self.x2_mid = 0.5 * params.screw.stroke
        self.b = 2.0 * params.zeta / self.first_natural_frequency_rad(self.x2_mid)  # eqs. (19), (21)
        self._friction = _make_friction(params.friction)
        fp = params.friction
        if fp.model == "table":
            tab = np.loadtxt(fp.table_csv, delimiter=",", comments="#", ndmin=2)
            self._tab_w, self._tab_T = np.ascontiguousarray(tab[:, 0]), np.ascontiguousarray(tab[:, 1])
        else:
            self._tab_w = self._tab_T = np.zeros(1)
        # per plant step h; plants of equal parameters share them (the matrices are a function
        # of the parameters alone, and a sweep or study builds many such plants)
        self._tables = _shared_tables(params, grid_step)
        # the two position-dependent series stiffnesses as 1/k = c + L_n * slope (eqs. 5, 9)
        sp, d = params.screw, params.driveline
        k_END_T = sp.G * math.pi * d.d_end**4 / 32.0 / d.l_end
        self._c23, self._s23 = 1.0 / k_END_T, 1.0 / (sp.G * math.pi * sp.d_r**4 / 32.0)
        self._c0, self._s0 = 1.0 / sp.k_S_A + 1.0 / sp.k_B_A, 1.0 / (sp.E * math.pi * sp.d_r**2 / 4.0)
        # constants of the compiled step (etd2_step), in its order
        model = {"none": 0.0, "stribeck": 1.0, "table": 2.0}[fp.model]
        self._consts = np.array([sp.L_a, self._c23, self._s23, self._c0, self._s0, self.b, model,
                                 fp.T_c, fp.T_s, fp.omega_s, fp.delta, fp.b_v, fp.omega_eps])
        # envelope for divergence detection: far beyond anything physical
        self._speed_limit = 100.0 * 2 * math.pi * 100.0   # 100x 6000 rpm [rad/s]

    # --- structure ------------------------------------------------------------------------------
    def K(self, x2: float) -> np.ndarray:
        """Stiffness matrix K of eq. (18), shape (6, 6), with the nut at x2 [m]."""
        return stiffness_matrix(self.p.stiffnesses(x2), self.h_screw)

    def B(self, x2: float) -> np.ndarray:
        """Structural damping, eq. (19)."""
        return self.b * self.K(x2)

    def natural_frequencies(self, x2: float) -> tuple[np.ndarray, np.ndarray]:
        """Undamped natural frequencies [Hz] and mass-normalised mode shapes of eq. (20).

        Includes the rigid-body mode (0 Hz) first.
        """
        w2, phi = scipy.linalg.eigh(self.K(x2), np.diag(self.M))
        return np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi), phi

    def first_natural_frequency_rad(self, x2: float) -> float:
        """First non-zero natural frequency ω1 [rad/s] with the nut at x2 [m] (the rigid-body mode skipped)."""
        f, _ = self.natural_frequencies(x2)
        return 2 * math.pi * float(f[1])

    # --- model equations --------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """State (13,) at rest and unloaded with the slide at ``x3_initial``: screw angles and nut follow it."""
        x = np.zeros(13)
        x3 = self.p.x3_initial
        x[0:3] = x3 / self.h_screw        # screw turned so that the nut sits at x3
        x[4] = x[5] = x3
        return x

    def friction_torque(self, omega3: float) -> float:
        """T_f(dθ3/dt) [N m] of the configured friction model at the screw speed [rad/s]."""
        return self._friction(omega3)

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """f(x, u) of the full nonlinear model (continuous K(x2), friction)."""
        q, dq, i_a = x[0:6], x[6:12], x[12]
        K = self.K(q[4])
        F = np.zeros(6)
        F[0] = self.p.motor.k_T * i_a
        F[2] = -self._friction(dq[2])
        k23, k0 = self._k_var(q[4])
        F[4] = 0.5 * (self._s23 * k23 * k23 * (q[1] - q[2]) ** 2 + self._s0 * k0 * k0 * q[3] ** 2)
        ddq = (F - self.b * (K @ dq) - K @ q) * self._Minv
        m = self.p.motor
        di = (float(u[0]) - m.R * i_a - m.k_e * dq[0]) / m.L
        return np.concatenate([dq, ddq, [di]])

    def jacobian(self, x: np.ndarray, u: np.ndarray, eps: float = 1e-7) -> np.ndarray:
        """df/dx: analytic for the linear part; the friction slope and the K(x2) terms numeric."""
        A = self._linear_A(x[4])
        d = max(eps, 1e-9 * abs(x[8]))
        A[8, 8] -= (self._friction(x[8] + d) - self._friction(x[8] - d)) / (2 * d) * self._Minv[2]
        # dependence of K on x2 (column 4): small, finite difference of the stiffness force
        dx = 1e-6
        Kp, Km = self.K(x[4] + dx), self.K(x[4] - dx)
        dK = (Kp - Km) / (2 * dx)
        A[6:12, 4] += -(dK @ x[0:6] + self.b * (dK @ x[6:12])) * self._Minv
        return A

    def _linear_A(self, x2: float) -> np.ndarray:
        K = self.K(x2)
        A = np.zeros((13, 13))
        A[0:6, 6:12] = np.eye(6)
        A[6:12, 0:6] = -K * self._Minv[:, None]
        A[6:12, 6:12] = -self.b * K * self._Minv[:, None]
        A[6, 12] = self.p.motor.k_T / self.M[0]
        m = self.p.motor
        A[12, 6] = -m.k_e / m.L
        A[12, 12] = -m.R / m.L
        return A

    # --- integrator -------------------------------------------------------------------------------
    def _table(self, h: float) -> "_NodeTable":
        t = self._tables.get(h)
        if t is None:
            # the stroke and a margin of eight nodes either side; grown if the nut goes beyond
            n = int(round(self.p.screw.stroke / self.grid_step)) + 17
            t = self._tables[h] = _NodeTable(-8, n)
        return t

    def discretisation(self, node: int, h: float
                        ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, tuple[float, float]]:
        """Φ = e^{Ah}, the input column Γ_u, the ETD2 matrices hφ1 B, hφ2 B (columns θ2, θ3,
        x0, x2) and (k23T, k0A) at a nut-position grid node, computed once per (node, h)."""
        t = self._table(h)
        if not t.lo <= node < t.lo + t.filled.size:
            t = self._tables[h] = t.grown(node)
        i = node - t.lo
        if not t.filled[i]:
            self._fill(t, i, node, h)
        return t.Phi[i], t.g_u[i], t.G1[i], t.G2[i], (float(t.kn[i, 0]), float(t.kn[i, 1]))

    def prepare(self, h: float, x_lo: float, x_hi: float) -> None:
        """Compute the ETD2 matrices of plant step h at every grid node from nut position
        ``x_lo`` to ``x_hi`` [m] (and one node beyond either side) before a run's clock starts."""
        for node in range(int(round(x_lo / self.grid_step)) - 1, int(round(x_hi / self.grid_step)) + 2):
            self.discretisation(node, h)

    def step_tables(self, h: float) -> "StepTables":
        """What the compiled step needs at plant step h: the node table (as filled so far),
        the constants and the divergence envelope (:func:`etd2_step`, the closed-loop kernels)."""
        t = self._table(h)
        return StepTables(self.grid_step, t.lo, t.filled, t.Phi, t.g_u, t.G1, t.G2, t.kn, self._consts,
                          self._tab_w, self._tab_T, self._speed_limit)

    def _fill(self, t: "_NodeTable", i: int, node: int, h: float) -> None:
        x2n = node * self.grid_step
        A = self._linear_A(x2n)
        n = 13
        # energy-scaled coordinates (sqrt(k) q, sqrt(m) dq, sqrt(L) i) make A ~ ω and keep
        # the matrix exponential accurate to round-off despite stiffnesses of 1e9 N/m
        s = np.concatenate([np.sqrt(np.diag(self.K(x2n))), np.sqrt(self.M), [math.sqrt(self.p.motor.L)]])
        C = np.zeros((3 * n, 3 * n))
        C[0:n, 0:n] = (s[:, None] * A / s[None, :]) * h
        C[0:n, n:2 * n] = np.eye(n)
        C[n:2 * n, 2 * n:3 * n] = np.eye(n)
        E = scipy.linalg.expm(C)

        def unscale(B: FloatArray) -> FloatArray:
            out: FloatArray = B / s[:, None] * s[None, :]
            return out
        P1 = unscale(E[0:n, n:2 * n]) * h          # ∫0^h e^{As} ds            = h φ1(hA)
        P2 = unscale(E[0:n, 2 * n:3 * n]) * h      # ∫0^h e^{A(h-s)} s/h ds    = h φ2(hA)
        b_u = np.zeros(n)
        b_u[12] = 1.0 / self.p.motor.L
        # the remainder forces act on the velocity rows through M^-1
        Bn = np.zeros((n, 6))
        Bn[6:12, :] = np.diag(self._Minv)
        t.Phi[i] = unscale(E[0:n, 0:n])
        t.g_u[i] = P1 @ b_u
        # only the generalised forces on θ2, θ3, x0 and x2 (columns 1-4) are ever non-zero
        t.G1[i] = (P1 @ Bn)[:, 1:5]
        t.G2[i] = (P2 @ Bn)[:, 1:5]
        t.kn[i] = self._k_var(x2n)
        t.filled[i] = True

    def _k_var(self, x2: float) -> tuple[float, float]:
        """k23T and k0A at nut position x2 (the stiffnesses that follow the nut)."""
        L_n = self.p.screw.L_a + x2
        return 1.0 / (self._c23 + L_n * self._s23), 1.0 / (self._c0 + L_n * self._s0)

    def step(self, x: FloatArray, u: FloatArray, h: float) -> FloatArray:
        """Advance by h with V_a held: ETD2RK, exact for the linear part (shapes as :meth:`advance`)."""
        return self.advance(x, u, h, 1)[0]

    def advance(self, x: FloatArray, u: FloatArray, h: float, n: int) -> tuple[FloatArray, FloatArray]:
        """n ETD2RK steps of h with V_a held: the plant's one update, for one axis or R rows.

        Parameters
        ----------
        x : ndarray, shape (13,) or (13, R)
            State (the DOFs of eq. 16, their rates, i_a), one column per row.
        u : ndarray, shape (1,) or (1, R)
            Armature voltage V_a [V] per row, held over the n steps.
        h : float
            Plant step [s].
        n : int
            Number of steps (one control period of the plant stage: ``plant_substeps``).

        Returns
        -------
        x : ndarray, shape of ``x``
            State after the n steps.
        energy : ndarray, shape of ``u``
            Motoring energy over the steps [J]: the integral of max(V i, 0), trapezoidal at
            the plant step (regenerated energy is dissipated, as the paper counts it).

        The arithmetic is :func:`_etd2_rows` (compiled, a loop over the rows, each row's
        steps in the same order whatever R is, so a row of R equals the R = 1 run); it
        returns to fill the matrices of a grid node that the nut reaches for the first time.
        """
        x_new, energy, _ = self.advance_traced(x, u, h, n, ())
        return x_new, energy

    def advance_traced(self, x: FloatArray, u: FloatArray, h: float, n: int, trace: tuple[int, ...]
                       ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`advance`, and the state components ``trace`` (e.g. (5, 12): slide and current)
        after every step, shape (n, len(trace), R)."""
        rows = x.ndim == 2
        X = np.array(x if rows else x[:, None], dtype=np.float64, order="C")
        V = np.ascontiguousarray(np.asarray(u, dtype=np.float64).reshape(-1))
        R = X.shape[1]
        energy, done = np.zeros(R), np.zeros(R, dtype=np.int64)
        samples = np.empty((n, len(trace), R))
        idx = np.array(trace, dtype=np.int64)
        info = np.zeros(1, dtype=np.int64)
        while True:
            t = self._table(h)
            status = _etd2_rows(X, V, h, n, done, energy, self.grid_step, t.lo, t.filled, t.Phi, t.g_u, t.G1,
                                t.G2, t.kn, self._consts, self._tab_w, self._tab_T, self._speed_limit, samples,
                                idx, info)
            if status == STEP_NODE_MISSING:
                self.discretisation(int(info[0]), h)
                continue
            if status == STEP_DIVERGED:
                r = int(info[0])
                raise DivergenceError(
                    f"servo axis{f' (row {r})' if rows else ''} diverged at motor speed {X[6, r]:.3g} rad/s, "
                    f"current {X[12, r]:.3g} A: lower the velocity-loop gains (k_p, k_i) or kv, or shorten "
                    "the plant step")
            break
        if rows:
            return X, energy[None, :], samples
        return X[:, 0], energy, samples

    # --- outputs ---------------------------------------------------------------------------------
    def measured_position(self, x: FloatArray) -> float:
        """Position-loop feedback [m] of one state (13,): motor encoder (h θ1, indirect) or linear scale (x3)."""
        if self.p.position_feedback == "linear_scale":
            return float(x[5])
        return self.h_screw * float(x[0])

    def measured_positions(self, X: FloatArray) -> FloatArray:
        """Position-loop feedback [m] per row, shape (R,), of states X (13, R) (or (N, 13, R))."""
        if self.p.position_feedback == "linear_scale":
            return np.array(X[..., 5, :])
        return self.h_screw * X[..., 0, :]

    def signals(self, x: np.ndarray, u: np.ndarray) -> DriveSignals:
        """Drive signals of one state x (13,) and input u = [V_a] (1,), each a (1,) array in SI units."""
        i_a = float(x[12])
        V = float(u[0])
        return DriveSignals(
            axis_position=np.array([self.measured_position(x)]),
            axis_velocity=np.array([self.h_screw * float(x[6])]),
            motor_speed=np.array([float(x[6])]),
            motor_current=np.array([i_a]),
            motor_torque=np.array([self.p.motor.k_T * i_a]),
            load_position=np.array([float(x[5])]),
            electrical_power=np.array([V * i_a]),
        )

    def electrical_power(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """V_a i_a [W] (negative when regenerating)."""
        return np.array([float(u[0]) * float(x[12])])

    def mechanical_energy(self, x: np.ndarray) -> float:
        """Kinetic + elastic energy [J] (for the conservation check)."""
        q, dq = x[0:6], x[6:12]
        # from the spring deformations: q^T K q would cancel the large rigid-body angles badly
        k = self.p.stiffnesses(float(q[4]))
        delta = spring_deformation_matrix(self.h_screw) @ q
        springs = np.array([k["k12T"], k["k23T"], k["k0A"], k["k12A"], k["k23A"]])
        return 0.5 * float(dq @ (self.M * dq)) + 0.5 * float(springs @ delta**2)


#: node tables of the plants built last, by (parameters, grid step): most recent last
_TABLES: "OrderedDict[tuple[BallScrewAxisParams, float], dict[float, _NodeTable]]" = OrderedDict()
#: how many parameter sets keep their tables (each ~0.4 MB per plant step)
_TABLES_KEPT = 16


def forget_tables() -> None:
    """Drop the shared node tables (the next plant computes its matrices again, as a fresh process does)."""
    _TABLES.clear()


def _shared_tables(params: BallScrewAxisParams, grid_step: float) -> dict[float, _NodeTable]:
    """The node tables (per plant step) of plants with these parameters, shared."""
    key = (params, grid_step)
    tables = _TABLES.pop(key, None)
    _TABLES[key] = tables = {} if tables is None else tables
    while len(_TABLES) > _TABLES_KEPT:
        _TABLES.popitem(last=False)
    return tables


def _make_friction(fp: FrictionParams) -> Callable[[float], float]:
    if fp.model == "none":
        return lambda w: 0.0
    if fp.model == "stribeck":
        def f(w: float) -> float:
            return stribeck(w, fp.T_c, fp.T_s, fp.omega_s, fp.delta, fp.b_v, fp.omega_eps)
        return f
    table = np.loadtxt(fp.table_csv, delimiter=",", comments="#", ndmin=2)
    if table.shape[1] != 2 or np.any(np.diff(table[:, 0]) <= 0) or table[0, 0] < 0:
        raise ParameterError("plant.friction.table_csv",
                             f"{fp.table_csv}: expected rows 'speed_rad_s, torque_Nm' with speed >= 0 increasing")
    w_tab, T_tab = table[:, 0], table[:, 1]

    def f_tab(w: float) -> float:
        # odd curve through zero; tanh regularisation as for the Stribeck curve
        return math.tanh(w / fp.omega_eps) * float(np.interp(abs(w), w_tab, T_tab)) + fp.b_v * w
    return f_tab
