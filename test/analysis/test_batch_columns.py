"""One analysis engine: a compiled batch run's columns give the metrics its records give, to
the bit (the blocks cut the same), across block boundaries and with the monitor at its own rate."""
from __future__ import annotations

import copy

import pytest

from feed_axis_sim.analysis.analyzer import TopicColumns, analyze_columns, analyze_records
from feed_axis_sim.analysis.metrics import batch_metrics, record_metrics
from feed_axis_sim.params import parse_run_config
from feed_axis_sim.sim.batch import simulate


@pytest.mark.parametrize("duration, monitor_hz", [(0.6, 1000), (4.5, 1000), (1.0, 250)],
                         ids=["one_block", "two_blocks", "monitor_at_250_hz"])
def test_the_columns_of_a_compiled_run_analyse_as_its_records(servo_cfg, duration, monitor_hz):
    m = copy.deepcopy(dict(servo_cfg.sections))
    m["duration"], m["rates"]["monitor_hz"] = duration, monitor_hz
    cfg = parse_run_config(m, servo_cfg.source)
    res = simulate(cfg)
    assert res.batch is not None
    cols = {t: TopicColumns(**c) for t, c in res.batch.columns().items()}
    assert analyze_columns(cols, cfg).result == analyze_records(res.records, cfg).result
    assert batch_metrics(res, cfg) == record_metrics(res.records, cfg)


@pytest.mark.parametrize("duration, monitor_hz", [(0.05, 10000), (0.7, 10000), (0.3, 2500)],
                         ids=["one_block", "two_blocks", "monitor_at_2500_hz"])
def test_the_columns_of_the_stepper_stages_compiled_run_analyse_as_its_records(servo_config_path, duration,
                                                                                monitor_hz):
    from feed_axis_sim.params import load_run_config
    base = load_run_config(servo_config_path.parent / "stepper_stage.yaml")
    m = copy.deepcopy(dict(base.sections))
    m["duration"], m["rates"]["monitor_hz"] = duration, monitor_hz
    cfg = parse_run_config(m, base.source)
    res = simulate(cfg)
    assert res.batch is not None
    cols = {t: TopicColumns(**c) for t, c in res.batch.columns().items()}
    assert analyze_columns(cols, cfg).result == analyze_records(res.records, cfg).result
    assert batch_metrics(res, cfg) == record_metrics(res.records, cfg)
