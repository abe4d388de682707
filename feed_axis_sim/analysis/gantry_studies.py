"""Studies of the gantry of seed paper 002: modes (Table 2, Figs. 7-9), axis coupling
(Figs. 10-11, 13) and the identification of the joint stiffnesses the paper does not give.

Pure functions returning frozen results; plotting is separate (matplotlib Agg).

* :func:`gantry_modes` -> rows ``{x_mm, y_mm, z_mm, frequencies_hz}`` (+ TCP FRFs), Table 2
  by shape and the TCP-visible modes Table 2 does not list (:func:`unlisted_peaks`).
* :func:`gantry_coupling` -> rows ``{moving, dev_um: {x, y, z}, ...}``: peak-to-peak of the
  TCP deviation (dynamic + gravity sag) per direction and per acceleration/braking window
  for the paper's speed profile; :func:`coupling_verdict` sets them against the paper.
* :func:`identify_gantry` -> one parameter set against Table 2 (tracked branches) and the
  coupling magnitudes together; :func:`coupling_criterion` checks the full coupling study over
  the start positions and damping (:func:`coupling_corners`).

Mode matching for Table 2: the paper names its modes (Section 3, Fig. 6): order 1 Y
translation with nodding, order 2 TCP X vibration, order 3 beam yaw, order 4 the beam guide
carriers in Z. The modes are followed along the Z stroke by mode-shape continuity
(:func:`track_branches`, mass-weighted MAC, :func:`mac_matrix`); each order is one such branch,
recognised by its shape (:data:`TABLE2_SHAPES`, :func:`match_table2`), not the nearest frequency
nor the largest compliance at each position. The model has more modes below 300 Hz than the
table; :func:`unlisted_peaks` lists the visible ones with their TCP modal compliance.

``python -m feed_axis_sim.analysis.gantry_studies coupling|criterion|modes|identify [config/gantry.yaml]``
prints the full text reports (:func:`format_coupling`, :func:`format_criterion`, :func:`format_modes`,
:func:`format_identify`); :func:`draw_gantry_figures` writes the docs' Table 2 and criterion PNGs.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from feed_axis_sim.control.gantry_profiles import PaperSpeedProfile
from feed_axis_sim.analysis.gantry_modal import TABLE2_POSITIONS, TABLE2_TEST_HZ, modes, tcp_frf
from feed_axis_sim.analysis.gantry_prescribed import AxisMotion, simulate_prescribed
from feed_axis_sim.models.gantry_dynamics import Q_NAMES, GantryStructure
from feed_axis_sim.models.gantry_params import GantryParams
from feed_axis_sim.typing import FloatArray

__all__ = [
    "IDENTIFIED_PARAMETERS", "ModesRow", "ModesResult", "CouplingRow", "CouplingResult",
    "IdentifyResult", "gantry_modes", "gantry_coupling", "identify_gantry", "match_table2",
    "table2_residuals", "with_values", "plot_modes", "plot_coupling", "PAPER_COUPLING_UM",
    "MODES_POSITIONS_MM", "TABLE2_SHAPES", "ModeShapes", "mode_shapes", "unlisted_peaks", "COUPLING_WINDOWS_S", "COUPLING_BANDS_UM",
    "COUPLING_UNREACHABLE", "coupling_verdict", "format_coupling", "coupling_deflection", "format_modes",
    "X_FAMILY", "TRACK_Z_M", "ModeBranches", "track_branches", "mac_matrix", "COUPLING_TARGETS", "coupling_estimate",
    "table2_cost", "coupling_cost", "format_identify", "format_identify_rows", "COUPLING_CORNERS", "coupling_corners", "coupling_criterion",
    "format_criterion", "plot_table2", "plot_criterion", "draw_gantry_figures", "pareto_front", "plot_pareto",
]

#: the fitted parameters (dotted paths into GantryParams), their design prior and bounds. Bounds
#: from physics: screw + nut + bearing axial stiffness of 32-40 mm ball screws 1e8-1e9 N/m (per
#: side for Y); k_x up to 2.5e9 N/m, the X stiffness the test's order 2 demands of the ram's X joint
#: ((2π 135 Hz)² 886 kg = 6.4e8 N/m at least; one 40 mm chain gives ~2.4e8, so this is an equivalent
#: of parallel paths, not a screw: docs/gantry.md); carriage spacings within the bodies, HIWIN
#: preload classes Z0-ZB (0.02-0.12 C), the Y screws at or below the bed carriage plane, the
#: headstock carriage centre within the stroke
IDENTIFIED_PARAMETERS: tuple[tuple[str, float, float, float], ...] = (
    ("drive_stiffness.k_y", 3.0e8, 5e7, 1e9),
    ("drive_stiffness.k_x", 3.0e8, 1e8, 2.5e9),
    ("drive_stiffness.k_z", 3.0e8, 1e8, 1e9),
    ("geometry.a2", 0.40, 0.15, 0.9),
    ("geometry.s2", 0.40, 0.15, 0.9),
    ("geometry.a3", 0.30, 0.15, 0.6),
    ("geometry.s3", 0.50, 0.15, 0.9),
    ("geometry.H1", 0.38, 0.20, 0.60),
    ("guides.joint1.preload_ratio", 0.05, 0.02, 0.12),
    ("guides.joint2.preload_ratio", 0.05, 0.02, 0.12),
    ("guides.joint3.preload_ratio", 0.05, 0.02, 0.12),
    ("geometry.H2", 0.38, 0.20, 0.80),
    ("geometry.zY", 0.0, -0.6, 0.0),
    ("geometry.z3c", 0.275, 0.0, 0.55),
)
#: fitted without the logarithm (the value may be zero or negative): prior and bounds in metres
_LINEAR_PARAMETERS = frozenset({"geometry.H2", "geometry.zY", "geometry.z3c"})

#: Figs. 10-11 (text of Section 5): cross-axis TCP deviations [µm] the paper reports
PAPER_COUPLING_UM: dict[str, dict[str, float]] = {
    "x": {"y": 30.0, "z": 3.0}, "y": {"z": 38.0, "x": 2.8}, "z": {"y": 25.0, "x": 2.5},
    "xy": {"z": 40.0}, "xz": {"y": 52.0}, "yz": {"x": 0.0},
}

#: positions of Table 2 and of the sweeps along X (Fig. 8b, 9a) and Z (Fig. 8a, 9b) [mm]
MODES_POSITIONS_MM: tuple[tuple[float, float, float], ...] = (
    (0, 0, 0), (0, 0, 275), (0, 0, 550),
    (-425, 0, 0), (425, 0, 0), (0, -900, 0), (0, 900, 0),
    (-800, 0, 500), (-400, 0, 500), (0, 0, 500), (400, 0, 500), (800, 0, 500),
    (800, 0, 0), (800, 0, 275), (800, 0, 550),
)

_PRIOR_WEIGHT = 0.01     # residual per ln-unit of departure from the prior (1 % per factor e)

def with_values(p: GantryParams, values: dict[str, float]) -> GantryParams:
    """A copy of ``p`` with dotted-path fields replaced, e.g. ``{"geometry.a2": 0.5}``."""
    def rep(obj: Any, path: list[str], v: float) -> Any:
        if len(path) == 1:
            return dataclasses.replace(obj, **{path[0]: v})
        return dataclasses.replace(obj, **{path[0]: rep(getattr(obj, path[0]), path[1:], v)})
    for k, v in values.items():
        p = rep(p, k.split("."), float(v))
    return p


def _get(p: GantryParams, path: str) -> float:
    obj: Any = p
    for a in path.split("."):
        obj = getattr(obj, a)
    return float(obj)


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


#: the coupling targets of the identification, (move, direction) -> (band [µm] of the estimate,
#: dynamic ratio). The estimate is the ratio x the quasi-static sensitivity of
#: :func:`coupling_deflection` at x0 = 400 mm; the ratio is the full study's peak-to-peak (whole:
#: dynamic + sag) over it, measured on the joint set before this one (Y -> Z 32.2 / 20.3 = 1.59,
#: Z -> Y 40.0 / 29.7 = 1.35, Y -> X 3.83 / 2.16 = 1.77). The bands are the paper's values
#: (38, 25 µm) within 1.2x and the small pair inside 1.5-5 µm: the acceptance bands (1.5x, 0.8-9 µm)
#: less the spread over x0 = 300-500 mm and ζ = 0.003-0.02 (up to 17 % on that set), so a set
#: inside them can meet the full study at every corner, which then confirms it
#: (:func:`coupling_criterion`)
COUPLING_TARGETS: dict[tuple[str, str], tuple[tuple[float, float], float]] = {
    ("y", "z"): ((38.0 / 1.2, 38.0 * 1.2), 1.6), ("z", "y"): ((25.0 / 1.2, 25.0 * 1.2), 1.35),
    ("y", "x"): ((1.5, 5.0), 1.77),
}


@dataclass(frozen=True)
class IdentifyResult:
    """The identified parameters and how well Table 2 and the coupling targets are met with them."""

    values: dict[str, float]              # fitted parameter values (dotted path -> SI)
    residuals: tuple[dict[str, Any], ...]  # per Table 2 entry, its order's branch (table2_residuals)
    max_abs_residual_pct: float           # largest |residual| over the 13 entries [%]
    coupling: dict[str, float]            # per COUPLING_TARGETS pair: ratio x quasi-static deflection [µm]
    table2_cost: float                    # Σ ln² of the 13 entries + the order penalties
    coupling_cost: float                  # Σ ln²(ratio x quasi-static / paper) over COUPLING_TARGETS
    objective: float                      # table2_cost + coupling_weight x coupling_cost + prior (minimised)
    params: GantryParams


def coupling_deflection(p: GantryParams, start: tuple[float, float, float] = (0.4, 0.0, 0.0),
                        a_peak: float = 4.5) -> dict[str, FloatArray]:
    """Quasi-static TCP deflection |A4 K⁻¹ M_q,j| 2 a_peak [µm] (3,) per accelerated axis j: the
    stand-in for the coupling magnitudes (linear, at rest loads, no dynamics)."""
    S = GantryStructure(p)
    g = np.asarray(start, dtype=float)
    M, K, A4 = S.mass(g), S.joint_stiffness(g, np.zeros(3)), S.A(3, g)
    return {ax: 2e6 * a_peak * np.abs(A4 @ np.linalg.solve(K, -M[3:, j])) for j, ax in enumerate("xyz")}


def coupling_estimate(p: GantryParams) -> dict[str, float]:
    """The coupling targets' estimate (:data:`COUPLING_TARGETS`): dynamic ratio x quasi-static
    deflection at x0 = 400 mm [µm], keyed 'Y -> Z' etc."""
    d = coupling_deflection(p)
    return {f"{mv.upper()} -> {c.upper()}": ratio * float(d[mv]["xyz".index(c)])
            for (mv, c), (_, ratio) in COUPLING_TARGETS.items()}


def table2_cost(p: GantryParams, target: Sequence[Sequence[float]] = TABLE2_TEST_HZ,
                structure: GantryStructure | None = None) -> tuple[float, list[dict[str, Any]]]:
    """Σ ln²(f_model / f_table) over Table 2's entries (each order one tracked branch) plus the
    order penalties, and the residual rows (:func:`table2_residuals`).

    Penalties, each 3 ln of the shortfall squared: a Y/Z-family branch below 0.95 x order 1 at a
    Table 2 position (at x = 0 Table 2's Y-excited test sees only the Y/Z family, and its first
    mode is order 1); order 2 less than 1.05 x its value at z = 0 or 550 mm at mid-stroke (Table 2:
    1.12 and 1.12).
    """
    br = track_branches(p, structure=structure)
    rows = table2_residuals(p, target, branches=br)
    r = [math.log(1.0 + x["residual_pct"] / 100.0) for x in rows]
    f1 = {x["z_mm"]: x["model_hz"] for x in rows if x["order"] == 1}
    b1 = next(x["branch"] for x in rows if x["order"] == 1)
    yz = br.x_family < 0.5
    for k, z in enumerate((0.0, 275.0, 550.0)):
        f = br.shapes[k].f_hz
        low = [f[b] for b in range(len(f)) if yz[b] and b != b1 and f[b] < 0.95 * f1[z]]
        if low:
            r.append(3.0 * math.log(min(low) / (0.95 * f1[z])))
    f2 = {x["z_mm"]: x["model_hz"] for x in rows if x["order"] == 2}
    for z in (0.0, 550.0):
        r.append(3.0 * min(0.0, math.log(f2[275.0] / (1.05 * f2[z]))))
    return float(np.sum(np.square(r))), rows


def coupling_cost(p: GantryParams, bands: bool = True) -> tuple[float, dict[str, float]]:
    """Σ (ln-distance of the estimate outside its band)² over :data:`COUPLING_TARGETS` (0 when
    every estimate is inside), plus that of Y -> Z / Z -> Y below 1.1 (the paper: 1.52), and the
    estimates (:func:`coupling_estimate`). ``bands`` False: Σ ln²(estimate / paper) against the
    paper's 38 / 25 / 2.8 µm instead (the form the knee of the front was searched with)."""
    est = coupling_estimate(p)
    if not bands:
        paper = {"Y -> Z": 38.0, "Z -> Y": 25.0, "Y -> X": 2.8}
        return float(sum(math.log(max(est[k], 1e-3) / v) ** 2 for k, v in paper.items())), est
    c = sum(_interval_violation(max(est[f"{mv.upper()} -> {d.upper()}"], 1e-3), *band) ** 2
            for (mv, d), (band, _) in COUPLING_TARGETS.items())
    c += _interval_violation(est["Y -> Z"] / max(est["Z -> Y"], 1e-3), 1.1, math.inf) ** 2
    return float(c), est


