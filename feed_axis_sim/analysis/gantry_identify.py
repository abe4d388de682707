"""Identification of the gantry's joint parameters the paper does not give (seed paper 002).

:func:`identify_gantry` searches one parameter set (:data:`IDENTIFIED_PARAMETERS`, within
physical bounds) against Table 2 by tracked branch (:func:`table2_cost`) and the coupling
magnitudes of Section 5 as quasi-static sensitivities scaled by their dynamic ratios
(:func:`coupling_cost`, :data:`COUPLING_TARGETS`); the full coupling study then confirms a set
(:func:`feed_axis_sim.analysis.gantry_coupling.coupling_criterion`).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from feed_axis_sim.analysis.gantry_coupling import PAPER_COUPLING_UM, _interval_violation
from feed_axis_sim.analysis.gantry_modal import TABLE2_TEST_HZ
from feed_axis_sim.analysis.gantry_table2 import table2_residuals, track_branches
from feed_axis_sim.models.gantry_dynamics import GantryStructure
from feed_axis_sim.models.gantry_params import GantryParams
from feed_axis_sim.typing import FloatArray

__all__ = ["IDENTIFIED_PARAMETERS", "with_values", "get_value", "COUPLING_TARGETS", "IdentifyResult",
           "coupling_deflection", "coupling_estimate", "table2_cost", "coupling_cost", "identify_gantry",
           "format_identify", "format_identify_rows"]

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


def get_value(p: GantryParams, path: str) -> float:
    """The value of the dotted-path field ``path`` of ``p``, e.g. ``"geometry.a2"``."""
    obj: Any = p
    for a in path.split("."):
        obj = getattr(obj, a)
    return float(obj)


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


def coupling_estimate(p: GantryParams, targets: dict[tuple[str, str], tuple[tuple[float, float], float]]
                      | None = None) -> dict[str, float]:
    """The coupling targets' estimate (``targets``, default :data:`COUPLING_TARGETS`): dynamic
    ratio x quasi-static deflection at x0 = 400 mm [µm], keyed 'Y -> Z' etc."""
    d = coupling_deflection(p)
    return {f"{mv.upper()} -> {c.upper()}": ratio * float(d[mv]["xyz".index(c)])
            for (mv, c), (_, ratio) in (targets or COUPLING_TARGETS).items()}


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


def coupling_cost(p: GantryParams, bands: bool = True,
                  targets: dict[tuple[str, str], tuple[tuple[float, float], float]] | None = None
                  ) -> tuple[float, dict[str, float]]:
    """Σ (ln-distance of the estimate outside its band)² over ``targets`` (default
    :data:`COUPLING_TARGETS`; 0 when every estimate is inside), plus that of Y -> Z / Z -> Y below
    1.1 (the paper: 1.52), and the estimates (:func:`coupling_estimate`). ``bands`` False:
    Σ ln²(estimate / paper) against the paper's values (:data:`PAPER_COUPLING_UM`: 38 / 25 / 2.8 µm
    for the default targets; the form the knee of the front was searched with)."""
    tg = targets or COUPLING_TARGETS
    est = coupling_estimate(p, tg)
    if not bands:
        paper = {f"{mv.upper()} -> {c.upper()}": PAPER_COUPLING_UM[mv][c] for mv, c in tg}
        return float(sum(math.log(max(est[k], 1e-3) / v) ** 2 for k, v in paper.items())), est
    c = sum(_interval_violation(max(est[f"{mv.upper()} -> {d.upper()}"], 1e-3), *band) ** 2
            for (mv, d), (band, _) in tg.items())
    c += _interval_violation(est["Y -> Z"] / max(est["Z -> Y"], 1e-3), 1.1, math.inf) ** 2
    return float(c), est


def identify_gantry(p: GantryParams | None = None, target: Sequence[Sequence[float]] = TABLE2_TEST_HZ,
                    verbose: bool = False, maxiter: int = 40, popsize: int = 10, seed: int = 1,
                    coupling_weight: float = 1.0, coupling_bands: bool = False,
                    bounds: Sequence[tuple[str, float, float, float]] | None = None,
                    targets: dict[tuple[str, str], tuple[tuple[float, float], float]] | None = None
                    ) -> IdentifyResult:
    """Identify the parameters of :data:`IDENTIFIED_PARAMETERS` against Table 2 by shape and the
    coupling magnitudes of Section 5 together.

    Objective: :func:`table2_cost` (the 13 entries of Table 2, each order one branch tracked by
    MAC over the three positions, and the order penalties) + ``coupling_weight`` x
    :func:`coupling_cost` (the quasi-static coupling sensitivities scaled by their dynamic
    ratios, ``targets``, default :data:`COUPLING_TARGETS`, against the paper's values, or with
    ``coupling_bands`` outside their bands) + a weak prior (1 % per ln-unit), over ln(value) (the value for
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
            c = coupling_weight * coupling_cost(pf, coupling_bands, targets)[0] if coupling_weight > 0.0 else 0.0
        except (np.linalg.LinAlgError, ValueError):
            return 1e3
        return float(t2 + c + np.sum((_PRIOR_WEIGHT * (x - prior)) ** 2))

    x_start = np.clip(tr(np.array([get_value(p0, n) for n in names])), lo + 1e-9, hi - 1e-9)
    sol = differential_evolution(objective, list(zip(lo, hi)), maxiter=maxiter, popsize=popsize, seed=seed,
                                 polish=False, x0=x_start, tol=1e-6, mutation=(0.5, 1.0), recombination=0.7)
    if verbose:
        print(f"differential evolution: objective {sol.fun:.4g} after {sol.nit} generations ({sol.message})")
    values = dict(zip(names, (float(v) for v in untr(sol.x))))
    pf = with_values(p0, values)
    t2, rows = table2_cost(pf, target)
    cc, est = coupling_cost(pf, coupling_bands, targets)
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
