"""One analysis engine: a compiled batch run's columns give the metrics its records give, to
the bit (the blocks cut the same), across block boundaries and with the monitor at its own rate."""
from __future__ import annotations

import copy

import pytest

from feed_axis_sim.analysis.analyzer import TopicColumns, analyze_columns, analyze_records
from feed_axis_sim.analysis.metrics import batch_metrics, record_metrics
from feed_axis_sim.params import load_run_config, parse_run_config
from feed_axis_sim.sim.batch import simulate


#: case -> machine, run length [s], monitor rate [Hz] (BLOCK is 4096 messages a topic)
CASES = {"servo_one_block": ("servo_axis", 0.6, 1000), "servo_two_blocks": ("servo_axis", 4.5, 1000),
         "servo_monitor_at_250_hz": ("servo_axis", 1.0, 250), "stepper_one_block": ("stepper_stage", 0.05, 10000),
         "stepper_two_blocks": ("stepper_stage", 0.7, 10000),
         "stepper_monitor_at_2500_hz": ("stepper_stage", 0.3, 2500)}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_columns_of_a_compiled_run_analyse_as_its_records(servo_config_path, case):
    machine, duration, monitor_hz = CASES[case]
    base = load_run_config(servo_config_path.parent / f"{machine}.yaml")
    m = copy.deepcopy(dict(base.sections))
    m["duration"], m["rates"]["monitor_hz"] = duration, monitor_hz
    cfg = parse_run_config(m, base.source)
    res = simulate(cfg)
    assert res.batch is not None
    cols = {t: TopicColumns(**c) for t, c in res.batch.columns().items()}
    assert analyze_columns(cols, cfg).result == analyze_records(res.records, cfg).result
    assert batch_metrics(res, cfg) == record_metrics(res.records, cfg)
