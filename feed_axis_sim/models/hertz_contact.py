"""Hertz contact stiffness of a four-row ball linear guide (seed paper 002, eqs. (6)-(7)).

Ball-raceway contact, eq. (6)::

    δ_n = K_n Q^(2/3)          δ_n normal approach [m], Q ball load [N], K_n [m/N^(2/3)]

and the joint stiffness under a given preload and external load, eq. (7), ``k = dF/dδ``.

* :func:`hertz_constant` gives K_n of one ball between the rail groove and the carriage
  groove (two elliptical contacts in series) with the Hamrock-Brewe closed-form
  approximations of the elliptic integrals (Hamrock & Brewe, J. Lubr. Technol. 105 (1983)
  171; error < 3 % against the exact elliptic solution over the conformities of linear
  guides). For a circular contact (sphere on flat) it reduces exactly to the classical
  closed form :func:`sphere_on_flat_approach`, which the tests check.
* :func:`carriage_state` solves the equilibrium of one carriage (four rows at the contact
  angle α, ``z`` loaded balls per row, preloaded by the interference that gives the ball
  load Q0) under a lateral and a normal external load and returns the 2x2 tangent
  stiffness ``dF/dd`` in (lateral, normal): the paper's eq. (7) in two directions.
  A row whose approach becomes negative lifts off (no tension in a Hertz contact).

Preload convention: ``preload`` is the internal force P between the radial and the
reverse-radial row pairs, P = 2 z Q0 sin α (catalogue classes are given as a fraction of
the dynamic load rating C, e.g. HIWIN ZA ≈ 0.05 C - 0.07 C). With this definition the
reverse rows of a symmetric 45° carriage lift off at a normal load of 2^(3/2) P.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from feed_axis_sim.params import ParameterError, spec
from feed_axis_sim.typing import FloatArray

__all__ = [
    "GuideParams",
    "hertz_constant",
    "sphere_on_flat_approach",
    "sphere_on_flat_stiffness",
    "ball_load",
    "ball_stiffness",
    "carriage_state",
    "carriage_force",
    "carriage_stiffness_preload",
    "CarriageStiffnessTable",
    "carriage_table",
]


@dataclass(frozen=True, kw_only=True)
class GuideParams:
    """One carriage type of a four-row 45° ball linear guide (SI).

    Defaults: HIWIN HG45 (HGH45CA) block, preload class ZA. C and C0 are catalogue values
    (HIWIN linear guideway catalogue G99TE, HG series table); the internal geometry (ball
    diameter, loaded balls per row, groove conformity) is not published by the maker and is
    an estimate typical of the size (documented in docs/gantry.md).
    """

    C: float = spec(77.57e3, unit="N", positive=True, doc="dynamic load rating (catalogue)")
    C0: float = spec(102.71e3, unit="N", positive=True, doc="static load rating (catalogue)")
    preload_ratio: float = spec(0.05, min=0.0, max=0.2,
                                doc="preload P as a fraction of C (HIWIN Z0 0-0.02, ZA 0.05-0.07, ZB 0.10-0.12)")
    D_w: float = spec(7.9375e-3, unit="m", positive=True, doc="ball diameter (estimate)")
    z: int = spec(12, min=1, doc="loaded balls per row (estimate)")
    conformity: float = spec(0.52, min=0.5001, max=0.7, doc="groove radius / ball diameter")
    alpha_deg: float = spec(45.0, unit="deg", positive=True, max=89.0, doc="contact angle")
    E: float = spec(2.08e11, unit="Pa", positive=True, doc="Young's modulus (bearing steel)")
    nu: float = spec(0.3, min=0.0, max=0.5, doc="Poisson's ratio")

    def __post_init__(self) -> None:
        if self.C0 < 0.5 * self.C:
            raise ParameterError("C0", "static load rating implausibly low against C")

    @property
    def preload(self) -> float:
        """Internal preload force P [N]."""
        return self.preload_ratio * self.C

    @property
    def K_n(self) -> float:
        """Hertz constant of one ball (rail + carriage contact) [m/N^(2/3)], eq. (6)."""
        return 2.0 * hertz_constant(self.D_w, self.conformity, self.E, self.nu)

    @property
    def Q0(self) -> float:
        """Ball load from the preload alone [N]."""
        return self.preload / (2.0 * self.z * math.sin(math.radians(self.alpha_deg)))


def hertz_constant(D_w: float, conformity: float, E: float, nu: float) -> float:
    """K_n of one ball on one straight circular-arc groove, δ = K_n Q^(2/3), eq. (6).

    Parameters
    ----------
    D_w : float
        Ball diameter [m].
    conformity : float
        Groove radius over ball diameter (> 0.5). ``math.inf`` gives a flat raceway.
    E, nu : float
        Young's modulus [Pa] and Poisson's ratio, the same for ball and raceway.

    Returns
    -------
    float
        K_n [m/N^(2/3)].
    """
    r = 0.5 * D_w
    inv_Rx = 1.0 / r                                     # rolling direction: straight rail
    inv_Ry = 1.0 / r - (0.0 if math.isinf(conformity) else 1.0 / (conformity * D_w))
    Rx, Ry = 1.0 / inv_Rx, 1.0 / inv_Ry
    R = 1.0 / (inv_Rx + inv_Ry)
    a_r = Ry / Rx
    k = a_r ** (2.0 / math.pi)                           # ellipticity parameter
    Eell = 1.0 + (math.pi / 2.0 - 1.0) / a_r             # elliptic integral of the 2nd kind
    Fell = math.pi / 2.0 + (math.pi / 2.0 - 1.0) * math.log(a_r)   # of the 1st kind
    E_eff = E / (1.0 - nu * nu)                          # E' of two equal bodies
    return float(Fell * (9.0 / (2.0 * Eell * R)) ** (1.0 / 3.0) * (1.0 / (math.pi * k * E_eff)) ** (2.0 / 3.0))


def sphere_on_flat_approach(Q: float, r: float, E: float, nu: float) -> float:
    """Closed-form Hertz approach δ [m] of a sphere of radius r [m] on a flat, same material.

    δ = (9 Q² / (16 r E*²))^(1/3),  1/E* = 2 (1 - ν²)/E; Q the load [N], E [Pa].
    """
    E_star = E / (2.0 * (1.0 - nu * nu))
    return float((9.0 * Q * Q / (16.0 * r * E_star**2)) ** (1.0 / 3.0))


def sphere_on_flat_stiffness(Q: float, r: float, E: float, nu: float) -> float:
    """Closed-form contact stiffness dQ/dδ = 2 a E* = (6 E*² r Q)^(1/3) [N/m] of a sphere
    (radius r [m], load Q [N]) on a flat, same material (E [Pa], ν)."""
    E_star = E / (2.0 * (1.0 - nu * nu))
    return float((6.0 * E_star**2 * r * Q) ** (1.0 / 3.0))


def ball_load(delta: FloatArray | float, K_n: float) -> FloatArray:
    """Q(δ) = (max(δ,0)/K_n)^(3/2) [N], the inverse of eq. (6); zero when lifted off.

    δ [m] of any shape, K_n [m/N^(2/3)]; Q has the shape of δ.
    """
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    Q: FloatArray = (d / K_n) ** 1.5
    return Q


def ball_stiffness(delta: FloatArray | float, K_n: float) -> FloatArray:
    """dQ/dδ = 1.5 δ^(1/2) / K_n^(3/2) [N/m], eq. (7) for one ball; the shape of δ [m]."""
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    k: FloatArray = 1.5 * np.sqrt(d) / K_n**1.5
    return k


def _row_normals(alpha: float) -> FloatArray:
    """Unit vectors (lateral, normal) along which each row's approach grows, shape (4, 2).

    Rows 0, 1 carry a normal (downward, -z) load; rows 2, 3 a reverse (lift) load.
    """
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[-c, -s], [c, -s], [-c, s], [c, s]])


def carriage_stiffness_preload(g: GuideParams) -> float:
    """Stiffness of an unloaded, preloaded carriage, equal in all four directions [N/m].

    Closed form: k = 2 z dQ/dδ(δ0) (Σ n nᵀ = 2 I for four rows at ±45°), with
    δ0 = K_n Q0^(2/3). For α ≠ 45° this is the normal stiffness 4 z sin²α dQ/dδ.
    """
    d0 = g.K_n * g.Q0 ** (2.0 / 3.0)
    a = math.radians(g.alpha_deg)
    return 4.0 * g.z * math.sin(a) ** 2 * float(ball_stiffness(d0, g.K_n))


def carriage_state(g: GuideParams, F_lat: FloatArray, F_norm: FloatArray,
                   iterations: int = 40, tol: float = 1e-10) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Equilibrium of carriages under external loads; vectorised over carriages.

    Parameters
    ----------
    g : GuideParams
    F_lat : array, shape (n,)
        Lateral external load on each carriage [N] (+ along the lateral axis).
    F_norm : array, shape (n,)
        Normal external load [N], positive pressing the carriage onto the rail.

    Returns
    -------
    d : array, shape (n, 2)
        Carriage displacement (lateral, normal) relative to the rail [m]; normal positive up.
    K : array, shape (n, 2, 2)
        Tangent stiffness dF/dd [N/m] in (lateral, normal), eq. (7).
    Q : array, shape (n, 4)
        Ball load of each row [N].
    """
    F_lat = np.atleast_1d(np.asarray(F_lat, dtype=float))
    F_norm = np.atleast_1d(np.asarray(F_norm, dtype=float))
    n = F_lat.shape[0]
    Kn, z = g.K_n, g.z
    N = _row_normals(math.radians(g.alpha_deg))                 # (4, 2)
    _NN = N[:, :, None] * N[:, None, :]                         # (4, 2, 2) n nᵀ per row
    d0 = Kn * g.Q0 ** (2.0 / 3.0)
    F = np.stack([F_lat, -F_norm], axis=1)                      # force on the carriage (lat, z-up)
    d = np.zeros((n, 2))
    # rail reaction on the carriage: -Σ z Q_r n_r ; equilibrium: Σ z Q_r(d) n_r = F
    k0 = carriage_stiffness_preload(g)
    for _ in range(iterations):
        delta = d0 + d @ N.T                                    # (n, 4)  approach of each row
        Q = ball_load(delta, Kn)
        kb = ball_stiffness(delta, Kn)
        resid = z * Q @ N - F                                   # (n, 2)
        # d(Σ z Q n)/dd = Σ z Q' n nᵀ ; regularise when every row has lifted off
        K = z * (kb[:, :, None, None] * _NN[None]).sum(axis=1) + 1e-9 * k0 * np.eye(2)
        step = _solve2(K, resid)
        d = d - step
        if np.max(np.abs(step)) < tol * max(d0, 1e-12):
            break
    delta = d0 + d @ N.T
    Q = ball_load(delta, Kn)
    kb = ball_stiffness(delta, Kn)
    K = z * (kb[:, :, None, None] * _NN[None]).sum(axis=1)
    return d, K, Q


