"""The stepper stage's compiled closed loop: the batch equals the stages tick by tick, bit for
bit (driver modes, excitations, delay, rates, a foreign setpoint stream, a divergence), and R
rows equal R single runs."""
from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from feed_axis_sim.basics.records import PulseTrainSample
from feed_axis_sim.basics.timebase import period_ns
from feed_axis_sim.control.stepper_driver import StepperDriverParams
from feed_axis_sim.models.base import DivergenceError
from feed_axis_sim.models.stepper_stage import StepperStage
from feed_axis_sim.params import load_run_config, parse_run_config
from feed_axis_sim.sim.machines import build_machine
from feed_axis_sim.sim.schedule import TOPICS, run_batch, run_stages
from feed_axis_sim.sim.stepper_loop import StepperLoop

CONFIG = Path(__file__).resolve().parents[2] / "config" / "stepper_stage.yaml"


def _cfg(**dotted):
    base = load_run_config(CONFIG)
    m = copy.deepcopy(dict(base.sections))
    for key, value in dotted.items():
        *path, last = key.split("__")
        node = m
        for p in path:
            node = node[p]
        node[last] = value
    return parse_run_config(m, base.source)


CASES = {
    "paper_stroke": {},
    "chopper": {"driver__mode": "chopper"},
    "one_phase_microsteps": {"driver__excitation": "one_phase", "driver__microsteps": 4, "setpoint__count": 30},
    "command_delay_2": {"rates__command_delay_ticks": 2},
    "substeps_and_slower_streams": {"rates__plant_substeps": 3, "rates__setpoint_hz": 5000,
                                    "rates__monitor_hz": 2500},
    "tolerance_breached": {"monitor__tolerance": 1.0e-6},
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_compiled_batch_equals_the_stages_tick_by_tick_bit_for_bit(case, assert_same_records):
    cfg = _cfg(duration=0.06, **CASES[case])
    compiled, stages = run_batch(build_machine(cfg)), run_stages(build_machine(cfg))
    assert compiled.batch is not None and stages.batch is None
    assert_same_records(compiled, stages)
    if case == "tolerance_breached":
        assert any(d.breach for d in compiled.records["tcp_deviation"])


class _ForeignPulses:
    """A pulse stream that no train gives: jumps of several steps, reversals, and ideal
    positions the monitor must not use (not finite, beyond a kilometre)."""

    def __init__(self, rate_hz: int) -> None:
        self.ns = period_ns(rate_hz)

    def sample(self, j: int) -> PulseTrainSample:
        n = (j // 40) % 7 - 2 if j < 400 else 3
        ideal = n * 5.0e-6
        if 100 <= j < 105:
            ideal = math.nan
        elif j == 150:
            ideal = 2.0e3
        return PulseTrainSample(j * self.ns, j, 250.0, n, 1, 1, ideal)


def test_the_compiled_batch_runs_a_foreign_setpoint_stream_as_the_stages_do(assert_same_records):
    machines = [build_machine(_cfg(duration=0.05)) for _ in range(2)]
    for m in machines:
        m.setpoint_stage = lambda m=m: _ForeignPulses(m.cfg.rates.setpoint_hz)
    compiled, stages = run_batch(machines[0]), run_stages(machines[1])
    assert_same_records(compiled, stages)
    assert compiled.batch.res.monitor_held[0] == 6          # the five NaNs and the wild one held


def test_a_diverging_run_keeps_its_records_up_to_the_diverging_tick():
    cfg = _cfg(duration=0.05, driver__V_rated=3000.0)
    seen = {t: [] for t in TOPICS}
    with pytest.raises(DivergenceError, match="V_rated") as compiled_error:
        run_batch(build_machine(cfg), sink=lambda t, r: seen[t].append(r), keep=False)
    stage_seen = {t: [] for t in TOPICS}
    with pytest.raises(DivergenceError) as stage_error:
        run_stages(build_machine(cfg), sink=lambda t, r: stage_seen[t].append(r), keep=False)
    assert str(compiled_error.value) == str(stage_error.value)
    assert 0 < len(seen["state"]) == len(stage_seen["state"]) < 500
    for topic in TOPICS:
        assert len(seen[topic]) == len(stage_seen[topic]), topic
    assert all(np.array_equal(a.x, b.x) for a, b in zip(seen["state"], stage_seen["state"]))


def test_R_rows_equal_R_single_runs():
    plant = StepperStage()
    base = StepperDriverParams()
    drivers = [base, dataclasses.replace(base, mode="chopper"), dataclasses.replace(base, V_rated=1.2),
               dataclasses.replace(base, microsteps=8)]
    N, f = 600, 10000
    t = np.arange(N) / f
    # per row its own pulse train: 200, 400, 300, 800 pulses/s from 5 ms on
    counts = np.stack([np.clip(np.floor((t - 0.005) * rate + 1e-9).astype(np.int64) + 1, 0, None)
                       for rate in (200.0, 400.0, 300.0, 800.0)], axis=1)
    ideal = counts * 5.0e-6
    x0 = np.repeat(plant.initial_state()[:, None], 4, axis=1)
    x0[6, 2] += 1.0e-7                                      # a row that starts off its spring's rest

    def loop(rows):
        return StepperLoop(plant, [drivers[r] for r in rows], 2, 0.5 / f, delay=1, d_sp=1, d_mon=2,
                           tolerance=2.0e-6, x_init=x0[:, rows]).run(counts[:, rows], ideal[:, rows], N)
    every = loop([0, 1, 2, 3])
    for r in range(4):
        one = loop([r])
        for name in ("x", "u", "V", "energy", "signals", "monitor"):
            np.testing.assert_allclose(getattr(every, name)[..., r], getattr(one, name)[..., 0], rtol=1e-12,
                                       atol=0, err_msg=name)
    assert np.ptp(every.x[-1, 6]) > 1.0e-6                 # the rows went their own ways


def test_the_pulse_trains_columns_are_its_samples():
    machine = build_machine(_cfg(driver__microsteps=2, setpoint__count=40, setpoint__t_start=0.0123))
    gen = machine.setpoint_stage()
    n = 2200                                                # past the last pulse at 0.2073 s
    cols = gen.columns(n)
    samples = [gen.sample(j) for j in range(n)]
    assert cols["pulse_count"].tolist() == [s.pulse_count for s in samples]
    assert cols["ideal_position"].tolist() == [s.ideal_position for s in samples]
    assert cols["stamps"].tolist() == [s.stamp_ns for s in samples]
    assert cols["pulse_count"][-1] == 40
