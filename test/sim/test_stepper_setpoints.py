"""The stepper stage's own setpoints: the pulse counter and the ideal table position
n * lead / (4 p * microsteps) of the plant's motor (seed 001: a full step is 1/(4 p) rev)."""
from __future__ import annotations

import copy
from pathlib import Path

import pytest

from feed_axis_sim.params import load_run_config, parse_run_config
from feed_axis_sim.sim.machines import build_machine

CONFIG = Path(__file__).resolve().parents[2] / "config" / "stepper_stage.yaml"


@pytest.mark.parametrize("teeth", [50, 25])
def test_the_ideal_position_counts_the_plants_full_steps_per_revolution(teeth):
    cfg = load_run_config(CONFIG)
    sections = copy.deepcopy(cfg.sections)
    sections["plant"]["motor"]["p"] = teeth
    machine = build_machine(parse_run_config(sections, cfg.source))
    stage = machine.setpoint_stage()
    lead = sections["plant"]["screw"]["lead"]
    microsteps = sections["driver"]["microsteps"]
    j = machine.cfg.rates.setpoint_hz // 10            # 0.1 s into the train
    sp = stage.sample(j)
    assert sp.pulse_count != 0
    assert sp.ideal_position == pytest.approx(sp.pulse_count * lead / (4 * teeth * microsteps), rel=1e-12)


@pytest.mark.parametrize("mode", ["voltage", "chopper"])
def test_the_edge_admits_the_phase_voltage_of_the_drivers_own_output_stage(mode):
    cfg = load_run_config(CONFIG)
    sections = copy.deepcopy(cfg.sections)
    sections["driver"]["mode"] = mode
    machine = build_machine(parse_run_config(sections, cfg.source))
    d = sections["driver"]
    expect = d["V_supply"] if mode == "chopper" else 2.0 ** 0.5 * d["V_rated"]
    assert machine.voltage_limits() == pytest.approx((expect, expect), rel=1e-12)
