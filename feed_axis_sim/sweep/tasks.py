"""What a worker runs: a chunk of variants, each a batch run or a study, into result rows.

The functions here are the only sweep code that runs on a Dask worker. They take plain data
(the base parameter mapping, each variant's overrides) and return plain rows, so that any
worker with this package installed can run them. A variant is built as the command line
builds a run (the base mapping, the variant's values set by dotted name, the schema's
validation) and runs the code the nodes run: :func:`feed_axis_sim.sim.batch.simulate` and
:func:`feed_axis_sim.analysis.metrics.batch_metrics` (the analysis ``launch`` and ``analyze``
run on a bag), or the study's own function.

A variant that diverges, is refused or raises becomes a row with its status and error; it
never fails the chunk.

Row: ``{"variant": int, "status": "ok"|"diverged"|"invalid"|"error", "error": str,
"metrics": {name: value}, "wall_s": float, "chunk": int}`` (``chunk``: the first variant
of the task, so that a kv group's cost can tell whether one task computed it whole).
"""
from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

from feed_axis_sim.analysis.metrics import RUN_METRIC_KEYS
from feed_axis_sim.models.base import DivergenceError
from feed_axis_sim.params import ParameterError, RunConfig, flatten, parse_run_config, unflatten

if TYPE_CHECKING:
    from feed_axis_sim.sim.machine import Machine

__all__ = ["Job", "run_chunk", "variant_config", "run_metric_names", "KV_METRICS", "KV_PARAMETER",
           "TIMING_KEYS", "flatten_result", "select_metrics", "kv_costs"]

#: the kv sweep's parameter, and the metrics of one of its rows that the cost needs and the
#: summary shows first (a row carries every key of ``kv_sweep``'s row but ``kv_per_min``)
KV_PARAMETER = "controller.kv_per_min"
KV_METRICS = ("error_um", "error_signed_um", "error_dwell_end_um", "tau_s", "energy_kj", "cost")
#: study result keys that measure the computer, not the machine (left out of the table)
TIMING_KEYS = ("wall_time_s", "cpu_time_s", "node_matrices_s")
#: study result keys left out of the table: figures, prose and the paper's own constants
SKIP_KEYS = ("plots", "definitions", "paper_rows")
#: run_metrics keys, per axis where a list (see :func:`run_metric_names`)
RUN_METRICS = RUN_METRIC_KEYS
#: a list longer than this in a study's result is a curve, not a metric
MAX_LIST = 32


@dataclass(frozen=True)
class Job:
    """One task: a chunk of variants of one sweep.

    Attributes
    ----------
    kind : str
        ``run`` (a batch run per variant), ``study`` (the study per variant) or ``kv``
        (the kv sweep's R-row vectorised stepper over the chunk's kv values).
    study : str or None
        The study's name (``study``, ``kv``).
    sections : dict
        The base parameter mapping (nested, as loaded, ``--set`` applied).
    source : str
        Where the base came from (the files).
    variants : tuple of (int, dict)
        Variant index and its values by dotted name.
    metrics : tuple of str or None
        Metric selection (None: all).
    validate_only : bool
        Only build each variant's configuration and machine; rows only for the refused ones.
    """

    kind: str
    study: str | None
    sections: dict[str, Any]
    source: str
    variants: tuple[tuple[int, dict[str, Any]], ...]
    metrics: tuple[str, ...] | None = None
    validate_only: bool = False


def variant_config(base_flat: Mapping[str, Any], values: Mapping[str, Any], source: str) -> RunConfig:
    """The run configuration of one variant: the base with its values set, validated."""
    flat = dict(base_flat)
    flat.update(values)
    return parse_run_config(unflatten(flat), source)


def build_checked(cfg: RunConfig) -> "Machine":
    """The machine of ``cfg`` (its sections validated, cross-field rules included)."""
    from feed_axis_sim.sim.machines import build_machine
    return build_machine(cfg)


def run_metric_names() -> tuple[str, ...]:
    """Metric names of a ``--run`` sweep (per-axis ones get ``.AXIS`` columns)."""
    return RUN_METRICS


def _suffixes(key: str, n: int, joints: Sequence[str]) -> list[str]:
    if n == len(joints):
        return list(joints)
    if n == 3 and key.startswith("tcp_"):
        return ["x", "y", "z"]
    return [str(i) for i in range(n)]


def flatten_run_metrics(m: Mapping[str, Any], joints: Sequence[str]) -> dict[str, Any]:
    """``run_metrics`` as flat columns: a list per axis becomes ``key.AXIS`` (``key.x``)."""
    out: dict[str, Any] = {}
    for k in RUN_METRICS:
        v = m.get(k)
        if v is None:
            continue
        if isinstance(v, (list, tuple)):
            for s, x in zip(_suffixes(k, len(v), joints), v):
                out[f"{k}.{s}"] = float(x)
        else:
            out[k] = v
    return out


def flatten_result(obj: Any, prefix: str = "", out: dict[str, Any] | None = None) -> dict[str, Any]:
    """A study's JSON result as flat columns: nested keys joined by '.', list items by index
    (lists longer than :data:`MAX_LIST` are curves and left out, as are :data:`TIMING_KEYS`
    and :data:`SKIP_KEYS`)."""
    out = {} if out is None else out
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            if k in SKIP_KEYS or any(str(k).endswith(t) for t in TIMING_KEYS):
                continue
            flatten_result(v, f"{prefix}{k}.", out)
    elif isinstance(obj, (list, tuple)):
        if len(obj) <= MAX_LIST:
            for i, v in enumerate(obj):
                flatten_result(v, f"{prefix}{i}.", out)
    elif obj is None or isinstance(obj, (bool, int, float, str)):
        out[prefix[:-1]] = obj
    return out


