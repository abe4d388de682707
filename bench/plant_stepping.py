"""Bench: plant stepping per machine against the fastest scipy solve_ivp at matched accuracy.

The closed-loop batch run of the machine's parameter file is made once; its commands (held
over each control period, as the plant node holds them) are replayed over a window of the
reference cycle to

* the plant's own integrator at the configured plant step (``plant.advance``, one control
  period per call),
* ``solve_ivp`` RK45, LSODA, Radau and BDF on ``plant.derivatives``, restarted each control
  period at the command change (what a plant node built on solve_ivp would do), over a
  ladder of rtol values; per method the loosest rtol whose error is not larger than the
  plant's own is its matched setting, and the fastest method at its setting is the baseline,
* a reference: LSODA (servo: with the analytic Jacobian) at rtol 1e-10.

Error: max over the control samples of |load position - reference| relative to the
reference's travel in the window. Also the floor of one state-size matrix-vector product,
and for the servo axis the cost per row-step of R = 20 rows in one call (the kv sweep's
batch, through the same update) against the one axis's step.

    .venv/bin/python bench/plant_stepping.py [--machine servo_axis|stepper_stage] [--smoke]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from feed_axis_sim.params import load_run_config  # noqa: E402
from feed_axis_sim.sim.machines import build_machine  # noqa: E402
from feed_axis_sim.sim.schedule import run_batch  # noqa: E402

#: machine -> (parameter file, window start [s], window end [s], load-position index in x)
WINDOWS = {"servo_axis": ("servo_axis.yaml", 0.2, 0.7, 5), "stepper_stage": ("stepper_stage.yaml", 0.0, 0.1, 6)}
RTOLS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)


def line(name: str, value: float, unit: str, base: float, base_unit: str = "", note: str = "") -> None:
    ratio = value / base if base else float("nan")
    print(f"{name}: {value:.4g} {unit} (baseline: {base:.4g} {base_unit or unit}, ratio: {ratio:.3g}){note}",
          flush=True)


def replay_solver(plant, x0, U, T, method, rtol, jac=None):
    x, out = x0.copy(), []
    for u in U:
        kw = {"jac": (lambda t, y, u=u: jac(y, u))} if jac is not None and method in ("Radau", "BDF", "LSODA") else {}
        sol = solve_ivp(lambda t, y, u=u: plant.derivatives(y, u), (0.0, T), x, method=method,
                        rtol=rtol, atol=rtol * 1e-3, **kw)
        if not sol.success:
            raise RuntimeError(sol.message)
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def bench_machine(machine_name: str, smoke: bool) -> None:
    cfg_file, t0, t1, ix = WINDOWS[machine_name]
    if smoke:
        t1 = t0 + 0.02
    cfg = load_run_config(ROOT / "config" / cfg_file)
    m = build_machine(cfg.with_overrides(duration=t1))
    run = run_batch(m)
    T = cfg.rates.control_period
    k0, k1 = int(round(t0 / T)), int(round(t1 / T))
    U = [np.asarray(c.voltage, dtype=float) for c in run.records["command"][k0:k1]]
    x0 = run.records["state"][k0].x.copy()
    plant = m.plant_model
    stage = m.plant_stage()
    jac = getattr(plant, "jacobian", None)

    ref = replay_solver(plant, x0, U, T, "LSODA", 1e-10, jac)
    travel = max(np.ptp(ref[:, ix]), 1e-12)

    def own():
        # the plant integrator alone, one control period per call, as the plant node calls it
        x, out = x0.copy(), []
        h, n = stage.h, stage.substeps
        for u in U:
            x = plant.advance(x, u, h, n)[0]
            out.append(x)
        return np.array(out)

    own()                                     # warm the caches (discretisations)
    t_start = time.perf_counter()
    mine = own()
    t_own = time.perf_counter() - t_start
    err_own = np.abs(mine[:, ix] - ref[:, ix]).max() / travel
    sim_s = (k1 - k0) * T

    best = None
    for method in ("RK45", "LSODA", "Radau", "BDF"):
        for rtol in RTOLS:
            t_start = time.perf_counter()
            try:
                got = replay_solver(plant, x0, U, T, method, rtol, jac)
            except RuntimeError:
                continue
            dt = time.perf_counter() - t_start
            err = np.abs(got[:, ix] - ref[:, ix]).max() / travel
            if err <= err_own:
                print(f"  {machine_name} {method:5s} rtol {rtol:.0e}: {sim_s / dt:.3g} sim s/s, error {err:.2e}")
                if best is None or dt < best[0]:
                    best = (dt, method, rtol, err)
                break
            if dt > 30 * max(t_own, 1e-3) * (3 if not smoke else 1):
                break                          # hopelessly slow at tighter tolerance
    n_steps = len(U) * stage.substeps
    n = len(x0)
    A, v = np.random.default_rng(0).random((n, n)), np.ones(n)
    t_start = time.perf_counter()
    for _ in range(20000):
        A @ v
    matvec = (time.perf_counter() - t_start) / 20000
    if best is None:
        print(f"plant_{machine_name}: {sim_s / t_own:.4g} sim s/s (no solve_ivp setting reached the "
              f"plant's error {err_own:.2e})")
    else:
        line(f"plant_{machine_name}", sim_s / t_own, "sim s/s", sim_s / best[0],
             note=f"  [own error {err_own:.2e}; baseline {best[1]} rtol {best[2]:.0e} error {best[3]:.2e}]")
    line(f"plant_{machine_name}_step", t_own / n_steps * 1e6, "us", matvec * 1e6,
         note=f"  [baseline: one {n}x{n} numpy matvec]")
    if machine_name == "servo_axis":
        rows = 20
        X = np.repeat(x0[:, None], rows, axis=1)
        Us = [np.repeat(u[:, None], rows, axis=1) for u in U]

        def own_rows() -> None:
            Xr = X
            for u in Us:
                Xr = plant.advance(Xr, u, stage.h, stage.substeps)[0]

        own_rows()
        t_start = time.perf_counter()
        own_rows()
        t_rows = time.perf_counter() - t_start
        line(f"plant_{machine_name}_row_step_R{rows}", t_rows / (n_steps * rows) * 1e6, "us",
             t_own / n_steps * 1e6, note=f"  [{rows} rows per call; baseline: the one axis's step, R = 1]")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--machine", choices=sorted(WINDOWS), action="append")
    ap.add_argument("--smoke", action="store_true", help="a short window: checks the script works")
    a = ap.parse_args()
    for name in a.machine or sorted(WINDOWS):
        bench_machine(name, a.smoke)


if __name__ == "__main__":
    main()
