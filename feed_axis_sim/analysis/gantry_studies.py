"""Studies of the gantry of seed paper 002: modes (Table 2, Figs. 7-9), axis coupling
(Figs. 10-11) and the identification of the joint stiffnesses the paper does not give.

Pure functions returning frozen results; plotting is separate (matplotlib Agg).

* :func:`gantry_modes` -> rows ``{x_mm, y_mm, z_mm, frequencies_hz}`` (+ TCP FRFs).
* :func:`gantry_coupling` -> rows ``{moving, dev_um: {x, y, z}}``: peak-to-peak of the
  structural TCP deviation per direction for the paper's speed profile.
* :func:`identify_gantry` -> fitted values and the residual per Table 2 frequency.

Mode matching for Table 2: the paper's table lists the peaks of the Y-direction TCP
FRF below 300 Hz (order 4 was seen only at z_g = 275 mm, in the test and in the paper's
own simulation), i.e. a subset of the structure's modes. The model's modes below 330 Hz
are assigned to the table's frequencies by a minimum-cost assignment on |ln f/f_table|
(:func:`match_table2`); the identification minimises the relative residuals plus a weak
prior that keeps every fitted value near its design estimate (the fit is otherwise not
unique: 11 parameters, 13 frequencies of partly similar sensitivity).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from scipy.optimize import least_squares, linear_sum_assignment

from feed_axis_sim.control.gantry_profiles import PaperSpeedProfile
from feed_axis_sim.models.gantry import (TABLE2_POSITIONS, TABLE2_TEST_HZ, GantryParams,
                                         modes, simulate_prescribed, tcp_frf)
from feed_axis_sim.models.gantry_dynamics import GantryStructure

__all__ = [
    "IDENTIFIED_PARAMETERS", "ModesRow", "ModesResult", "CouplingRow", "CouplingResult",
    "IdentifyResult", "gantry_modes", "gantry_coupling", "identify_gantry", "match_table2",
    "table2_residuals", "with_values", "plot_modes", "plot_coupling", "PAPER_COUPLING_UM",
    "MODES_POSITIONS_MM", "coupling_proxy", "COUPLING_FIT_PAIRS",
]

#: the fitted parameters (dotted paths into GantryParams), their design prior and bounds
IDENTIFIED_PARAMETERS: tuple[tuple[str, float, float, float], ...] = (
    ("drive_stiffness.k_y", 3.0e8, 5e7, 3e9),
    ("drive_stiffness.k_x", 3.0e8, 1e8, 1e10),
    ("drive_stiffness.k_z", 3.0e8, 1e8, 1e10),
    ("geometry.a2", 0.40, 0.15, 0.9),
    ("geometry.s2", 0.40, 0.15, 0.9),
    ("geometry.a3", 0.30, 0.15, 0.6),
    ("geometry.s3", 0.50, 0.15, 0.9),
    ("geometry.H1", 0.38, 0.10, 0.80),
    ("guides.joint1.preload_ratio", 0.05, 0.02, 0.12),
    ("guides.joint2.preload_ratio", 0.05, 0.02, 0.12),
    ("guides.joint3.preload_ratio", 0.05, 0.02, 0.12),
    ("geometry.H2", 0.38, 0.05, 1.0),
    ("geometry.zY", 0.0, -0.6, 0.6),
    ("geometry.z3c", 0.275, -0.2, 0.8),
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

#: the cross-axis pairs of the coupling objective (X move -> Y is left out: no mechanism, docs)
COUPLING_FIT_PAIRS: tuple[tuple[str, str], ...] = (("x", "z"), ("y", "z"), ("y", "x"), ("z", "y"), ("z", "x"),
                                                   ("xy", "z"), ("xz", "y"))
#: simulated peak-to-peak (gantry_coupling) over the proxy of coupling_proxy, per pair, measured
#: with the load-dependent joints 2 and 3 at the parameters the fit starts from (the proxy is
#: linear at g̈ = 0 and misses the dynamics and the load-dependent stiffness under acceleration,
#: e.g. X -> Z; the ratio is held fixed in the fit). Recipe: docs/gantry.md, "Identification"
_PROXY_CAL: dict[tuple[str, str], float] = {("x", "z"): 12.32, ("y", "z"): 1.29, ("y", "x"): 1.33, ("z", "y"): 0.96,
                                            ("z", "x"): 1.60, ("xy", "z"): 1.25, ("xz", "y"): 1.00}


def coupling_proxy(p: GantryParams, start: tuple[float, float, float] = (0.4, 0.0, 0.0),
                   a_peak: float = 4.5) -> dict[str, np.ndarray]:
    """Quasi-static stand-in for the peak-to-peak TCP deviation of each move [µm] (3,).

    The structural TCP deflection under a unit axis acceleration with the axes held,
    K q = -M_qg e_j, times 2 a_peak (accelerating and braking at the paper's peak
    acceleration 1.5 v / 0.1 s). Two-axis moves superpose. Used by the identification only.
    """
    S = GantryStructure(p)
    g = np.asarray(start, dtype=float)
    M, K, A4 = S.mass(g), S.joint_stiffness(g, np.zeros(3)), S.A(3, g)
    d = {ax: 2e6 * a_peak * (A4 @ np.linalg.solve(K, -M[3:, j])) for j, ax in enumerate("xyz")}
    d["xy"], d["xz"], d["yz"] = d["x"] + d["y"], d["x"] + d["z"], d["y"] + d["z"]
    return d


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


def match_table2(f: np.ndarray, target: Sequence[float], f_max: float = 330.0) -> tuple[list[int], np.ndarray]:
    """Assign model modes (below f_max) to the finite Table 2 frequencies.

    Returns the table orders (0-based) and the matched model mode indices.
    """
    orders = [i for i, t in enumerate(target) if not math.isnan(t)]
    cand = np.where(f < f_max)[0]
    if cand.size < len(orders):
        cand = np.arange(len(orders))
    cost = np.abs(np.log(f[cand][None, :] / np.array([target[i] for i in orders])[:, None]))
    _, col = linear_sum_assignment(cost)
    return orders, cand[col]


def table2_residuals(p: GantryParams, target: Sequence[Sequence[float]] = TABLE2_TEST_HZ
                     ) -> list[dict[str, Any]]:
    """Per Table 2 entry: position, order, model and table frequency, residual [%]."""
    S = GantryStructure(p)
    out = []
    for pos, tgt in zip(TABLE2_POSITIONS, target):
        f, _ = modes(p, pos, structure=S)
        orders, idx = match_table2(f, tgt)
        for o, i in zip(orders, idx):
            out.append({"z_mm": pos[2] * 1e3, "order": o + 1, "mode": int(i) + 1, "model_hz": float(f[i]),
                        "table_hz": float(tgt[o]), "residual_pct": 100.0 * (f[i] / tgt[o] - 1.0)})
    return out


@dataclass(frozen=True)
class IdentifyResult:
    values: dict[str, float]              # fitted parameter values (dotted path -> SI)
    residuals: tuple[dict[str, Any], ...]  # per Table 2 frequency, see table2_residuals
    max_abs_residual_pct: float
    params: GantryParams


def identify_gantry(p: GantryParams | None = None, starts: int = 1, seed: int = 0,
                    target: Sequence[Sequence[float]] = TABLE2_TEST_HZ, verbose: bool = False,
                    coupling_weight: float = 0.4) -> IdentifyResult:
    """Identify the joint parameters of :data:`IDENTIFIED_PARAMETERS` against Table 2.

    scipy.optimize.least_squares (trust-region reflective, bounds) on ln(value) (on the value
    for the lever heights H2, zY, z3c), from the current values and ``starts - 1`` random
    points inside the bounds; the best start by the largest residual wins. Deterministic for
    a given ``seed``. With ``coupling_weight`` > 0 the residuals also hold
    ``coupling_weight * ln(model / paper)`` of the cross-axis deviations of
    :data:`COUPLING_FIT_PAIRS` (from :func:`coupling_proxy`, calibrated to the simulation).
    """
    p0 = p or GantryParams()
    names = [n for n, *_ in IDENTIFIED_PARAMETERS]
    lin = np.array([n in _LINEAR_PARAMETERS for n in names])
    tr = lambda v: np.where(lin, v, np.log(np.where(lin, 1.0, v)))      # noqa: E731
    untr = lambda x: np.where(lin, x, np.exp(np.where(lin, 0.0, x)))    # noqa: E731
    prior = tr(np.array([pr for _, pr, _, _ in IDENTIFIED_PARAMETERS]))
    lo = tr(np.array([a for _, _, a, _ in IDENTIFIED_PARAMETERS]))
    hi = tr(np.array([b for _, _, _, b in IDENTIFIED_PARAMETERS]))

    def params_of(x: np.ndarray) -> GantryParams:
        return with_values(p0, dict(zip(names, untr(x))))

    def freq_res(x: np.ndarray) -> np.ndarray:
        return np.array([r["residual_pct"] / 100.0 for r in table2_residuals(params_of(x), target)])

    def fun(x: np.ndarray) -> np.ndarray:
        r = [freq_res(x), _PRIOR_WEIGHT * (x - prior)]
        if coupling_weight > 0:
            d = coupling_proxy(params_of(x))
            r.append(coupling_weight * np.array([
                math.log(_PROXY_CAL[(mv, c)] * abs(d[mv]["xyz".index(c)]) / PAPER_COUPLING_UM[mv][c])
                for mv, c in COUPLING_FIT_PAIRS]))
        return np.concatenate(r)

    rng = np.random.default_rng(seed)
    x_start = np.clip(tr(np.array([_get(p0, n) for n in names])), lo, hi)
    cands = [x_start] + [lo + (hi - lo) * rng.random(len(names)) for _ in range(max(0, starts - 1))]
    best = None
    for x0 in cands:
        sol = least_squares(fun, x0, bounds=(lo, hi), diff_step=1e-4, max_nfev=400)
        worst = float(np.max(np.abs(freq_res(sol.x))))
        score = worst + 0.5 * float(np.sum((_PRIOR_WEIGHT * (sol.x - prior)) ** 2))
        if verbose:
            print(f"start: max residual {100 * worst:.2f} % ({sol.nfev} evaluations, {sol.message})")
        if best is None or score < best[0]:
            best = (score, sol.x)
    assert best is not None
    values = dict(zip(names, (float(v) for v in untr(best[1]))))
    pf = with_values(p0, values)
    res = tuple(table2_residuals(pf, target))
    worst = max(abs(r["residual_pct"]) for r in res)
    if verbose:
        for k, v in values.items():
            print(f"  {k:32s} {v:.6g}")
        for r in res:
            print(f"  z={r['z_mm']:5.0f} mm order {r['order']}: model {r['model_hz']:7.2f} Hz "
                  f"table {r['table_hz']:7.2f} Hz  {r['residual_pct']:+.2f} %")
    return IdentifyResult(values=values, residuals=res, max_abs_residual_pct=worst, params=pf)


# --- gantry-modes ---------------------------------------------------------------------------

@dataclass(frozen=True)
class ModesRow:
    x_mm: float
    y_mm: float
    z_mm: float
    frequencies_hz: tuple[float, ...]     # the modes below f_max [Hz]


@dataclass(frozen=True)
class ModesResult:
    rows: tuple[ModesRow, ...]
    freqs_hz: np.ndarray                          # FRF frequency grid (n,)
    frf_y: tuple[np.ndarray, ...]                 # |H_yy| [m/N] per row (n,)
    frf_x: tuple[np.ndarray, ...]                 # |H_xx| [m/N] per row (n,)
    table2: tuple[dict[str, Any], ...]            # the Table 2 comparison


def gantry_modes(p: GantryParams | None = None,
                 positions_mm: Sequence[tuple[float, float, float]] = MODES_POSITIONS_MM,
                 f_max: float = 330.0, frf_grid: np.ndarray | None = None) -> ModesResult:
    """Natural frequencies and TCP receptances at tool positions (Table 2, Figs. 7-9)."""
    p = p or GantryParams()
    S = GantryStructure(p)
    grid = np.linspace(20.0, 400.0, 381) if frf_grid is None else np.asarray(frf_grid)
    rows, fy, fx = [], [], []
    for pos in positions_mm:
        g = tuple(v * 1e-3 for v in pos)
        f, _ = modes(p, g, structure=S)
        rows.append(ModesRow(float(pos[0]), float(pos[1]), float(pos[2]), tuple(float(v) for v in f[f < f_max])))
        fy.append(np.abs(tcp_frf(p, g, grid, "y", structure=S)))
        fx.append(np.abs(tcp_frf(p, g, grid, "x", structure=S)))
    return ModesResult(rows=tuple(rows), freqs_hz=grid, frf_y=tuple(fy), frf_x=tuple(fx),
                       table2=tuple(table2_residuals(p)))


# --- gantry-coupling ------------------------------------------------------------------------

@dataclass(frozen=True)
class CouplingRow:
    moving: str                       # "x", "y", "z", "xy", "xz", "yz"
    dev_um: dict[str, float]          # peak-to-peak structural TCP deviation per direction [µm]


@dataclass(frozen=True)
class CouplingResult:
    rows: tuple[CouplingRow, ...]
    start_mm: tuple[float, float, float]
    t: np.ndarray                     # (n,) [s]
    traces_um: dict[str, np.ndarray]  # moving -> (n, 3) structural TCP deviation [µm]


def _motion(moving: str, start: tuple[float, float, float], v: float):
    prof = {ax: PaperSpeedProfile(v=v, start=start["xyz".index(ax)]) for ax in moving}

    def f(t: float):
        pos, vel, acc = list(start), [0.0] * 3, [0.0] * 3
        for ax, pr in prof.items():
            j = "xyz".index(ax)
            pos[j], vel[j], acc[j] = pr.sample(t)
        return np.array(pos), np.array(vel), np.array(acc)
    return f


def gantry_coupling(p: GantryParams | None = None, moves: Sequence[str] = ("x", "y", "z", "xy", "xz", "yz"),
                    start_mm: tuple[float, float, float] = (400.0, 0.0, 0.0), v: float = 0.3,
                    t_end: float = 3.0, h: float = 1e-3) -> CouplingResult:
    """TCP deviation from single- and two-axis moves with the paper's profile (Figs. 10-11).

    The axes follow the profile exactly (prescribed motion, as the paper's simulation);
    the deviation is the structural part A4(g) q, reported as peak-to-peak per direction.
    The default start is x = 400 mm (the paper does not state it; at x = 0 the model is
    mirror-symmetric and the X deviations of Y and Z moves vanish exactly).
    """
    p = p or GantryParams()
    # the guide stiffness of every step from the carriage tables (bilinear, < 0.1 % median error):
    # three Newton carriage solutions per step would double the study's time
    S = GantryStructure(p, tabulated=True)
    start = tuple(v_ * 1e-3 for v_ in start_mm)
    rows, traces = [], {}
    t = None
    for mv in moves:
        r = simulate_prescribed(p, _motion(mv, start, v), t_end, h, structure=S)
        d = r.tcp_structural * 1e6
        traces[mv] = d
        t = r.t
        pp = d.max(axis=0) - d.min(axis=0)
        rows.append(CouplingRow(moving=mv, dev_um={"x": float(pp[0]), "y": float(pp[1]), "z": float(pp[2])}))
    return CouplingResult(rows=tuple(rows), start_mm=tuple(float(s) for s in start_mm),
                          t=t if t is not None else np.zeros(0), traces_um=traces)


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
    """Structural TCP deviation traces per move (Figs. 10-11)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(res.traces_um)
    fig, axs = plt.subplots(n, 1, figsize=(8, 2.0 * n), sharex=True, squeeze=False)
    for ax, (mv, d) in zip(axs[:, 0], res.traces_um.items()):
        for j, c in enumerate("xyz"):
            if c not in mv:
                ax.plot(res.t, d[:, j], lw=0.8, label=f"{c}")
        ax.set_ylabel(f"{mv.upper()} move\n[µm]")
        ax.legend(fontsize=7, loc="upper right")
    axs[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
