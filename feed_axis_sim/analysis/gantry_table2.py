"""Table 2 of seed paper 002 by shape: the gantry's modes followed along the Z stroke as branches.

The paper names its modes (Section 3, Fig. 6): order 1 Y translation with nodding, order 2 TCP X
vibration, order 3 beam yaw, order 4 the beam guide carriers in Z. The modes are followed along
the Z stroke by mode-shape continuity (:func:`track_branches`, mass-weighted MAC,
:func:`mac_matrix`); each order is one such branch, recognised by its shape
(:data:`TABLE2_SHAPES`, :func:`match_table2`), not the nearest frequency nor the largest
compliance at each position (:func:`table2_residuals`). The model has more modes below 300 Hz
than the table; :func:`unlisted_peaks` lists the visible ones with their TCP modal compliance.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from feed_axis_sim.analysis.gantry_modal import TABLE2_POSITIONS, TABLE2_TEST_HZ, modes
from feed_axis_sim.models.gantry_dynamics import Q_NAMES, GantryStructure
from feed_axis_sim.models.gantry_params import GantryParams
from feed_axis_sim.typing import FloatArray

__all__ = ["TABLE2_SHAPES", "ModeShapes", "mode_shapes", "X_FAMILY", "TRACK_Z_M", "ModeBranches",
           "track_branches", "mac_matrix", "match_table2", "table2_residuals", "unlisted_peaks"]


#: Table 2's orders by the shape the paper gives them (Section 3, Fig. 6) and how a model mode is
#: recognised as that shape (modal kinetic-energy share of a coordinate, or the TCP's modal
#: compliance t_j² / ω² in a direction, t = A4 φ of the mass-normalised mode φ)
TABLE2_SHAPES: dict[int, str] = {
    1: "Y translation with nodding: the branch with the largest TCP-Y modal compliance at z = 0",
    2: "TCP X vibration: the branch with the largest TCP-X modal compliance at z = 0 (X family)",
    3: "beam yaw (rotation about Z): the branch with the largest phi1z kinetic-energy share at z = 0",
    4: "beam guide carriers in Z: the branch with the largest w1 kinetic-energy share at z = 275 mm",
    5: "not named by the paper: of the remaining branches the one nearest Table 2's order 5 (least sum ln^2)",
}
_QI = {n: i for i, n in enumerate(Q_NAMES)}


@dataclass(frozen=True)
class ModeShapes:
    """The modes below f_max at one position, described by shape."""

    f_hz: FloatArray            # (n,) undamped natural frequencies [Hz]
    energy: FloatArray          # (n, 18) kinetic-energy share of each joint coordinate (rows sum to 1)
    compliance: FloatArray      # (n, 3) TCP modal compliance t_j² / ω² in X, Y, Z [µm/kN]

    def dominant(self, i: int, k: int = 3) -> str:
        """The k coordinates with the largest energy share of mode i, e.g. 'phi1z 0.70, ...'."""
        top = np.argsort(-self.energy[i])[:k]
        return ", ".join(f"{Q_NAMES[j]} {self.energy[i, j]:.2f}" for j in top)


def mode_shapes(p: GantryParams, position: tuple[float, float, float], f_max: float = 330.0,
                structure: GantryStructure | None = None) -> ModeShapes:
    """Frequencies, energy shares and TCP modal compliances of the modes below f_max (axes held)."""
    S = structure or GantryStructure(p)
    g = np.asarray(position, dtype=float)
    f, phi = modes(p, position, structure=S)
    n = int(np.sum(f < f_max))
    M = S.mass(g)[3:, 3:]
    A4 = S.A(3, g)
    v = phi[:, :n] / np.sqrt(np.einsum("in,ij,jn->n", phi[:, :n], M, phi[:, :n]))
    energy = (v * (M @ v)).T
    t = (A4 @ v).T
    comp = t**2 / (2.0 * math.pi * f[:n, None]) ** 2 * 1e9
    return ModeShapes(f_hz=f[:n], energy=energy, compliance=comp)


#: joint coordinates that a mirror about the plane x = 0 reverses (translations along X, rotations
#: about Y and Z): at x = 0 the structure is mirror-symmetric and every mode lies in this X family
#: or in the Y/Z family (v, w, rotations about X), never in both
X_FAMILY: tuple[str, ...] = tuple(n for n in Q_NAMES if n[0] == "u" or n in (
    "phi1y", "phi2y", "phi3y", "phi1z", "phi2z", "phi3z"))
_XF = np.array([n in X_FAMILY for n in Q_NAMES])

#: the headstock positions z3g [m] along which the branches are tracked (x = y = 0): Table 2's
#: 0 / 275 / 550 mm and the steps between (55 mm; :func:`track_branches` halves a step where a
#: branch's shape changes faster, so a veering pair of one family is followed by shape)
TRACK_Z_M: tuple[float, ...] = tuple(float(z) for z in np.linspace(0.0, 0.55, 11))


def _mass_normalised(S: GantryStructure, g: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Undamped frequencies [Hz] (18,), M-normalised shapes (18, 18) and M_qq (18, 18) at g (axes held)."""
    import scipy.linalg
    M = S.mass(g)[3:, 3:]
    K = S.joint_stiffness(g, np.zeros(3)) + S.k_inertial(g, np.zeros(3), False)[3:]
    w2, phi = scipy.linalg.eigh(0.5 * (K + K.T), M)
    f = np.sqrt(np.clip(w2, 0.0, None)) / (2.0 * math.pi)
    return f, phi, M


