"""A chunk's servo-axis batch runs as R rows of one compiled loop.

Variants of a ``--run`` sweep of the servo axis that share a plant differ only in what
:class:`~feed_axis_sim.sim.servo_loop.ServoLoop` takes per row: the cascade's gains (the
``controller`` section) and the setpoints (the ``setpoint`` section). Such variants are run
together: one machine (its plant, node matrices, rates, limits and monitor) for the group,
each variant's gains a column of the loop's table and its setpoints a row of its input,
then each row's columns cut out and analysed as the single run's are
(:func:`~feed_axis_sim.analysis.metrics.batch_metrics`). The rows of the kernel are
independent, so a row's metrics are those of the variant's own ``simulate`` run.

Each variant's configuration is still built and validated as a run builds it
(:func:`~feed_axis_sim.sweep.tasks.variant_config`, the machine's sections and cross-field
rules); a refused variant is a row of its own and leaves the group. A row that diverges ends
the call at its tick: it is run again alone (its row then carries the single run's error),
and the other rows are run again without it.
"""
from __future__ import annotations

import dataclasses
import json
import time
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence, cast

import numpy as np

from feed_axis_sim.params import RunConfig

if TYPE_CHECKING:
    from feed_axis_sim.models.ballscrew_axis import BallScrewAxis
    from feed_axis_sim.sim.machine import LoopBatch
    from feed_axis_sim.sim.servo_axis import ServoAxisMachine
    from feed_axis_sim.sim.servo_loop import ServoLoopResult

__all__ = ["ROW_SECTIONS", "row_group_key", "servo_rows", "row_result"]

#: the sections whose parameters the compiled loop takes per row (gains, setpoints)
ROW_SECTIONS = ("controller", "setpoint")

#: (variant index, its values) as a plan lists them
Variant = tuple[int, dict[str, Any]]
#: a variant's row from its metrics (flat), or from the error it raised
OkRow = Callable[[int, RunConfig, Mapping[str, Any], float], dict[str, Any]]
ErrorRow = Callable[[int, BaseException, float], dict[str, Any]]


def row_group_key(values: Mapping[str, Any]) -> str:
    """Variants with one key share their plant and everything but :data:`ROW_SECTIONS`."""
    return json.dumps({k: v for k, v in values.items() if k.split(".", 1)[0] not in ROW_SECTIONS},
                      sort_keys=True, default=str)


def row_result(res: ServoLoopResult, r: int) -> ServoLoopResult:
    """Row ``r`` of an R-row result as a one-row result (contiguous copies: the analysis then
    reduces the same memory layout as a single run's)."""
    def cut(a: np.ndarray | None) -> Any:
        return None if a is None else np.ascontiguousarray(a[..., r:r + 1])
    return dataclasses.replace(
        res, x=cut(res.x), u=cut(res.u), energy=cut(res.energy), energy_final=cut(res.energy_final),
        V=cut(res.V), saturated=cut(res.saturated), drive_state=cut(res.drive_state),
        following_error=cut(res.following_error), monitor=cut(res.monitor), fine=cut(res.fine),
        guard_events=cut(res.guard_events), alarm=cut(res.alarm), monitor_held=cut(res.monitor_held), error=None)


@dataclasses.dataclass
class _Member:
    """One variant of a group: its index, configuration, machine, setpoints and tick count."""

    index: int
    cfg: RunConfig
    machine: ServoAxisMachine
    samples: list[Any]
    N: int


