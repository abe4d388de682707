"""Sweep throughput: variants per second on the local Dask cluster against a serial loop of the
same variants in this process, the scheduling overhead per task, and the projected time of
10^5 variants on N workers.

    .venv/bin/python bench/sweep_throughput.py [--variants N] [--duration S] [--smoke]

Every line: ``name: value unit (baseline: value, ratio: r)``, the baseline measured in the
same run. The variants are servo-axis batch runs (``sweep --run``) of the reference cycle cut
to ``--duration`` simulated seconds, kv varied; both sides run the sweep's own task function
(:func:`feed_axis_sim.sweep.tasks.run_chunk`) after one warm-up variant each (imports and
numba's cached kernels), so the ratio is the engine's, not the start-up's; the serial loop
runs before and after the cluster and its mean is the baseline.

Projection (printed with its inputs): T(N, W) = T_start + ceil(N / c) t_task + N t_v / W, with
t_v the serial time of one variant, t_task the scheduler's cost per task (measured with empty
tasks; the scheduler is one process, so it does not shrink with W), c = 32 variants per task
(the chunking at large N), T_start the cluster's start-up. It assumes W equal cores, one
worker per core, and variants as long as these; it ignores stragglers (at most one chunk).
"""
from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path
from typing import Any

# as the workers run (distributed's pre-spawn environment) and as bench/run_all.py runs: one BLAS thread
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

ROOT = Path(__file__).resolve().parents[1]


def line(name: str, value: float, unit: str, base: float, base_unit: str | None = None, note: str = "") -> None:
    ratio = value / base if base else float("nan")
    print(f"{name}: {value:.4g} {unit} (baseline: {base:.4g} {base_unit or unit}, ratio: {ratio:.3g}){note}",
          flush=True)


def _noop(x: int) -> int:
    return x


def _warm() -> int:
    import os

    from feed_axis_sim.params import load_run_config
    from feed_axis_sim.sweep.tasks import Job, run_chunk
    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml")
    run_chunk(Job("run", None, {**cfg.sections, "duration": 0.002}, cfg.source, ((0, {}),)))
    return os.getpid()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=48)
    ap.add_argument("--duration", type=float, default=0.5, help="simulated seconds per variant")
    ap.add_argument("--workers", type=int, help="local cluster size (default: one per core)")
    ap.add_argument("--smoke", action="store_true", help="a brief run that checks the script works")
    a = ap.parse_args()
    if a.smoke:
        a.variants, a.duration = 4, 0.05
    from feed_axis_sim.params import load_run_config
    from feed_axis_sim.sweep.engine import Engine, default_workers
    from feed_axis_sim.sweep.plan import MAX_CHUNK, SweepPlan
    from feed_axis_sim.sweep.tasks import run_chunk
    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml")
    cfg = cfg.with_overrides(duration=a.duration)
    kvs = ",".join(str(1000 + 50 * i) for i in range(a.variants))
    plan = SweepPlan.make(cfg, None, [f"controller.kv_per_min={kvs}"], [], None, None)
    variants = plan.variants()

    def serial_loop() -> float:
        """The same task function, one variant per call, in this process [s]."""
        t0 = time.perf_counter()
        for job in plan.jobs(variants, 1):
            for r in run_chunk(job):
                assert r["status"] == "ok", r["error"]
        return time.perf_counter() - t0

    _warm()
    serial_before = serial_loop()

    workers = a.workers or default_workers()
    t0 = time.perf_counter()
    with Engine(None, workers) as eng:
        t_start = time.perf_counter() - t0
        eng.client.run(_warm)
        jobs = plan.jobs(variants, workers)
        rows: list[Any] = []
        t0 = time.perf_counter()
        eng.map(run_chunk, jobs, lambda job, rr: rows.extend(rr), lambda job, err: rows.append(err))
        dask_s = time.perf_counter() - t0
        assert len(rows) == len(variants) and all(r["status"] == "ok" for r in rows)
        # scheduling overhead: empty tasks, one at a time through the same map
        m = 40 if a.smoke else 400
        t0 = time.perf_counter()
        eng.map(_noop, list(range(m)), lambda job, r: None, lambda job, err: None)
        t_task = (time.perf_counter() - t0) / m
    serial = 0.5 * (serial_before + serial_loop())     # before and after: the machine's load drifts
    t_v = serial / len(variants)
    print(f"# {len(variants)} servo-axis batch runs of {a.duration:g} s simulated, {len(jobs)} tasks, "
          f"{workers} workers x 1 thread; serial {t_v * 1e3:.1f} ms per variant", flush=True)
    line("sweep_variants_per_s_local_cluster", len(variants) / dask_s, "variants/s", len(variants) / serial,
         note=f"  [serial loop in one process; {workers} workers]")
    line("sweep_variants_per_s_per_core", len(variants) / dask_s / workers, "variants/s", 100.0,
         note=f"  [{a.duration:g} s servo runs (1 kHz), the cluster's rate over its {workers} workers; "
         "baseline: the 100 variants/s per core target]")
    line("sweep_task_overhead", t_task * 1e3, "ms/task", t_v * 1e3, "ms/variant",
         note="  [empty tasks through the engine; baseline: one variant's run]")
    line("sweep_cluster_start", t_start, "s", t_v, "s/variant", note="  [LocalCluster up, before the workers' warm-up]")
    n = 100_000
    for w in (2, 8, 32, 128):
        proj = t_start + math.ceil(n / MAX_CHUNK) * t_task + n * t_v / w
        line(f"sweep_projected_1e5_variants_{w}_workers", proj / 3600.0, "h", n * t_v / 3600.0, "h serial",
             note=f"  [T_start + ceil(N/{MAX_CHUNK}) t_task + N t_v / W]")


if __name__ == "__main__":
    main()