def identify_gantry(p: GantryParams | None = None, target: Sequence[Sequence[float]] = TABLE2_TEST_HZ,
                    verbose: bool = False, maxiter: int = 40, popsize: int = 10, seed: int = 1,
                    coupling_weight: float = 1.0, coupling_bands: bool = False,
                    bounds: Sequence[tuple[str, float, float, float]] | None = None) -> IdentifyResult:
    """Identify the parameters of :data:`IDENTIFIED_PARAMETERS` against Table 2 by shape and the
    coupling magnitudes of Section 5 together.

    Objective: :func:`table2_cost` (the 13 entries of Table 2, each order one branch tracked by
    MAC over the three positions, and the order penalties) + ``coupling_weight`` x
    :func:`coupling_cost` (the quasi-static coupling sensitivities scaled by their dynamic
    ratios, against the paper's values, or with ``coupling_bands`` outside their bands) + a weak prior (1 % per ln-unit), over ln(value) (the value for
    H2, zY, z3c) inside the bounds (``bounds``, default :data:`IDENTIFIED_PARAMETERS`).
    ``coupling_weight`` = 0 is the Table-2-only fit; a sweep of it traces the trade-off (the
    default, 1 against the paper's values, is the knee of the front, docs/gantry.md).
    scipy.optimize.differential_evolution (a branch's order can change hands where shapes
    exchange, a gradient fit stalls there; deterministic for ``seed``; the file's values are in
    the first population, so a rerun from the shipped file is no worse than it by the objective).
    Several starts: :mod:`feed_axis_sim.sweep.restarts` (seed + r per restart).
    """
    from scipy.optimize import differential_evolution

    p0 = p or GantryParams()
    spec_ = tuple(bounds or IDENTIFIED_PARAMETERS)
    names = [n for n, *_ in spec_]
    lin = np.array([n in _LINEAR_PARAMETERS for n in names])

    def tr(v: FloatArray) -> FloatArray:
        # the search runs in log space for the stiffnesses and ratios, linear for the offsets
        out: FloatArray = np.where(lin, v, np.log(np.where(lin, 1.0, v)))
        return out

    def untr(x: FloatArray) -> FloatArray:
        out: FloatArray = np.where(lin, x, np.exp(np.where(lin, 0.0, x)))
        return out

    prior = tr(np.array([pr for _, pr, _, _ in spec_]))
    lo = tr(np.array([a for _, _, a, _ in spec_]))
    hi = tr(np.array([b for _, _, _, b in spec_]))

    def params_of(x: FloatArray) -> GantryParams:
        return with_values(p0, dict(zip(names, untr(x))))

    def objective(x: FloatArray) -> float:
        try:
            pf = params_of(x)
            t2, _ = table2_cost(pf, target)
            c = coupling_weight * coupling_cost(pf, coupling_bands)[0] if coupling_weight > 0.0 else 0.0
        except (np.linalg.LinAlgError, ValueError):
            return 1e3
        return float(t2 + c + np.sum((_PRIOR_WEIGHT * (x - prior)) ** 2))

    x_start = np.clip(tr(np.array([_get(p0, n) for n in names])), lo + 1e-9, hi - 1e-9)
    sol = differential_evolution(objective, list(zip(lo, hi)), maxiter=maxiter, popsize=popsize, seed=seed,
                                 polish=False, x0=x_start, tol=1e-6, mutation=(0.5, 1.0), recombination=0.7)
    if verbose:
        print(f"differential evolution: objective {sol.fun:.4g} after {sol.nit} generations ({sol.message})")
    values = dict(zip(names, (float(v) for v in untr(sol.x))))
    pf = with_values(p0, values)
    t2, rows = table2_cost(pf, target)
    cc, est = coupling_cost(pf, coupling_bands)
    res = IdentifyResult(values=values, residuals=tuple(rows),
                         max_abs_residual_pct=max(abs(r["residual_pct"]) for r in rows), coupling=est,
                         table2_cost=t2, coupling_cost=cc, objective=float(sol.fun), params=pf)
    if verbose:
        print(format_identify(res))
    return res


