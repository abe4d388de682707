"""The gantry's compiled closed loop: the batch equals the stages tick by tick, bit for bit
(the moving axes, a command delay, rejected and wild setpoints), the analysis of its columns
equals that of the records, and R rows equal R single runs."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from feed_axis_sim.analysis.metrics import batch_metrics, record_metrics
from feed_axis_sim.basics.records import SetpointSample
from feed_axis_sim.basics.timebase import period_ns
from feed_axis_sim.params import load_parameter_file, parse_run_config, set_by_name
from feed_axis_sim.sim.gantry_batch import gantry_law, gantry_setpoint_columns
from feed_axis_sim.sim.gantry_loop import GantryLoop
from feed_axis_sim.sim.machines import build_machine
from feed_axis_sim.sim.schedule import run_batch, run_stages

CFG = Path(__file__).resolve().parents[2] / "config" / "gantry.yaml"


def _cfg(**dotted):
    """config/gantry.yaml with the parameters ``a__b=value`` (a.b) set."""
    m = load_parameter_file(CFG)
    for key, value in dotted.items():
        m = set_by_name(m, key.replace("__", "."), value)
    return parse_run_config(m, str(CFG))


class _WildSetpoints:
    """The paper's motion on X with a non-finite sample on Y, a run of them on X, and a
    nominal beyond any travel (the monitor holds its last usable inputs)."""

    def __init__(self, inner, rate_hz: int) -> None:
        self.inner, self.ns = inner, period_ns(rate_hz)

    def sample(self, j: int) -> SetpointSample:
        s = self.inner.sample(j)
        pos, vel = list(s.position), list(s.velocity)
        if j == 40:
            pos[1] = math.nan
        elif 120 <= j < 125:
            vel[0] = math.inf
        elif 200 <= j < 203:
            pos[2] = 5.0e3
        return dataclasses.replace(s, position=tuple(pos), velocity=tuple(vel))


#: dotted overrides per case; the X-Z move crosses bins from 0.5 s on
CASES = {
    "papers_xz_move": {"duration": 0.65},
    "command_delay_1": {"duration": 0.3, "rates__command_delay_ticks": 1},
    "monitor_every_second_tick": {"duration": 0.3, "rates__monitor_hz": 500, "setpoint__moving": "y"},
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_compiled_batch_equals_the_stages_tick_by_tick_bit_for_bit(case, assert_same_records):
    cfg = _cfg(**CASES[case])
    compiled, stages = run_batch(build_machine(cfg)), run_stages(build_machine(cfg))
    assert compiled.batch is not None and stages.batch is None
    assert_same_records(compiled, stages)


def test_the_compiled_batch_rejects_and_holds_setpoints_as_the_stages_do(assert_same_records):
    machines = [build_machine(_cfg(duration=0.25)) for _ in range(2)]
    for m in machines:
        own = m.setpoint_stage()
        m.setpoint_stage = lambda m=m, own=own: _WildSetpoints(own, m.cfg.rates.setpoint_hz)
    compiled, stages = run_batch(machines[0]), run_stages(machines[1])
    assert_same_records(compiled, stages)
    assert compiled.batch.res.rejected[0] == 1 + 5          # Y once, X five times
    assert compiled.batch.res.monitor_held[0] == 1 + 3      # positions only: the NaN and the implausible nominals


def test_the_sink_sees_the_records_in_the_schedules_order():
    cfg = _cfg(duration=0.05)
    seen: dict[str, list] = {"compiled": [], "stages": []}
    run_batch(build_machine(cfg), sink=lambda t, r: seen["compiled"].append((t, r.stamp_ns)), keep=False)
    run_stages(build_machine(cfg), sink=lambda t, r: seen["stages"].append((t, r.stamp_ns)), keep=False)
    assert seen["compiled"] == seen["stages"] and len(seen["stages"]) == 4 * 50


def test_the_analysis_of_the_columns_equals_that_of_the_records():
    cfg = _cfg(duration=0.6)
    compiled = run_batch(build_machine(cfg))
    assert batch_metrics(compiled, cfg) == record_metrics(run_stages(build_machine(cfg)).records, cfg)


def test_R_rows_equal_R_single_runs():
    machine = build_machine(_cfg(duration=0.7))
    rates, plant = machine.cfg.rates, machine.plant_model
    N = 700
    sp = gantry_setpoint_columns(machine.setpoint_stage().samples(N))
    base = machine.drives

    def drives(kv: float, k_p_scale: float):
        axes = {a: dataclasses.replace(getattr(base, a), controller=dataclasses.replace(
            getattr(base, a).controller, kv_per_min=kv, k_p=k_p_scale * getattr(base, a).controller.k_p))
            for a in "xyz"}
        return dataclasses.replace(base, **axes)
    variants = [drives(kv, s) for kv, s in ((1500.0, 1.0), (2500.0, 0.8), (3500.0, 1.2))]

    def loop(ds):
        laws = [gantry_law(_With(d), rates.control_period) for d in ds]
        law = dataclasses.replace(laws[0], **{f: np.concatenate([getattr(w, f) for w in laws])
                                             for f in ("kv", "k_FF", "k_p", "k_i", "V_max", "h", "R", "k_e",
                                                       "i_max")})
        return GantryLoop(plant, law, rates.plant_substeps, rates.plant_step, rates.command_delay_ticks, 1, 1,
                          machine.monitor.tolerance).run(sp, N)
    rows = loop(variants)
    assert rows.error is None
    for r, d in enumerate(variants):
        one = loop([d])
        for name in ("x", "V", "energy", "following_error", "monitor"):
            np.testing.assert_allclose(getattr(rows, name)[..., r], getattr(one, name)[..., 0], rtol=1e-12, atol=0,
                                       err_msg=name)
    # the variants differ: the rows are not one run repeated
    assert not np.array_equal(rows.x[..., 0], rows.x[..., 2])


@dataclasses.dataclass(frozen=True)
class _With:
    """A stand-in machine for :func:`gantry_law`: only its drives."""

    drives: object
