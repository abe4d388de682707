"""Sweep throughput: variants per second on the local Dask cluster against a serial loop of the
same tasks in this process, per core, against the one-variant path; the kv sweep of Table 1
(20 gains, full reference cycle) in wall time; the scheduling overhead per task and the
projected time of 10^5 variants on N workers.

    .venv/bin/python bench/sweep_throughput.py [--variants N] [--rounds K] [--duration S] [--workers W] [--smoke]

Every line: ``name: value unit (baseline: value, ratio: r)``, the baseline measured in the
same run. The variants are servo-axis batch runs (``sweep --run``) of the reference cycle cut
to ``--duration`` simulated seconds, kv varied. The cluster and the serial loop run the same
tasks (the plan's chunks for the cluster's workers) through the sweep's task function
(:func:`feed_axis_sim.sweep.tasks.run_chunk`: a chunk's variants as R rows of one compiled
loop) after a warm-up each (imports, numba's cached kernels, the node matrices of the plant
over the reference cycle), so the ratio is the engine's, not the start-up's. The load of a shared
machine drifts within seconds: ``--rounds`` rounds each time the serial loop just before and
after the cluster (its mean that round's baseline), and the median round is reported, every
round printed. The cluster's chunks shrink to the end (:func:`feed_axis_sim.sweep.plan.chunk_sizes`);
each round prints, per worker, its tasks, its variants and its idle time at the end (``# round``).
``one_variant_path`` is the task's one-variant run (``simulate`` and
its metrics per variant, what a chunk ran before its rows were stepped together), serially.

The machine is shared: the load average (``os.getloadavg``) is printed before and after, and
the rates per CPU second (the processes' own CPU time: the workers', the scheduler's in this
process, the serial loop's) stand beside the wall-time ones: on a loaded machine a process gets
a share of a core, and the wall-time ratio then measures the share, not the engine.

Projection (printed with its inputs): T(N, W) = T_start + ceil(N / c) t_task + N t_v / W, with
t_v the serial time of one variant, t_task the scheduler's cost per task (measured with empty
tasks; the scheduler is one process, so it does not shrink with W), c = MAX_CHUNK (64) variants per task
(the chunking at large N), T_start the cluster's start-up.
"""
from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path
from typing import Any, Callable, NamedTuple

# as the workers run (distributed's pre-spawn environment) and as bench/run_all.py runs: one BLAS thread
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

ROOT = Path(__file__).resolve().parents[1]
#: the per-core target of issue 27 for 0.5 s servo runs [variants/s]
PER_CORE_TARGET = 100.0
#: the cluster-over-serial target on two idle cores
CLUSTER_TARGET = 1.8


class Round(NamedTuple):
    """One (serial, cluster, serial) round [s]: the serial loop's wall and CPU time (the mean of
    before and after), the cluster's wall time, its workers' and this process's CPU time, and
    the plain processes' wall time."""

    serial: float
    cluster: float
    serial_cpu: float
    worker_cpu: float
    main_cpu: float
    plain: float


def line(name: str, value: float, unit: str, base: float, base_unit: str | None = None, note: str = "") -> None:
    ratio = value / base if base else float("nan")
    print(f"{name}: {value:.4g} {unit} (baseline: {base:.4g} {base_unit or unit}, ratio: {ratio:.3g}){note}",
          flush=True)


def load() -> str:
    """The load average now (1, 5, 15 min)."""
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


#: why the cluster's wall-time ratio follows the machine's load where the kernel groups by session
AUTOGROUP = ("sched_autogroup is on: the kernel shares the cores between sessions first, so the cluster's "
             "workers split this session's share as the serial loop has it alone")


def _autogroup() -> bool:
    """The kernel shares CPU time between sessions (autogroups) before processes."""
    try:
        return Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1"
    except OSError:
        return False


def _noop(x: int) -> int:
    return x