def _member(i: int, cfg: RunConfig) -> _Member | None:
    """The variant's machine, setpoints and ticks; None where its batch does not run through the
    servo axis's compiled loop on its own cycle (another machine, the drive's velocity loop,
    recorded setpoints)."""
    from feed_axis_sim.sim.machines import build_machine
    from feed_axis_sim.sim.schedule import tick_count
    from feed_axis_sim.sim.servo_axis import ServoAxisMachine, ServoSetpointStage
    m = build_machine(cfg)
    if not isinstance(m, ServoAxisMachine) or cfg.rates.velocity_periods:
        return None
    gen = m.setpoint_stage()
    if not isinstance(gen, ServoSetpointStage):
        return None
    N = tick_count(m.duration, cfg.rates.control_hz)
    d_sp = cfg.rates.divider(cfg.rates.setpoint_hz)
    return _Member(i, cfg, m, list(gen.samples((N + d_sp - 1) // d_sp)), N)


def servo_rows(variants: Sequence[Variant], configure: Callable[[Mapping[str, Any]], RunConfig],
               ok_row: OkRow, error_row: ErrorRow,
               single: Callable[[int, Mapping[str, Any]], dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of ``variants`` (one :func:`row_group_key`), run as R rows where they can be.

    Parameters
    ----------
    variants : sequence of (int, dict)
        The group's variants.
    configure : callable
        A variant's values -> its validated run configuration.
    ok_row, error_row : callable
        A row from a variant's configuration, its metrics (as
        :func:`~feed_axis_sim.analysis.metrics.batch_metrics` gives them) and its start time,
        or from the error it raised and its start time.
    single : callable
        The task's run of one variant (index, values) -> row, for a group whose machine has no
        compiled servo loop (another machine, the drive's velocity loop, recorded setpoints).

    Returns
    -------
    list of dict
        One row per variant, in the order of ``variants``.
    """
    t0 = time.perf_counter()
    members: list[_Member] = []
    rows: dict[int, dict[str, Any]] = {}
    for i, values in variants:
        t = time.perf_counter()
        try:
            member = _member(i, configure(values))
            if member is None:
                return [single(j, v) for j, v in variants]
            members.append(member)
        except Exception as err:  # noqa: BLE001 - a refused variant is a row, not a failed chunk
            rows[i] = error_row(i, err, t)
    by_n: dict[int, list[_Member]] = {}
    for m in members:
        by_n.setdefault(m.N, []).append(m)
    for group in by_n.values():
        _run_group(group, rows, ok_row, error_row)
    wall = (time.perf_counter() - t0) / max(1, len(variants))
    for r in rows.values():
        if r["status"] == "ok":
            r["wall_s"] = wall
    return [rows[i] for i, _ in variants]


def _run_group(group: list[_Member], rows: dict[int, dict[str, Any]], ok_row: OkRow, error_row: ErrorRow) -> None:
    """Rows of members of equal N in one loop; a diverging row again alone, the others without it."""
    t = time.perf_counter()
    try:
        res = _loop(group)
    except Exception as err:  # noqa: BLE001 - an error of the group is each member's row
        for m in group:
            rows[m.index] = error_row(m.index, err, t)
        return
    if res.error is not None:
        bad = int(_row_of(res.error, len(group)))
        if len(group) == 1:
            rows[group[0].index] = error_row(group[0].index, res.error, t)
            return
        _run_group([group[bad]], rows, ok_row, error_row)
        rest = group[:bad] + group[bad + 1:]
        if rest:
            _run_group(rest, rows, ok_row, error_row)
        return
    plant = group[0].machine.plant_model
    for r, m in enumerate(group):
        try:
            rows[m.index] = ok_row(m.index, m.cfg, _metrics(m, row_result(res, r), plant), t)
        except Exception as err:  # noqa: BLE001 - a row whose analysis fails is a row
            rows[m.index] = error_row(m.index, err, t)


def _row_of(err: BaseException, R: int) -> int:
    """The row a divergence names (``servo axis (row r) diverged``; 0 when R is 1)."""
    text = str(err)
    if R == 1 or "(row " not in text:
        return 0
    return int(text.split("(row ", 1)[1].split(")", 1)[0])


def _loop(group: list[_Member]) -> ServoLoopResult:
    """The group's R closed loops, as :func:`~feed_axis_sim.sim.servo_batch.run_servo_loop`
    runs one: the first member's plant, rates, limits and monitor, each member's gains and setpoints."""
    from feed_axis_sim.control.cascade import CascadeParams
    from feed_axis_sim.sim.servo_batch import setpoint_columns
    from feed_axis_sim.sim.servo_loop import ServoLoop
    m0 = group[0].machine
    rates, pp = m0.cfg.rates, m0.params
    d_sp, d_mon = rates.divider(rates.setpoint_hz), rates.divider(rates.monitor_hz)
    plant, mot = m0.plant_model, pp.plant.motor
    law = CascadeParams.of([m.machine.params.controller for m in group], pp.plant.h, rates.control_period,
                           mot.R, mot.k_e, mot.i_max)
    loop = ServoLoop(plant, law, rates.plant_substeps, rates.plant_step, rates.command_delay_ticks, d_sp, d_mon,
                     pp.limits, pp.monitor.tolerance, x_last=pp.plant.x3_initial)
    shared = all(m.machine.params.setpoint == m0.params.setpoint for m in group)
    sp = (setpoint_columns(group[0].samples) if shared
          else np.concatenate([setpoint_columns(m.samples) for m in group], axis=2))
    return loop.run(sp, group[0].N, chunk=1000)


def _metrics(m: _Member, res: ServoLoopResult, plant: BallScrewAxis) -> dict[str, Any]:
    """:func:`~feed_axis_sim.analysis.metrics.batch_metrics` of one row, as of the member's own
    run (``plant``: the group's, equal to the member's)."""
    from feed_axis_sim.analysis.metrics import batch_metrics
    from feed_axis_sim.sim.schedule import TOPICS, BatchResult
    from feed_axis_sim.sim.servo_batch import ServoBatch
    rates, pp = m.cfg.rates, m.machine.params
    batch = ServoBatch(m.machine.name, m.samples, res, res.ticks, rates.divider(rates.setpoint_hz),
                       rates.divider(rates.monitor_hz), rates.control_hz, plant.h_screw, pp.plant.motor.k_T,
                       pp.monitor.tolerance, plant.p.position_feedback != "linear_scale")
    # a ServoBatch is the servo axis's LoopBatch (its error a DivergenceError, the protocol's an Exception)
    run = BatchResult(m.machine.name, res.ticks, 0.0, {t: [] for t in TOPICS}, cast("LoopBatch", batch))
    return batch_metrics(run, m.cfg)
