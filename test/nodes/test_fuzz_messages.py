"""Property-based (hypothesis): malformed and wild messages into what the nodes do with an
incoming message, without DDS: message -> record (nodes.conversion.msg_to_record), the edge
checks (sim.inputs), then the stage the node feeds (controller, plant, monitor).

Whatever arrives, a node never raises, and what it publishes is finite: a sample is either
refused at the edge with a reason, or the stage's own policy (setpoint guard, held nominal)
turns it into finite numbers; a wild but well-formed command may only end the run with the
plant's divergence report."""
from __future__ import annotations

import math
from pathlib import Path

import feed_axis_sim.msg as fam
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from feed_axis_sim.models.base import DivergenceError
from feed_axis_sim.nodes.conversion import msg_to_record, record_to_msg
from feed_axis_sim.sim.runtime import SetpointJoin
from feed_axis_sim.params import load_run_config
from feed_axis_sim.sim.inputs import InputCheck, SequenceCheck
from feed_axis_sim.sim.machines import build_machine
from feed_axis_sim.basics.records import CommandSample, DeviationSample, StateSample

CONFIG = Path(__file__).resolve().parents[2] / "config"
MACHINES = {n: build_machine(load_run_config(CONFIG / f"{n}.yaml"))
            for n in ("servo_axis", "stepper_stage", "gantry")}
CHECKS = {n: InputCheck(m) for n, m in MACHINES.items()}
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

wild = st.floats(allow_nan=True, allow_infinity=True)          # NaN, inf, 1e308, -0.0, subnormals
plausible = st.floats(-1.0, 1.0)
values = st.one_of(wild, plausible, st.sampled_from([0.4, 0.0, math.nan, math.inf, -math.inf, 1e308]))
arrays = st.lists(values, max_size=5)
names = st.one_of(st.just(["x"]), st.just(["x", "y", "z"]), st.just(["V_a"]),
                  st.lists(st.text(max_size=6), max_size=4))
seqs = st.one_of(st.integers(0, 2**64 - 1), st.integers(0, 2_000_000_000_000))
stamps = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))
@st.composite
def _stamps_of(draw, seq: int, tick_ns: int):
    """Mostly the stamp of ``seq`` (so the sample gets past the stamp check to the stage),
    sometimes any stamp at all."""
    ns = seq * tick_ns
    if ns < 2**31 * 10**9 and draw(st.integers(0, 4)):
        return divmod(ns, 1_000_000_000)
    return draw(stamps)


def _stamped(msg, stamp, seq):
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.seq = seq
    return msg


def _seq_and_stamp(draw, tick_ns: int):
    seq = draw(seqs)
    return draw(_stamps_of(seq, tick_ns)), seq


@st.composite
def setpoint_msgs(draw):
    n = draw(st.sampled_from([0, 1, 3, None]))       # None: each array its own length
    arr = arrays if n is None else st.lists(values, min_size=n, max_size=n)
    msg = fam.AxisSetpoint(axis_names=draw(names), position=draw(arr), velocity=draw(arr),
                           acceleration=draw(arr))
    return _stamped(msg, *_seq_and_stamp(draw, CHECKS["servo_axis"].tick_ns["setpoint"]))


@st.composite
def pulse_msgs(draw):
    msg = fam.PulseTrain(pulse_frequency_hz=draw(values), pulse_count=draw(st.integers(-2**63, 2**63 - 1)),
                         direction=draw(st.integers(-128, 127)), microsteps=draw(st.integers(0, 2**16 - 1)),
                         ideal_position=draw(values))
    return _stamped(msg, *_seq_and_stamp(draw, CHECKS["stepper_stage"].tick_ns["setpoint"]))


def _reference_state(machine: str, k: int = 0) -> StateSample:
    stage = MACHINES[machine].plant_stage()
    return stage.observe(stage.initial_state(), np.zeros(stage.n_inputs), k, 1000)


@st.composite
def state_msgs(draw, machine: str):
    """Mostly the plant's own shape with wild values in places; sometimes wrong shapes."""
    ref = record_to_msg(_reference_state(machine), fam.PlantState)
    msg = fam.PlantState(machine=draw(st.one_of(st.just(machine), st.text(max_size=12))))
    for f in ("x", "axis_position", "axis_velocity", "motor_speed", "motor_current", "motor_torque",
              "load_position", "electrical_power", "energy_motoring"):
        good = list(getattr(ref, f))
        how = draw(st.sampled_from(["good", "good", "poke", "wrong"]))
        if how == "poke" and good:
            i = draw(st.integers(0, len(good) - 1))
            good[i] = draw(values)
        elif how == "wrong":
            good = draw(arrays)
        setattr(msg, f, good)
    return _stamped(msg, *_seq_and_stamp(draw, CHECKS[machine].tick_ns["control"]))


