"""Design of the gantry's three feed drives (seed paper 002) from the discrete closed-loop eigenvalues.

The plant is the project's ``GantryPlant`` (18 joint DOFs + 3 axis DOFs + 3 armature
currents, 45 states) linearised at a configuration bin: ``GantryPlant.linear_part`` gives
the continuous A, B of the model frozen at the bin centre (M, K, joint damping, the
rigid-screw drives and their armature circuits), discretised exactly for the zero-order
hold of the 1 kHz controller (``phi_functions``: Φ = e^{AT}, Γ = T φ1(AT) B). The three
cascade controllers (``control/cascade.py``: P position loop with kv and velocity
feed-forward, PI velocity loop with voltage output, forward-Euler integrator) close it
without delay, as the batch/lockstep schedule does (state k -> command k held over
[k, k+1]). Closed loop: 45 + 3 integrator states, per axis j::

    V_j   = k_p (kv (r_j - g_j) + v_j) / h_j - k_p ġ_j / h_j + k_i I_j
    I_j+  = I_j + T ((kv (r_j - g_j) + v_j) / h_j - ġ_j / h_j)

What the script does:

1. catalogue check of the drive data in the parameter file (motor + screw per axis; the Y
   axis is two motors on two screws, modelled as one equivalent drive: two armatures on
   the same voltage, i.e. R/2, L/2, k_e, k_T per total ampere, 2 J, 2 i_max);
2. for each axis, a grid over (k_p, k_i) with the other axes at their file gains: keep
   the acceptable pairs (below) and among those the pair with the smallest linear
   following error on the paper's motion;
3. the margins and the linear (small-signal) following error, torque, speed and voltage
   of the file's gains on the paper's motion (4.5 m/s² peak, 18 m/min).

Verdict (:func:`acceptable`): the closed loop, at the design bin and at every check bin,

* rings no longer than the structure itself: every eigenvalue |z| <= radius_max, the
  largest |z| = exp(-ζ_k ω_k T) of the structure's own modes with the axes held;
* is no less damped than the structure itself: every mode's ζ >= zeta_floor, the
  structure's least modal damping ratio with the axes held;
* stays stable (|z| < 1) with both velocity gains doubled (gain margin 2) and over kv
  625-6025 1/min (Table 1 of the servo paper).

radius_max and zeta_floor come from the parameter file's joint damping (``plant.damping``,
eq. 5, :func:`~feed_axis_sim.analysis.gantry_modal.modal_damping` at the bins' positions),
so the bounds follow the model: the paper's "some seconds" of ringing gives ζ = 0.003
(docs/gantry.md) and a structure whose slowest mode sits at |z| ≈ 0.999 at 1 kHz. The
drives are there to move the axes, not to damp the structure; they must not make it worse.

The small-signal prediction ignores the bins' variation and the current-limit window; the
batch command (``feed-axis-sim simulate config/gantry.yaml --set setpoint.moving=xyz
--json``) is the check on the full model.

Run: ``.venv/bin/python bench/gantry_drive_design.py [--config config/gantry.yaml] [--design] [--json]``
(``--design`` adds the grid search, 16 x 18 (k_p, k_i) pairs per axis).
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from feed_axis_sim.analysis.gantry_modal import modal_damping  # noqa: E402
from feed_axis_sim.control.gantry_profiles import PaperSpeedProfile  # noqa: E402
from feed_axis_sim.models.gantry_dynamics import GantryStructure  # noqa: E402
from feed_axis_sim.sim.gantry_config import GantryConfig  # noqa: E402
from feed_axis_sim.models.gantry_params import GantryParams  # noqa: E402
from feed_axis_sim.sim.gantry_config import GantryDriveSection as GantryDrives  # noqa: E402
from feed_axis_sim.models.gantry_plant import GantryPlant, phi_functions  # noqa: E402
from feed_axis_sim.params import KV_PER_MIN_TO_PER_S, load_parameter_file  # noqa: E402

T_CTRL = 1e-3                 # [s] control period (rates.control_hz = 1000)
START = (0.4, 0.0, 0.0)       # [m] the paper's motion starts here (setpoint.start)
#: design bin: X at the motion's start, Z at mid-stroke of Table 2 (0.275 m), no acceleration
DESIGN_POSITION = (0.4, 0.275)
#: check bins (x2g, z3g, accelerations): the ends of the paper's motion and Table 2's z range,
#: with the guide loads of the peak accelerations
CHECK_BINS = (
    ((0.0, 0.0), (0.0, 0.0, 0.0)), ((0.4, 0.0), (0.0, 0.0, 0.0)), ((0.52, 0.12), (0.0, 0.0, 0.0)),
    ((0.4, 0.55), (0.0, 0.0, 0.0)), ((0.4, 0.0), (4.5, 4.5, 4.5)), ((0.52, 0.12), (-4.5, -4.5, -4.5)),
)
KV_RANGE = (625.0, 6025.0)    # [1/min] Table 1 range of the servo paper: stable over all of it
GAIN_MARGIN = 2.0             # stable with k_p and k_i both multiplied by this
FE_DESIGN = 25e-6             # [m] small-signal following error the design asks for (target 100 um)


# --- catalogue data ----------------------------------------------------------------------------
#: Motor catalogue limits (per motor). Printed-armature DC servo motor B23MACH, the catalogue
#: data the servo axis uses (config/servo_axis.yaml, docs/servo_axis.md): rated 7.0 N m at
#: 3000 rpm, 2.2 kW, k_E 53 V/1000 rpm, k_T 50.6 N cm/A, R_t 0.9 ohm, L_a < 250 uH,
#: J_m 23000 g cm^2, peak 50 N m / 100 A; maximum speed 5000 rpm (servo axis limits).
MOTOR_LIMITS = {"T_peak": 50.0, "i_peak": 100.0, "T_rated": 7.0, "n_rated_rpm": 3000.0,
                "n_max_rpm": 5000.0}
#: motors per axis drive (the Y drive is the two gantry-side motors as one equivalent drive)
MOTORS = {"x": 1, "y": 2, "z": 1}
#: PWM amplifier bus (the servo axis' 220 V): V_max of the controllers must not exceed it
V_BUS = 220.0
#: axis loads [kg]: what each drive accelerates (Table 1): X ram + headstock + tool,
#: Y beam + ram + headstock + tool, Z headstock + tool
AXIS_MASS = {"x": 240.0 + 638.0 + 8.0, "y": 1454.0 + 240.0 + 638.0 + 8.0, "z": 638.0 + 8.0}
A_PEAK = 4.5                  # [m/s²] the paper's motion: 1.5 v / 0.1 s
V_FEED = 0.3                  # [m/s] 18 m/min
SCREW_EFFICIENCY = 0.9        # ball screw, forward efficiency (catalogue class 0.9)


def load_config(path: str | Path = ROOT / "config" / "gantry.yaml") -> GantryConfig:
    """The gantry's plant and drives sections of a parameter file."""
    m = load_parameter_file(path)
    return GantryConfig.from_mapping({k: m[k] for k in ("plant", "drives") if k in m})