def carriage_force(g: GuideParams, d: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Contact force and tangent stiffness of carriages at a given displacement; no iteration.

    Eq. (6) inverted per row, Q = (δ/K_n)^(3/2) with δ = δ0 + n·d (lifted rows carry
    nothing), summed over the four rows: the exact Hertz force, of which
    :func:`carriage_state` is the inverse.

    Parameters
    ----------
    g : GuideParams
    d : array, shape (n, 2)
        Carriage displacement (lateral, normal up) relative to the rail [m], from the
        preloaded, unloaded state.

    Returns
    -------
    F : array, shape (n, 2)
        External load that holds the carriage at ``d`` [N]: (F_lat, F_norm) in the
        convention of :func:`carriage_state` (F_norm positive pressing onto the rail);
        zero at d = 0.
    K : array, shape (n, 2, 2)
        Tangent stiffness dR/dd [N/m] in (lateral, normal up), eq. (7); R = (F_lat, -F_norm).
    """
    d = np.atleast_2d(np.asarray(d, dtype=float))
    N = _row_normals(math.radians(g.alpha_deg))
    delta = g.K_n * g.Q0 ** (2.0 / 3.0) + d @ N.T
    R = g.z * ball_load(delta, g.K_n) @ N
    kb = ball_stiffness(delta, g.K_n)
    K = g.z * (kb[:, :, None, None] * (N[:, :, None] * N[:, None, :])[None]).sum(axis=1)
    return np.stack([R[:, 0], -R[:, 1]], axis=1), K


def _solve2(K: FloatArray, r: FloatArray) -> FloatArray:
    """Batched 2x2 solve K x = r: K (n, 2, 2), r (n, 2) -> x (n, 2).

    Cramer's rule: np.linalg.solve's per-call overhead dominates for 2x2 systems.
    """
    a, b, c, d = K[:, 0, 0], K[:, 0, 1], K[:, 1, 0], K[:, 1, 1]
    det = a * d - b * c
    return np.stack([(d * r[:, 0] - b * r[:, 1]) / det, (a * r[:, 1] - c * r[:, 0]) / det], axis=1)


class CarriageStiffnessTable:
    """Tabulated tangent stiffness of one carriage type over (lateral, normal) load.

    The Newton equilibrium of :func:`carriage_state` costs ~0.1 ms per call; a plant that
    needs the load-dependent stiffness in every derivative evaluation reads it from this
    table instead: a regular grid over ``|F_lat| <= span`` and ``-span <= F_norm <= span``
    (``span`` = ``span_C0`` x C0, default 0.3 C0, far beyond any load of the gantry's
    reference cycle) with ``n`` nodes per direction, bilinear interpolation of the three
    independent entries (k_ll, k_ln, k_nn). Loads outside the grid are clamped to its edge.
    Interpolation error against the Newton solution: < 0.1 % of the preload stiffness on the
    default grid (test ``test_stiffness_table_matches_newton``).
    """

    def __init__(self, g: GuideParams, span_C0: float = 0.3, n: int = 241) -> None:
        self.guide = g
        self.span = span_C0 * g.C0
        self.n = n
        self.df = 2.0 * self.span / (n - 1)
        f = np.linspace(-self.span, self.span, n)
        FL, FN = np.meshgrid(f, f, indexing="ij")
        d, K, _ = carriage_state(g, FL.ravel(), FN.ravel())
        tab = np.stack([K[:, 0, 0], K[:, 0, 1], K[:, 1, 1], d[:, 0], d[:, 1]], axis=1)     # (n*n, 5)
        self._tab = tab.reshape(n, n, 5)
        self._flat = tab                                                  # row = i*n + j

    def __call__(self, F_lat: FloatArray, F_norm: FloatArray) -> FloatArray:
        """Stiffness (m, 2, 2) [N/m] in (lateral, normal) for loads (m,), (m,) [N]."""
        k = self.entries(F_lat, F_norm)
        return np.stack([k[:, 0], k[:, 1], k[:, 1], k[:, 2]], axis=1).reshape(-1, 2, 2)

    def entries(self, F_lat: FloatArray, F_norm: FloatArray) -> FloatArray:
        """(k_ll, k_ln, k_nn) per carriage (m, 3) [N/m]; bilinear in the loads."""
        return self.state(F_lat, F_norm)[:, 0:3]

    def state(self, F_lat: FloatArray, F_norm: FloatArray) -> FloatArray:
        """(k_ll, k_ln, k_nn [N/m], d_lat, d_norm [m]) per carriage (m, 5); bilinear in the loads."""
        n = self.n
        uv = (np.stack([np.asarray(F_lat, dtype=float), np.asarray(F_norm, dtype=float)]) + self.span) / self.df
        np.clip(uv, 0.0, n - 1.000001, out=uv)
        ij = uv.astype(np.intp)
        w = uv - ij
        r = ij[0] * n + ij[1]
        c = self._flat[np.concatenate([r, r + 1, r + n, r + n + 1])].reshape(4, -1, 5)
        wu, wv = w[0][:, None], w[1][:, None]
        st: FloatArray = (1.0 - wu) * ((1.0 - wv) * c[0] + wv * c[1]) + wu * ((1.0 - wv) * c[2] + wv * c[3])
        return st


# one table per guide type (frozen, hashable): the joints of a gantry share HG35 tables
_TABLES: dict[GuideParams, CarriageStiffnessTable] = {}


def carriage_table(g: GuideParams) -> CarriageStiffnessTable:
    """The (cached) :class:`CarriageStiffnessTable` of a guide type."""
    t = _TABLES.get(g)
    if t is None:
        if len(_TABLES) > 16:
            _TABLES.clear()
        t = _TABLES[g] = CarriageStiffnessTable(g)
    return t