@st.composite
def command_msgs(draw, machine: str):
    plant = MACHINES[machine].plant_model
    n = len(plant.input_names)
    chans = draw(st.one_of(st.just(list(plant.input_names)), names))
    volts = draw(st.one_of(st.lists(values, min_size=n, max_size=n), arrays,
                           st.lists(st.floats(-30.0, 30.0), min_size=n, max_size=n)))
    msg = fam.DriveCommand(channel_names=chans, voltage=volts, saturated=draw(st.booleans()),
                           drive_state=draw(st.integers(0, 255)))
    return _stamped(msg, *_seq_and_stamp(draw, CHECKS[machine].tick_ns["control"]))


def _finite_record(rec) -> bool:
    return all(np.all(np.isfinite(np.asarray(v, dtype=float))) for k, v in rec.fields().items()
               if isinstance(v, (tuple, np.ndarray, float)) and k not in ("axis_names", "channel_names"))


@pytest.mark.parametrize("machine", ["servo_axis", "gantry"])
@FUZZ
@given(data=st.data())
def test_wild_setpoints_give_finite_commands_or_are_refused(machine, data):
    """A stream of wild setpoints into the controller stage: every command finite and within
    the drive's voltage limits; a refused setpoint leaves the last good one in force."""
    m, check = MACHINES[machine], CHECKS[machine]
    stage = m.controller_stage()
    st_rec = _reference_state(machine)
    v_max = max(c.gains.V_max for c in getattr(stage, "ctrls", [getattr(stage, "ctrl", None)]))
    for k, msg in enumerate(data.draw(st.lists(setpoint_msgs(), min_size=1, max_size=20))):
        sp = msg_to_record(msg, m.setpoint_type[1])
        if check.setpoint(sp):
            continue                    # refused at the edge: the node drops it
        cmd = stage.update(sp, st_rec)
        assert _finite_record(cmd), (sp, cmd)
        assert all(abs(v) <= v_max for v in cmd.voltage)
        # the velocity-loop integrator is not wound up to inf by one wild sample
        assert all(math.isfinite(c.integral) for c in getattr(stage, "ctrls", [getattr(stage, "ctrl", None)]))
    # still a working controller: a good setpoint afterwards gives a finite command
    good = m.setpoint_stage().sample(0)
    assert _finite_record(stage.update(good, st_rec))


@FUZZ
@given(st.lists(pulse_msgs(), min_size=1, max_size=20))
def test_wild_pulse_trains_give_finite_phase_voltages_or_are_refused(msgs):
    m, check = MACHINES["stepper_stage"], CHECKS["stepper_stage"]
    stage, mon = m.controller_stage(), m.monitor_stage()
    st_rec = _reference_state("stepper_stage")
    for msg in msgs:
        sp = msg_to_record(msg, m.setpoint_type[1])
        if check.setpoint(sp):
            continue
        assert _finite_record(stage.update(sp, st_rec))
        assert _finite_record(mon.update(sp, st_rec, 0))


@pytest.mark.parametrize("machine", ["servo_axis", "stepper_stage", "gantry"])
@FUZZ
@given(data=st.data())
def test_wild_states_are_refused_or_give_finite_commands_and_deviations(machine, data):
    m, check = MACHINES[machine], CHECKS[machine]
    ctrl, mon = m.controller_stage(), m.monitor_stage()
    sp = m.setpoint_stage().sample(0)
    for msg in data.draw(st.lists(state_msgs(machine), min_size=1, max_size=8)):
        rec = msg_to_record(msg, StateSample)
        reason = check.state(rec)
        if reason:
            assert reason.split(":")[0] in ("stamp not of its seq", "wrong machine", "wrong length", "not finite")
            continue
        assert _finite_record(ctrl.update(sp, rec))
        assert _finite_record(mon.update(sp, rec, 0))


@pytest.mark.parametrize("machine", ["servo_axis", "stepper_stage", "gantry"])
@FUZZ
@given(data=st.data())
def test_wild_commands_are_refused_or_integrated_finite(machine, data):
    """A command the edge lets through (within the drive's voltage) gives a finite next state:
    never a NaN state, never a divergence, never another error."""
    m, check = MACHINES[machine], CHECKS[machine]
    plant = m.plant_stage()
    x = plant.initial_state()
    for msg in data.draw(st.lists(command_msgs(machine), min_size=1, max_size=5)):
        cmd = msg_to_record(msg, CommandSample)
        if check.command(cmd):
            continue
        x = plant.advance(x, cmd)
        assert np.all(np.isfinite(x))


@pytest.mark.parametrize("machine", ["servo_axis", "stepper_stage", "gantry"])
@FUZZ
@given(data=st.data())
def test_a_divergence_report_is_one_line(machine, data):
    """The plant's divergence report (e.g. a wild voltage straight into the stage, past the
    edge check) is one line: the CLI prints it as it is."""
    plant = MACHINES[machine].plant_stage()
    n = plant.n_inputs
    volts = data.draw(st.lists(st.floats(-1e6, 1e6), min_size=n, max_size=n))
    try:
        x = plant.advance(plant.initial_state(), CommandSample(0, 0, (), tuple(volts), False))
    except DivergenceError as err:
        assert str(err) and "\n" not in str(err)
    else:
        assert np.all(np.isfinite(x))