def mac_matrix(phi_a: FloatArray, phi_b: FloatArray, M: FloatArray) -> FloatArray:
    """Mass-weighted modal assurance criterion (n_a, n_b) between the columns of two shape sets.

    MAC_ij = (φa_iᵀ M φb_j)² / ((φa_iᵀ M φa_i)(φb_jᵀ M φb_j)); 1 for the same shape, 0 for
    M-orthogonal ones. M weighs the translations and rotations of q by their inertia (q mixes
    metres and radians); for shapes at two positions it is the mean of both mass matrices.
    """
    c = phi_a.T @ M @ phi_b
    na = np.einsum("in,ij,jn->n", phi_a, M, phi_a)
    nb = np.einsum("in,ij,jn->n", phi_b, M, phi_b)
    out: FloatArray = c**2 / np.outer(na, nb)
    return out


@dataclass(frozen=True)
class ModeBranches:
    """The 18 modes followed along the headstock stroke by mode-shape continuity (x = y = 0).

    Branch b is the mode b (ascending frequency) at z3g = 0; at each next step of ``z_m`` the
    modes are assigned to the branches one to one by the largest total MAC with the branches'
    shapes at the step before (Hungarian assignment). A branch therefore keeps its shape where
    two modes of one family veer and where modes of the two families cross, not its rank.
    """

    z_m: FloatArray                    # (n_z,) tracked positions z3g [m]
    f_hz: FloatArray                   # (n_z, 18) frequency of each branch [Hz]
    mac_step: FloatArray               # (n_z - 1, 18) MAC of each branch between neighbouring steps
    shapes: tuple[ModeShapes, ...]     # at Table 2's three positions, row b = branch b (all 18 modes)
    mac_table2: FloatArray             # (2, 18) MAC of each branch between z = 0 and 275 mm, 275 and 550 mm
    x_family: FloatArray               # (18,) kinetic-energy share of the X family at z = 0 (≈ 0 or 1)


def track_branches(p: GantryParams, structure: GantryStructure | None = None,
                   z_m: Sequence[float] = TRACK_Z_M, x: float = 0.0) -> ModeBranches:
    """Track the modes along the Z stroke at x = ``x`` by MAC (:class:`ModeBranches`).

    ``z_m`` (ascending) must contain Table 2's positions 0, 0.275 and 0.55 m. A step whose
    assignment leaves a branch below 600 Hz with a MAC under :data:`_MAC_REFINE` is halved (down to
    2 mm), so a fast exchange of shapes is followed in steps short enough to see it.
    """
    from scipy.optimize import linear_sum_assignment
    S = structure or GantryStructure(p)
    zs = [float(z) for z in z_m]
    if any(min(abs(z - t[2]) for z in zs) > 1e-9 for t in TABLE2_POSITIONS):
        raise ValueError(f"z_m must contain Table 2's positions 0, 0.275, 0.55 m, got {zs}")
    f0, v0, M0 = _mass_normalised(S, np.array([x, 0.0, zs[0]]))
    # the tracked state: per step z, branch frequencies, branch shapes (columns), M
    z_tr, f_tr, v_tr, M_tr, mac_tr = [zs[0]], [f0], [v0], [M0], []

    def advance(z: float, depth: int = 0) -> None:
        f, v, M = _mass_normalised(S, np.array([x, 0.0, z]))
        C = mac_matrix(v_tr[-1], v, 0.5 * (M_tr[-1] + M))
        rows, cols = linear_sum_assignment(-C)
        mac = C[rows, cols]                    # rows = 0..n-1: branch b -> mode cols[b]
        low = (f_tr[-1] < 600.0) | (f[cols] < 600.0)
        if np.min(mac[low]) < _MAC_REFINE and z - z_tr[-1] > 2e-3 and depth < 6:
            advance(0.5 * (z_tr[-1] + z), depth + 1)
            advance(z, depth + 1)
            return
        z_tr.append(z)
        f_tr.append(f[cols])
        v_tr.append(v[:, cols])
        M_tr.append(M)
        mac_tr.append(mac)

    for z in zs[1:]:
        advance(z)
    shapes, vt = [], []
    for t2 in TABLE2_POSITIONS:
        i = int(np.argmin(np.abs(np.array(z_tr) - t2[2])))
        g = np.array([x, 0.0, z_tr[i]])
        v, M, f = v_tr[i], M_tr[i], f_tr[i]
        energy = (v * (M @ v)).T
        t = (S.A(3, g) @ v).T
        comp = t**2 / np.maximum(2.0 * math.pi * f[:, None], 1e-9) ** 2 * 1e9
        shapes.append(ModeShapes(f_hz=f, energy=energy, compliance=comp))
        vt.append((v, M))
    mac_t2 = np.array([np.diag(mac_matrix(vt[j][0], vt[j + 1][0], 0.5 * (vt[j][1] + vt[j + 1][1])))
                       for j in range(2)])
    xf = shapes[0].energy[:, _XF].sum(axis=1)
    return ModeBranches(z_m=np.array(z_tr), f_hz=np.array(f_tr), mac_step=np.array(mac_tr), shapes=tuple(shapes),
                        mac_table2=mac_t2, x_family=xf)


