"""Bench: the batch closed loop against the plant's own stepping, and ``simulate`` against the
tick-by-tick implementation it replaced.

* ``batch_closed_loop_<machine>``: :func:`run_batch` per control tick (setpoints, controller,
  plant, monitor, energy; records left unbuilt) against the plant's own stepping of that tick
  (``plant.advance`` over the control period with the run's commands replayed, or
  ``PlantStage.advance``), both in this process after a warm-up run, the node matrices
  computed. Target: ratio <= 2.
* ``simulate_servo_reference_cycle``: what ``feed-axis-sim simulate config/servo_axis.yaml``
  does in its process (the batch run of the 3.09 s cycle and its metrics) against the
  implementation before the compiled loop, kept here as :func:`baseline_simulate`: the stages
  tick by tick, a record per sample, the analysis over the records, the run description
  through YAML. Both with a fresh plant (its node matrices computed again) and warm numba
  caches. Target: >= 5x.

* ``realtime_plant_<machine>``: the plant's integration per control period of the machine's
  realtime profile against that period (the share of a core the plant node takes).

    .venv/bin/python bench/closed_loop.py [--smoke] [--repeat N]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from feed_axis_sim.analysis.analyzer import analyze_records  # noqa: E402
from feed_axis_sim.analysis.metrics import batch_metrics, run_metrics  # noqa: E402
from feed_axis_sim.analysis.run_info import RunInfo  # noqa: E402
from feed_axis_sim.bag.writer import run_info  # noqa: E402
from feed_axis_sim.models import ballscrew_axis  # noqa: E402
from feed_axis_sim.params import RunConfig, load_run_config, to_plain  # noqa: E402
from feed_axis_sim.sim.batch import simulate  # noqa: E402
from feed_axis_sim.sim.machines import build_machine  # noqa: E402
from feed_axis_sim.sim.schedule import run_batch, run_stages  # noqa: E402

#: machine -> (parameter file, simulated seconds per run)
MACHINES = {"servo_axis": ("servo_axis.yaml", 1.0), "stepper_stage": ("stepper_stage.yaml", 0.05),
            "gantry": ("gantry.yaml", 0.3)}


def line(name: str, value: float, unit: str, base: float, base_unit: str = "", note: str = "") -> None:
    ratio = value / base if base else float("nan")
    print(f"{name}: {value:.4g} {unit} (baseline: {base:.4g} {base_unit or unit}, ratio: {ratio:.3g}){note}",
          flush=True)


def _best(f: Any, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_closed_loop(name: str, smoke: bool, repeat: int) -> None:
    cfg_file, duration = MACHINES[name]
    cfg = load_run_config(ROOT / "config" / cfg_file).with_overrides(duration=duration * (0.2 if smoke else 1.0))
    machine = build_machine(cfg)
    ref = run_batch(machine)                               # warm-up: numba, node matrices
    N = ref.ticks
    cmds = ref.records["command"]
    x0 = ref.records["state"][0].x.copy()
    stage, plant, rates = machine.plant_stage(), machine.plant_model, cfg.rates
    n_steps, h, u0 = N * rates.plant_substeps, rates.plant_step, np.zeros(stage.n_inputs)

    def plant_steps() -> None:
        """The plant's own integrator over the run's plant steps in one call (input held)."""
        advance = getattr(plant, "advance", None)
        if advance is not None:
            advance(x0, u0, h, n_steps)
            return
        x = x0
        for _ in range(n_steps):
            x = plant.step(x, u0, h)

    def stage_ticks() -> None:
        """The plant stage's advance per control period, the run's commands replayed."""
        x = x0
        for c in cmds:
            x = stage.advance(x, c)
    plant_steps()
    stage_ticks()                                          # warm-up: the plant's own compiled step
    t_loop = _best(lambda: run_batch(machine, keep=False), repeat)
    t_plant, t_stage = _best(plant_steps, repeat), _best(stage_ticks, repeat)
    compiled = ref.batch is not None
    line(f"batch_closed_loop_{name}", t_loop / N * 1e6, "us/tick", t_plant / N * 1e6,
         note=f"  [{N} ticks, {rates.plant_substeps} plant steps each; "
         f"{'compiled loop (sim/' + name.split('_')[0] + '_loop)' if compiled else 'stages tick by tick (no compiled loop yet)'}; "
         "baseline: the plant's own integrator over the same plant steps in one call; the plant stage's "
         f"advance per tick (commands replayed) costs {t_stage / N * 1e6:.3g} us/tick; target ratio <= 2]")


def baseline_simulate(cfg: RunConfig) -> dict[str, Any]:
    """``simulate`` and its metrics as they were before the compiled loop: the stages tick
    by tick, every record built, the analysis over the records, the run description
    written to YAML and parsed back."""
    res = run_stages(build_machine(cfg))
    info = RunInfo.from_custom_data(run_info(cfg.machine, "batch", cfg.sections, to_plain(cfg.rates), [],
                                             cfg.source))
    return run_metrics(analyze_records(res.records, info).result)


def current_simulate(cfg: RunConfig) -> dict[str, Any]:
    """What ``feed-axis-sim simulate`` does now in its process."""
    return batch_metrics(simulate(cfg), cfg)


def bench_simulate(smoke: bool, repeat: int) -> None:
    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml")
    if smoke:
        cfg = cfg.with_overrides(duration=0.3)
    a, b = current_simulate(cfg), baseline_simulate(cfg)       # warm-up, and the same numbers
    assert np.isclose(a["energy_motoring_J"], b["energy_motoring_J"], rtol=1e-12)

    def cold(f: Any) -> Any:
        def run() -> None:
            ballscrew_axis.forget_tables()          # a fresh process's plant: its node matrices again
            f(cfg)
        return run
    t_new, t_old = _best(cold(current_simulate), repeat), _best(cold(baseline_simulate), repeat)
    t_new_warm, t_old_warm = _best(lambda: current_simulate(cfg), repeat), _best(lambda: baseline_simulate(cfg), repeat)
    line("simulate_servo_reference_cycle", t_new, "s", t_old,
         note=f"  [{cfg.duration or 3.09:.2f} s cycle with its metrics, node matrices computed afresh; "
         f"{t_old / t_new:.1f}x faster; baseline: the tick-by-tick implementation before the compiled loop "
         "(bench/closed_loop.py baseline_simulate); target >= 5x]")
    line("simulate_servo_reference_cycle_tables_kept", t_new_warm, "s", t_old_warm,
         note=f"  [the same with the node matrices of an earlier run (a sweep's or a study's later runs); "
         f"{t_old_warm / t_new_warm:.1f}x faster]")


#: machine -> simulated seconds of its realtime profile's run (the gantry's through its move's bins)
REALTIME_S = {"servo_axis": 3.0, "stepper_stage": 0.5, "gantry": 2.5}


def bench_realtime_plant(name: str, smoke: bool, repeat: int) -> None:
    """``realtime_plant_<machine>``: what the plant node integrates per control period of the
    machine's realtime profile (``PlantStage.advance``, the commands of a batch run replayed,
    warm: a second pass) against that period, i.e. the share of one core the plant takes."""
    cfg = load_run_config(ROOT / "config" / MACHINES[name][0], [ROOT / "config" / "realtime" / MACHINES[name][0]])
    cfg = cfg.with_overrides(duration=REALTIME_S[name] * (0.2 if smoke else 1.0))
    machine = build_machine(cfg)
    cmds = run_batch(machine).records["command"]
    stage = machine.plant_stage()

    def periods() -> None:
        x = stage.initial_state()
        for c in cmds:
            x = stage.advance(x, c)
    periods()
    t = _best(periods, repeat) / len(cmds)
    line(f"realtime_plant_{name}", t * 1e6, "us/period", cfg.rates.control_period * 1e6,
         note=f"  [{cfg.rates.control_hz} Hz, {cfg.rates.plant_substeps} plant steps a period, "
              f"config/realtime/{MACHINES[name][0]}; baseline: the control period]")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    repeat = 2 if a.smoke else a.repeat
    for name in MACHINES:
        bench_closed_loop(name, a.smoke, repeat)
    bench_simulate(a.smoke, repeat)
    for name in MACHINES:
        bench_realtime_plant(name, a.smoke, repeat)


if __name__ == "__main__":
    main()