def make_plant(cfg: GantryConfig, drives: GantryDrives | None = None) -> GantryPlant:
    """The plant of ``cfg`` (or with other ``drives``) at the paper's start position."""
    p = dataclasses.replace(cfg.plant, x_initial=START[0], y_initial=START[1], z_initial=START[2])
    return GantryPlant(p, drives or cfg.drives)


# --- linear model --------------------------------------------------------------------------------

def discrete_plant(plant: GantryPlant, position: tuple[float, float] = DESIGN_POSITION,
                   accel: tuple[float, float, float] = (0.0, 0.0, 0.0),
                   T: float = T_CTRL) -> tuple[np.ndarray, np.ndarray]:
    """Φ (45, 45), Γ (45, 3): the plant frozen at the bin of (x2g, z3g, g̈), zero-order hold T."""
    x = np.zeros(45)
    x[0], x[2] = position
    x[42:45] = np.asarray(accel, dtype=float) / plant._a_gain     # currents that give these g̈ estimates
    A, B, _ = plant.linear_part(plant._node(x))
    P0, P1, _ = phi_functions(A * T)
    return P0, T * P1 @ B


def gain_arrays(drives: GantryDrives, override: dict[str, dict[str, float]] | None = None) -> dict[str, np.ndarray]:
    """kv [1/s], k_p, k_i, h per axis (3,) from the drives, with {axis: {name: value}} overrides."""
    out = {k: np.zeros(3) for k in ("kv", "k_p", "k_i", "h")}
    for j, a in enumerate("xyz"):
        d = drives.axis(j)
        g = {"kv_per_min": d.controller.kv_per_min, "k_p": d.controller.k_p, "k_i": d.controller.k_i}
        g.update((override or {}).get(a, {}))
        out["kv"][j] = g["kv_per_min"] * KV_PER_MIN_TO_PER_S
        out["k_p"][j], out["k_i"][j], out["h"][j] = g["k_p"], g["k_i"], d.h
    return out


