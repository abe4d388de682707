"""Accuracy of the servo axis integrator (ETD2RK, BallScrewAxis.advance) against solve_ivp.

    .venv/bin/python bench/servo_accuracy.py [--json]

Prints, for the 6-DOF ball-screw model of config/servo_axis.yaml (nut at mid-stroke):

* the error after 30 ms of accelerate / coast / brake from standstill (armature voltage
  +60 V, 0 V, -60 V for 10 ms each, held as the drive holds it) at the shipped step
  h = 0.1 ms, against solve_ivp LSODA (rtol 1e-10, atol 1e-13, analytic Jacobian): slide
  position [m], motor speed (relative), armature current [A];
* the motor-speed error at h = 0.4, 0.2, 0.1 ms with and without friction and the ratio
  per halving (second order: 4x without friction);
* the mechanical-energy drift of the undamped, frictionless free vibration (motor
  decoupled) over 0.2 s at h and h/2;
* the round-off floor of the closed loop: the 3.09 s reference cycle run as two rows of the
  studies' R-row loop whose initial rigid-body angles (~250 rad) differ in their last bit,
  max |Δ| / range per signal: how far a last-bit difference of the state carries.

Every figure goes through the one plant update (:meth:`BallScrewAxis.advance`, R = 1 for
the open-loop runs, R = 2 for the round-off floor); the reference is the continuous model
(:meth:`BallScrewAxis.derivatives`, K(x2) continuous) under LSODA.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from feed_axis_sim.analysis.servo_studies import servo_machine, cycle_setpoints, run_closed_loop_many  # noqa: E402
from feed_axis_sim.models.ballscrew_axis import BallScrewAxis, BallScrewAxisParams  # noqa: E402
from feed_axis_sim.params import RunConfig, load_run_config  # noqa: E402
from feed_axis_sim.sim.machines import build_machine  # noqa: E402

__all__ = ["main"]

T_END = 0.03


def voltage(t: float) -> np.ndarray:
    """Accelerate, coast, brake [V]."""
    return np.array([60.0 if t < 0.01 else (0.0 if t < 0.02 else -60.0)])


def reference(plant: BallScrewAxis, x0: np.ndarray) -> np.ndarray:
    # integrate each constant-voltage piece separately: LSODA never steps across a jump
    x = x0.copy()
    for t0, t1 in ((0.0, 0.01), (0.01, 0.02), (0.02, T_END)):
        u = voltage(0.5 * (t0 + t1))
        sol = solve_ivp(lambda t, y: plant.derivatives(y, u), (t0, t1), x, method="LSODA",
                        rtol=1e-10, atol=1e-13, jac=lambda t, y: plant.jacobian(y, u))
        assert sol.success, sol.message
        x = sol.y[:, -1]
    return x


def stepped(plant: BallScrewAxis, x0: np.ndarray, h: float) -> np.ndarray:
    x = x0.copy()
    for i in range(int(round(T_END / h))):
        x = plant.step(x, voltage((i + 0.5) * h), h)
    return x


def energy_drift(params: BallScrewAxisParams, h: float, t_end: float = 0.2) -> float:
    p = dataclasses.replace(params, friction=dataclasses.replace(params.friction, model="none"), zeta=1e-12,
                            motor=dataclasses.replace(params.motor, k_T=1e-12, k_e=1e-12))
    plant = BallScrewAxis(p)
    x = plant.initial_state()
    x[5] += 20e-6
    e0 = plant.mechanical_energy(x)
    u = np.zeros(1)
    drift = 0.0
    for _ in range(int(round(t_end / h))):
        x = plant.step(x, u, h)
        drift = max(drift, abs(plant.mechanical_energy(x) - e0))
    return drift / e0


def roundoff_floor(cfg: RunConfig) -> dict[str, float]:
    """max |Δ| / range per state over the reference cycle, between two closed-loop rows whose
    initial rigid-body angles θ1, θ2, θ3 differ by one unit in the last place."""
    machine = servo_machine(cfg)
    plant = machine.plant_model
    N = int(round(machine.duration * machine.cfg.rates.control_hz))
    xs, vs = cycle_setpoints(machine, N)
    x0 = plant.initial_state()
    X0 = np.repeat(x0[:, None], 2, axis=1)
    X0[0:3, 1] = np.nextafter(x0[0:3], np.inf)
    kv = machine.params.controller.kv_per_min
    run = run_closed_loop_many(machine, [kv, kv], xs, vs, x_init=X0)
    a, b = run.x[:, 0, :], run.x[:, 1, :]
    rel = np.abs(b - a).max(axis=0) / np.ptp(a, axis=0)
    return {n: float(r) for n, r in zip(plant.state_names, rel)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--config", default=str(ROOT / "config" / "servo_axis.yaml"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    cfg = load_run_config(args.config)
    params = build_machine(cfg).params.plant
    out: dict = {}

    plant = BallScrewAxis(params)
    x0 = plant.initial_state()
    ref = reference(plant, x0)
    got = stepped(plant, x0, 1e-4)
    out["vs_lsoda_h_0.1ms"] = {
        "slide_position_abs_m": float(abs(got[5] - ref[5])),
        "motor_speed_rel": float(abs(got[6] - ref[6]) / abs(ref[6])),
        "current_abs_A": float(abs(got[12] - ref[12])),
        "motor_speed_ref_rad_s": float(ref[6]),
    }
    order: dict = {}
    for fr in ("none", "stribeck"):
        p = dataclasses.replace(params, friction=dataclasses.replace(params.friction, model=fr))
        pl = BallScrewAxis(p)
        r = reference(pl, pl.initial_state())
        err = {h: float(abs(stepped(pl, pl.initial_state(), h)[6] - r[6])) for h in (4e-4, 2e-4, 1e-4)}
        order[fr] = {"speed_error_rad_s": {f"{h * 1e3:g} ms": e for h, e in err.items()},
                     "ratio_per_halving": [err[4e-4] / err[2e-4], err[2e-4] / err[1e-4]]}
    out["step_halving"] = order
    out["energy_drift_rel"] = {"h_0.1ms": energy_drift(params, 1e-4), "h_0.05ms": energy_drift(params, 5e-5)}
    out["roundoff_floor_rel_range"] = roundoff_floor(cfg)
    out["wall_time_s"] = time.perf_counter() - t0

    if args.json:
        print(json.dumps(out))
        return 0
    v = out["vs_lsoda_h_0.1ms"]
    print("servo axis integrator (ETD2RK) vs solve_ivp LSODA rtol 1e-10, 30 ms accelerate/coast/brake, h = 0.1 ms")
    print(f"  slide position     {v['slide_position_abs_m'] * 1e9:.3f} nm")
    print(f"  motor speed        {v['motor_speed_rel']:.2e} relative (of {v['motor_speed_ref_rad_s']:.1f} rad/s)")
    print(f"  armature current   {v['current_abs_A']:.2e} A")
    for fr, o in order.items():
        e = o["speed_error_rad_s"]
        print(f"  step halving, friction {fr:8s}: speed error " + ", ".join(f"{k} {x:.2e}" for k, x in e.items())
              + f" rad/s; ratios {o['ratio_per_halving'][0]:.2f}, {o['ratio_per_halving'][1]:.2f}")
    d = out["energy_drift_rel"]
    print(f"  free vibration, 0.2 s: energy drift {d['h_0.1ms']:.2e} (h) / {d['h_0.05ms']:.2e} (h/2) relative")
    f = out["roundoff_floor_rel_range"]
    print("  round-off floor (closed-loop cycle, rigid-body angles 1 ulp apart), max |Δ| / range: "
          + ", ".join(f"{k} {f[k]:.1e}" for k in ("x3", "dtheta1", "dx0", "x0", "i_a")))
    print(f"  ({out['wall_time_s']:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
