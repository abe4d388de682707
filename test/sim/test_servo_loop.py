"""The servo axis's compiled closed loop: the batch equals the stages tick by tick, bit for
bit (guard, contour alarm, delay, feedback kinds), and R rows equal R single runs."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from feed_axis_sim.control.cascade import CascadeParams
from feed_axis_sim.params import parse_run_config
from feed_axis_sim.sim.machines import build_machine
from feed_axis_sim.basics.records import SetpointSample
from feed_axis_sim.sim.schedule import TOPICS, run_batch, run_stages
from feed_axis_sim.sim.servo_loop import GUARD_EVENTS, ServoLoop
from feed_axis_sim.basics.timebase import period_ns


def _cfg(servo_cfg, **dotted):
    m = copy.deepcopy(dict(servo_cfg.sections))
    for key, value in dotted.items():
        *path, last = key.split("__")
        node = m
        for p in path:
            node = node[p]
        node[last] = value
    return parse_run_config(m, servo_cfg.source)


class _WildSetpoints:
    """A setpoint stream that trips every rule of the guard: a ramp, a non-finite sample, a
    step beyond the axis speed, a target beyond the travel, a speed beyond v_max."""

    def __init__(self, rate_hz: int) -> None:
        self.ns = period_ns(rate_hz)

    def sample(self, j: int) -> SetpointSample:
        x, v = 0.4 + 0.1 * min(j, 200) * 1e-3, 0.1 if j < 200 else 0.0
        if j == 100:
            x = math.nan
        elif 250 <= j < 260:
            x += 0.01                       # a 10 mm step: ramped at v_max
        elif 300 <= j < 305:
            x = 0.9                         # beyond travel_max
        elif 350 <= j < 355:
            v = 0.7                         # beyond limits.v_max
        return SetpointSample(j * self.ns, j, ("x",), (x,), (v,), (0.0,))


CASES = {
    "reference_cycle": {},
    "command_delay_2": {"rates__command_delay_ticks": 2, "controller__k_p": 1.5, "controller__k_i": 100.0},
    "linear_scale": {"plant__position_feedback": "linear_scale"},
    "contour_alarm": {"limits__following_error_limit": 5.0e-5},
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_compiled_batch_equals_the_stages_tick_by_tick_bit_for_bit(servo_cfg, case, assert_same_records):
    cfg = _cfg(servo_cfg, duration=0.6, **CASES[case])
    compiled, stages = run_batch(build_machine(cfg)), run_stages(build_machine(cfg))
    assert_same_records(compiled, stages)
    if case == "contour_alarm":
        assert {c.drive_state for c in compiled.records["command"]} == {0, 1, 2}


def test_the_compiled_batch_applies_the_guard_as_the_stage_does(servo_cfg, assert_same_records):
    machines = [build_machine(_cfg(servo_cfg, duration=0.45)) for _ in range(2)]
    for m in machines:
        m.setpoint_stage = lambda m=m: _WildSetpoints(m.cfg.rates.setpoint_hz)
    assert_same_records(run_batch(machines[0]), run_stages(machines[1]))
    # the stream trips each of the guard's rules (the loop's event table is the guard's texts)
    guard = machines[1].controller_stage().guard
    gen = _WildSetpoints(1000)
    for sp in map(gen.sample, range(450)):
        guard.filter(sp.position[0], sp.velocity[0], sp.acceleration[0])
    assert set(guard.events) == set(GUARD_EVENTS)


def test_a_diverging_run_keeps_its_records_up_to_the_diverging_tick(servo_cfg):
    cfg = _cfg(servo_cfg, duration=0.5, controller__k_p=2000.0, controller__V_max=1.0e9,
               plant__motor__i_max=1.0e9)
    from feed_axis_sim.models.base import DivergenceError
    seen: dict[str, list] = {t: [] for t in TOPICS}
    with pytest.raises(DivergenceError, match="k_p"):
        run_batch(build_machine(cfg), sink=lambda t, r: seen[t].append(r), keep=False)
    stage_seen: dict[str, list] = {t: [] for t in TOPICS}
    with pytest.raises(DivergenceError):
        run_stages(build_machine(cfg), sink=lambda t, r: stage_seen[t].append(r), keep=False)
    assert 0 < len(seen["state"]) == len(stage_seen["state"]) < 500
    assert all(np.array_equal(a.x, b.x) for a, b in zip(seen["state"], stage_seen["state"]))


def test_R_rows_equal_R_single_runs(servo_cfg):
    machine = build_machine(_cfg(servo_cfg, duration=0.4))
    rates, pp, plant = machine.cfg.rates, machine.params, machine.plant_model
    N = 400
    gen = machine.setpoint_stage()
    sp = np.array([[s.position[0], s.velocity[0], s.acceleration[0]] for s in map(gen.sample, range(N))])[:, :, None]
    import dataclasses
    gains = [dataclasses.replace(pp.controller, kv_per_min=kv, k_p=kp) for kv, kp in
             ((625.0, 6.0), (2725.0, 3.0), (6025.0, 1.7), (2725.0, 6.0))]
    m = pp.plant.motor

    def loop(g):
        law = CascadeParams.of(g, pp.plant.h, rates.control_period, m.R, m.k_e, m.i_max)
        return ServoLoop(plant, law, rates.plant_substeps, rates.plant_step, 1, 1, 1, pp.limits,
                         pp.monitor.tolerance, x_last=pp.plant.x3_initial).run(sp, N, keep_fine=True)
    rows = loop(gains)
    for r, g in enumerate(gains):
        one = loop([g])
        for name in ("x", "V", "energy", "following_error", "monitor", "fine"):
            np.testing.assert_allclose(getattr(rows, name)[..., r], getattr(one, name)[..., 0], rtol=1e-12, atol=0,
                                       err_msg=name)