@FUZZ
@given(st.lists(st.integers(0, 60), max_size=60), st.lists(st.floats(0.0, 0.5), max_size=60))
def test_sequence_check_passes_only_increasing_seq_and_resyncs_after_silence(seqs_in, gaps):
    chk = SequenceCheck(resync_s=0.1)
    t, accepted = 0.0, []
    for i, s in enumerate(seqs_in):
        t += gaps[i] if i < len(gaps) else 0.001
        before = (chk.last, chk.t_last)
        if not chk.accept(s, t):
            accepted.append((s, t))
            # accepted: a higher seq, or the first after a silence longer than resync_s
            assert before[0] is None or s > before[0] or t - before[1] > 0.1
        else:
            assert s <= before[0] and t - before[1] <= 0.1
    # between resyncs the accepted seqs strictly increase
    for (s0, t0), (s1, t1) in zip(accepted, accepted[1:]):
        assert s1 > s0 or t1 - t0 > 0.1


def test_a_sample_from_the_future_is_refused_and_does_not_hold_back_the_stream():
    """Stamped as its seq says, seq 10**9 (a foreign writer's) a few ms into a run: refused by
    the run's clock, so the producer's next sample is taken; without the clock it would stand
    as the latest and hold the stream back as out of order until a resync (a CI garbage run:
    the plant went stale 'last seq 1000000000')."""
    chk, blind = SequenceCheck(resync_s=0.1), SequenceCheck(resync_s=0.1)
    for c, newest in ((chk, 505), (blind, None)):
        assert c.accept(5, 0.005, newest) == ""
    assert chk.accept(10**9, 0.0055, 505).startswith("from the future: seq 1000000000")
    assert blind.accept(10**9, 0.0055) == ""
    assert chk.accept(6, 0.006, 506) == ""
    assert blind.accept(6, 0.006).startswith("duplicated or out of order")


def test_lockstep_sequence_check_takes_only_the_next_tick():
    chk = SequenceCheck(next_only=True)
    assert [chk.accept(s) == "" for s in (0, 1, 1, 3, 2, 0, 3)] == [True, True, False, False, True, False, True]


@FUZZ
@given(st.lists(st.tuples(st.integers(0, 12), values), max_size=40))
def test_lockstep_join_pairs_each_state_with_the_first_setpoint_of_its_tick(arrivals):
    """Duplicated and out-of-order setpoints: each state k gets the first setpoint that came
    with seq k // d_sp, states are handled in order, none twice, no exception."""
    from feed_axis_sim.basics.records import SetpointSample
    got = []
    join = SetpointJoin(2, True, lambda sp, s: got.append((sp, s)), handle_in_realtime=False, setpoint_period_ns=2_000_000)
    first: dict[int, float] = {}
    for j, x in arrivals:
        first.setdefault(j, x)
        join.add_setpoint(SetpointSample(j, j, ("x",), (x,), (0.0,), (0.0,)))
    for k in range(26):
        join.add_state(_reference_state("servo_axis", k))
    ks = [s.seq for _, s in got]
    assert ks == list(range(len(ks)))
    for sp, s in got:
        assert sp.seq == s.seq // 2
        assert sp.position[0] == first[sp.seq] or (math.isnan(sp.position[0]) and math.isnan(first[sp.seq]))


@pytest.mark.parametrize("machine", ["servo_axis", "stepper_stage", "gantry"])
@FUZZ
@given(data=st.data())
def test_a_non_finite_nominal_is_held_by_the_monitor(machine, data):
    """The monitor's statistics are never poisoned: a non-finite setpoint position holds the
    last finite nominal, and peak/RMS stay finite."""
    m = MACHINES[machine]
    mon = m.monitor_stage()
    st_rec = _reference_state(machine)
    good = m.setpoint_stage().sample(0)
    for msg in data.draw(st.lists(setpoint_msgs() if machine != "stepper_stage" else pulse_msgs(),
                                  min_size=1, max_size=10)):
        sp = msg_to_record(msg, m.setpoint_type[1])
        if CHECKS[machine].setpoint(sp):
            continue
        dev = mon.update(sp, st_rec, 0)
        assert isinstance(dev, DeviationSample) and _finite_record(dev), dev
    assert _finite_record(mon.update(good, st_rec, 1))


def test_realtime_commands_may_repeat_their_seq_but_not_go_back():
    """The controller's timer and the plant's are not in step: a state may be answered twice,
    and the later (newer) command must be taken."""
    chk = SequenceCheck(resync_s=0.1, repeat=True)
    assert [chk.accept(s, 0.001 * i) == "" for i, s in enumerate((5, 5, 6, 4, 6, 7))] == \
        [True, True, True, False, True, True]