def closed_loop(Phi: np.ndarray, Gam: np.ndarray, g: dict[str, np.ndarray], T: float = T_CTRL
                ) -> tuple[np.ndarray, np.ndarray]:
    """Closed-loop F (48, 48) and reference input G (48, 6) for [r (3); v (3)]."""
    n = Phi.shape[0]
    kv, kp, ki, h = g["kv"], g["k_p"], g["k_i"], g["h"]
    C = np.zeros((3, n))                 # omega_ref - omega with r = v = 0:  -(kv g + ġ)/h
    C[:, 0:3] = -np.diag(kv / h)
    C[:, 21:24] = -np.diag(1.0 / h)
    Cr = np.hstack([np.diag(kv / h), np.diag(1.0 / h)])   # (3, 6)
    F = np.zeros((n + 3, n + 3))
    F[:n, :n] = Phi + Gam @ (kp[:, None] * C)
    F[:n, n:] = Gam * ki[None, :]
    F[n:, :n] = T * C
    F[n:, n:] = np.eye(3)
    G = np.zeros((n + 3, 6))
    G[:n] = Gam @ (kp[:, None] * Cr)
    G[n:] = T * Cr
    return F, G


def eig_summary(F: np.ndarray, T: float = T_CTRL) -> dict[str, Any]:
    """Spectral radius and least damping ratio of the discrete F, and the eigenvalues z, s = ln z / T."""
    z = np.linalg.eigvals(F)
    r = np.abs(z)
    s = np.log(z.astype(complex)) / T
    zeta = -s.real / np.maximum(np.abs(s), 1e-12)
    return {"radius": float(r.max()), "zeta_min": float(zeta.min()), "eig": z, "zeta": zeta, "s": s}


# --- small-signal run of the paper's motion -------------------------------------------------------

def paper_reference(moving: str = "xyz", n: int = 2500, start: tuple[float, float, float] = START) -> np.ndarray:
    """[r (3), v (3)] per tick (n, 6) of the paper's motion (Section 5)."""
    ref = np.zeros((n, 6))
    ref[:, 0:3] = start
    for j, a in enumerate("xyz"):
        if a in moving:
            prof = PaperSpeedProfile(v=V_FEED, start=start[j])
            for k in range(n):
                ref[k, j], ref[k, 3 + j], _ = prof.sample(k * T_CTRL)
    return ref


def linear_run(plant: GantryPlant, g: dict[str, np.ndarray], ref: np.ndarray,
               position: tuple[float, float] = DESIGN_POSITION,
               T: float = T_CTRL) -> dict[str, np.ndarray]:
    """Deviation-from-start small-signal run: following error (n, 3), current, voltage, speed."""
    Phi, Gam = discrete_plant(plant, position)
    F, G = closed_loop(Phi, Gam, g, T)
    n = len(ref)
    dref = ref.copy()
    dref[:, 0:3] -= ref[0, 0:3]
    z = np.zeros(F.shape[0])
    fe, cur, volt, vel = (np.zeros((n, 3)) for _ in range(4))
    kv, kp, ki, h = g["kv"], g["k_p"], g["k_i"], g["h"]
    for k in range(n):
        r, v = dref[k, 0:3], dref[k, 3:6]
        e = (kv * (r - z[0:3]) + v) / h - z[21:24] / h
        fe[k] = r - z[0:3]
        cur[k] = z[42:45]
        vel[k] = z[21:24]
        volt[k] = kp * e + ki * z[45:48]
        z = F @ z + G @ dref[k]
    return {"fe": fe, "i": cur, "V": volt, "v": vel}


# --- catalogue check -------------------------------------------------------------------------------