def format_identify(res: IdentifyResult) -> str:
    """The identification as text (:func:`format_identify_rows` of its values, rows and estimates)."""
    return format_identify_rows(res.values, res.residuals, res.coupling)


def format_identify_rows(values: dict[str, float], residuals: Sequence[dict[str, Any]],
                         coupling: dict[str, float]) -> str:
    """Values, then per order and position the model and test frequency, the error and the
    branch's MAC to the previous Table 2 position, then the coupling estimates against the paper."""
    lines = [f"  {k:32s} {v:.6g}" for k, v in values.items()]
    lines.append("Table 2 (Test column), each order one branch tracked by MAC (MAC: to the previous position):")
    for r in sorted(residuals, key=lambda r: (r["order"], r["z_mm"])):
        mac = "     -" if math.isnan(r["mac"]) else f"{r['mac']:6.2f}"
        lines.append(f"  order {r['order']} z = {r['z_mm']:3.0f} mm: model {r['model_hz']:7.2f} Hz  test "
                     f"{r['table_hz']:7.2f} Hz  {r['residual_pct']:+6.2f} %  MAC {mac} (min step "
                     f"{r['mac_min_step']:.2f})  [{r['shape']}]")
    lines.append(f"  largest |error| {max(abs(r['residual_pct']) for r in residuals):.2f} %")
    lines.append("coupling estimates (dynamic ratio x quasi-static, x0 = 400 mm) and their bands [um]:")
    for (mv, c), ((lo, hi), ratio) in COUPLING_TARGETS.items():
        k = f"{mv.upper()} -> {c.upper()}"
        if k in coupling:
            lines.append(f"  {k}: {coupling[k]:6.2f}  band {lo:.1f}-{hi:.1f}  (ratio {ratio})")
    return "\n".join(lines)