def _warm() -> int:
    """Imports, numba's cached kernels and the plant's node matrices over the whole reference
    cycle (a worker computes them once per plant; this process and each worker alike)."""
    from feed_axis_sim.analysis.servo_studies import kv_sweep, servo_machine
    from feed_axis_sim.params import load_run_config
    from feed_axis_sim.sweep.tasks import Job, run_chunk
    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml")
    run_chunk(Job("run", None, cfg.sections, cfg.source, ((0, {}), (1, {}))))
    kv_sweep(servo_machine(cfg), [1000.0, 2000.0])
    return os.getpid()


def _timed(fn: Callable[[], Any]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _timed_cpu(fn: Callable[[], Any]) -> tuple[float, float]:
    """Wall time and this process's CPU time (all its threads) of ``fn()`` [s]."""
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def _worker_cpu(eng: Any) -> float:
    """The CPU time of the cluster's worker processes so far [s]."""
    return float(sum(eng.client.run(time.process_time).values()))


def _serial(jobs: list[Any]) -> None:
    """The tasks one after the other in this process."""
    from feed_axis_sim.sweep.tasks import run_chunk
    for job in jobs:
        for r in run_chunk(job):
            assert r["status"] == "ok", r["error"]


def _one_by_one(jobs: list[Any]) -> None:
    """Every variant through the task's one-variant path (its own simulate and metrics)."""
    from feed_axis_sim.params import flatten
    from feed_axis_sim.sweep.tasks import _run_one
    for job in jobs:
        base = flatten(job.sections)
        for i, v in job.variants:
            r = _run_one(job, base, i, v)
            assert r["status"] == "ok", r["error"]


def _share(jobs: list[Any], barrier: Any) -> float:
    """One process's share of the tasks, started with the others' after every warm-up; its
    wall time [s]."""
    _warm()
    barrier.wait()
    return _timed(lambda: _serial(jobs))


def _plain_processes(jobs: list[Any], workers: int) -> float:
    """The machine's own ceiling: ``workers`` plain processes, each a fixed share of the tasks
    (every ``workers``-th), no scheduler; the wall time of the slowest after its warm-up [s]."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    ctx = multiprocessing.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        barrier = manager.Barrier(workers)
        return max(pool.map(_share, [jobs[k::workers] for k in range(workers)], [barrier] * workers))


def _timed_chunk(job: Any) -> tuple[int, float, list[Any]]:
    """The task function and, for the balance of the workers, its process and end time
    (``time.monotonic``: one clock for every process of the machine)."""
    from feed_axis_sim.sweep.tasks import run_chunk
    rows = run_chunk(job)
    return os.getpid(), time.monotonic(), rows


def _cluster(eng: Any, jobs: list[Any]) -> list[str]:
    """The tasks on the cluster; per worker: its tasks, variants and idle time at the end
    (from its last task's end to the sweep's)."""
    rows: list[Any] = []
    workers: dict[int, list[float]] = {}

    def done(job: Any, out: tuple[int, float, list[Any]]) -> None:
        pid, end, rr = out
        w = workers.setdefault(pid, [0, 0, 0.0])
        w[0], w[1], w[2] = w[0] + 1, w[1] + len(rr), max(w[2], end)
        rows.extend(rr)

    eng.map(_timed_chunk, jobs, done, lambda job, err: rows.append(err))
    t_end = time.monotonic()
    n = sum(len(j.variants) for j in jobs)
    assert len(rows) == n and all(isinstance(r, dict) and r["status"] == "ok" for r in rows), rows[:2]
    return [f"{int(k)} tasks, {int(v)} variants, idle at the end {t_end - e:.3f} s" for k, v, e in workers.values()]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=960, help="variants per sweep (960: about 4 s serially)")
    ap.add_argument("--rounds", type=int, default=3, help="(serial, cluster, serial) rounds; the median is reported")
    ap.add_argument("--duration", type=float, default=0.5, help="simulated seconds per variant")
    ap.add_argument("--workers", type=int, help="local cluster size (default: one per core)")
    ap.add_argument("--smoke", action="store_true", help="a brief run that checks the script works")
    a = ap.parse_args()
    if a.smoke:
        a.variants, a.duration = 4, 0.05
    from feed_axis_sim.analysis.servo_cost import TABLE1_KV_PER_MIN
    from feed_axis_sim.params import load_run_config
    from feed_axis_sim.sweep.engine import Engine, default_workers
    from feed_axis_sim.sweep.plan import MAX_CHUNK, SweepPlan
    print(f"# {load()} (start)", flush=True)
    base = load_run_config(ROOT / "config" / "servo_axis.yaml")
    cfg = base.with_overrides(duration=a.duration)
    kvs = ",".join(f"{1000 + 9000 * i / a.variants:.6g}" for i in range(a.variants))   # 1000 .. 10000 1/min
    plan = SweepPlan.make(cfg, None, [f"controller.kv_per_min={kvs}"], [], None, None)
    variants = plan.variants()
    workers = a.workers or default_workers()
    jobs = plan.jobs(variants, workers)
    # Table 1's kv sweep on the full reference cycle: the study's R-row task (sweep --study
    # servo-kv-sweep) and the batch runs (sweep --run), against its 20 one-variant runs
    table1 = TABLE1_KV_PER_MIN[:3] if a.smoke else TABLE1_KV_PER_MIN
    full = base.with_overrides(duration=0.05) if a.smoke else base
    kv_grid = [f"controller.kv_per_min={','.join(str(k) for k in table1)}"]
    kv_study = SweepPlan.make(full, "servo-kv-sweep", kv_grid, [], None, None)
    kv_run = SweepPlan.make(full, None, kv_grid, [], None, None)

    _warm()
    one_by_one, one_cpu = _timed_cpu(lambda: _one_by_one(jobs))
    # rounds of (serial, cluster, serial): the load of a shared machine drifts within seconds,
    # so each round's ratio has its own baseline around it; the median round is reported
    rounds: list[Round] = []
    t0 = time.perf_counter()
    with Engine(None, workers) as eng:
        t_start = time.perf_counter() - t0
        eng.client.run(_warm)
        for k in range(1 if a.smoke else a.rounds):
            before, cpu_before = _timed_cpu(lambda: _serial(jobs))
            w0 = _worker_cpu(eng)
            balance: list[str] = []
            dask_s, main_cpu = _timed_cpu(lambda: balance.extend(_cluster(eng, jobs)))
            for j, b in enumerate(balance):
                print(f"# round {k + 1} worker {j + 1}: {b}", flush=True)
            worker_cpu = _worker_cpu(eng) - w0
            plain = _plain_processes(jobs, workers)
            after, cpu_after = _timed_cpu(lambda: _serial(jobs))
            rounds.append(Round(0.5 * (before + after), dask_s, 0.5 * (cpu_before + cpu_after), worker_cpu, main_cpu,
                                plain))
        kv_study_s = _timed(lambda: _cluster(eng, kv_study.jobs(kv_study.variants(), workers)))
        kv_run_s = _timed(lambda: _cluster(eng, kv_run.jobs(kv_run.variants(), workers)))
        m = 40 if a.smoke else 400
        t_task = _timed(lambda: eng.map(_noop, list(range(m)), lambda job, r: None, lambda job, err: None)) / m
    print("# rounds (serial s, cluster s, ratio, plain processes s, ratio): " + "; ".join(
        f"{r.serial:.3f}, {r.cluster:.3f}, {r.serial / r.cluster:.3f}, {r.plain:.3f}, {r.serial / r.plain:.3f}"
        for r in rounds), flush=True)
    serial, dask_s, serial_cpu, worker_cpu, main_cpu, _ = sorted(rounds, key=lambda r: r.serial / r.cluster)[
        len(rounds) // 2]
    plain_ratio = sorted(r.serial / r.plain for r in rounds)[len(rounds) // 2]
    cluster_cpu = worker_cpu + main_cpu      # the workers' and the scheduler's (this process)
    kv_one_s = _timed(lambda: _one_by_one(kv_run.jobs(kv_run.variants(), 1)))
    n, t_v = len(variants), serial / len(variants)
    print(f"# {n} servo-axis batch runs of {a.duration:g} s simulated in {len(jobs)} tasks of up to "
          f"{max(len(j.variants) for j in jobs)}, {workers} workers x 1 thread; serial {t_v * 1e3:.2f} ms "
          f"per variant; {load()} (end)", flush=True)
    line("sweep_variants_per_s_local_cluster", n / dask_s, "variants/s", n / serial,
         note=f"  [the median of {len(rounds)} rounds; baseline: the same tasks serially in one process just "
         f"before and after; {workers} workers; target ratio >= {CLUSTER_TARGET:g} on two idle cores]")
    line("sweep_variants_per_s_plain_processes", plain_ratio * n / serial, "variants/s", n / serial,
         note=f"  [the machine's ceiling: {workers} plain processes, each every {workers}th task, no scheduler "
         "(the slowest one's time), in each round; the median round's ratio; baseline: the median cluster round's "
         "serial loop]")
    line("sweep_variants_per_s_per_core", n / dask_s / workers, "variants/s", PER_CORE_TARGET,
         note=f"  [{a.duration:g} s servo runs (1 kHz), the cluster's rate over its {workers} workers; "
         f"baseline: the {PER_CORE_TARGET:g} variants/s per core target]")
    line("sweep_variants_per_cpu_s_cluster", n / cluster_cpu, "variants/s", n / serial_cpu,
         note=f"  [per CPU second: the workers' CPU time ({worker_cpu:.3g} s) and the scheduler's (this "
         f"process's, {main_cpu:.3g} s) during the cluster's run; baseline: the serial loop's CPU time "
         f"({n / serial:.3g} variants/s of wall time: this process had {serial_cpu / serial:.2f} of a core); "
         f"on {workers} idle cores the cluster would run {workers * serial_cpu / cluster_cpu:.3g}x the serial "
         f"loop{'; ' + AUTOGROUP if _autogroup() else ''}]")
    line("sweep_variants_per_s_serial", n / serial, "variants/s", n / one_by_one,
         note="  [one process, a chunk's variants as R rows of one loop; baseline: each variant its own "
         f"simulate and metrics (the one-variant path); per CPU second {n / serial_cpu:.3g} against "
         f"{n / one_cpu:.3g}]")
    k = len(table1)
    line("sweep_kv_table1_wall", kv_study_s, "s", kv_one_s,
         note=f"  [{k} gains of Table 1, {'0.05 s of the' if a.smoke else 'the full'} reference cycle: "
         "sweep --study servo-kv-sweep on the cluster "
         f"(one R-row task); baseline: the {k} batch runs one by one in one process]")
    line("sweep_kv_table1_run_wall", kv_run_s, "s", kv_one_s,
         note=f"  [the same {k} gains as sweep --run on the cluster ({len(kv_run.jobs(kv_run.variants(), workers))} "
         "R-row tasks, batch-run metrics); baseline: as above]")
    line("sweep_task_overhead", t_task * 1e3, "ms/task", t_v * 1e3, "ms/variant",
         note="  [empty tasks through the engine; baseline: one variant's run]")
    line("sweep_cluster_start", t_start, "s", t_v, "s/variant", note="  [LocalCluster up, before the workers' warm-up]")
    for w in (2, 8, 32, 128):
        proj = t_start + math.ceil(100_000 / MAX_CHUNK) * t_task + 100_000 * t_v / w
        line(f"sweep_projected_1e5_variants_{w}_workers", proj / 3600.0, "h", 100_000 * t_v / 3600.0, "h serial",
             note=f"  [T_start + ceil(N/{MAX_CHUNK}) t_task + N t_v / W]")


if __name__ == "__main__":
    main()