#: a tracking step is halved where a branch's MAC to its shape one step before falls below this
_MAC_REFINE = 0.9


#: the frequency below which a branch may stand for a Table 2 order at its defining position [Hz]
#: (the paper neglects the modes above 300 Hz; Table 2's highest entry is 293.5 Hz)
_F_ORDER_MAX = 330.0


def match_table2(br: ModeBranches, target: Sequence[Sequence[float]] = TABLE2_TEST_HZ) -> dict[int, int]:
    """The branch (index into ``br``) of each Table 2 order, by the shapes of :data:`TABLE2_SHAPES`.

    Orders 1-3 are recognised at z = 0 (Table 2's first row), order 4 at z = 275 mm (the one
    position Table 2 lists it), each among the branches below 330 Hz there and not taken by a
    lower order; order 5 is the remaining branch nearest Table 2's order 5 over the positions
    that list it (least Σ ln²(f / f_table)). One order is one branch at all three positions.
    """
    s0, s1 = br.shapes[0], br.shapes[1]
    taken: dict[int, int] = {}

    def pick(score: FloatArray, f: FloatArray) -> int:
        ok = [b for b in range(len(f)) if f[b] < _F_ORDER_MAX and b not in taken.values()]
        return max(ok, key=lambda b: score[b])
    taken[1] = pick(s0.compliance[:, 1], s0.f_hz)
    taken[2] = pick(s0.compliance[:, 0], s0.f_hz)
    taken[3] = pick(s0.energy[:, _QI["phi1z"]], s0.f_hz)
    taken[4] = pick(s1.energy[:, _QI["w1"]], s1.f_hz)
    rows = [k for k in range(3) if not math.isnan(target[k][4])]
    rest = [b for b in range(br.f_hz.shape[1]) if b not in taken.values()]
    taken[5] = min(rest, key=lambda b: sum(math.log(br.shapes[k].f_hz[b] / target[k][4]) ** 2 for k in rows))
    return taken


def table2_residuals(p: GantryParams, target: Sequence[Sequence[float]] = TABLE2_TEST_HZ,
                     positions: Sequence[int] = (0, 1, 2), branches: ModeBranches | None = None
                     ) -> list[dict[str, Any]]:
    """Per Table 2 entry, its order's branch (:func:`match_table2`): position, order, branch, shape,
    model and table frequency, residual [%], ``mac`` (MAC of the branch between this and the
    previous Table 2 position, NaN at z = 0) and ``mac_min_step`` (the branch's smallest MAC
    between neighbouring tracking steps)."""
    br = branches or track_branches(p)
    orders = match_table2(br, target)
    out = []
    for k in positions:
        pos, tgt, ms = TABLE2_POSITIONS[k], target[k], br.shapes[k]
        for o, b in sorted(orders.items()):
            if math.isnan(tgt[o - 1]):
                continue
            out.append({"z_mm": pos[2] * 1e3, "order": o, "branch": b, "shape": ms.dominant(b),
                        "model_hz": float(ms.f_hz[b]), "table_hz": float(tgt[o - 1]),
                        "residual_pct": 100.0 * (ms.f_hz[b] / tgt[o - 1] - 1.0),
                        "mac": float(br.mac_table2[k - 1, b]) if k > 0 else math.nan,
                        "mac_min_step": float(br.mac_step[:, b].min())})
    return out


def unlisted_peaks(p: GantryParams, f_limit: float = 300.0, visible_um_per_kN: float = 0.05,
                   target: Sequence[Sequence[float]] = TABLE2_TEST_HZ) -> list[dict[str, Any]]:
    """The TCP-visible modes below f_limit that Table 2 does not list, at its three positions.

    Visible: TCP modal compliance t_j² / ω² above ``visible_um_per_kN`` in any direction (the
    modal residue t_j² over ω², the mode's static share of H_jj; its resonance peak is that
    divided by 2ζ).
    """
    br = track_branches(p)
    orders = match_table2(br, target)
    out = []
    for k, (pos, tgt) in enumerate(zip(TABLE2_POSITIONS, target)):
        ms = br.shapes[k]
        listed = {b for o, b in orders.items() if not math.isnan(tgt[o - 1])}
        for b in np.argsort(ms.f_hz):
            c = ms.compliance[b]
            if b in listed or ms.f_hz[b] >= f_limit or np.max(c) < visible_um_per_kN:
                continue
            out.append({"z_mm": pos[2] * 1e3, "branch": int(b), "f_hz": float(ms.f_hz[b]), "shape": ms.dominant(b),
                        "compliance_x_um_per_kN": float(c[0]), "compliance_y_um_per_kN": float(c[1]),
                        "compliance_z_um_per_kN": float(c[2])})
    return out
