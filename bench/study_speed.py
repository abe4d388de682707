"""Bench: the servo studies' speed targets, with the share of numba compilation stated.

The kv sweep (20 closed loops of Table 1 stepped together) and the FRF study are run twice in
this process: the first call includes numba's compilation (``NUMBA_CACHE_DIR`` points at an
empty directory, so nothing is loaded from an earlier run's cache), the second is warm. The
baseline of the sweep is one scalar batch run of the same cycle times the number of gains,
measured in the same process (a loaded machine slows both alike). The sweep's target: its
warm CPU time under 2 s.

    .venv/bin/python bench/study_speed.py [--only kv-sweep|frf]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="numba-cold-")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from feed_axis_sim.analysis.servo_studies import STUDIES  # noqa: E402
from feed_axis_sim.params import RunConfig, load_run_config  # noqa: E402
from feed_axis_sim.sim.machines import build_machine  # noqa: E402
from feed_axis_sim.sim.schedule import run_batch  # noqa: E402


def line(name: str, value: float, unit: str, base: float, note: str = "") -> None:
    print(f"{name}: {value:.4g} {unit} (baseline: {base:.4g} {unit}, ratio: {value / base:.3g}){note}", flush=True)


#: [s] warm CPU time of the kv sweep's stepping
KV_SWEEP_CPU_TARGET_S = 2.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=("kv-sweep", "frf"), help="run one of the two studies")
    only = ap.parse_args().only
    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml")
    if only != "frf":
        kv_sweep(cfg)
    if only != "kv-sweep":
        frf(cfg)


def kv_sweep(cfg: RunConfig) -> None:
    """The sweep's warm CPU time against 20 warm scalar batch runs and against its target."""
    cold = STUDIES["servo-kv-sweep"](cfg, None)
    warm = STUDIES["servo-kv-sweep"](cfg, None)
    run_batch(build_machine(cfg))                       # compiles the scalar kernels
    t0 = time.perf_counter()
    run_batch(build_machine(cfg))
    n = len(warm["rows"])
    t_one = time.perf_counter() - t0
    cpu = warm["sweep_cpu_time_s"]
    verdict = "meets" if cpu < KV_SWEEP_CPU_TARGET_S else "MISSES"
    line("kv_sweep_cpu", cpu, "s", t_one * n,
         note=f"  [{n} gains stepped together, warm; baseline: {n} warm scalar batch runs (wall)]")
    line("kv_sweep_cpu_vs_target", cpu, "s", KV_SWEEP_CPU_TARGET_S,
         note=f"  [{verdict} the target: warm CPU < {KV_SWEEP_CPU_TARGET_S:g} s]")
    compile_s = cold["wall_time_s"] - warm["wall_time_s"]
    line("kv_sweep_study_wall_cold", cold["wall_time_s"], "s", warm["wall_time_s"],
         note=f"  [the whole study, first call with an empty numba cache, minus the warm call: "
         f"{compile_s:.2f} s; baseline: the warm call]")


def frf(cfg: RunConfig) -> None:
    """The FRF study's warm wall time against its 10 s target."""
    frf_cold = STUDIES["servo-frf"](cfg, None)
    warm = STUDIES["servo-frf"](cfg, None)
    line("frf_study_wall", warm["wall_time_s"], "s", 10.0,
         note=f"  [warm; cold {frf_cold['wall_time_s']:.2f} s; baseline: the 10 s target]")


if __name__ == "__main__":
    main()
