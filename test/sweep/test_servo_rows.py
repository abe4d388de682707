"""A chunk of servo-axis batch variants runs as R rows of one compiled loop and gives each
variant the row its own run gives (the task's one-variant path: ``simulate`` and its metrics)."""
from __future__ import annotations

from pathlib import Path

import pytest

from feed_axis_sim.params import flatten, load_run_config, unflatten
from feed_axis_sim.sweep.servo_rows import row_group_key
from feed_axis_sim.sweep.tasks import Job, _run_one, run_chunk
from sweep_helpers import CONFIG

#: the short cycle of the sweep tests (mid-stroke, 50 mm out and back), 0.1 s of it
SHORT = {"setpoint.waypoints": [0.45, 0.4], "setpoint.initial_dwell": 0.01, "setpoint.dwell": 0.02}


def _base() -> tuple[dict, str]:
    cfg = load_run_config(CONFIG)
    flat = {**flatten(cfg.sections), **SHORT, "duration": 0.1}
    return unflatten(flat), cfg.source


def _assert_rows_equal(got: list[dict], ref: list[dict]) -> None:
    assert [r["variant"] for r in got] == [r["variant"] for r in ref]
    for a, b in zip(got, ref):
        assert (a["status"], a["error"]) == (b["status"], b["error"])
        assert set(a["metrics"]) == set(b["metrics"])
        for k, v in b["metrics"].items():
            assert a["metrics"][k] == pytest.approx(v, rel=1e-12, abs=1e-15), k


def test_a_chunk_of_gains_and_setpoints_equals_its_single_runs():
    sections, source = _base()
    variants = tuple((i, {"controller.kv_per_min": 800.0 + 700.0 * i, "controller.k_p": 4.0 + i % 3,
                          "setpoint.v_max": (0.15, 0.25, 0.4)[i % 3]}) for i in range(7))
    job = Job("run", None, sections, source, variants)
    assert len({row_group_key(v) for _, v in variants}) == 1        # one plant: one loop of 7 rows
    rows = run_chunk(job)
    ref = [_run_one(job, flatten(sections), i, v) for i, v in variants]
    assert all(r["status"] == "ok" for r in rows) and rows[0]["metrics"]["energy_motoring_J"] > 0
    _assert_rows_equal(rows, ref)
    # the rows differ: each ran its own gains and setpoints
    assert len({r["metrics"]["following_error_peak_m.x"] for r in rows}) == len(rows)


def test_a_chunk_over_plants_with_refused_and_diverging_variants_equals_its_single_runs():
    sections, source = _base()
    variants = []
    for b_v in (0.001, 100.0):                   # b_v 100 diverges (test_faults): a group of its own
        for kv in (1000.0, 3000.0):
            variants.append((len(variants), {"plant.friction.b_v": b_v, "controller.kv_per_min": kv,
                                             "setpoint.v_max": 0.3}))
    variants.append((len(variants), {"plant.friction.b_v": 0.001, "controller.kv_per_min": 2000.0,
                                     "setpoint.v_max": 5.0}))         # beyond limits.v_max: refused
    job = Job("run", None, sections, source, tuple(variants), metrics=("following_error_peak_m",
                                                                       "energy_motoring_J"))
    rows = run_chunk(job)
    ref = [_run_one(job, flatten(sections), i, v) for i, v in variants]
    assert [r["status"] for r in rows] == ["ok", "ok", "diverged", "diverged", "invalid"]
    assert "diverged at motor speed" in rows[2]["error"] and "(row" not in rows[2]["error"]
    _assert_rows_equal(rows, ref)
    assert set(rows[0]["metrics"]) == {"following_error_peak_m.x", "energy_motoring_J"}


def test_a_stepper_chunk_runs_variant_by_variant():
    cfg = load_run_config(Path(CONFIG).with_name("stepper_stage.yaml"))
    flat = {**flatten(cfg.sections), "duration": 0.05}
    job = Job("run", None, unflatten(flat), cfg.source, ((0, {}), (1, {})))
    rows = run_chunk(job)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    _assert_rows_equal(rows, [_run_one(job, flat, i, v) for i, v in job.variants])


def test_a_row_that_diverges_among_rows_runs_again_alone_and_the_others_without_it(monkeypatch):
    """Gains inside the amplifier's current limit keep the loop bounded, so the divergence of
    one row (variant 2) is injected where the loop reports it: at the end of its call, the
    row named as the loop names it."""
    import dataclasses

    from feed_axis_sim.models.base import DivergenceError
    from feed_axis_sim.sweep import servo_rows
    real = servo_rows._loop
    calls: list[list[int]] = []

    def loop(group):
        calls.append([m.index for m in group])
        res = real(group)
        pos = [m.index for m in group].index(2) if any(m.index == 2 for m in group) else None
        if pos is None:
            return res
        where = f" (row {pos})" if len(group) > 1 else ""
        return dataclasses.replace(res, error=DivergenceError(f"servo axis{where} diverged at motor speed 1e+05"))

    monkeypatch.setattr(servo_rows, "_loop", loop)
    sections, source = _base()
    variants = tuple((i, {"controller.kv_per_min": 1000.0 + 500.0 * i}) for i in range(5))
    job = Job("run", None, sections, source, variants)
    rows = run_chunk(job)
    assert calls == [[0, 1, 2, 3, 4], [2], [0, 1, 3, 4]]
    assert [r["status"] for r in rows] == ["ok", "ok", "diverged", "ok", "ok"]
    assert rows[2]["error"] == "servo axis diverged at motor speed 1e+05"
    monkeypatch.setattr(servo_rows, "_loop", real)
    ref = [_run_one(job, flatten(sections), i, v) for i, v in variants if i != 2]
    _assert_rows_equal([r for r in rows if r["variant"] != 2], ref)
