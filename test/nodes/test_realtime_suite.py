"""The node suite in realtime: wall-clock timers, simulated time follows the wall clock,
loop periods measured and reported."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros


def _fifo_allowed() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except PermissionError:
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


@pytest.mark.slow      # a process per node at SCHED_FIFO: make test-slow, CI (make test runs the composed default)
def test_realtime_run_reports_its_loop_periods(tmp_path, servo_config_path):
    cfg = tmp_path / "servo_axis.yaml"
    cfg.write_text(servo_config_path.read_text().replace("realtime_priority: 0 ", "realtime_priority: 50"))
    before = time.perf_counter()        # the loops' clock (CLOCK_MONOTONIC): one timebase for every process
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(cfg),
                          "--mode", "realtime", "--processes", "--duration", "2.0", "--record", str(tmp_path),
                          "--params-file", str(servo_config_path.parent / "realtime/servo_axis.yaml"),
                          "--name", "rt", "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    # the realtime profile's velocity loop has its margin: no warning (test_cli_warnings below)
    assert "unstable" not in out.stderr
    s = json.loads(out.stdout)
    assert s["mode"] == "realtime"
    after = time.perf_counter()
    # the run simulated its duration (how closely it kept pace with the wall clock is
    # bench/run_all.py --only realtime's real-time factor)
    assert s["sim_time_s"] == pytest.approx(2.0)
    loop = s["loop"]
    for key in ("period_mean_s", "period_p99_s", "period_max_s", "overruns", "cycles", "caught_up_periods",
                "slots_hit", "slots_missed", "longest_miss_run", "watchdog_faults", "late_commands"):
        assert key in loop
    # every period from the first command's slot on is a slot, hit or missed
    n = round(s["sim_time_s"] * s["control_rate_hz"])
    assert loop["slots_hit"] > 0 and loop["slots_hit"] + loop["slots_missed"] == n - loop["command_delay_ticks"]
    assert loop["longest_miss_run"] <= loop["slots_missed"]
    # how well the periods hold is a benchmark's business (bench/run_all.py --only realtime);
    # here: the statistics are consistent (the p99 and the mean within the max, overruns counted
    # among the cycles)
    assert loop["cycles"] > 0 and loop["overruns"] <= loop["cycles"]
    assert 0.0 < loop["period_p99_s"] <= loop["period_max_s"] and 0.0 < loop["period_mean_s"] <= loop["period_max_s"]
    # ros.realtime_priority 50: the critical path runs SCHED_FIFO where this machine allows it
    # (else at normal priority, with a warning); the listeners stay at normal priority
    fifo = "SCHED_FIFO 50" if _fifo_allowed() else "normal"
    for n, r in s["nodes"].items():
        assert r["scheduling"] == (fifo if n in ("plant_integrator", "axis_controller", "setpoint_generator")
                                   else "normal"), (n, r)
    # the recording holds the streams; in realtime a late sample may be skipped (a loaded
    # machine skips many: the benchmark measures how many), never duplicated or reordered
    from feed_axis_sim.bag.reader import read_run
    run = read_run(s["bag"])
    seq = [m.seq for m in run.messages["state"]]
    assert seq == sorted(set(seq)) and seq[-1] > 0.5 * s["sim_time_s"] * s["control_rate_hz"] and len(seq) > 10
    # the plant's tick 0 is a reading of the wall clock the loops pace on, taken during this run
    origin = [m.origin_s for m in run.messages["run_status"] if m.node == "plant_integrator" and m.state == 1]
    assert origin and before < origin[0] < after, (before, origin[:1], after)


def test_realtime_streams_count_from_the_plants_tick_zero(tmp_path, servo_config_path):
    """The plant's RUNNING carries its tick 0 on the loop clock and the generator counts its
    samples from it: setpoint j and state j are of one instant, so the analysis of the bag
    (setpoint held at the state's stamp) measures the following error the controller saw, but
    for the race between the two streams' arrival. Gains with a margin for late commands, a
    0.1 m/s cycle and a 20 mm contour limit keep a realtime run on a loaded machine out of the
    drive's alarm (whose braking setpoint is not the stream's)."""
    from feed_axis_sim.analysis.analyzer import analyze
    from feed_axis_sim.bag.reader import iter_bag
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(servo_config_path),
                          "--mode", "realtime", "--processes", "--duration", "3.0", "--record", str(tmp_path), "--name", "rt",
                          "--set", "setpoint.v_max=0.1", "--set", "limits.following_error_limit=0.02",
                          "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    bag = s["bag"]
    sp, fe_ctrl, fb, origin = {}, {}, {}, []
    for topic, stamp, m in iter_bag(bag):
        if topic == "/setpoint":
            sp[stamp] = (m.position[0], m.velocity[0])
        elif topic == "/command" and m.drive_state == 0:
            fe_ctrl[stamp] = m.following_error[0]
        elif topic == "/state":
            fb[stamp] = m.axis_position[0]
        elif topic == "/run_status" and m.node == "plant_integrator" and m.state == 1:
            origin.append(m.origin_s)
    assert origin and origin[0] > 0.0
    # every recorded setpoint is stamped seq x period from the plant's tick 0 (the analysis
    # counts any other stamp as foreign). The stream need not start at seq 0: a generator that
    # hears RUNNING more than CATCH_UP periods late skips the samples already past, as any
    # late timer does (sim/runtime/pacing.py)
    setpoints = analyze(bag)["messages"]["/setpoint"]
    assert setpoints["foreign"] == 0 and setpoints["received"] > 0.5 * 3.0 * s["control_rate_hz"], setpoints
    t_sp = np.array(sorted(sp))
    diff = []
    for t, x in fb.items():
        i = int(np.searchsorted(t_sp, t, side="right")) - 1
        if i < 0 or t not in fe_ctrl:
            continue
        x_set, v = sp[t_sp[i]]
        if abs(v) > 0.09:                                       # at the 0.1 m/s cruise
            diff.append(abs((x_set - x) - fe_ctrl[t]))
    assert len(diff) > 50
    same = float(np.mean(np.array(diff) < 1e-9))
    print(f"\ncruise: the controller paired state k with setpoint k in {100 * same:.1f} % of {len(diff)} ticks, "
          f"median |difference| {np.median(diff) * 1e6:.1f} um")
    # how often the controller has setpoint k when it answers state k is a race between the
    # two streams that the machine's load decides: printed, not asserted


def test_launch_warns_of_a_velocity_loop_without_margin_at_its_command_slot(servo_config_path):
    """The 1 kHz file's loop (tuned for the paper's d = 0) has none for one period late; the
    realtime profile's has it at d and d + 1 (no DDS: the warning is computed before launch)."""
    from feed_axis_sim.sim.servo_margin import delay_margin_warning
    from feed_axis_sim.params import load_run_config, realtime_profile
    bare = load_run_config(servo_config_path)
    text = delay_margin_warning(bare, "REMEDY")
    assert "unstable with its command 0 or 1 periods late (rates.command_delay_ticks 0; spectral radius 1.171)" \
        in text and "REMEDY" in text
    assert delay_margin_warning(load_run_config(servo_config_path, [realtime_profile(servo_config_path)]), "") is None


def test_the_default_realtime_run_is_composed_and_records_every_sample_it_published(tmp_path, servo_config_path):
    """launch --mode realtime without a deployment: the suite_container with the machine's
    realtime profile (the drive closes the velocity loop, SCHED_FIFO where allowed); every
    sample published is in the bag (how many slots hold is a benchmark's business)."""
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(servo_config_path),
                          "--mode", "realtime", "--duration", "2.0", "--record", str(tmp_path), "--name", "rt",
                          "--json"], capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert "suite_container" in s["nodes"] and s["control_rate_hz"] == 250
    assert s["nodes"]["plant_integrator"]["scheduling"] == ("SCHED_FIFO 50" if _fifo_allowed() else "normal")
    for stream, (recorded, published) in s["recorded_of_published"].items():
        assert recorded == published > 0, stream
    from feed_axis_sim.bag.reader import read_run
    cmd = read_run(s["bag"]).messages["command"][-1]
    assert cmd.voltage.size == 0 and cmd.velocity.size == 1 and list(cmd.channel_names) == ["omega_a"]