def catalogue_check(drives: GantryDrives, run: dict[str, np.ndarray] | None = None) -> dict[str, dict[str, Any]]:
    """Per axis: the torque per motor [N m] (quasi-static sizing and, with ``run``, the linear
    run's peak and RMS), speed [rpm], voltage against the catalogue, and the margins."""
    out = {}
    for j, a in enumerate("xyz"):
        d = drives.axis(j)
        nm = MOTORS[a]
        J_per_motor = (d.J_motor + d.J_screw) / nm
        m_side = AXIS_MASS[a] / nm
        alpha = A_PEAK / d.h
        T_inertia = J_per_motor * alpha
        T_load = (m_side * A_PEAK + d.c_v / nm * V_FEED) * d.h / SCREW_EFFICIENCY
        T_size = T_inertia + T_load
        n_rpm = V_FEED / d.h * 60.0 / (2.0 * math.pi)
        emf = d.k_e * V_FEED / d.h
        i_size = T_size / d.k_T                            # per motor (k_T per motor ampere)
        V_size = emf + (d.R * nm) * i_size                 # one motor's armature at its current
        row = {"motors": nm, "T_inertia_Nm": T_inertia, "T_load_Nm": T_load, "T_peak_sizing_Nm": T_size,
               "speed_rpm": n_rpm, "emf_V": emf, "V_sizing_V": V_size,
               "torque_margin": MOTOR_LIMITS["T_peak"] / T_size,
               "speed_margin": MOTOR_LIMITS["n_max_rpm"] / n_rpm,
               "voltage_margin": min(V_BUS, d.controller.V_max) / V_size,
               "i_max_per_motor_A": d.i_max / nm, "i_max_ok": d.i_max / nm <= MOTOR_LIMITS["i_peak"] + 1e-9}
        if run is not None:
            T_motor = d.k_T * run["i"][:, j] / nm
            row.update({"T_peak_run_Nm": float(np.abs(T_motor).max()),
                        "T_rms_run_Nm": float(np.sqrt(np.mean(T_motor**2))),
                        "V_peak_run_V": float(np.abs(run["V"][:, j]).max()),
                        "i_peak_run_A": float(np.abs(run["i"][:, j]).max() / nm)})
            row["torque_margin_run"] = MOTOR_LIMITS["T_peak"] / max(row["T_peak_run_Nm"], 1e-9)
            row["rms_over_rated"] = row["T_rms_run_Nm"] / MOTOR_LIMITS["T_rated"]
        out[a] = row
    return out


# --- margins and design ----------------------------------------------------------------------------

Bins = tuple[tuple[tuple[float, float], tuple[float, float, float]], ...]
ALL_BINS: Bins = ((DESIGN_POSITION, (0.0, 0.0, 0.0)),) + CHECK_BINS


@functools.lru_cache(maxsize=8)
def structure_bounds(p: GantryParams, bins: Bins = ALL_BINS, T: float = T_CTRL) -> dict[str, float]:
    """The structure's own decay with the axes held, the verdict's bounds (joint damping of p, eq. 5).

    ``zeta_floor``: the least modal damping ratio over the bins' positions (x2g, 0, z3g);
    ``radius_max``: the largest |z| = exp(Re(s_k) T) of those modes, i.e. the slowest decay of
    the structure per control period T [s].
    """
    S = GantryStructure(p)
    zeta, radius = 1.0, 0.0
    for x2g, z3g in sorted({pos for pos, _ in bins}):
        f_hz, zk = modal_damping(p, (x2g, 0.0, z3g), structure=S)
        zeta = min(zeta, float(zk.min()))
        radius = max(radius, float(np.exp(-zk * 2.0 * math.pi * f_hz * T).max()))
    return {"zeta_floor": zeta, "radius_max": radius}


