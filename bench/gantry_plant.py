"""Bench: gantry plant step (seed paper 002) against scipy's solve_ivp at matched accuracy.

Reference cycle: the paper's two-axis X-Z move (Section 5: 18 m/min, cubic velocity steps
0.5-0.6 s up, 0.9-1.0 s down) from x = 400 mm, z = 0, closed by the project's cascade
P/PI controllers at 1 kHz. The voltages of that closed-loop run are recorded once and then
replayed, held over each 1 ms period, to every integrator:

* the plant's own step (``GantryPlant.step``, h = 1 ms and 0.5 ms);
* solve_ivp RK45 / LSODA / Radau / BDF on ``GantryPlant.derivatives`` (restarted every
  1 ms at the voltage change, as a lockstep plant node would call it), over a ladder of
  rtol values; for each method the loosest rtol whose error is not larger than the plant's
  is the "matched accuracy" setting;
* the reference: DOP853, rtol 1e-10, atol 1e-13.

Error = max over the 1 ms samples of |TCP structural deviation - reference| divided by the
reference's max |TCP structural deviation| (the deviation the paper plots), plus the axis
position error. Run: ``.venv/bin/python bench/gantry_plant.py [--t0 0.45 --t1 0.75]``.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

# small matrices: OpenBLAS threads only add overhead (and noise) on 45x45 products
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from feed_axis_sim.control.cascade import CascadeController  # noqa: E402
from feed_axis_sim.control.gantry_profiles import PaperSpeedProfile  # noqa: E402
from feed_axis_sim.sim.gantry_config import GantryConfig  # noqa: E402
from feed_axis_sim.models.gantry_plant import GantryPlant  # noqa: E402
from feed_axis_sim.params import load_parameter_file  # noqa: E402

T_CTRL = 1e-3


def reference_cycle(t0: float, t1: float, start=(0.4, 0.0, 0.0), moving="xz"):
    """Closed-loop run of the paper's profile; returns plant, x(t0), voltages (n, 3)."""
    cfg = GantryConfig.from_mapping(load_parameter_file(ROOT / "config" / "gantry.yaml"))
    p = dataclasses.replace(cfg.plant, x_initial=start[0], y_initial=start[1], z_initial=start[2])
    plant = GantryPlant(p, cfg.drives)
    prof = {j: PaperSpeedProfile(start=start[j]) for j in range(3) if "xyz"[j] in moving}
    ctrl = [CascadeController(cfg.drives.axis(j).controller, cfg.drives.axis(j).h, T_CTRL,
                              R=cfg.drives.axis(j).R, k_e=cfg.drives.axis(j).k_e,
                              i_max=cfg.drives.axis(j).i_max) for j in range(3)]
    x = plant.initial_state()
    n0, n1 = int(round(t0 / T_CTRL)), int(round(t1 / T_CTRL))
    x_start, U = None, []
    for k in range(n1):
        t = k * T_CTRL
        u = np.empty(3)
        for j in range(3):
            ref, vel = (prof[j].sample(t)[0:2] if j in prof else (start[j], 0.0))
            u[j] = ctrl[j].update(ref, vel, float(x[j]), float(x[21 + j] / plant.h_s[j])).voltage
        if k == n0:
            x_start = x.copy()
        if k >= n0:
            U.append(u)
        x = plant.step(x, u, T_CTRL)
    return plant, x_start, np.array(U)


def tcp_struct(plant, X):
    return np.array([plant.S.A(3, x[0:3]) @ x[3:21] for x in X])


def run_plant(plant, x0, U, h):
    sub = int(round(T_CTRL / h))
    X = [x0]
    x = x0.copy()
    t = time.perf_counter()
    for u in U:
        for _ in range(sub):
            x = plant.step(x, u, h)
        X.append(x)
    wall = time.perf_counter() - t
    return np.array(X), wall


def run_ivp(plant, x0, U, method, rtol, atol_scale=1e-3):
    # absolute tolerance per state: atol_scale * rtol * a typical magnitude (0.1 m, 10 µm, ...)
    typ = np.concatenate([np.full(3, 0.1), np.full(18, 1e-5), np.full(3, 0.3), np.full(18, 1e-3), np.full(3, 10.0)])
    atol = atol_scale * rtol * typ if method != "DOP853" else 1e-13
    X = [x0]
    x = x0.copy()
    t = time.perf_counter()
    for u in U:
        sol = solve_ivp(lambda _t, y: plant.derivatives(y, u), (0.0, T_CTRL), x, method=method,
                        rtol=rtol, atol=atol)
        x = sol.y[:, -1]
        X.append(x)
    wall = time.perf_counter() - t
    return np.array(X), wall


