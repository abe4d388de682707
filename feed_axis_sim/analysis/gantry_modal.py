"""Modal analysis of the gantry of seed paper 002 with the axes held (the eigenproblem of eq. 4).

Undamped modes (:func:`modes`), damped frequencies and modal damping ratios of the joint
damping of eq. (5) (:func:`modal_damping`) and the TCP's direct receptance (:func:`tcp_frf`),
all of the 18 elastic coordinates q at a fixed axis position g; and the paper's Table 2 that
they are compared with.
"""
from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import scipy.linalg

from feed_axis_sim.models.gantry_dynamics import GantryStructure
from feed_axis_sim.models.gantry_params import GantryParams
from feed_axis_sim.typing import FloatArray

#: complex128 array (receptances)
ComplexArray = npt.NDArray[np.complex128]

__all__ = ["modes", "modal_damping", "tcp_frf", "TABLE2_POSITIONS", "TABLE2_TEST_HZ", "TABLE2_SIM_HZ"]

#: Table 2: tool positions (x_g, y_g, z_g) [m] and the measured ("Test") / simulated frequencies
#: [Hz] of orders 1-5 (order 4 only measured at z_g = 275 mm).
TABLE2_POSITIONS = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.275), (0.0, 0.0, 0.550))
TABLE2_TEST_HZ = ((48.89, 134.54, 224.10, math.nan, 288.01),
                  (50.17, 151.25, 228.92, 239.82, 280.92),
                  (49.99, 135.08, 223.84, math.nan, 293.51))
TABLE2_SIM_HZ = ((51.0, 140.0, 220.0, math.nan, 295.0),
                 (52.0, 155.0, 230.0, 245.0, 285.0),
                 (51.0, 142.0, 225.0, math.nan, 298.0))


def _q_matrices(S: GantryStructure, damping_c: FloatArray, g: FloatArray, a: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """M_qq (18, 18), K_qq (18, 18) and D = diag(c) (18, 18) of eq. (4) with the axes held at g.

    Gravity is left out of K: the paper's eigenproblem has no weight terms.
    """
    M = S.mass(g)[3:, 3:]
    K: FloatArray = S.joint_stiffness(g, a) + S.k_inertial(g, a, False)[3:]
    return M, K, np.diag(damping_c)


def modes(p: GantryParams, position: tuple[float, float, float], accel: tuple[float, float, float] = (0.0, 0.0, 0.0),
          structure: GantryStructure | None = None) -> tuple[FloatArray, FloatArray]:
    """Undamped natural frequencies and mode shapes with the axes held (eq. 4 without D).

    Parameters
    ----------
    p : GantryParams
    position : (x_g, y_g, z_g)
        Axis coordinates [m].
    accel : (a_x, a_y, a_z)
        Axis accelerations [m/s²] that load the guides, eqs. (8)-(10); nonzero makes K
        unsymmetric (the inertial terms), solved as a general eigenproblem.
    structure : GantryStructure, optional
        The equations of ``p`` (built if not given).

    Returns
    -------
    f_hz : (18,)
        Natural frequencies [Hz], ascending.
    phi : (18, 18)
        Mode shapes in q (columns; M-normalised for ``accel`` = 0).
    """
    S = structure or GantryStructure(p)
    g = np.asarray(position, dtype=float)
    M, K, _ = _q_matrices(S, np.zeros(18), g, np.asarray(accel, dtype=float))
    if np.any(accel):
        w2c, phic = scipy.linalg.eig(K, M)
        order = np.argsort(w2c.real)
        w2, phi = w2c.real[order], phic.real[:, order]
    else:
        w2, phi = scipy.linalg.eigh(0.5 * (K + K.T), M)
    f_hz: FloatArray = np.sqrt(np.clip(w2, 0.0, None)) / (2.0 * math.pi)
    return f_hz, np.asarray(phi, dtype=np.float64)


def modal_damping(p: GantryParams, position: tuple[float, float, float],
                  structure: GantryStructure | None = None) -> tuple[FloatArray, FloatArray]:
    """Natural frequencies and modal damping ratios of the damped structure with the axes held.

    From the eigenvalues s = -ζω ± iω√(1-ζ²) of the first-order form of
    M q̈ + D q̇ + K q = 0 with the joint damping of eq. (5) (``p.damping``).

    Parameters
    ----------
    p : GantryParams
    position : (x_g, y_g, z_g)
        Axis coordinates [m].
    structure : GantryStructure, optional
        The equations of ``p`` (built if not given).

    Returns
    -------
    f_hz : (18,)
        ω / 2π = |s| / 2π [Hz], ascending.
    zeta : (18,)
        Modal damping ratios -Re(s) / |s| [-] of the same modes.
    """
    S = structure or GantryStructure(p)
    M, K, C = _q_matrices(S, S.joint_damping(p.damping), np.asarray(position, dtype=float), np.zeros(3))
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((18, 18)), np.eye(18)], [-Minv @ K, -Minv @ C]])
    s = np.linalg.eigvals(A)
    s = s[s.imag > 0]                    # one of each conjugate pair
    s = s[np.argsort(np.abs(s))]
    f_hz: FloatArray = np.abs(s) / (2.0 * math.pi)
    zeta: FloatArray = -s.real / np.abs(s)
    return f_hz, zeta


def tcp_frf(p: GantryParams, position: tuple[float, float, float], freqs_hz: FloatArray,
            direction: str = "y", structure: GantryStructure | None = None) -> ComplexArray:
    """Direct receptance of the TCP, force and response along one machine axis, axes held.

    H(ω) = aᵀ (K - ω² M + iω D)⁻¹ a with a the row of A_4(g) (the TCP's elastic displacement
    per q) along ``direction``.

    Parameters
    ----------
    p : GantryParams
    position : (x_g, y_g, z_g)
        Axis coordinates [m].
    freqs_hz : (n,)
        Frequencies [Hz].
    direction : "x", "y" or "z"
    structure : GantryStructure, optional
        The equations of ``p`` (built if not given).

    Returns
    -------
    (n,) complex
        Receptance [m/N].
    """
    S = structure or GantryStructure(p)
    g = np.asarray(position, dtype=float)
    M, K, C = _q_matrices(S, S.joint_damping(p.damping), g, np.zeros(3))
    a = S.A(3, g)["xyz".index(direction)]
    out = np.empty(len(freqs_hz), dtype=np.complex128)
    for n, f in enumerate(freqs_hz):
        w = 2.0 * math.pi * f
        out[n] = a @ np.linalg.solve(K - w * w * M + 1j * w * C, a)
    return out
