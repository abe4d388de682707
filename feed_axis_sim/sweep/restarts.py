"""``feed-axis-sim identify NAME CONFIG --restarts N``: N identifications from N starts, on the
sweep's engine (a local cluster by default, ``--scheduler`` for an existing one), the best kept.

What a restart varies, per identification:

* ``stepper-stage`` (least squares, bounded): restart 0 starts from the identification's own
  start values (what ``identify stepper-stage`` runs); restart r >= 1 from start values drawn
  uniformly inside the bounds (``numpy.random.default_rng([seed, r])``). The best restart has
  the least cost (half the sum of the squared residuals [mm/s]^2).
* ``gantry`` (differential evolution, deterministic for its seed): restart r runs the search
  with seed ``seed + r`` (the file's values in its first population, as always). The best
  restart has the least objective (Table 2 by tracked branch + the weighted coupling estimates).
* ``servo-axis`` has one unknown, bracketed: the root is unique and no start value exists, so
  restarts are refused with that reason.

Each restart is one task; a restart that raises is a row with its error (the best is taken over
the others), a killed worker's restart is rerun by the scheduler, as in a sweep.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from feed_axis_sim.params import ParameterError, RunConfig

__all__ = ["RestartJob", "run_restart", "identify_restarts", "format_restarts"]

#: identification name -> machine
_MACHINE = {"stepper-stage": "stepper_stage", "stepper_stage": "stepper_stage", "gantry": "gantry",
            "identify-gantry": "gantry", "servo-axis": "servo_axis", "servo_axis": "servo_axis"}


@dataclass(frozen=True)
class RestartJob:
    """One restart: identification ``name`` on the base mapping ``sections``, restart ``r``."""

    name: str
    sections: dict[str, Any]
    source: str
    r: int
    seed: int


def _stepper(job: RestartJob) -> dict[str, Any]:
    from feed_axis_sim.analysis.stepper_strokes import IDENTIFIED_BOUNDS, IDENTIFIED_START, identify_unknowns
    from feed_axis_sim.control.stepper_driver import StepperDriverParams
    from feed_axis_sim.models.stepper_stage import StepperStageParams
    s = job.sections
    params = StepperStageParams.from_mapping(s.get("plant", {}))
    driver = StepperDriverParams.from_mapping(s.get("driver", {}))
    start = dict(IDENTIFIED_START)
    if job.r > 0:
        rng = np.random.default_rng([job.seed, job.r])
        start = {k: float(rng.uniform(*IDENTIFIED_BOUNDS[k])) for k in start}
    r = identify_unknowns(params, driver, start=start)
    return {"start": start, "cost": float(r.cost), "values": dict(r.values), "success": bool(r.success),
            "nfev": int(r.nfev),
            "residuals": [{"target": k, "paper": r.targets[k], "model": r.achieved[k]} for k in r.targets]}


def _gantry(job: RestartJob) -> dict[str, Any]:
    from feed_axis_sim.analysis.gantry_studies import identify_gantry
    from feed_axis_sim.sim.gantry_config import GantryConfig
    p = GantryConfig.from_mapping(job.sections).plant
    r = identify_gantry(p, seed=job.seed + job.r)
    return {"start": {"differential_evolution_seed": job.seed + job.r}, "cost": float(r.objective),
            "values": dict(r.values), "residuals": [dict(x) for x in r.residuals],
            "max_abs_residual_pct": r.max_abs_residual_pct, "coupling_estimate_um": dict(r.coupling)}


def run_restart(job: RestartJob) -> dict[str, Any]:
    """What a worker runs: one restart, as a row (``status`` ok or error)."""
    t0 = time.perf_counter()
    try:
        out = _stepper(job) if _MACHINE[job.name] == "stepper_stage" else _gantry(job)
    except Exception as err:  # noqa: BLE001 - a failed restart is a row
        return {"restart": job.r, "status": "error", "error": f"{type(err).__name__}: {err}",
                "wall_s": time.perf_counter() - t0}
    return {"restart": job.r, "status": "ok", "error": "", **out, "wall_s": time.perf_counter() - t0}


def identify_restarts(name: str, cfg: RunConfig, restarts: int, seed: int = 0, scheduler: str | None = None,
                      workers: int | None = None, task: Callable[[RestartJob], dict[str, Any]] = run_restart) -> dict[str, Any]:
    """``restarts`` identifications of ``name`` on the engine; the result of ``identify`` for the
    best one (``values``, ``residuals``) plus ``restarts`` (every restart's start, cost, values,
    status) and ``best_restart``."""
    from feed_axis_sim.sweep.engine import Engine
    machine = _MACHINE.get(name)
    if machine is None:
        raise ParameterError("", f"unknown identification '{name}': servo-axis, stepper-stage, gantry")
    if cfg.machine != machine:
        raise ParameterError("machine", f"identification '{name}' is for a {machine} file, this one is {cfg.machine}")
    if machine == "servo_axis":
        raise ParameterError("--restarts", "servo-axis identifies one stiffness by a bracketed root (unique, "
                             "no start value): restarts would repeat it; run it without --restarts")
    if restarts < 1:
        raise ParameterError("--restarts", f"must be >= 1, got {restarts}")
    jobs = [RestartJob(name, cfg.sections, cfg.source, r, seed) for r in range(restarts)]
    rows: list[dict[str, Any]] = []

    def lost(job: RestartJob, err: BaseException) -> None:
        rows.append({"restart": job.r, "status": "lost", "error": f"{type(err).__name__}: {err}"})

    t0 = time.perf_counter()
    with Engine(scheduler, workers) as eng:
        eng.map(task, jobs, lambda job, row: rows.append(row), lost)
    rows.sort(key=lambda r: r["restart"])
    ok = [r for r in rows if r["status"] == "ok" and math.isfinite(r["cost"])]
    if not ok:
        raise RuntimeError(f"every restart failed: {rows[0].get('error') if rows else 'no result'}")
    best = min(ok, key=lambda r: r["cost"])
    out: dict[str, Any] = {"values": best["values"], "residuals": best["residuals"], "best_restart": best["restart"],
                           "seed": seed, "restarts": [{k: v for k, v in r.items() if k != "residuals"} for r in rows],
                           "wall_time_s": time.perf_counter() - t0}
    for k in ("max_abs_residual_pct", "coupling_estimate_um"):
        if k in best:
            out[k] = best[k]
    return out


def format_restarts(result: dict[str, Any]) -> str:
    """The restarts as a table below the identification's own text."""
    lines = [f"restarts (seed {result['seed']}; best: {result['best_restart']}):"]
    for r in result["restarts"]:
        start = ", ".join(f"{k} {v:.4g}" for k, v in r.get("start", {}).items())
        what = f"cost {r['cost']:.4g}" if r["status"] == "ok" else f"{r['status']}: {r['error']}"
        lines.append(f"  {r['restart']:3d}  {what}   start: {start}")
    return "\n".join(lines)