def margins(plant: GantryPlant, override: dict[str, dict[str, float]] | None = None,
            bins: Bins | None = None) -> dict[str, float]:
    """Worst case over the design and check bins: radius, zeta_min, and the worst radius with
    doubled velocity gains and over the kv range; with the structure's bounds
    (:func:`structure_bounds`) that :func:`acceptable` holds them to."""
    bins = bins if bins is not None else ALL_BINS
    g = gain_arrays(plant.drives, override)
    res = {"radius": 0.0, "zeta_min": 1.0, "radius_gain_x2": 0.0, "radius_kv_range": 0.0,
           **structure_bounds(plant.p, bins)}
    for pos, acc in bins:
        Phi, Gam = discrete_plant(plant, pos, acc)
        F, _ = closed_loop(Phi, Gam, g)
        e = eig_summary(F)
        res["radius"] = max(res["radius"], e["radius"])
        res["zeta_min"] = min(res["zeta_min"], e["zeta_min"])
        g2 = dict(g, k_p=g["k_p"] * GAIN_MARGIN, k_i=g["k_i"] * GAIN_MARGIN)
        res["radius_gain_x2"] = max(res["radius_gain_x2"], eig_summary(closed_loop(Phi, Gam, g2)[0])["radius"])
        for kv in KV_RANGE:
            gk = dict(g, kv=np.full(3, kv * KV_PER_MIN_TO_PER_S))
            res["radius_kv_range"] = max(res["radius_kv_range"], eig_summary(closed_loop(Phi, Gam, gk)[0])["radius"])
    return res


def acceptable(m: dict[str, float]) -> bool:
    """The verdict on :func:`margins`: no mode rings longer or is less damped than the
    structure's own (``radius_max``, ``zeta_floor``), stable with doubled gains and over the kv range."""
    return (m["radius"] <= m["radius_max"] and m["zeta_min"] >= m["zeta_floor"]
            and m["radius_gain_x2"] < 1.0 and m["radius_kv_range"] < 1.0)


def design_axis(plant: GantryPlant, axis: str, kp_grid: np.ndarray, ki_grid: np.ndarray, ref: np.ndarray,
                override: dict[str, dict[str, float]] | None = None,
                fe_design: float | None = None) -> tuple[dict[str, Any], list[tuple[float, float, float, float]]]:
    """Grid search for one axis (the others at ``override`` / file gains).

    Every (k_p, k_i) is screened at the design bin (the structure's radius and damping bounds); the survivors
    get the small-signal following error on ``ref``. Among the pairs that pass all margins
    (:func:`acceptable`, all bins, doubled gains, kv range) and reach ``fe_design`` (default
    FE_DESIGN), the most robust one is taken: the smallest spectral radius with both
    velocity gains doubled. If none reaches ``fe_design``, the smallest error wins.
    """
    fe_design = FE_DESIGN if fe_design is None else fe_design
    j = "xyz".index(axis)
    base = {k: dict(v) for k, v in (override or {}).items()}
    Phi, Gam = discrete_plant(plant, DESIGN_POSITION)
    bound = structure_bounds(plant.p)
    rows, cands = [], []
    for kp in kp_grid:
        for ki in ki_grid:
            ov = {**base, axis: {**base.get(axis, {}), "k_p": float(kp), "k_i": float(ki)}}
            g = gain_arrays(plant.drives, ov)
            e = eig_summary(closed_loop(Phi, Gam, g)[0])
            if e["radius"] > bound["radius_max"] or e["zeta_min"] < bound["zeta_floor"]:
                rows.append((kp, ki, e["radius"], math.nan))
                continue
            fe = float(np.abs(linear_run(plant, g, ref)["fe"][:, j]).max())
            rows.append((kp, ki, e["radius"], fe))
            cands.append((fe, ov))
    reach = sorted([c for c in cands if c[0] <= fe_design], key=lambda c: c[0])
    best = None
    for fe, ov in reach:
        m = margins(plant, ov)
        if acceptable(m) and (best is None or m["radius_gain_x2"] < best[2]["radius_gain_x2"]):
            best = (fe, ov, m)
    if best is None:
        for fe, ov in sorted(cands, key=lambda c: c[0]):
            m = margins(plant, ov)
            if acceptable(m):
                best = (fe, ov, m)
                break
    return ({} if best is None else {"fe": best[0], "gains": best[1][axis], "margins": best[2]}), rows


