"""Derived equations of motion of the gantry of seed paper 002: kinematics, M, C, K.

Generalised coordinates (21): the three rigid axis coordinates and the 18 elastic joint
coordinates of the paper (eq. 4)::

    z = [g; q],  g = (x2g, y1g, z3g)            axis order X, Y, Z
    q = (u1, v1, w1, u2, v2, w2, u3, v3, w3,  φ1x, φ1y, φ1z, φ2x, φ2y, φ2z, φ3x, φ3y, φ3z)

Kinematics (small joint deformations, right-handed X-Y-Z with Z up). Joint i has its
elastic centre O_i (where its springs' potential energy is diagonal, eq. 2); a body k
downstream of joints 1..j moves by

    d_k = Σ_{i<=j} [ t_i + φ_i × (P_k - O_i) ],   Φ_k = Σ_{i<=j} φ_i

so that its centre of gravity is r_k = r0_k(g) + A_k(g) q with A_k affine in g (the lever
arms grow with x2g and z3g). Points (relative to O1 = (0, y1g, 0), the centre of the four
beam carriages on the bed, Fig. 2)::

    P1 (beam)        = (0, 0, H1)
    O2 = P2 (ram)    = (x2g, -c1, H2)
    P3 (headstock)   = O2 + (0, -c2, z3g - h3)
    O3 (Z carriages) = O2 + (0, -c2, z3c - h3)           fixed in the ram
    P4 (tool = TCP)  = P3 + (0, 0, -h4)

Lagrange, eq. (3), with the kinetic energy eq. (1) written with r_k(z): for the constraint
form r_k = r0_k(g) + A_k(g) q the exact result is

    Σ_k m_k J_kᵀ r̈_k + Σ_k B_kᵀ J_k B_k q̈ + ∂E_p/∂z = Q,     J_k = ∂r_k/∂z = [E_k | A_k]
    r̈_k = E_k g̈ + A_k q̈ + 2 Ȧ_k q̇ + Ä_k q,   Ȧ_k = Σ_j A_k,j ġ_j,  Ä_k = Σ_j A_k,j g̈_j

Dropping products of more than two small quantities (q, q̇ times q, q̇) this is
eq. (4) with

    M(g)      = Σ m_k J0_kᵀ J0_k + Σ B_kᵀ J_k B_k             (J0: J at q = 0)
    C(g, ġ)   = 2 Σ_j ġ_j Σ_k m_k J0_kᵀ A_k,j                 Coriolis, e.g. -2(m3+m4) ż3g φ̇2y (A.1)
    K(g, g̈)  = K_joint(g, g̈) + Σ_j g̈_j Σ_k m_k J0_kᵀ A_k,j  e.g. -(m3+m4) z̈3g φ2y (A.1),
                + rows g_l: Σ_k m_k (E_k g̈ + g e_z)ᵀ A_k,l      (m2+m3+m4) x2g ẍ2g (A.12)

(the centrifugal terms Ȧᵀ... cancel exactly between d/dt ∂T/∂q̇ and ∂T/∂q). M, C and the
inertial part of K are assembled from coefficient matrices precomputed for the affine
dependence on (x2g, z3g); y1g does not enter (Table 2, Fig. 8c).

Joint stiffness K_joint: every joint is a set of point springs (the guide carriages of
:mod:`feed_axis_sim.models.hertz_contact`, the screw of the drive) at their positions
relative to O_i: Tᵀ k T with T = [lᵀ; nᵀ] [I, -[p]×] and k the 2x2 Hertz tangent stiffness
(lateral, normal) of eq. (7). Every joint's carriages carry the preload and the weight and
quasi-static inertial loads of the bodies downstream of it (eqs. (8)-(10), computed as the
rigid-plate distribution of the resultant wrench about O_i; the paper writes them out for
joint 1, joints 2 and 3 follow the same statics), so that K_joint depends on g and g̈ as in
Figs. 3-4 and eq. (4). Under combined lateral and normal load a carriage's k_ln ≠ 0: this is
what couples an X acceleration into the TCP's Z (docs/gantry.md, "Coupling").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from feed_axis_sim.models.gantry_params import DampingParams, GantryParams
from feed_axis_sim.models.hertz_contact import carriage_force, carriage_state, carriage_table
from feed_axis_sim.typing import FloatArray, IntArray

__all__ = ["Q_NAMES", "G_NAMES", "GantryStructure", "skew", "GRAVITY"]

Q_NAMES = ("u1", "v1", "w1", "u2", "v2", "w2", "u3", "v3", "w3",
           "phi1x", "phi1y", "phi1z", "phi2x", "phi2y", "phi2z", "phi3x", "phi3y", "phi3z")
G_NAMES = ("x2g", "y1g", "z3g")
GRAVITY = 9.81
_NQ, _NZ = 18, 21
# joints upstream of each body (beam, ram, headstock, tool)
_UPSTREAM = ((0,), (0, 1), (0, 1, 2), (0, 1, 2))
_EX, _EY, _EZ = np.eye(3)


def skew(r: FloatArray) -> FloatArray:
    """The cross-product matrix [r]× (3, 3) of r (3,), [r]× v = r × v (units of r)."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def _joint_cols(i: int) -> IntArray:
    """q indices (6,) of joint i's (t, φ): translations 3i..3i+2, rotations 9+3i..9+3i+2."""
    return np.array([3 * i, 3 * i + 1, 3 * i + 2, 9 + 3 * i, 10 + 3 * i, 11 + 3 * i], dtype=np.int64)