# --- gantry-modes ---------------------------------------------------------------------------

@dataclass(frozen=True)
class ModesRow:
    """One tool position [mm] and its natural frequencies below f_max [Hz] (axes held)."""

    x_mm: float
    y_mm: float
    z_mm: float
    frequencies_hz: tuple[float, ...]     # the modes below f_max [Hz]


@dataclass(frozen=True)
class ModesResult:
    """The gantry-modes study: frequencies and TCP receptances per position, Table 2 by shape."""

    rows: tuple[ModesRow, ...]
    freqs_hz: FloatArray                          # FRF frequency grid (n,)
    frf_y: tuple[FloatArray, ...]                 # |H_yy| [m/N] per row (n,)
    frf_x: tuple[FloatArray, ...]                 # |H_xx| [m/N] per row (n,)
    table2: tuple[dict[str, Any], ...]            # the Table 2 comparison, by shape (table2_residuals)
    unlisted: tuple[dict[str, Any], ...]          # TCP-visible modes < 300 Hz Table 2 lacks (unlisted_peaks)


def gantry_modes(p: GantryParams | None = None,
                 positions_mm: Sequence[tuple[float, float, float]] = MODES_POSITIONS_MM,
                 f_max: float = 330.0, frf_grid: FloatArray | None = None) -> ModesResult:
    """Natural frequencies and TCP receptances at tool positions (Table 2, Figs. 7-9)."""
    p = p or GantryParams()
    S = GantryStructure(p)
    grid = np.linspace(20.0, 400.0, 381) if frf_grid is None else np.asarray(frf_grid)
    rows, fy, fx = [], [], []
    for pos in positions_mm:
        g = (pos[0] * 1e-3, pos[1] * 1e-3, pos[2] * 1e-3)
        f, _ = modes(p, g, structure=S)
        rows.append(ModesRow(float(pos[0]), float(pos[1]), float(pos[2]), tuple(float(v) for v in f[f < f_max])))
        fy.append(np.abs(tcp_frf(p, g, grid, "y", structure=S)))
        fx.append(np.abs(tcp_frf(p, g, grid, "x", structure=S)))
    return ModesResult(rows=tuple(rows), freqs_hz=grid, frf_y=tuple(fy), frf_x=tuple(fx),
                       table2=tuple(table2_residuals(p)), unlisted=tuple(unlisted_peaks(p)))


def format_modes(res: ModesResult) -> str:
    """Table 2 by tracked branch and the unlisted TCP-visible modes as text."""
    lines = ["Table 2 (Test column), each order one branch tracked by MAC (MAC to the previous position):"]
    for r in res.table2:
        mac = "   -" if math.isnan(r["mac"]) else f"{r['mac']:.2f}"
        lines.append(f"  z = {r['z_mm']:3.0f} mm  order {r['order']}: branch {r['branch']:2d} {r['model_hz']:7.2f} Hz  "
                     f"table {r['table_hz']:7.2f} Hz  {r['residual_pct']:+7.2f} %  MAC {mac}  [{r['shape']}]")
    lines.append("TCP-visible modes below 300 Hz that Table 2 does not list (modal compliance x / y / z [um/kN]):")
    for r in res.unlisted:
        lines.append(f"  z = {r['z_mm']:3.0f} mm  branch {r['branch']:2d} {r['f_hz']:7.2f} Hz  "
                     f"{r['compliance_x_um_per_kN']:6.3f} / {r['compliance_y_um_per_kN']:6.3f} / "
                     f"{r['compliance_z_um_per_kN']:6.3f}  [{r['shape']}]")
    return "\n".join(lines)