def report(cfg: GantryConfig, plant: GantryPlant) -> dict[str, Any]:
    """Margins, verdict, small-signal following error, catalogue check and gains of the file's drives."""
    g = gain_arrays(cfg.drives)
    ref = paper_reference("xyz")
    run = linear_run(plant, g, ref)
    m = margins(plant)
    cat = catalogue_check(cfg.drives, run)
    return {"margins": m, "acceptable": acceptable(m),
            "linear_fe_peak_m": np.abs(run["fe"]).max(axis=0).tolist(),
            "catalogue": cat,
            "gains": {a: {"kv_per_min": cfg.drives.axis(j).controller.kv_per_min,
                          "k_p": cfg.drives.axis(j).controller.k_p, "k_i": cfg.drives.axis(j).controller.k_i}
                      for j, a in enumerate("xyz")}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "config" / "gantry.yaml"))
    ap.add_argument("--design", action="store_true", help="grid search of k_p, k_i per axis")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    cfg = load_config(a.config)
    plant = make_plant(cfg)
    out = report(cfg, plant)
    if a.design:
        ref = paper_reference("xyz")
        kp_grid = np.geomspace(1.0, 32.0, 16)
        ki_grid = np.geomspace(200.0, 1.0e4, 18)
        ov, des = {}, {}
        for axis in "xyz":
            best, _ = design_axis(plant, axis, kp_grid, ki_grid, ref, ov)
            des[axis] = best
            if best:
                ov[axis] = best["gains"]
        out["design"] = des
    if a.json:
        print(json.dumps(out, indent=1, default=float))
        return 0
    m = out["margins"]
    print(f"gantry drives ({a.config}), closed loop at 1 kHz, {len(CHECK_BINS) + 1} bins:")
    print(f"  structure alone (axes held, plant.damping zeta {cfg.plant.damping.zeta:g} at "
          f"{cfg.plant.damping.f_ref:g} Hz): least damped mode zeta {m['zeta_floor']:.4f}, "
          f"slowest decay |z| {m['radius_max']:.5f} per {T_CTRL * 1e3:g} ms")
    print("  verdict: closed-loop |z| <= the structure's slowest, zeta >= the structure's least, "
          f"stable with k_p, k_i x{GAIN_MARGIN:g} and over kv {KV_RANGE[0]:g}-{KV_RANGE[1]:g} 1/min")
    print(f"  spectral radius {m['radius']:.5f} (<= {m['radius_max']:.5f}); "
          f"least damped mode zeta {m['zeta_min']:.4f} (>= {m['zeta_floor']:.4f})")
    print(f"  k_p, k_i x{GAIN_MARGIN:g}: radius {m['radius_gain_x2']:.5f}; kv {KV_RANGE[0]:g}-{KV_RANGE[1]:g} 1/min: "
          f"radius {m['radius_kv_range']:.5f}  -> {'acceptable' if out['acceptable'] else 'NOT acceptable'}")
    for j, ax in enumerate("xyz"):
        gx, c = out["gains"][ax], out["catalogue"][ax]
        print(f"  {ax}: kv {gx['kv_per_min']:g} 1/min, k_p {gx['k_p']:g} V s/rad, k_i {gx['k_i']:g} V/rad | "
              f"small-signal fe peak {out['linear_fe_peak_m'][j] * 1e6:.1f} um")
        print(f"     per motor ({c['motors']}x): sizing {c['T_peak_sizing_Nm']:.1f} N m (inertia {c['T_inertia_Nm']:.1f} + "
              f"load {c['T_load_Nm']:.1f}), run peak {c['T_peak_run_Nm']:.1f} / rms {c['T_rms_run_Nm']:.2f} N m "
              f"(peak {MOTOR_LIMITS['T_peak']:g}: margin {c['torque_margin']:.2f}x; rms/rated {c['rms_over_rated']:.2f}); "
              f"{c['speed_rpm']:.0f} rpm (max {MOTOR_LIMITS['n_max_rpm']:g}: {c['speed_margin']:.2f}x); "
              f"voltage {c['V_sizing_V']:.0f} V sizing, {c['V_peak_run_V']:.0f} V run (bus {V_BUS:g}: {c['voltage_margin']:.2f}x)")
    if a.design:
        for ax, d in out["design"].items():
            if d:
                print(f"  design {ax}: k_p {d['gains']['k_p']:.3g}, k_i {d['gains']['k_i']:.4g} -> small-signal fe "
                      f"{d['fe'] * 1e6:.1f} um, radius {d['margins']['radius']:.5f}, zeta_min {d['margins']['zeta_min']:.4f}")
            else:
                print(f"  design {ax}: no acceptable pair on the grid")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