def _point_T(p: FloatArray, n: FloatArray) -> FloatArray:
    """Row (6,) mapping a joint's (t [m], φ [rad]) to the displacement [m] of point p (3,) [m]
    (relative to the joint centre) along the unit vector n (3,)."""
    return n @ np.hstack([np.eye(3), -skew(p)])


@dataclass(frozen=True)
class _Geo:
    L: float
    b2: float
    c1: float
    c2: float
    h3: float
    h4: float
    H1: float
    H2: float
    z3c: float
    zY: float
    a2: float
    s2: float
    a3: float
    s3: float


class GantryStructure:
    """Precomputed coefficient matrices of the 21-coordinate equations; pure functions of g.

    Coordinates z = [g; q] (21,): g = (x2g, y1g, z3g) [m], q the 18 joint deformations
    (9 translations [m], 9 rotations [rad]). Matrices acting on z are in SI per coordinate
    (M [kg, kg m, kg m²], K [N/m, N/rad, N m/rad]); forces are [N] on translations and [N m]
    on rotations. g (3,) and the axis accelerations a = g̈ (3,) [m/s²] are the arguments.

    Parameters
    ----------
    p : GantryParams
        (:mod:`feed_axis_sim.models.gantry_params`): ``bodies``, ``geometry``, ``guides``,
        ``drive_stiffness``.
    tabulated : bool
        The carriage stiffness of the three joints from a
        :class:`~feed_axis_sim.models.hertz_contact.CarriageStiffnessTable` per guide type
        (bilinear over the loads, ~20 µs) instead of the Newton solution of every carriage
        (~0.1 ms per joint). The plant and the coupling study use the tables; the modal
        studies and the identification the Newton solution.
    """

    def __init__(self, p: GantryParams, tabulated: bool = False) -> None:
        self.tabulated = tabulated
        b, ge = p.bodies, p.geometry
        self.geo = _Geo(**{f: getattr(ge, f) for f in _Geo.__dataclass_fields__})
        self.m = np.array([b.m1, b.m2, b.m3, b.m4])
        self.J = [np.diag([b.J1x, b.J1y, b.J1z]), np.diag([b.J2x, b.J2y, b.J2z]),
                  np.diag([b.J3x, b.J3y, b.J3z]), np.zeros((3, 3))]
        self.guides = p.guides
        self.ks = p.drive_stiffness
        # E_k = ∂r0_k/∂g (columns X, Y, Z axis)
        self.E = [np.column_stack([0 * _EX, _EY, 0 * _EZ]), np.column_stack([_EX, _EY, 0 * _EZ]),
                  np.eye(3), np.eye(3)]
        # A_k(g) = A0_k + x2g Ax_k + z3g Az_k  (exact: the points are affine in g)
        A0: list[FloatArray] = [self._A(k, 0.0, 0.0) for k in range(4)]
        Ax: list[FloatArray] = [self._A(k, 1.0, 0.0) - A0[k] for k in range(4)]
        Az: list[FloatArray] = [self._A(k, 0.0, 1.0) - A0[k] for k in range(4)]
        self.A0, self.Ax, self.Az = A0, Ax, Az
        Bq = []
        for k in range(4):
            B = np.zeros((3, _NQ))
            for i in _UPSTREAM[k]:
                B[:, 9 + 3 * i:12 + 3 * i] = np.eye(3)
            Bq.append(B)
        self.Bq = Bq
        G0 = [np.hstack([self.E[k], A0[k]]) for k in range(4)]
        Gx = [np.hstack([np.zeros((3, 3)), Ax[k]]) for k in range(4)]
        Gz = [np.hstack([np.zeros((3, 3)), Az[k]]) for k in range(4)]
        m = self.m
        Mrot = np.zeros((_NZ, _NZ))
        for k in range(3):
            Br = np.hstack([np.zeros((3, 3)), Bq[k]])
            Mrot += Br.T @ self.J[k] @ Br

        def S(X: list[FloatArray], Y: list[FloatArray]) -> FloatArray:
            # Σ_k m_k X_kᵀ Y_k over the four bodies
            out: FloatArray = sum((m[k] * X[k].T @ Y[k] for k in range(4)), np.zeros((X[0].shape[1], Y[0].shape[1])))
            return out

        self.M00 = S(G0, G0) + Mrot
        self.Mx = S(G0, Gx) + S(Gx, G0)
        self.Mz = S(G0, Gz) + S(Gz, G0)
        self.Mxx, self.Mzz = S(Gx, Gx), S(Gz, Gz)
        self.Mxz = S(Gx, Gz) + S(Gz, Gx)
        # Σ m J0ᵀ A_kj (21x18), affine in g: for j = X and Z
        self.Hj: dict[str, tuple[FloatArray, FloatArray, FloatArray]] = {}
        for j, Aj in (("x", Ax), ("z", Az)):
            self.Hj[j] = (S(G0, Aj), S(Gx, Aj), S(Gz, Aj))
        # g-row terms Σ_k m_k E_k[:, i]ᵀ A_k,l  (i in X,Y,Z; l in X,Z) and gravity e_zᵀ A_k,l
        self.T = {(i, l): sum(m[k] * self.E[k][:, i] @ Aj[k] for k in range(4))
                  for i in range(3) for l, Aj in (("x", Ax), ("z", Az))}
        self.Tg = {l: sum(m[k] * _EZ @ Aj[k] for k in range(4)) for l, Aj in (("x", Ax), ("z", Az))}
        # gravity generalised force  -g Σ m J0ᵀ e_z  (affine in g)
        self.fg0: FloatArray = -GRAVITY * sum(m[k] * G0[k].T @ _EZ for k in range(4))
        self.fgx: FloatArray = -GRAVITY * sum(m[k] * Gx[k].T @ _EZ for k in range(4))
        self.fgz: FloatArray = -GRAVITY * sum(m[k] * Gz[k].T @ _EZ for k in range(4))
        self._build_joint_springs()
        self._build_fast_forms()

    # --- kinematics --------------------------------------------------------------------------
    def points(self, x2g: float, z3g: float) -> tuple[FloatArray, FloatArray]:
        """Joint centres O (3, 3) and centres of gravity P (4, 3) relative to O1 [m]."""
        g = self.geo
        O1 = np.zeros(3)
        O2 = np.array([x2g, -g.c1, g.H2])
        O3 = O2 + np.array([0.0, -g.c2, g.z3c - g.h3])
        P1 = np.array([0.0, 0.0, g.H1])
        P3 = O2 + np.array([0.0, -g.c2, z3g - g.h3])
        P4 = P3 + np.array([0.0, 0.0, -g.h4])
        return np.array([O1, O2, O3]), np.array([P1, O2, P3, P4])

    def _A(self, k: int, x2g: float, z3g: float) -> FloatArray:
        """A_k (3, 18) from the lever arms P_k - O_i of the joints upstream of body k, at (x2g, z3g) [m]."""
        O, P = self.points(x2g, z3g)
        A = np.zeros((3, _NQ))
        for i in _UPSTREAM[k]:
            A[:, 3 * i:3 * i + 3] = np.eye(3)
            A[:, 9 + 3 * i:12 + 3 * i] = -skew(P[k] - O[i])
        return A

    def A(self, k: int, g: FloatArray) -> FloatArray:
        """A_k(g) (3, 18): elastic displacement [m] of body k's CG (k = 3: the TCP) per q [m, rad]."""
        A: FloatArray = self.A0[k] + g[0] * self.Ax[k] + g[2] * self.Az[k]
        return A

    def tcp_nominal(self, g: FloatArray) -> FloatArray:
        """Nominal TCP (3,) [m] in machine coordinates (O1 at y = y1g, x = 0, z = 0)."""
        _, P = self.points(g[0], g[2])
        tcp: FloatArray = P[3] + np.array([0.0, g[1], 0.0])
        return tcp

    # --- matrices ----------------------------------------------------------------------------
    def mass(self, g: FloatArray) -> FloatArray:
        """M(g) (21, 21) without the drives' own inertia [kg, kg m, kg m²]."""
        x, z = g[0], g[2]
        return (np.array([1.0, x, z, x * x, z * z, x * z]) @ self._Mstack).reshape(_NZ, _NZ)

    def _H(self, j: str, g: FloatArray) -> FloatArray:
        """Σ_k m_k J0_kᵀ A_k,j (21, 18) [kg, kg m] at g: the Coriolis / inertial-stiffness coefficient of axis j ("x" or "z")."""
        H0, Hx, Hz = self.Hj[j]
        H: FloatArray = H0 + g[0] * Hx + g[2] * Hz
        return H

    def coriolis(self, g: FloatArray, gd: FloatArray) -> FloatArray:
        """C(g, ġ) (21, 18) acting on q̇, ġ (3,) [m/s]: Coriolis forces [N, N m] per q̇ [m/s, rad/s]."""
        C: FloatArray = 2.0 * (gd[0] * self._H("x", g) + gd[2] * self._H("z", g))
        return C

    def k_inertial(self, g: FloatArray, a: FloatArray, gravity: bool) -> FloatArray:
        """Inertial and gravitational part of K(g, g̈) (21, 18), acting on q; a = g̈ (3,) [m/s²].

        ``gravity``: include the weight's terms (the equations of motion carry the weight).
        """
        K: FloatArray = a[0] * self._H("x", g) + a[2] * self._H("z", g)
        for row, l in ((0, "x"), (2, "z")):
            r = sum(a[i] * self.T[(i, l)] for i in range(3))
            if gravity:
                r = r + GRAVITY * self.Tg[l]
            K[row] += r
        return K

    def gravity_force(self, g: FloatArray) -> FloatArray:
        """-∂(Σ m g Z_k)/∂z at q = 0 (21,) [N, N m]."""
        f: FloatArray = self.fg0 + g[0] * self.fgx + g[2] * self.fgz
        return f

    # --- joint springs ----------------------------------------------------------------------
    def _build_joint_springs(self) -> None:
        g = self.geo
        sx, sy = 0.5 * g.L, 0.5 * g.b2
        self.car1 = np.array([[-sx, -sy, 0.0], [-sx, sy, 0.0], [sx, sy, 0.0], [sx, -sy, 0.0]])
        # joint 1 carriages: rows (lateral = X, normal = Z)
        self.T1 = np.array([[_point_T(p, _EX), _point_T(p, _EZ)] for p in self.car1])   # (4, 2, 6)
        K1y = np.zeros((6, 6))
        for s in (-sx, sx):                     # the two gantry-side Y screws (dual drive)
            t = _point_T(np.array([s, 0.0, g.zY]), _EY)
            K1y += self.ks.k_y * np.outer(t, t)
        self.K1_screw: FloatArray = K1y
        # joint 2 (ram on the beam's front face): carriages at (±s2/2, 0, ±a2/2) about O2,
        # normal Y, lateral Z (the rails run along X); the X screw at O2
        self.car2 = np.array([[px, 0.0, pz] for px in (-0.5 * g.s2, 0.5 * g.s2) for pz in (-0.5 * g.a2, 0.5 * g.a2)])
        self.T2 = np.array([[_point_T(p, _EZ), _point_T(p, _EY)] for p in self.car2])
        t = _point_T(np.zeros(3), _EX)
        self.K2_screw: FloatArray = self.ks.k_x * np.outer(t, t)
        # joint 3 (headstock on the ram): carriages at (±a3/2, 0, ±s3/2) about O3, normal Y,
        # lateral X (the rails run along Z); the Z screw at O3
        self.car3 = np.array([[px, 0.0, pz] for px in (-0.5 * g.a3, 0.5 * g.a3) for pz in (-0.5 * g.s3, 0.5 * g.s3)])
        self.T3 = np.array([[_point_T(p, _EX), _point_T(p, _EY)] for p in self.car3])
        t = _point_T(np.zeros(3), _EZ)
        self.K3_screw: FloatArray = self.ks.k_z * np.outer(t, t)
        self.cols = [_joint_cols(i) for i in range(3)]
        self.c1 = self.cols[0]

    def _build_fast_forms(self) -> None:
        """Stacked coefficient matrices for the per-call evaluations of the plant."""
        self._Mstack = np.stack([self.M00, self.Mx, self.Mz, self.Mxx, self.Mzz, self.Mxz]).reshape(6, -1)
        self._Hstack = np.concatenate([*self.Hj["x"], *self.Hj["z"]], axis=0)      # (6*21, 18)
        # g rows (X: 0, Z: 2) of the inertial stiffness: coefficients of (a_x, a_y, a_z, gravity)
        self._Tstack = np.array([[self.T[(i, "x")], self.T[(i, "z")]] for i in range(3)]
                                + [[GRAVITY * self.Tg["x"], GRAVITY * self.Tg["z"]]]).reshape(8, _NQ)
        # the carriage loads of all three joints are bilinear in (1, x2g, z3g) x (1, a_x, a_y, a_z):
        # fit exactly from the basis evaluations
        basis_g = (np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
        basis_a = (np.zeros(3), *np.eye(3))

        def loads(g: FloatArray, a: FloatArray) -> FloatArray:
            return np.concatenate([np.concatenate(tr) for tr in self._joint_loads_direct(g, a)])
        F = np.array([[loads(gb, ab) for ab in basis_a] for gb in basis_g])     # (3, 4, 24)
        C = F.copy()
        C[1:] -= F[0][None]
        C[:, 1:] -= C[:, :1]
        self._load_coef = C.reshape(12, 24).T                                      # (24, 12)
        # K_i (6x6) = W_i @ vec(Kc) with Kc (4 carriages, 2, 2)
        self._W: list[FloatArray] = [np.einsum("cai,cbj->ijcab", T, T).reshape(36, 16) for T in (self.T1, self.T2, self.T3)]
        self._W1 = self._W[0]
        self._Tflat = [np.ascontiguousarray(T.reshape(8, 6)) for T in (self.T1, self.T2, self.T3)]
        self._screw: tuple[FloatArray, FloatArray, FloatArray] = (self.K1_screw, self.K2_screw, self.K3_screw)
        self._guide = (self.guides.joint1, self.guides.joint2, self.guides.joint3)
        self._tables = tuple(carriage_table(gd) for gd in self._guide) if self.tabulated else None
        if self._tables is not None:
            # the three tables stacked: one bilinear lookup for the carriages of all joints
            t = self._tables
            self._tab_n = t[0].n
            assert all(ti.n == self._tab_n for ti in t)
            self._tab_flat = np.concatenate([ti._flat for ti in t])
            self._tab_off = {m: np.repeat(np.arange(3) * self._tab_n**2, m) for m in (4, 8)}
            self._tab_span = {m: np.repeat([ti.span for ti in t], m) for m in (4, 8)}
            self._tab_df = {m: np.repeat([ti.df for ti in t], m) for m in (4, 8)}
        #: index of each joint's block in the 15 joint coordinates (their stiffness blocks add there)
        self.joint_slices = [np.ix_(c, c) for c in self.cols]
        self._blk_rows = [np.ix_(c + 3, c) for c in self.cols]

    def carriage_loads(self, g: FloatArray, a: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Lateral (X) and normal loads (4,), (4,) [N] on the beam carriages, eqs. (8)-(10).

        Weight plus the quasi-static inertial forces -m_k E_k g̈ of every body at its CG,
        reduced to O1; the Y force goes to the screws at height zY, the rest to the four
        carriages as a rigid plate (normal: force and the moments about X and Y). The result is
        bilinear in (1, x2g, z3g) x (1, g̈) and evaluated from precomputed coefficients.
        """
        L = self.all_carriage_loads(g, a)
        return L[0, 0], L[0, 1]

    def all_carriage_loads(self, g: FloatArray, a: FloatArray) -> FloatArray:
        """(lateral, normal) loads (3, 2, 4) [N] of the carriages of joints 1, 2, 3 (eqs. 8-10)."""
        w = np.outer([1.0, g[0], g[2]], [1.0, a[0], a[1], a[2]]).ravel()
        return (self._load_coef @ w).reshape(3, 2, 4)

    def _wrench(self, bodies: tuple[int, ...], O: FloatArray, P: FloatArray, a: FloatArray
                ) -> tuple[FloatArray, FloatArray]:
        """Resultant F and moment about O of weight and inertial forces -m_k E_k g̈ of ``bodies``."""
        F = np.zeros(3)
        Mo = np.zeros(3)
        for k in bodies:
            Fk = self.m[k] * (-GRAVITY * _EZ - self.E[k] @ a)
            F += Fk
            Mo += np.cross(P[k] - O, Fk)
        return F, Mo

    def _joint_loads_direct(self, g: FloatArray, a: FloatArray) -> tuple[tuple[FloatArray, FloatArray], ...]:
        """(lateral, normal) carriage loads [N] of joints 1, 2, 3, each (4,), (4,); eqs. (8)-(10).

        Every joint carries the weight and the quasi-static inertial forces of the bodies
        downstream of it, reduced to its centre O_i and shared by its four carriages as a rigid
        plate; the force along the rails goes to the axis screw (joint 1: at height zY, which
        adds zY F_y to the moment about X; joints 2, 3: at O_i, no moment). Normal loads are
        positive pressing the carriage onto its rail (the rail side is immaterial: a 45°
        four-row carriage is symmetric). Joint 1 reproduces eq. (8) exactly; the paper gives
        eqs. (8)-(10) for joint 1 only, joints 2 and 3 follow the same statics.
        """
        O, P = self.points(g[0], g[2])
        # joint 1, normal Z, lateral X
        F, Mo = self._wrench((0, 1, 2, 3), O[0], P, a)
        Mo[0] += self.geo.zY * F[1]         # the Y screws take -F_y at height zY
        xc, yc = self.car1[:, 0], self.car1[:, 1]
        R1 = -F[2] / 4.0 - Mo[0] * yc / np.sum(yc**2) + Mo[1] * xc / np.sum(xc**2)
        T1 = np.full(4, F[0] / 4.0)
        # joint 2, normal Y, lateral Z: M_x = -Σ z L_y, M_y = -Σ x L_z, M_z = Σ x L_y
        F, Mo = self._wrench((1, 2, 3), O[1], P, a)
        xc, zc = self.car2[:, 0], self.car2[:, 2]
        Ly = F[1] / 4.0 - Mo[0] * zc / np.sum(zc**2) + Mo[2] * xc / np.sum(xc**2)
        T2 = F[2] / 4.0 - Mo[1] * xc / np.sum(xc**2)
        # joint 3, normal Y, lateral X: M_x = -Σ z L_y, M_y = Σ z L_x, M_z = Σ x L_y
        F, Mo = self._wrench((2, 3), O[2], P, a)
        xc, zc = self.car3[:, 0], self.car3[:, 2]
        Ly3 = F[1] / 4.0 - Mo[0] * zc / np.sum(zc**2) + Mo[2] * xc / np.sum(xc**2)
        T3 = F[0] / 4.0 + Mo[1] * zc / np.sum(zc**2)
        return (T1, R1), (T2, -Ly), (T3, -Ly3)

    def _carriage_loads_direct(self, g: FloatArray, a: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Joint 1's (lateral, normal) loads (4,), (4,) [N] from the statics (reference for the fast form)."""
        return self._joint_loads_direct(g, a)[0]

    def _carriage_kd(self, i: int, lat: FloatArray, nor: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Tangent stiffness (4, 2, 2) [N/m] and displacement (4, 2) [m] of joint i's carriages
        under the loads (lateral, normal): eq. (6) inverted per carriage (table or Newton)."""
        if self._tables is not None:
            st = self._tables[i].state(lat, nor)
            return st[:, (0, 1, 1, 2)].reshape(-1, 2, 2), st[:, 3:5]
        d, Kc, _ = carriage_state(self._guide[i], lat, nor)
        return Kc, d

    def _stacked_state(self, lat: FloatArray, nor: FloatArray) -> FloatArray:
        """:meth:`CarriageStiffnessTable.state` of joints 1-3 at once: loads lat, nor (3 m,) [N], m carriages
        per joint, joint-major; returns (3 m, 5): k_ll, k_ln, k_nn [N/m], d_lat, d_norm [m]."""
        m = lat.size // 3
        n = self._tab_n
        span, df = self._tab_span[m], self._tab_df[m]
        u = np.clip((lat + span) / df, 0.0, n - 1.000001)
        v = np.clip((nor + span) / df, 0.0, n - 1.000001)
        iu, iv = u.astype(np.intp), v.astype(np.intp)
        wu, wv = (u - iu)[:, None], (v - iv)[:, None]
        r = self._tab_off[m] + iu * n + iv
        c = self._tab_flat[np.concatenate([r, r + 1, r + n, r + n + 1])].reshape(4, -1, 5)
        st: FloatArray = (1.0 - wu) * ((1.0 - wv) * c[0] + wv * c[1]) + wu * ((1.0 - wv) * c[2] + wv * c[3])
        return st

    def joint_blocks(self, g: FloatArray, a: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """K_1, K_2, K_3 (6, 6) of the three joints at g and g̈ (eq. 7 on the loads of eqs. 8-10).

        Each acts on the joint's (t [m], φ [rad]) and includes its screw; [N/m, N/rad, N m/rad].
        """
        L = self.all_carriage_loads(g, a)
        out = []
        if self._tables is not None:
            st = self._stacked_state(L[:, 0].ravel(), L[:, 1].ravel()).reshape(3, 4, 5)
            for i in range(3):
                out.append((self._W[i] @ st[i][:, (0, 1, 1, 2)].ravel()).reshape(6, 6) + self._screw[i])
            return out[0], out[1], out[2]
        for i in range(3):
            Kc, _ = self._carriage_kd(i, L[i, 0], L[i, 1])
            out.append((self._W[i] @ Kc.ravel()).reshape(6, 6) + self._screw[i])
        return out[0], out[1], out[2]

    def joint_offset(self, g: FloatArray, a: FloatArray, gravity: bool) -> FloatArray:
        """Exact-force offset b(g, g̈) (18,) [N, N m]: the joint force is K_joint(g, g̈) q + b.

        Each carriage's contact force is its Hertz force (eq. 6 inverted per row, not the
        tangent stiffness times the whole deflection): with the loads L of eqs. (8)-(10), the
        carriage displacement d(L) that carries them (eq. 6 inverted per carriage) and the
        reference state (L_r, d_r) from which q is measured,

            f_c(q) = (L - L_r) + k(L) (T_c q - (d(L) - d_r)),   b = Σ_c T_cᵀ [(L - L_r) - k(L)(d(L) - d_r)]

        which is the exact Hertz force at the quasi-static deflection and its tangent about it
        (k = dF/dδ, eq. 7). Reference: the weight-loaded state at g if the weight is not in the
        equations of motion (``gravity`` false: q is the deflection from the static sag), the
        preloaded, unloaded guides otherwise. Zero at rest without gravity.
        """
        return self.joint_eval(g, a, gravity)[1]

    def joint_eval(self, g: FloatArray, a: FloatArray, gravity: bool
                   ) -> tuple[tuple[FloatArray, FloatArray, FloatArray], FloatArray]:
        """(K_1, K_2, K_3) (6, 6) of :meth:`joint_blocks` and b (18,) of :meth:`joint_offset` from one lookup."""
        L = self.all_carriage_loads(g, a)
        Lr = self.all_carriage_loads(g, np.zeros(3)) if not gravity else np.zeros_like(L)
        b = np.zeros(_NQ)
        blocks = []
        st = None
        if self._tables is not None:    # all carriages (and their reference states) in one lookup
            LL = L if gravity else np.concatenate([L, Lr], axis=2)          # (3, 2, 4 or 8)
            st = self._stacked_state(LL[:, 0].ravel(), LL[:, 1].ravel()).reshape(3, LL.shape[2], 5)
        for i, T in enumerate((self.T1, self.T2, self.T3)):
            if st is not None:
                Kc = st[i, :4][:, (0, 1, 1, 2)].reshape(4, 2, 2)
                d = st[i, :4, 3:5]
                dr = 0.0 if gravity else st[i, 4:, 3:5]
            elif gravity:
                Kc, d = self._carriage_kd(i, L[i, 0], L[i, 1])
                dr = 0.0
            else:   # load and reference state in one lookup
                Kc2, d2 = self._carriage_kd(i, np.concatenate([L[i, 0], Lr[i, 0]]), np.concatenate([L[i, 1], Lr[i, 1]]))
                Kc, d, dr = Kc2[:4], d2[:4], d2[4:]
            dd = d - dr
            r = np.empty((4, 2))                     # (lat, normal up) axes
            r[:, 0] = L[i, 0] - Lr[i, 0] - (Kc[:, 0, 0] * dd[:, 0] + Kc[:, 0, 1] * dd[:, 1])
            r[:, 1] = Lr[i, 1] - L[i, 1] - (Kc[:, 1, 0] * dd[:, 0] + Kc[:, 1, 1] * dd[:, 1])
            b[self.cols[i]] += r.ravel() @ self._Tflat[i]
            blocks.append((self._W[i] @ Kc.ravel()).reshape(6, 6) + self._screw[i])
        return (blocks[0], blocks[1], blocks[2]), b

    def exact_joint_force(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Joint force (18,) [N, N m] and its tangent (18, 18) at the deflection q from the
        preloaded, unloaded guides: every carriage's exact Hertz force (eq. 6 inverted per row,
        :func:`~feed_axis_sim.models.hertz_contact.carriage_force`) plus the linear screws."""
        f = np.zeros(_NQ)
        K = np.zeros((_NQ, _NQ))
        for i, T in enumerate((self.T1, self.T2, self.T3)):
            c = self.cols[i]
            d = np.einsum("cai,i->ca", T, q[c])
            F, Kc = carriage_force(self._guide[i], d)
            R = np.stack([F[:, 0], -F[:, 1]], axis=1)
            f[c] += np.einsum("cai,ca->i", T, R) + self._screw[i] @ q[c]
            K[np.ix_(c, c)] += (self._W[i] @ Kc.ravel()).reshape(6, 6) + self._screw[i]
        return f, K

    def static_solution(self, f: FloatArray, q0: FloatArray | None = None, tol: float = 1e-10,
                        iterations: int = 30) -> FloatArray:
        """q (18,) [m, rad] with exact_joint_force(q) = f: the static deflection under the generalised
        force f (18,) [N, N m], solved by Newton on the exact Hertz forces of all twelve carriages,
        from q0 (zeros if not given) until the step is below tol relative to |q|."""
        q = np.zeros(_NQ) if q0 is None else np.array(q0, dtype=float)
        for _ in range(iterations):
            F, K = self.exact_joint_force(q)
            dq = np.linalg.solve(K, f - F)
            q += dq
            if np.max(np.abs(dq)) <= tol * max(np.max(np.abs(q)), 1e-12):
                break
        return q

    def gravity_sag(self, g: FloatArray, q0: FloatArray | None = None) -> FloatArray:
        """Static deflection q_w(g) (18,) under the weight at configuration g (section 5.2, "the
        static deformation error of the system"): the static solution at the current
        configuration, exact Hertz forces; the TCP sag is A(3, g) q_w."""
        return self.static_solution(self.gravity_force(np.asarray(g, dtype=float))[3:], q0)

    def joint1_stiffness(self, g: FloatArray, a: FloatArray) -> FloatArray:
        """K1 (6, 6) [N/m, N/rad, N m/rad] of joint 1 at configuration g and axis accelerations a (eq. 7)."""
        T, R = self.carriage_loads(g, a)
        if self._tables is not None:
            k = self._tables[0].entries(T, R)
            Kc = k[:, (0, 1, 1, 2)]
        else:
            _, Kc, _ = carriage_state(self.guides.joint1, T, R)
        return (self._W1 @ Kc.ravel()).reshape(6, 6) + self.K1_screw

    def k_full(self, g: FloatArray, a: FloatArray, gravity: bool) -> FloatArray:
        """K(g, g̈) (21, 18) acting on q: joint springs plus the inertial/gravity terms [N/m, N/rad, N m/rad]."""
        x, z = g[0], g[2]
        cq = np.array([a[0], a[0] * x, a[0] * z, a[2], a[2] * x, a[2] * z])
        K: FloatArray = (cq @ self._Hstack.reshape(6, -1)).reshape(_NZ, _NQ)
        w = np.array([a[0], a[1], a[2], 1.0 if gravity else 0.0])
        K[(0, 2), :] += (w @ self._Tstack.reshape(4, -1)).reshape(2, _NQ)
        for blk, Ki in zip(self._blk_rows, self.joint_blocks(g, a)):
            K[blk] += Ki
        return K

    def joint_force(self, g: FloatArray, a: FloatArray, q: FloatArray) -> FloatArray:
        """K_joint(g, g̈) q (18,) [N, N m] for q (18,), without forming the 18x18 matrix."""
        f = np.zeros(_NQ)
        for c, Ki in zip(self.cols, self.joint_blocks(g, a)):
            f[c] += Ki @ q[c]
        return f

    def inertial_force(self, g: FloatArray, a: FloatArray, gd: FloatArray, q: FloatArray,
                       qd: FloatArray, gravity: bool) -> FloatArray:
        """k_inertial(g, g̈) q + coriolis(g, ġ) q̇ (21,) [N, N m], from the stacked coefficients.

        gd = ġ (3,) [m/s], q (18,), qd = q̇ (18,).
        """
        x, z = g[0], g[2]
        Hq = (self._Hstack @ q).reshape(6, _NZ)
        Hv = (self._Hstack @ qd).reshape(6, _NZ)
        cq = np.array([a[0], a[0] * x, a[0] * z, a[2], a[2] * x, a[2] * z])
        cv = 2.0 * np.array([gd[0], gd[0] * x, gd[0] * z, gd[2], gd[2] * x, gd[2] * z])
        f: FloatArray = cq @ Hq + cv @ Hv
        Tq = (self._Tstack @ q).reshape(4, 2)
        w = np.array([a[0], a[1], a[2], 1.0 if gravity else 0.0])
        f[0] += w @ Tq[:, 0]
        f[2] += w @ Tq[:, 1]
        return f

    def joint_damping(self, damping: DampingParams) -> FloatArray:
        """Viscous joint damping c_i of eq. (5) (18,) [N s/m, N m s/rad]: (2ζ / 2πf_ref) K_ii.

        K_ii is the diagonal of the joint stiffness at the centre position at rest, so the
        damping matrix is constant (the paper's eq. 5 fixes c_i, not a modal damping).
        """
        K = self.joint_stiffness(np.zeros(3), np.zeros(3))
        out: FloatArray = 2.0 * damping.zeta / (2.0 * math.pi * damping.f_ref) * np.diag(K)
        return out

    def joint_stiffness(self, g: FloatArray, a: FloatArray) -> FloatArray:
        """K_joint (18, 18) [N/m, N/rad, N m/rad], eq. (2) generalised to point springs; depends on g and g̈."""
        K = np.zeros((_NQ, _NQ))
        for blk, Ki in zip(self.joint_slices, self.joint_blocks(g, a)):
            K[blk] += Ki
        return K