def select_metrics(metrics: Mapping[str, Any], selection: Sequence[str] | None) -> dict[str, Any]:
    """The metrics named in ``selection`` (a name selects itself and its ``name.*`` columns)."""
    if not selection:
        return dict(metrics)
    return {k: v for k, v in metrics.items() if any(k == s or k.startswith(s + ".") for s in selection)}


def _error_row(i: int, err: BaseException, t0: float) -> dict[str, Any]:
    if isinstance(err, DivergenceError):
        status, text = "diverged", str(err)
    elif isinstance(err, ParameterError):
        status, text = "invalid", str(err)
    else:
        tb = traceback.extract_tb(err.__traceback__)
        where = f" ({tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
        status, text = "error", f"{type(err).__name__}: {err}{where}"
    return {"variant": i, "status": status, "error": text, "metrics": {}, "wall_s": time.perf_counter() - t0}


def _ok_row(job: Job, i: int, metrics: Mapping[str, Any], t0: float) -> dict[str, Any]:
    return {"variant": i, "status": "ok", "error": "", "metrics": select_metrics(metrics, job.metrics),
            "wall_s": time.perf_counter() - t0}


def _run_one(job: Job, base_flat: Mapping[str, Any], i: int, values: Mapping[str, Any]) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        cfg = variant_config(base_flat, values, job.source)
        if job.kind == "run":
            from feed_axis_sim.analysis.metrics import batch_metrics
            from feed_axis_sim.sim.batch import simulate
            metrics = flatten_run_metrics(batch_metrics(simulate(cfg), cfg), cfg.ros.joint_names)
        else:
            from feed_axis_sim.analysis import studies
            metrics = flatten_result(studies.run(job.study or "", cfg))
    except Exception as err:  # noqa: BLE001 - a failed variant is a row, not a failed sweep
        return _error_row(i, err, t0)
    return _ok_row(job, i, metrics, t0)


def _run_rows(job: Job, base_flat: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The batch runs of a chunk: the variants that share a plant (one
    :func:`~feed_axis_sim.sweep.servo_rows.row_group_key`) as R rows of one compiled loop."""
    from feed_axis_sim.sweep.servo_rows import row_group_key, servo_rows
    groups: dict[str, list[tuple[int, dict[str, Any]]]] = {}
    for v in job.variants:
        groups.setdefault(row_group_key(v[1]), []).append(v)

    def configure(values: Mapping[str, Any]) -> RunConfig:
        return variant_config(base_flat, values, job.source)

    def ok_row(i: int, cfg: RunConfig, m: Mapping[str, Any], t0: float) -> dict[str, Any]:
        return _ok_row(job, i, flatten_run_metrics(m, cfg.ros.joint_names), t0)

    out: dict[int, dict[str, Any]] = {}
    for g in groups.values():
        rows = servo_rows(g, configure, ok_row, _error_row, lambda i, v: _run_one(job, base_flat, i, v))
        out.update({r["variant"]: r for r in rows})
    return [out[i] for i, _ in job.variants]


def _kv_rows(job: Job, base_flat: Mapping[str, Any], variants: Sequence[tuple[int, dict[str, Any]]]) -> list[dict[str, Any]]:
    """The kv sweep's rows for variants that differ in kv alone, stepped together (R rows);
    when the R-row run diverges, each row alone, so that only the diverging ones fail."""
    from feed_axis_sim.analysis.servo_studies import servo_machine, kv_sweep
    t0 = time.perf_counter()
    try:
        cfg = variant_config(base_flat, variants[0][1], job.source)
        machine = servo_machine(cfg)
        kvs = [float(v[KV_PARAMETER]) for _, v in variants]
        rows, _, _ = kv_sweep(machine, kvs)
    except DivergenceError as err:
        if len(variants) == 1:
            return [_error_row(variants[0][0], err, t0)]
        return [r for v in variants for r in _kv_rows(job, base_flat, [v])]
    except Exception as err:  # noqa: BLE001 - every variant of the chunk gets the error
        return [_error_row(i, err, t0) for i, _ in variants]
    wall = (time.perf_counter() - t0) / len(variants)
    return [{"variant": i, "status": "ok", "error": "",
             "metrics": select_metrics({k: v for k, v in r.items() if k != "kv_per_min"}, job.metrics),
             "wall_s": wall}
            for (i, _), r in zip(variants, rows)]


def run_chunk(job: Job) -> list[dict[str, Any]]:
    """The rows of one chunk (one per variant; with ``validate_only``, one per refused variant)."""
    base_flat = flatten(job.sections)
    if job.validate_only:
        bad = []
        for i, values in job.variants:
            t0 = time.perf_counter()
            try:
                build_checked(variant_config(base_flat, values, job.source))
            except ParameterError as err:
                bad.append(_error_row(i, err, t0))
        return bad
    if job.kind == "kv":
        rows = _kv_rows(job, base_flat, job.variants)
    elif job.kind == "run":
        rows = _run_rows(job, base_flat)
    else:
        rows = [_run_one(job, base_flat, i, v) for i, v in job.variants]
    for r in rows:
        r["chunk"] = job.variants[0][0]
    return rows


def kv_costs(err_um: Sequence[float], energy_kj: Sequence[float], tau_s: Sequence[float]) -> list[float]:
    """Eq. (22) over one group of kv rows (the study's :func:`cost_function`); NaN where τ is."""
    from feed_axis_sim.analysis.servo_studies import cost_function
    c = cost_function(err_um, energy_kj, tau_s)
    return [float(x) if math.isfinite(x) else math.nan for x in c]
