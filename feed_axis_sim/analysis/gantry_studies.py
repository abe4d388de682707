"""Studies of the gantry of seed paper 002: modes (Table 2, Figs. 7-9), axis coupling
(Figs. 10-11, 13) and the identification of the joint stiffnesses the paper does not give.

Pure functions returning frozen results; plotting is separate (matplotlib Agg).

* :func:`gantry_modes` -> rows ``{x_mm, y_mm, z_mm, frequencies_hz}`` (+ TCP FRFs), Table 2
  by shape and the TCP-visible modes Table 2 does not list (:func:`unlisted_peaks`).
* :func:`gantry_coupling` -> rows ``{moving, dev_um: {x, y, z}, ...}``: peak-to-peak of the
  TCP deviation (dynamic + gravity sag) per direction and per acceleration/braking window
  for the paper's speed profile; :func:`coupling_verdict` sets them against the paper.
* :func:`identify_gantry` -> fitted values and the residual per Table 2 order, matched by shape.

Mode matching for Table 2: the paper names its modes (Section 3, Fig. 6): order 1 Y
translation with nodding, order 2 TCP X vibration, order 3 beam yaw, order 4 the beam guide
carriers in Z; each is met by the model mode of that shape (:data:`TABLE2_SHAPES`,
:func:`match_table2`), not by the nearest frequency. The model has more modes below 300 Hz
than the table; :func:`unlisted_peaks` lists the visible ones with their TCP modal compliance.

``python -m feed_axis_sim.analysis.gantry_studies coupling|modes [config/gantry.yaml]`` prints
the full text reports (:func:`format_coupling`, :func:`format_modes`).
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
]

#: the fitted parameters (dotted paths into GantryParams), their design prior and bounds. Bounds
#: from physics: screw + nut + bearing axial stiffness of 32-40 mm ball screws 1e8-1e9 N/m (per
#: side for Y), carriage spacings within the bodies, HIWIN preload classes Z0-ZB (0.02-0.12 C),
#: the Y screws at or below the bed carriage plane, the headstock carriage centre within the stroke
IDENTIFIED_PARAMETERS: tuple[tuple[str, float, float, float], ...] = (
    ("drive_stiffness.k_y", 3.0e8, 5e7, 1e9),
    ("drive_stiffness.k_x", 3.0e8, 1e8, 1e9),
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
    1: "Y translation with nodding: largest TCP-Y modal compliance",
    2: "TCP X vibration: largest TCP-X modal compliance",
    3: "beam yaw (rotation about Z): largest phi1z kinetic-energy share",
    4: "beam guide carriers in Z: largest w1 kinetic-energy share",
    5: "not named by the paper: the remaining mode nearest in frequency",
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


def match_table2(ms: ModeShapes, target: Sequence[float]) -> dict[int, int]:
    """Model mode index (0-based) per Table 2 order (1-based) by the shapes of :data:`TABLE2_SHAPES`."""
    sel = {1: int(np.argmax(ms.compliance[:, 1])), 2: int(np.argmax(ms.compliance[:, 0])),
           3: int(np.argmax(ms.energy[:, _QI["phi1z"]])), 4: int(np.argmax(ms.energy[:, _QI["w1"]]))}
    out = {o: i for o, i in sel.items() if not math.isnan(target[o - 1])}
    # a mode of a named shape is never order 5, also where the table lacks that order (order 4)
    rest = [i for i in range(len(ms.f_hz)) if i not in sel.values()]
    if not math.isnan(target[4]) and rest:
        out[5] = min(rest, key=lambda i: abs(math.log(ms.f_hz[i] / target[4])))
    return out


def table2_residuals(p: GantryParams, target: Sequence[Sequence[float]] = TABLE2_TEST_HZ,
                     positions: Sequence[int] = (0, 1, 2)) -> list[dict[str, Any]]:
    """Per Table 2 entry, matched by shape: position, order, shape, model mode, frequencies, residual [%]."""
    S = GantryStructure(p)
    out = []
    for k in positions:
        pos, tgt = TABLE2_POSITIONS[k], target[k]
        ms = mode_shapes(p, pos, structure=S)
        for o, i in sorted(match_table2(ms, tgt).items()):
            out.append({"z_mm": pos[2] * 1e3, "order": o, "mode": i + 1, "shape": ms.dominant(i),
                        "model_hz": float(ms.f_hz[i]), "table_hz": float(tgt[o - 1]),
                        "residual_pct": 100.0 * (ms.f_hz[i] / tgt[o - 1] - 1.0)})
    return out


def unlisted_peaks(p: GantryParams, f_limit: float = 300.0, visible_um_per_kN: float = 0.05,
                   target: Sequence[Sequence[float]] = TABLE2_TEST_HZ) -> list[dict[str, Any]]:
    """The TCP-visible modes below f_limit that Table 2 does not list, at its three positions.

    Visible: TCP modal compliance t_j² / ω² above ``visible_um_per_kN`` in any direction (the
    modal residue t_j² over ω², the mode's static share of H_jj; its resonance peak is that
    divided by 2ζ).
    """
    S = GantryStructure(p)
    out = []
    for pos, tgt in zip(TABLE2_POSITIONS, target):
        ms = mode_shapes(p, pos, f_max=f_limit, structure=S)
        listed = set(match_table2(ms, tgt).values())
        for i in range(len(ms.f_hz)):
            c = ms.compliance[i]
            if i in listed or np.max(c) < visible_um_per_kN:
                continue
            out.append({"z_mm": pos[2] * 1e3, "mode": i + 1, "f_hz": float(ms.f_hz[i]), "shape": ms.dominant(i),
                        "compliance_x_um_per_kN": float(c[0]), "compliance_y_um_per_kN": float(c[1]),
                        "compliance_z_um_per_kN": float(c[2])})
    return out


@dataclass(frozen=True)
class IdentifyResult:
    """The identified parameters and how well Table 2 is met with them."""

    values: dict[str, float]              # fitted parameter values (dotted path -> SI)
    residuals: tuple[dict[str, Any], ...]  # per Table 2 entry by shape (table2_residuals) + "fitted"
    max_abs_residual_pct: float           # over the fitted positions
    max_abs_check_pct: float              # over the positions the fit did not see
    params: GantryParams


def coupling_deflection(p: GantryParams, start: tuple[float, float, float] = (0.4, 0.0, 0.0),
                        a_peak: float = 4.5) -> dict[str, FloatArray]:
    """Quasi-static TCP deflection |A4 K⁻¹ M_q,j| 2 a_peak [µm] (3,) per accelerated axis j: the
    stand-in for the coupling magnitudes (linear, at rest loads, no dynamics)."""
    S = GantryStructure(p)
    g = np.asarray(start, dtype=float)
    M, K, A4 = S.mass(g), S.joint_stiffness(g, np.zeros(3)), S.A(3, g)
    return {ax: 2e6 * a_peak * np.abs(A4 @ np.linalg.solve(K, -M[3:, j])) for j, ax in enumerate("xyz")}


def identify_gantry(p: GantryParams | None = None, target: Sequence[Sequence[float]] = TABLE2_TEST_HZ,
                    verbose: bool = False, fit_positions: Sequence[int] = (0, 2), maxiter: int = 30,
                    popsize: int = 10, seed: int = 1, coupling_weight: float = 0.0) -> IdentifyResult:
    """Identify the joint parameters of :data:`IDENTIFIED_PARAMETERS` against Table 2 by shape.

    Each Table 2 order is matched by the model mode of its shape (:func:`match_table2`). The
    objective is the sum of squares of ln(f_model / f_table) at the positions ``fit_positions``
    (indices into Table 2's three; default z = 0 and 550 mm, so that z = 275 mm is the check
    the fit does not see), plus 3 ln(f_1 / 0.95 f_table,1) for a model mode below order 1
    (Table 2's order 1 is the first mode), plus a weak prior (1 % per ln-unit), over
    ln(value) (the value for H2, zY, z3c) inside the physical bounds. The assignment by shape
    jumps when two modes exchange their character, so a gradient fit stalls; the search is
    scipy.optimize.differential_evolution (deterministic for ``seed``; the file's values are
    in the first population). 1 min on a quiet machine (4.5 min loaded). With ``coupling_weight`` > 0 the objective also holds
    that weight times ln²(model / paper) of the quasi-static Y -> Z (38 µm), Z -> Y (25 µm) and
    Y -> X (2.8 µm) of :func:`coupling_deflection`: the compromise between Table 2 by shape and
    the coupling magnitudes (docs/gantry.md).
    """
    from scipy.optimize import differential_evolution

    p0 = p or GantryParams()
    names = [n for n, *_ in IDENTIFIED_PARAMETERS]
    lin = np.array([n in _LINEAR_PARAMETERS for n in names])

    def tr(v: FloatArray) -> FloatArray:
        # the search runs in log space for the stiffnesses and ratios, linear for the offsets
        out: FloatArray = np.where(lin, v, np.log(np.where(lin, 1.0, v)))
        return out

    def untr(x: FloatArray) -> FloatArray:
        out: FloatArray = np.where(lin, x, np.exp(np.where(lin, 0.0, x)))
        return out

    prior = tr(np.array([pr for _, pr, _, _ in IDENTIFIED_PARAMETERS]))
    lo = tr(np.array([a for _, _, a, _ in IDENTIFIED_PARAMETERS]))
    hi = tr(np.array([b for _, _, _, b in IDENTIFIED_PARAMETERS]))

    def params_of(x: FloatArray) -> GantryParams:
        return with_values(p0, dict(zip(names, untr(x))))

    def freq_res(x: FloatArray) -> FloatArray:
        pf = params_of(x)
        S = GantryStructure(pf)
        r = []
        for k in fit_positions:
            ms = mode_shapes(pf, TABLE2_POSITIONS[k], structure=S)
            tgt = target[k]
            r += [math.log(ms.f_hz[i] / tgt[o - 1]) for o, i in sorted(match_table2(ms, tgt).items())]
            r.append(3.0 * min(0.0, math.log(ms.f_hz[0] / (0.95 * tgt[0]))))
        return np.array(r)

    def objective(x: FloatArray) -> float:
        try:
            r = freq_res(x)
            c = 0.0
            if coupling_weight > 0.0:
                d = coupling_deflection(params_of(x))
                c = coupling_weight * (math.log(d["y"][2] / 38.0) ** 2 + math.log(d["z"][1] / 25.0) ** 2
                                       + math.log(max(d["y"][0], 1e-3) / 2.8) ** 2)
        except (np.linalg.LinAlgError, ValueError):
            return 10.0
        return float(np.sum(r**2) + c + np.sum((_PRIOR_WEIGHT * (x - prior)) ** 2))

    x_start = np.clip(tr(np.array([_get(p0, n) for n in names])), lo + 1e-9, hi - 1e-9)
    sol = differential_evolution(objective, list(zip(lo, hi)), maxiter=maxiter, popsize=popsize, seed=seed,
                                 polish=False, x0=x_start, tol=1e-6, mutation=(0.5, 1.0), recombination=0.7)
    if verbose:
        print(f"differential evolution: objective {sol.fun:.4g} after {sol.nit} generations ({sol.message})")
    values = dict(zip(names, (float(v) for v in untr(sol.x))))
    pf = with_values(p0, values)
    fitted_z = [TABLE2_POSITIONS[k][2] * 1e3 for k in fit_positions]
    res = tuple({**r, "fitted": r["z_mm"] in fitted_z} for r in table2_residuals(pf, target))
    fit = max(abs(r["residual_pct"]) for r in res if r["fitted"])
    chk = max((abs(r["residual_pct"]) for r in res if not r["fitted"]), default=math.nan)
    if verbose:
        for k, v in values.items():
            print(f"  {k:32s} {v:.6g}")
        for r in res:
            print(f"  z={r['z_mm']:5.0f} mm order {r['order']} ({'fit' if r['fitted'] else 'check'}): mode "
                  f"{r['mode']:2d} {r['model_hz']:7.2f} Hz, table {r['table_hz']:7.2f} Hz, {r['residual_pct']:+6.2f} %"
                  f"  [{r['shape']}]")
    return IdentifyResult(values=values, residuals=res, max_abs_residual_pct=fit, max_abs_check_pct=chk, params=pf)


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
    """Table 2 by shape and the unlisted TCP-visible modes as text."""
    lines = ["Table 2 (Test column) by shape:"]
    for r in res.table2:
        lines.append(f"  z = {r['z_mm']:3.0f} mm  order {r['order']}: mode {r['mode']:2d} {r['model_hz']:7.2f} Hz  "
                     f"table {r['table_hz']:7.2f} Hz  {r['residual_pct']:+7.2f} %  [{r['shape']}]")
    lines.append("TCP-visible modes below 300 Hz that Table 2 does not list (modal compliance x / y / z [um/kN]):")
    for r in res.unlisted:
        lines.append(f"  z = {r['z_mm']:3.0f} mm  mode {r['mode']:2d} {r['f_hz']:7.2f} Hz  "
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


def _main(argv: Sequence[str] | None = None) -> int:
    import argparse

    from feed_axis_sim.sim.gantry_config import GantryConfig
    from feed_axis_sim.params import load_parameter_file
    ap = argparse.ArgumentParser(prog="python -m feed_axis_sim.analysis.gantry_studies",
                                 description="text reports of the gantry studies (seed paper 002)")
    ap.add_argument("study", choices=("coupling", "modes", "identify"))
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
    else:
        identify_gantry(p, verbose=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
