"""One sweep from its plan to its table: validate, run the missing variants on the engine,
keep every finished row on the disk as it comes, write the table.

:func:`execute` is what ``feed-axis-sim sweep`` runs (and what the tests drive with a task
function of their own, to kill a worker from inside a task).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from feed_axis_sim.params import ParameterError
from feed_axis_sim.sweep.engine import Engine, EngineInfo
from feed_axis_sim.sweep.plan import SweepPlan, refusal
from feed_axis_sim.sweep.store import SweepDir, table_rows, write_table
from feed_axis_sim.sweep.tasks import Job, run_chunk

__all__ = ["execute", "SweepOutcome", "Progress", "CHECK_HERE"]

#: up to this many variants are validated in this process (about 5 ms each), more on the cluster
CHECK_HERE = 2000

#: progress(done, total, failed) after each task
Progress = Callable[[int, int, int], None]


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did.

    Attributes
    ----------
    out : Path
        The sweep's directory.
    total : int
        Variants of the sweep.
    ran : int
        Variants finished by this invocation (``--resume``: of the missing ones).
    counts : dict
        Rows by status (``ok``, ``diverged``, ``invalid``, ``error``, ``lost``).
    interrupted : bool
        Stopped by Ctrl-C (the rows finished before are kept).
    wall_time_s : float
        Wall time of the running (engine start to the last row) [s].
    engine : EngineInfo
    table : list of dict
        The table's rows (as written).
    files : dict
        ``parquet``, ``csv`` paths.
    lost : list of str
        Why tasks were lost (worker deaths past the scheduler's allowed failures).
    """

    out: Path
    total: int
    ran: int
    counts: dict[str, int]
    interrupted: bool
    wall_time_s: float
    engine: EngineInfo
    table: list[dict[str, Any]]
    files: dict[str, str] = field(default_factory=dict)
    lost: list[str] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """Every variant has a row (none lost) and the sweep was not interrupted."""
        return not self.interrupted and sum(self.counts.values()) - self.counts.get("lost", 0) == self.total


def _check_resumed(done: dict[int, dict[str, Any]], variants: list[tuple[int, dict[str, Any]]]) -> None:
    """The rows on the disk are of these variants (same values), else refused."""
    by_index = dict(variants)
    for i, r in done.items():
        if i not in by_index:
            raise ParameterError("--resume", f"rows.jsonl has variant {i}, the sweep has {len(variants)}")
        if r.get("values") != by_index[i]:
            raise ParameterError("--resume", f"variant {i} on the disk has values {r.get('values')}, the "
                                 f"description gives {by_index[i]} (another numpy draws other samples?)")


def execute(plan: SweepPlan, sweep_dir: SweepDir, description: dict[str, Any], scheduler: str | None = None,
            workers: int | None = None, progress: Progress | None = None,
            task: Callable[[Job], list[dict[str, Any]]] = run_chunk, checked: bool = False) -> SweepOutcome:
    """Run the variants of ``plan`` that ``sweep_dir`` has no row for, and write the table.

    Every variant is validated before any runs (here up to :data:`CHECK_HERE`, on the cluster
    beyond; ``checked``: the caller did it here already); a refused one raises
    :class:`ParameterError` and nothing runs.
    """
    variants = plan.variants()
    done = sweep_dir.rows()
    before = len(done)
    _check_resumed(done, variants)
    missing = [v for v in variants if v[0] not in done]
    values = dict(variants)
    if len(missing) <= CHECK_HERE and not checked:
        plan.check(missing)
    counts: dict[str, int] = {}
    for r in done.values():
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    lost_rows: dict[int, dict[str, Any]] = {}
    lost_why: list[str] = []
    interrupted = False
    t0 = time.perf_counter()
    with Engine(scheduler, workers) as engine:
        info = engine.info()
        description = {**description, "engine": {"scheduler": info.scheduler, "local": info.local,
                                                 "workers": info.workers, "threads": info.threads}}
        sweep_dir.write_description({**description, "complete": False})
        if len(missing) > CHECK_HERE:
            refused: list[dict[str, Any]] = []
            engine.map(task, plan.jobs(missing, info.workers, validate_only=True),
                       lambda job, rows: refused.extend(rows), lambda job, err: None)
            if refused:
                first = min(refused, key=lambda r: r["variant"])
                raise refusal(first["variant"], values[first["variant"]], first["error"])
        n_done = len(done)

        def on_rows(job: Job, rows: list[dict[str, Any]]) -> None:
            nonlocal n_done
            for r in rows:
                r["values"] = values[r["variant"]]
                counts[r["status"]] = counts.get(r["status"], 0) + 1
            sweep_dir.append(rows)
            done.update({r["variant"]: r for r in rows})
            n_done += len(rows)
            if progress:
                progress(n_done, len(variants), sum(n for s, n in counts.items() if s != "ok"))

        def on_lost(job: Job, err: BaseException) -> None:
            why = f"{type(err).__name__}: {err}"
            lost_why.append(why)
            for i, v in job.variants:
                lost_rows[i] = {"variant": i, "values": v, "status": "lost", "error": why, "metrics": {},
                                "wall_s": None}
            counts["lost"] = counts.get("lost", 0) + len(job.variants)

        try:
            engine.map(task, plan.jobs(missing, info.workers), on_rows, on_lost)
        except KeyboardInterrupt:
            interrupted = True
    wall = time.perf_counter() - t0
    # the disk is the record: a Ctrl-C between a row's line and its count leaves the line
    rows = {**lost_rows, **sweep_dir.rows()}
    counts = {}
    for r in rows.values():
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    table = table_rows(plan.space.names, rows, plan.kind, plan.group_key)
    ran = len(rows) - len(lost_rows) - before
    outcome = SweepOutcome(sweep_dir.path, len(variants), ran, counts, interrupted, wall, info, table,
                           lost=lost_why)
    description = {**description, "complete": outcome.complete, "interrupted": interrupted, "counts": counts,
                   "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                   "wall_time_s": wall}
    sweep_dir.write_description(description)
    pq, csv = write_table(sweep_dir.path, table, description)
    return SweepOutcome(sweep_dir.path, len(variants), ran, counts, interrupted, wall, info, table,
                        {"parquet": str(pq), "csv": str(csv)}, lost_why)