# --- gantry-coupling ------------------------------------------------------------------------

#: the acceleration and braking windows of the paper's profile [s] (Section 5): accelerate, brake,
#: reverse accelerate, reverse brake
COUPLING_WINDOWS_S: tuple[tuple[float, float], ...] = ((0.5, 0.6), (0.9, 1.0), (1.5, 1.6), (1.9, 2.0))

#: acceptance bands of the coupling study [µm] per (move, direction): the dominant pairs within 1.5x
#: of the paper (Section 5.1-5.2), the small ones "a few µm" (0.8-9 µm; the paper's Y-Z -> X "so
#: small that can be ignored")
COUPLING_BANDS_UM: dict[tuple[str, str], tuple[float, float]] = {
    ("y", "z"): (38.0 / 1.5, 38.0 * 1.5), ("z", "y"): (25.0 / 1.5, 25.0 * 1.5), ("xy", "z"): (40.0 / 1.5, 40.0 * 1.5),
    ("x", "z"): (0.8, 9.0), ("y", "x"): (0.8, 9.0), ("z", "x"): (0.8, 9.0), ("yz", "x"): (0.8, 9.0),
}
#: the pairs the paper reports that no consistent model reaches (docs/gantry.md, "Coupling")
COUPLING_UNREACHABLE: dict[tuple[str, str], str] = {
    ("x", "y"): "X -> Y and Y -> X both run through the beam yaw (TCP y = x2g φ1z, TCP x = -y_TCP φ1z under the "
                "yaw moment (m2+m3+m4) x2g ÿ1g; appendix A.1, A.4, A.12): their ratio is the lever ratio, about 1 "
                "whatever the yaw stiffness, not the paper's 30 / 2.8 = 10.7",
    ("xz", "y"): "the paper's 52 µm is about X -> Y + Z -> Y (30 + 25) and inherits the X -> Y gap (lever identity of "
                 "A.1, A.4, A.12)",
}


@dataclass(frozen=True)
class CouplingRow:
    """One move of the coupling study: the TCP deviation's peak-to-peak per direction [µm]."""

    moving: str                       # "x", "y", "z", "xy", "xz", "yz"
    dev_um: dict[str, float]          # peak-to-peak of the whole TCP deviation (dynamic + sag) per direction [µm]
    dynamic_um: dict[str, float]      # peak-to-peak of the dynamic (elastic) part A4(g) q [µm]
    sag_um: dict[str, float]          # peak-to-peak of the gravity sag at the current configuration [µm]
    windows_um: dict[str, tuple[float, ...]]   # peak-to-peak of dev in each of COUPLING_WINDOWS_S [µm]


@dataclass(frozen=True)
class CouplingResult:
    """The coupling study: its rows, start position [mm] and the deviation traces [µm]."""

    rows: tuple[CouplingRow, ...]
    start_mm: tuple[float, float, float]
    t: FloatArray                     # (n,) [s]
    traces_um: dict[str, FloatArray]  # moving -> (n, 3) whole TCP deviation (dynamic + sag) [µm]
    sag_um: dict[str, FloatArray]     # moving -> (n, 3) the gravity-sag part [µm]