def errors(plant, X, ref_tcp, ref_g):
    tcp = tcp_struct(plant, X)
    e_rel = float(np.max(np.abs(tcp - ref_tcp)) / np.max(np.abs(ref_tcp)))
    e_g = float(np.max(np.abs(X[:, 0:3] - ref_g)))
    return e_rel, e_g


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--t0", type=float, default=0.45)
    ap.add_argument("--t1", type=float, default=1.05)
    ap.add_argument("--methods", default="RK45,LSODA,Radau,BDF")
    ap.add_argument("--plant-only", action="store_true", help="skip the solve_ivp ladder")
    args = ap.parse_args()
    plant, x0, U = reference_cycle(args.t0, args.t1)
    n = len(U)
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    print(f"reference cycle: X-Z move, t = {args.t0}-{args.t1} s, {n} control periods of 1 ms")
    t = time.perf_counter()
    Xr, _ = run_ivp(plant, x0, U, "DOP853", 1e-10)
    print(f"reference DOP853 rtol 1e-10: {time.perf_counter() - t:.1f} s, "
          f"max |TCP structural| {1e6 * np.max(np.abs(tcp_struct(plant, Xr))):.2f} um")
    ref_tcp, ref_g = tcp_struct(plant, Xr), Xr[:, 0:3]
    res = {}
    for h in (1e-3, 5e-4):
        wall_cold = wall_warm = float("inf")
        for _ in range(3):                                  # best of 3 (shared machine)
            fresh = GantryPlant(plant.p, plant.drives)      # cold cache: bins are built inside
            X, w = run_plant(fresh, x0, U, h)
            wall_cold = min(wall_cold, w)
            _, w = run_plant(fresh, x0, U, h)               # warm cache (repeated cycle)
            wall_warm = min(wall_warm, w)
        e, eg = errors(fresh, X, ref_tcp, ref_g)
        res[h] = (wall_cold, e)
        print(f"plant h = {1e3 * h:.2f} ms: {1e6 * wall_cold / n:.0f} us per 1 ms period cold cache "
              f"({1e6 * wall_cold / (n * round(T_CTRL / h)):.0f} us/step, {fresh.bin_table(h).count} bins), "
              f"{1e6 * wall_warm / n:.0f} us warm; TCP error {e:.2e} rel, axis error {1e9 * eg:.2f} nm")
    wall_p, e_p = res[1e-3]
    if args.plant_only:
        return
    best = None
    for m in args.methods.split(","):
        for atol_scale in (1.0, 1e-1, 1e-2, 1e-3):
            for rtol in (1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5):
                try:
                    X, wall = run_ivp(plant, x0, U, m, rtol, atol_scale)
                except Exception as exc:   # noqa: BLE001  (a failing setting is reported, not fatal)
                    print(f"  {m} rtol {rtol:g} atol x{atol_scale:g}: failed ({exc})")
                    continue
                e, eg = errors(plant, X, ref_tcp, ref_g)
                print(f"  {m:5s} rtol {rtol:7.0e} atol x{atol_scale:<6g}: {1e6 * wall / n:8.0f} us per 1 ms, "
                      f"TCP error {e:.2e}")
                if e <= e_p:
                    if best is None or wall < best[0]:
                        best = (wall, m, rtol, e)
                    break
                if best is not None and wall > 3 * best[0]:
                    break
    if best is None:
        print("no solve_ivp setting reached the plant's accuracy")
        return
    wall_b, m, rtol, e = best
    print(f"gantry_plant_step: {1e6 * wall_p / n:.0f} us/step (h = 1 ms, TCP error {e_p:.2e}) "
          f"(baseline solve_ivp best-of RK45/LSODA/Radau/BDF at matched accuracy: "
          f"{1e6 * wall_b / n:.0f} us ({m}, rtol {rtol:g}, error {e:.2e}), ratio {wall_b / wall_p:.1f})")


if __name__ == "__main__":
    main()