def _motion(moving: str, start: tuple[float, float, float], v: float) -> AxisMotion:
    """The paper's speed profile (peak speed v [m/s]) on the axes in ``moving`` from ``start`` [m]."""
    prof = {ax: PaperSpeedProfile(v=v, start=start["xyz".index(ax)]) for ax in moving}

    def f(t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        pos, vel, acc = list(start), [0.0] * 3, [0.0] * 3
        for ax, pr in prof.items():
            j = "xyz".index(ax)
            pos[j], vel[j], acc[j] = pr.sample(t)
        return np.array(pos), np.array(vel), np.array(acc)
    return f


def _p2p(d: FloatArray) -> dict[str, float]:
    pp = d.max(axis=0) - d.min(axis=0)
    return {"x": float(pp[0]), "y": float(pp[1]), "z": float(pp[2])}


def gantry_coupling(p: GantryParams | None = None, moves: Sequence[str] = ("x", "y", "z", "xy", "xz", "yz"),
                    start_mm: tuple[float, float, float] = (400.0, 0.0, 0.0), v: float = 0.3,
                    t_end: float = 3.0, h: float = 1e-3, sag: bool = True) -> CouplingResult:
    """TCP deviation from single- and two-axis moves with the paper's profile (Figs. 10-11, 13).

    The axes follow the profile exactly (prescribed motion, as the paper's simulation).
    The deviation is the dynamic structural part A4(g) q (guides by their exact Hertz
    forces, eqs. 6-10) plus the gravity sag at the current configuration (section 5.2,
    "the static deformation error"; ``sag``), each reported as peak-to-peak per direction,
    the whole also per acceleration/braking window (:data:`COUPLING_WINDOWS_S`, Fig. 13's
    view). The default start is x = 400 mm (the paper does not state it; at x = 0 the
    model is mirror-symmetric and the X deviations of Y and Z moves vanish exactly).
    """
    p = p or GantryParams()
    # the guide stiffness of every step from the carriage tables (bilinear, < 0.1 % median error):
    # three Newton carriage solutions per step would double the study's time
    S = GantryStructure(p, tabulated=True)
    start = (start_mm[0] * 1e-3, start_mm[1] * 1e-3, start_mm[2] * 1e-3)
    rows, traces, sags = [], {}, {}
    t = None
    for mv in moves:
        r = simulate_prescribed(p, _motion(mv, start, v), t_end, h, structure=S,
                                sag_step=0.01 if sag else None)
        dyn = r.tcp_structural * 1e6
        sg = r.tcp_sag * 1e6
        d = dyn + sg
        traces[mv], sags[mv] = d, sg
        t = r.t
        win = {c: tuple(float(np.ptp(d[(t >= a) & (t <= b), j])) for a, b in COUPLING_WINDOWS_S)
               for j, c in enumerate("xyz")}
        rows.append(CouplingRow(moving=mv, dev_um=_p2p(d), dynamic_um=_p2p(dyn), sag_um=_p2p(sg), windows_um=win))
    return CouplingResult(rows=tuple(rows), start_mm=(float(start_mm[0]), float(start_mm[1]), float(start_mm[2])),
                          t=t if t is not None else np.zeros(0), traces_um=traces, sag_um=sags)


def coupling_verdict(res: CouplingResult) -> list[dict[str, Any]]:
    """Per cross-axis pair: model and paper [µm], band, inside or not, and why (docs/gantry.md)."""
    dev = {r.moving: r.dev_um for r in res.rows}
    out = []
    for (mv, c), band in COUPLING_BANDS_UM.items():
        if mv not in dev:
            continue
        val = dev[mv][c]
        paper = PAPER_COUPLING_UM.get(mv, {}).get(c, math.nan)
        inside = band[0] <= val <= band[1]
        out.append({"pair": f"{mv.upper()} -> {c.upper()}", "model_um": val, "paper_um": paper,
                    "band_um": band, "inside": inside,
                    "why": "within the band" if inside else ("above" if val > band[1] else "below") + " the band"})
    for (mv, c), why in COUPLING_UNREACHABLE.items():
        if mv not in dev:
            continue
        paper = PAPER_COUPLING_UM[mv][c]
        val = dev[mv][c]
        out.append({"pair": f"{mv.upper()} -> {c.upper()}", "model_um": val, "paper_um": paper,
                    "band_um": (paper / 1.5, paper * 1.5), "inside": paper / 1.5 <= val <= paper * 1.5, "why": why})
    if "x" in dev and "y" in dev:
        r = dev["x"]["y"] / dev["y"]["x"]
        out.append({"pair": "X -> Y / Y -> X", "model_um": r, "paper_um": 30.0 / 2.8, "band_um": (0.5, 2.0),
                    "inside": 0.5 <= r <= 2.0, "why": "lever identity of the beam yaw (A.1, A.4, A.12): about 1"})
    return out


#: the points over which the coupling criterion must hold: (start x0 [mm], damping ζ of eq. 5);
#: the nominal point first, then the corners of x0 = 300-500 mm and ζ = 0.003-0.02
COUPLING_CORNERS: tuple[tuple[float, float], ...] = ((400.0, 0.003), (300.0, 0.003), (300.0, 0.02),
                                                     (500.0, 0.003), (500.0, 0.02))


def coupling_corners(p: GantryParams, corners: Sequence[tuple[float, float]] = COUPLING_CORNERS,
                     h: float = 2e-3, moves: Sequence[str] = ("x", "y", "z", "xy", "xz", "yz")
                     ) -> dict[tuple[float, float], CouplingResult]:
    """The coupling study (:func:`gantry_coupling`, step ``h``) at each (x0 [mm], ζ) of ``corners``."""
    out = {}
    for x0, zeta in corners:
        pz = dataclasses.replace(p, damping=dataclasses.replace(p.damping, zeta=zeta))
        out[(x0, zeta)] = gantry_coupling(pz, moves=moves, start_mm=(x0, 0.0, 0.0), h=h)
    return out


def _signed_distance(v: float, lo: float, hi: float) -> float:
    """ln-distance of v outside [lo, hi]: positive outside, negative inside (minus the margin to the nearer edge)."""
    if v <= 0.0:
        return math.inf
    return max(math.log(lo / v), math.log(v / hi) if math.isfinite(hi) else -math.inf)


def _interval_violation(v: float, lo: float, hi: float) -> float:
    """ln-distance of v outside [lo, hi] (0 inside)."""
    return max(0.0, _signed_distance(v, lo, hi))


def coupling_criterion(results: dict[tuple[float, float], CouplingResult]) -> list[dict[str, Any]]:
    """The coupling criterion at every point of ``results`` (:func:`coupling_corners`), one row per check.

    Checks (docs/gantry.md, "Coupling"): the pairs of :data:`COUPLING_BANDS_UM` in band (the
    dominant Y -> Z, Z -> Y, X-Y -> Z within 1.5x of the paper, the small X -> Z, Y -> X, Z -> X,
    Y-Z -> X 0.8-9 µm); for a Y move Z ≥ 5 x X, for a Z move Y ≥ 5 x X; Y -> Z / Z -> Y above 1;
    X -> Y / Y -> X 0.5-2 (the lever identity); X-Y -> Z within 25 % of Y -> Z + X -> Z (near,
    not equal to, the superposition). Each row: ``check``, ``worst`` (the value at the point
    farthest outside, or nearest an edge when inside everywhere), ``at`` (that point), ``band``,
    ``met`` (at every point), ``violation`` (the largest ln-distance outside the band, 0 when met).
    """
    checks: dict[str, tuple[tuple[float, float], Any]] = {
        f"{mv.upper()} -> {c.upper()} [um]": (band, lambda d, mv=mv, c=c: d[mv][c])
        for (mv, c), band in COUPLING_BANDS_UM.items()}
    checks["Y move: Z / X"] = ((5.0, math.inf), lambda d: d["y"]["z"] / d["y"]["x"])
    checks["Z move: Y / X"] = ((5.0, math.inf), lambda d: d["z"]["y"] / d["z"]["x"])
    checks["Y -> Z / Z -> Y"] = ((1.0, math.inf), lambda d: d["y"]["z"] / d["z"]["y"])
    checks["X -> Y / Y -> X"] = ((0.5, 2.0), lambda d: d["x"]["y"] / d["y"]["x"])
    checks["X-Y -> Z / (Y -> Z + X -> Z)"] = ((0.75, 1.25), lambda d: d["xy"]["z"] / (d["y"]["z"] + d["x"]["z"]))
    out = []
    for name, ((lo, hi), fn) in checks.items():
        worst, at, s_max = math.nan, None, -math.inf
        for pt, res in results.items():
            d = {r.moving: r.dev_um for r in res.rows}
            try:
                v = float(fn(d))
            except (KeyError, ZeroDivisionError):
                continue
            s = _signed_distance(v, lo, hi)
            if s > s_max:
                worst, at, s_max = v, pt, s
        if at is None:
            continue
        out.append({"check": name, "worst": worst, "at": at, "band": (lo, hi), "met": s_max <= 0.0,
                    "violation": max(0.0, s_max)})
    return out


def format_criterion(rows: list[dict[str, Any]]) -> str:
    """The coupling criterion as text (:func:`coupling_criterion`)."""
    lines = ["coupling criterion over x0 [mm], zeta (worst point):"]
    for r in rows:
        lo, hi = r["band"]
        lines.append(f"  {r['check']:30s} worst {r['worst']:7.2f} at {r['at']}  band {lo:g}-{hi:g}  "
                     f"{'met' if r['met'] else 'NOT met'}")
    return "\n".join(lines)


def format_coupling(res: CouplingResult) -> str:
    """The coupling study as text: whole / dynamic / sag peak-to-peak, the four windows, the verdict."""
    lines = [f"start x, y, z = {res.start_mm} mm; peak-to-peak [um]: whole (dynamic + sag) | dynamic | sag | "
             "windows accel / brake / reverse accel / reverse brake"]
    for r in res.rows:
        for c in "xyz":
            if c in r.moving:
                continue
            w = " / ".join(f"{v:.2f}" for v in r.windows_um[c])
            lines.append(f"  {r.moving.upper():3s} -> {c.upper()}: {r.dev_um[c]:7.2f} | {r.dynamic_um[c]:7.2f} | "
                         f"{r.sag_um[c]:6.2f} | {w}")
    lines.append("against the paper (Section 5):")
    for v in coupling_verdict(res):
        lines.append(f"  {v['pair']:16s} model {v['model_um']:7.2f}  paper {v['paper_um']:6.2f}  band "
                     f"{v['band_um'][0]:.2f}-{v['band_um'][1]:.2f}  {'in' if v['inside'] else 'OUT'}: {v['why']}")
    return "\n".join(lines)


# --- plots ----------------------------------------------------------------------------------

def plot_modes(res: ModesResult, path: str) -> None:
    """FRFs |H_yy| of the TCP at the positions (Figs. 7-8)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for row, hy, hx in zip(res.rows, res.frf_y, res.frf_x):
        lab = f"x={row.x_mm:.0f} y={row.y_mm:.0f} z={row.z_mm:.0f} mm"
        axs[0].semilogy(res.freqs_hz, hy, lw=0.8, label=lab)
        axs[1].semilogy(res.freqs_hz, hx, lw=0.8, label=lab)
    axs[0].set_ylabel("|H_yy| TCP [m/N]")
    axs[1].set_ylabel("|H_xx| TCP [m/N]")
    axs[1].set_xlabel("frequency [Hz]")
    axs[0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_coupling(res: CouplingResult, path: str) -> None:
    """Per move: the TCP deviation traces (whole, and the gravity-sag part dashed) with the
    acceleration/braking windows shaded (Figs. 10-11), and beside them the peak-to-peak of each
    cross-axis direction per window (the amplitudes Fig. 13's measurement is compared by)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(res.traces_um)
    fig, axs = plt.subplots(n, 2, figsize=(11, 2.0 * n), squeeze=False,
                            gridspec_kw={"width_ratios": (3, 1)})
    rows = {r.moving: r for r in res.rows}
    labels = ("acc", "brake", "rev acc", "rev brake")
    for (ax, bx), (mv, d) in zip(axs, res.traces_um.items()):
        for a_, b_ in COUPLING_WINDOWS_S:
            ax.axvspan(a_, b_, color="0.9", lw=0)
        cross = [c for c in "xyz" if c not in mv]
        for k, c in enumerate(cross):
            j = "xyz".index(c)
            ax.plot(res.t, d[:, j], lw=0.8, color=f"C{k}", label=f"{c}")
            ax.plot(res.t, res.sag_um[mv][:, j], lw=0.8, ls="--", color=f"C{k}")
            w = rows[mv].windows_um[c]
            bx.bar(np.arange(4) + 0.4 * k - 0.2 * (len(cross) - 1), w, width=0.4, color=f"C{k}", label=c)
        ax.set_ylabel(f"{mv.upper()} move\n[µm]")
        ax.legend(fontsize=7, loc="upper right")
        bx.set_xticks(range(4), labels, fontsize=7)
        bx.set_ylabel("p2p [µm]", fontsize=7)
    axs[-1, 0].set_xlabel("t [s] (dashed: gravity sag at the current configuration)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_table2(rows: Sequence[dict[str, Any]], path: str) -> None:
    """Table 2 by tracked branch (:func:`table2_residuals`): model against test per order and
    position, the error [%] beside it with the 5.5 % bar (the paper's own model's worst, 5.14 %)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(7.5, 3.0), gridspec_kw={"width_ratios": (3, 2)})
    labels = [f"{r['order']}@{r['z_mm']:.0f}" for r in rows]
    xs = np.arange(len(rows))
    ax.bar(xs - 0.2, [r["table_hz"] for r in rows], width=0.4, color="0.6", label="test (Table 2)")
    ax.bar(xs + 0.2, [r["model_hz"] for r in rows], width=0.4, color="C0", label="model")
    ax.set_xticks(xs, labels, fontsize=6, rotation=90)
    ax.set_ylabel("frequency [Hz]", fontsize=7)
    ax.set_xlabel("order@z [mm]", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=6)
    err = [r["residual_pct"] for r in rows]
    bx.barh(xs, err, color=["C0" if abs(e) <= 5.5 else "C3" for e in err])
    bx.axvline(5.5, color="k", lw=0.6, ls="--")
    bx.axvline(-5.5, color="k", lw=0.6, ls="--")
    bx.set_yticks(xs, labels, fontsize=6)
    bx.invert_yaxis()
    bx.set_xlabel("error [%] (bar: 5.5 %)", fontsize=7)
    bx.tick_params(labelsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_criterion(rows: Sequence[dict[str, Any]], path: str) -> None:
    """The coupling criterion (:func:`coupling_criterion`): per check its worst value over the
    start positions and damping, on a log axis, with its band."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 3.2))
    ys = np.arange(len(rows))
    for y, r in zip(ys, rows):
        lo, hi = r["band"]
        ax.plot([lo, min(hi, 1e3)], [y, y], color="0.75", lw=5, solid_capstyle="butt")
        ax.plot([r["worst"]], [y], "o", color="C0" if r["met"] else "C3", ms=4)
    ax.set_xscale("log")
    ax.set_yticks(ys, [r["check"] for r in rows], fontsize=6)
    ax.invert_yaxis()
    ax.set_xlabel("worst over x0 = 300-500 mm, zeta = 0.003-0.02 (grey: band; red: outside)", fontsize=7)
    ax.tick_params(labelsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def pareto_front(points: Sequence[dict[str, Any]], a: str = "table2_pct", b: str = "coupling_violation"
                 ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The non-dominated points of ``points`` (both keys minimised), sorted by ``a``, and the knee:
    the front point farthest from the line between its two ends, each axis scaled to the ends' span."""
    front = [p for p in points if not any(q[a] <= p[a] and q[b] <= p[b] and (q[a] < p[a] or q[b] < p[b])
                                          for q in points)]
    front.sort(key=lambda p: p[a])
    if len(front) < 3:
        return front, front[0]
    (a0, b0), (a1, b1) = (front[0][a], front[0][b]), (front[-1][a], front[-1][b])
    sa, sb = max(a1 - a0, 1e-12), max(b0 - b1, 1e-12)

    def dist(p: dict[str, Any]) -> float:
        x, y = float(p[a] - a0) / sa, float(p[b] - b1) / sb        # ends at (0, 1) and (1, 0)
        return float((1.0 - x - y) / math.sqrt(2.0))
    return front, max(front[1:-1], key=dist)


def plot_pareto(points: Sequence[dict[str, Any]], path: str) -> None:
    """Table 2 error against coupling error of the searched sets, the front and its knee marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    front, knee = pareto_front(points)
    fig, ax = plt.subplots(figsize=(5.0, 3.5))
    ax.plot([p["table2_pct"] for p in points], [p["coupling_violation"] for p in points], ".", color="0.6",
            label="searched sets")
    ax.plot([p["table2_pct"] for p in front], [p["coupling_violation"] for p in front], "-o", color="C0", ms=4,
            label="front")
    ax.plot([knee["table2_pct"]], [knee["coupling_violation"]], "*", color="C3", ms=12, label="knee")
    ax.axvline(5.5, color="k", lw=0.6, ls="--")
    ax.set_xlabel("largest Table 2 error [%]", fontsize=8)
    ax.set_ylabel("largest ln-distance outside a coupling band", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def draw_gantry_figures(p: GantryParams, out_dir: str,
                        corners: dict[tuple[float, float], CouplingResult] | None = None) -> list[str]:
    """The docs' Table 2 and coupling-criterion figures of ``p``: ``gantry_table2.png`` and
    ``gantry_coupling_criterion.png`` in ``out_dir`` (each < 200 kB); the paths written.

    ``corners`` (:func:`coupling_corners`) if already computed; otherwise computed here (five
    coupling studies, ~1-3 min).
    """
    import os
    os.makedirs(out_dir, exist_ok=True)
    t2 = os.path.join(out_dir, "gantry_table2.png")
    plot_table2(table2_residuals(p), t2)
    cc = os.path.join(out_dir, "gantry_coupling_criterion.png")
    plot_criterion(coupling_criterion(corners if corners is not None else coupling_corners(p)), cc)
    return [t2, cc]


def _main(argv: Sequence[str] | None = None) -> int:
    import argparse

    from feed_axis_sim.sim.gantry_config import GantryConfig
    from feed_axis_sim.params import load_parameter_file
    ap = argparse.ArgumentParser(prog="python -m feed_axis_sim.analysis.gantry_studies",
                                 description="text reports of the gantry studies (seed paper 002)")
    ap.add_argument("study", choices=("coupling", "criterion", "modes", "identify"))
    ap.add_argument("config", nargs="?", default="config/gantry.yaml")
    ap.add_argument("--plot", help="write the study's figure to this path")
    a = ap.parse_args(argv)
    p = GantryConfig.from_mapping(load_parameter_file(a.config)).plant
    if a.study == "coupling":
        res = gantry_coupling(p)
        print(format_coupling(res))
        if a.plot:
            plot_coupling(res, a.plot)
    elif a.study == "modes":
        m = gantry_modes(p, positions_mm=MODES_POSITIONS_MM[:3])
        print(format_modes(m))
        if a.plot:
            plot_modes(m, a.plot)
    elif a.study == "criterion":
        corners = coupling_corners(p)
        print(format_criterion(coupling_criterion(corners)))
        if a.plot:
            plot_criterion(coupling_criterion(corners), a.plot)
    else:
        identify_gantry(p, verbose=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
