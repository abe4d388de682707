"""Offline analysis of recorded runs: bag metrics equal batch metrics, tolerant reading of a cut
file, loss accounting, plots that draw the recorded data, the HTML report, compare, FRF."""
from __future__ import annotations

import base64
import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from feed_axis_sim.analysis.analyzer import analyze, analyze_records, analyze_run
from feed_axis_sim.analysis.compare import compare
from feed_axis_sim.analysis.frf import WelchH1, h1_estimate
from feed_axis_sim.analysis.metrics import record_metrics, run_metrics
from feed_axis_sim.bag.columns import columns_of as columns
from feed_axis_sim.analysis.run_info import RunInfo, config_run_info
from feed_axis_sim.analysis.streaming import Decimator, SeqTracker
from feed_axis_sim.bag.columns import BlockDecoder, RawMessage
from feed_axis_sim.params import load_run_config, parse_run_config, set_by_name
from feed_axis_sim.sim.batch import simulate
from feed_axis_sim.basics.records import StatusSample

ROOT = Path(__file__).resolve().parents[2]
SERVO = ROOT / "config" / "servo_axis.yaml"
STEPPER = ROOT / "config" / "stepper_stage.yaml"
# keys that describe the source, not the run
SOURCE_KEYS = ("bag", "complete", "truncated", "read_error")


def _run(tmp: Path, config: Path, name: str, duration: float | None = None, cfg=None):
    cfg = cfg or load_run_config(config)
    if duration is not None:
        cfg = cfg.with_overrides(duration=duration)
    bag = tmp / name
    res = simulate(cfg, record=bag)
    return cfg, res, bag


@pytest.fixture(scope="module")
def servo(tmp_path_factory):
    """One reference cycle (3.09 s: two moves with dwells), recorded."""
    return _run(tmp_path_factory.mktemp("servo"), SERVO, "cycle")


@pytest.fixture(scope="module")
def stepper(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("stepper"), STEPPER, "stroke")


@pytest.fixture(scope="module")
def gantry(tmp_path_factory):
    """Three axes, 1 s (the coordinated move is still under way at the end)."""
    return _run(tmp_path_factory.mktemp("gantry"), ROOT / "config" / "gantry.yaml", "xyz", duration=1.0)


def _metrics(res: dict) -> dict:
    return {k: v for k, v in res.items() if k not in SOURCE_KEYS}


def _held_following_error(records) -> np.ndarray:
    """Setpoint held at each state tick minus the feedback, straight from the records."""
    sp, st = records["setpoint"], records["state"]
    t_sp = np.array([s.stamp_ns for s in sp])
    idx = np.searchsorted(t_sp, [s.stamp_ns for s in st], side="right") - 1
    pos = np.array([s.ideal_position if hasattr(s, "ideal_position") else s.position[0] for s in sp])
    return pos[idx] - np.array([s.axis_position[0] for s in st])


# --- bag == batch ----------------------------------------------------------------------------

@pytest.mark.parametrize("which", ["servo", "stepper", "gantry"])
def test_bag_metrics_equal_batch_metrics(which, request):
    cfg, res, bag = request.getfixturevalue(which)
    from_bag = analyze_run(bag, frf=True).result
    from_rec = analyze_records(res.records, cfg, frf=True).result
    assert from_bag["complete"] and not from_bag["truncated"]
    assert from_bag["machine"] == cfg.machine
    assert _metrics(from_bag) == _metrics(from_rec)          # exactly, every key
    n = len(res.records["state"])
    assert from_bag["samples"]["state"] == n
    assert from_bag["messages"]["/state"]["received"] == n
    assert from_bag["messages"]["/state"]["missing"] == 0
    n_axes = len(res.records["setpoint"][0].position) if cfg.machine != "stepper_stage" else 1
    assert len(from_bag["axes"]) == len(from_bag["following_error"]["peak_m"]) == n_axes


def _whole_array_metrics(setpoints, states, deviations, control_period: float) -> dict:
    """An independent implementation of the headline metrics over whole arrays."""
    t_state = np.array([m.stamp_ns for m in states], dtype=np.int64)
    t_sp = np.array([m.stamp_ns for m in setpoints], dtype=np.int64)
    sp_pos = (columns(setpoints, "ideal_position")[:, None] if hasattr(setpoints[0], "ideal_position")
              else columns(setpoints, "position"))
    idx = np.clip(np.searchsorted(t_sp, t_state, side="right") - 1, 0, len(setpoints) - 1)
    fe = sp_pos[idx] - columns(states, "axis_position")
    torque, dev = columns(states, "motor_torque"), columns(deviations, "deviation")
    return {
        "following_error_peak_m": np.abs(fe).max(axis=0).tolist(),
        "following_error_rms_m": np.sqrt(np.mean(fe**2, axis=0)).tolist(),
        "following_error_final_m": fe[-1].tolist(),
        "energy_motoring_J": float(np.sum(columns(states, "energy_motoring")[-1])),
        "torque_peak_Nm": np.abs(torque).max(axis=0).tolist(),
        "torque_rms_Nm": np.sqrt(np.mean(torque**2, axis=0)).tolist(),
        "current_peak_A": np.abs(columns(states, "motor_current")).max(axis=0).tolist(),
        "sim_time_s": float((t_state[-1] - t_state[0]) * 1e-9 + control_period),
        "tcp_deviation_peak_m": np.abs(dev).max(axis=0).tolist(),
        "tcp_deviation_rms_m": np.sqrt(np.mean(dev**2, axis=0)).tolist(),
        "tcp_deviation_p2p_m": (dev.max(axis=0) - dev.min(axis=0)).tolist(),
        "tolerance_breaches": int(sum(bool(d.breach) for d in deviations)),
    }


@pytest.mark.parametrize("which", ["servo", "stepper", "gantry"])
def test_run_metrics_agree_with_whole_array_metrics(which, request):
    """The summary metrics (simulate, launch, sweep) of the streaming analysis equal an
    independent whole-array computation, and those of the bag equal those of the records."""
    cfg, res, bag = request.getfixturevalue(which)
    r = res.records
    ref = _whole_array_metrics(r["setpoint"], r["state"], r["tcp_deviation"], cfg.rates.control_period)
    got = record_metrics(r, cfg)
    assert run_metrics(analyze_run(bag).result) == got
    exact = ("following_error_peak_m", "following_error_final_m", "torque_peak_Nm", "current_peak_A",
             "tcp_deviation_peak_m", "tolerance_breaches")
    for k, v in ref.items():
        if k in exact:
            assert got[k] == v, k
        else:
            np.testing.assert_allclose(got[k], v, rtol=1e-12, atol=1e-300, err_msg=k)
    assert got["saturated_ticks"] == sum(bool(c.saturated) for c in r["command"])
    assert got["alarm_ticks"] == sum(c.drive_state > 0 for c in r["command"])
    assert got["samples"]["state"] == len(r["state"])


def test_servo_cycle_moves_standstill_energy(servo):
    cfg, res, bag = servo
    got = analyze_run(bag).result
    mv = got["moves"]
    assert mv["count"] == [2] and mv["unsettled"] == [0]
    assert mv["band_m"] == cfg.sections["monitor"]["tolerance"]
    a, b = mv["list"]
    assert a["distance_m"] == pytest.approx(0.4, abs=1e-12)
    assert b["distance_m"] == pytest.approx(-0.4, abs=1e-12)
    assert a["start_s"] == pytest.approx(cfg.sections["setpoint"]["initial_dwell"], abs=2e-3)
    for m in (a, b):
        # settled after the setpoint stopped, and before the next move
        assert 0.0 < m["settle_after_end_s"] < cfg.sections["setpoint"]["dwell"]
        assert m["settle_time_s"] == pytest.approx(m["end_s"] - m["start_s"] + m["settle_after_end_s"])
    # one closed cycle (mid-stroke -> end -> mid-stroke); its energy is the motoring energy
    # up to the arrival back home, which the two moves share out
    e = got["energy"]
    assert e["cycles"] == 1
    assert e["per_cycle_J"][0] <= e["motoring_J"]
    assert a["energy_motoring_J"] + b["energy_motoring_J"] == pytest.approx(e["motoring_J"], rel=1e-9)
    assert e["regenerated_sampled_J"] > 0.0 and e["source"] == "plant"
    # standstill after a move: the same error signal restricted to zero setpoint velocity
    fe = _held_following_error(res.records)
    v = np.array([s.velocity[0] for s in res.records["setpoint"]])
    still = (v == 0.0) & np.logical_or.accumulate(v != 0.0)
    assert got["following_error"]["standstill_samples"] == [int(still.sum())]
    assert got["following_error"]["standstill_peak_m"] == [float(np.abs(fe[still]).max())]
    # TCP time over tolerance: samples beyond the tolerance times the monitor period
    dev = np.array([d.deviation[0] for d in res.records["tcp_deviation"]])
    over = int((np.abs(dev) > cfg.sections["monitor"]["tolerance"]).sum())
    assert got["tcp_deviation"]["time_over_tolerance_s"][0] == pytest.approx(over * 1e-3)
    assert got["loop"] is None


def test_stepper_move_is_the_pulse_train(stepper):
    cfg, res, bag = stepper
    got = analyze_run(bag).result
    sp = cfg.sections["setpoint"]
    (m,) = got["moves"]["list"]
    assert m["start_s"] == pytest.approx(sp["t_start"], abs=1e-9)
    last_pulse = sp["t_start"] + (sp["count"] - 1) / sp["frequency"]
    assert m["end_s"] == pytest.approx(last_pulse + 2.0 / sp["frequency"], abs=2e-4)
    assert m["distance_m"] == pytest.approx(sp["count"] * 5e-6, rel=1e-9)
    assert got["energy"]["cycles"] == 0                   # a one-way stroke closes no cycle
    assert len(got["drive"]["voltage_peak_V"]) == 2       # two phases


# --- tolerant reading -------------------------------------------------------------------------

def test_killed_writer_is_read_to_the_last_complete_chunk(servo, tmp_path):
    """A cut .mcap without footer, summary or metadata.yaml: analysed up to the last chunk,
    and what was read equals the batch records of the same prefix."""
    cfg, res, bag = servo
    src = next(bag.glob("*.mcap"))
    cut = tmp_path / "killed" / "killed_0.mcap"
    cut.parent.mkdir()
    data = src.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    got = analyze_run(cut.parent).result
    assert got["truncated"] and not got["complete"] and got["read_error"]
    assert got["machine"] == "servo_axis"                  # from the state messages
    n = got["samples"]
    full = len(res.records["state"])
    assert 0 < n["state"] < full
    assert max(n[t] for t in ("setpoint", "state", "command", "tcp_deviation")) - \
        min(n[t] for t in ("setpoint", "state", "command", "tcp_deviation")) <= 1
    prefix = {t: res.records[t][: n[t]] for t in ("setpoint", "state", "command", "tcp_deviation")}
    ref = analyze_records(prefix, RunInfo()).result
    assert _metrics(got) == _metrics(ref)
    # the chunk boundary: a cut mid-chunk loses that chunk only (chunks are ~1 MiB)
    assert n["state"] * (len(data) / full) > 0.6 * len(data) - 2 * 2**20


def test_cut_inside_the_header_is_a_clean_empty_result(tmp_path):
    p = tmp_path / "x.mcap"
    p.write_bytes(b"\x89MCAP0\r\n\x01\x05")
    got = analyze(p)
    assert got["truncated"] and got["samples"]["state"] == 0 and got["following_error"]["peak_m"] == []


# --- message loss ---------------------------------------------------------------------------------

def test_seq_tracker_counts_gaps_duplicates_out_of_order():
    t = SeqTracker()
    for s in [0, 1, 2, 5, 6, 6, 4, 7, 10]:
        t.add(s)
    r = t.result(expected=12)
    assert r["received"] == 9 and r["duplicates"] == 1 and r["out_of_order"] == 1
    assert r["gaps"] == 2 and r["largest_gap"] == 2          # 3-4 (4 came late), 8-9
    assert r["missing"] == 3                                 # 3, 8, 9
    assert r["missing_at_end"] == 1                          # 11


def test_loss_in_a_recorded_bag(servo, tmp_path):
    from feed_axis_sim.bag.writer import BagWriter, run_info
    from feed_axis_sim.params import to_plain
    from feed_axis_sim.sim.batch import bag_topics
    from feed_axis_sim.sim.machines import build_machine
    cfg, res, _ = servo
    topics = bag_topics(build_machine(cfg))
    st = list(res.records["state"][:400])
    st = st[:100] + st[105:]                       # lost 100..104
    st = st[:250] + [st[249]] + st[250:]           # a duplicate
    st[300], st[301] = st[301], st[300]            # out of order
    with BagWriter(tmp_path / "lossy", topics, run_info(cfg.machine, "realtime", cfg.sections,
                                                         to_plain(cfg.rates), [])) as w:
        for r in res.records["setpoint"][:400]:
            w.write_record("/setpoint", r)
        for r in st:
            w.write_record("/state", r)
    got = analyze(tmp_path / "lossy")
    m = got["messages"]["/state"]
    # the swapped pair shows as a transient forward jump (a gap) and one late arrival
    assert (m["missing"], m["gaps"], m["largest_gap"], m["duplicates"], m["out_of_order"]) == (5, 2, 5, 1, 1)
    assert m["expected"] == len(res.records["state"]) and m["missing_at_end"] == len(res.records["state"]) - 400
    assert got["messages"]["/setpoint"]["missing"] == 0
    assert got["loop"]["state_skipped"] == 5       # a realtime run: skipped periods


def test_a_foreign_writers_samples_are_counted_and_left_out(servo, tmp_path):
    """A recorder stores what was on the wire: here a second writer's setpoints of another
    width with valid stamps, and states and commands whose stamps are not seq x period, among
    the run's own. The analysis is that of the run alone, the foreign samples counted per topic."""
    from feed_axis_sim.bag.writer import BagWriter, run_info
    from feed_axis_sim.params import to_plain
    from feed_axis_sim.sim.batch import bag_topics
    from feed_axis_sim.sim.machines import build_machine
    cfg, res, _ = servo
    topics = bag_topics(build_machine(cfg))
    n = 600
    rec = {t: res.records[t][:n] for t in ("setpoint", "state", "command", "tcp_deviation")}
    info = run_info(cfg.machine, "realtime", cfg.sections, to_plain(cfg.rates), [])
    with BagWriter(tmp_path / "clean", topics, info) as w:
        for t, rs in rec.items():
            for r in rs:
                w.write_record("/" + t, r)
    sp2 = replace(rec["setpoint"][0], axis_names=("x", "y"), position=(0.4, 0.1), velocity=(0.0, 0.0),
                  acceleration=(0.0, 0.0))
    with BagWriter(tmp_path / "mixed", topics, info) as w:
        for t, rs in rec.items():
            for k, r in enumerate(rs):
                w.write_record("/" + t, r)
                if k % 50 == 10:
                    if t == "setpoint":          # valid stamp, the wrong width
                        w.write_record("/setpoint", replace(sp2, stamp_ns=r.stamp_ns, seq=r.seq))
                    elif t in ("state", "command"):   # seq 10**9 at this stamp
                        w.write_record("/" + t, replace(r, seq=10**9, voltage=(1e9,)) if t == "command"
                                       else replace(r, seq=10**9))
    clean, mixed = analyze(tmp_path / "clean"), analyze(tmp_path / "mixed")
    assert mixed["messages"]["/setpoint"]["foreign"] == mixed["messages"]["/state"]["foreign"] \
        == mixed["messages"]["/command"]["foreign"] == n // 50
    assert mixed["messages"]["/tcp_deviation"]["foreign"] == 0
    for m in mixed["messages"].values():
        m["foreign"] = 0
    assert _metrics(mixed) == _metrics(clean)


def test_realtime_loop_timing_from_run_status(stepper):
    cfg, res, _ = stepper
    info = config_run_info(cfg, clock_mode="realtime")
    done = StatusSample(10**9, 7, "plant_integrator", cfg.machine, "realtime", StatusSample.DONE,
                        0.185, 0.37, 1850, '{"loop": {"period_p99_s": 0.00012, "overruns": 3}}')
    recs = {**res.records, "run_status": [done]}
    got = analyze_records(recs, info).result
    assert got["loop"]["real_time_factor"] == pytest.approx(0.5)
    assert got["loop"]["loop"] == {"period_p99_s": 0.00012, "overruns": 3}
    assert got["messages"]["/run_status[plant_integrator]"]["received"] == 1


# --- plots and report -------------------------------------------------------------------------------

def test_plots_draw_the_recorded_signals(servo, stepper, tmp_path):
    import matplotlib.pyplot as plt
    from feed_axis_sim.analysis.plots import make_figures, save_figures
    cfg, res, bag = servo
    a = analyze_run(bag)
    figs = make_figures(a)
    r = res.records
    t = np.array([s.stamp_ns for s in r["state"]]) * 1e-9
    fe = _held_following_error(r)
    ax = figs["following_error"].axes[0]
    np.testing.assert_array_equal(ax.lines[0].get_xdata(), t - t[0])
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), fe * 1e6)
    pos = figs["position"].axes[0]
    np.testing.assert_array_equal(pos.lines[0].get_ydata(), [s.position[0] for s in r["setpoint"]])
    np.testing.assert_array_equal(pos.lines[1].get_ydata(), [s.axis_position[0] for s in r["state"]])
    np.testing.assert_array_equal(pos.lines[2].get_ydata(), [s.load_position[0] for s in r["state"]])
    dev = figs["tcp_deviation"].axes
    assert len(dev) == 3
    for i in range(3):
        np.testing.assert_array_equal(dev[i].lines[0].get_ydata(),
                                      np.array([d.deviation[i] for d in r["tcp_deviation"]]) * 1e6)
    np.testing.assert_array_equal(figs["drive"].axes[0].lines[0].get_ydata(), [s.motor_torque[0] for s in r["state"]])
    np.testing.assert_array_equal(figs["drive"].axes[1].lines[0].get_ydata(), [s.motor_current[0] for s in r["state"]])
    np.testing.assert_array_equal(figs["power"].axes[0].lines[0].get_ydata(),
                                  [s.electrical_power[0] for s in r["state"]])
    paths = save_figures(figs, tmp_path / "png")
    assert {p.name for p in paths} >= {"position.png", "following_error.png", "tcp_deviation.png",
                                       "drive.png", "power.png", "velocity.png"}
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)
    for f in figs.values():
        plt.close(f)
    # the stepper's velocity
    cfg, res, bag = stepper
    figs = make_figures(analyze_run(bag))
    np.testing.assert_array_equal(figs["velocity"].axes[0].lines[0].get_ydata(),
                                  np.array([s.axis_velocity[0] for s in res.records["state"]]) * 1e3)
    for f in figs.values():
        plt.close(f)


def test_decimator_keeps_exact_samples_in_bounded_memory():
    d = Decimator(capacity=1000)
    x = np.arange(25_000, dtype=float) * 0.5
    i = 0
    for n in [1, 7, 999, 4096, 3, 10_000, 9894]:
        d.feed({"x": x[i:i + n]})
        i += n
    got = d.arrays()["x"]
    assert got.size <= 1000 and d.stride == 32
    np.testing.assert_array_equal(got, x[::d.stride])


def test_report_is_one_self_contained_page(stepper, tmp_path):
    _, _, bag = stepper
    out = analyze(bag, report=tmp_path / "r" / "run.html", plot_dir=tmp_path / "png")
    text = Path(out["report"]).read_text()
    imgs = re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", text)
    assert len(imgs) == len(out["plots"]) >= 6
    assert base64.b64decode(imgs[0])[:4] == b"\x89PNG"
    assert "http" not in re.sub(r"<title>.*?</title>", "", text) and "<script" not in text
    assert "Following error" in text and "/state" in text
    assert f"{out['following_error']['peak_m'][0]:.6g}" in text


# --- compare ------------------------------------------------------------------------------------------

def test_compare_flags_a_changed_gain_and_passes_an_identical_run(tmp_path):
    base = load_run_config(SERVO).with_overrides(duration=0.5)
    _, _, a = _run(tmp_path, SERVO, "a", cfg=base)
    _, _, b = _run(tmp_path, SERVO, "b", cfg=base)
    kp = base.sections["controller"]["k_p"]
    changed = parse_run_config(set_by_name(base.sections, "controller.k_p", kp * 1.2), base.source)
    _, _, c = _run(tmp_path, SERVO, "c", cfg=changed)
    same = compare(a, b)
    assert not same["exceeds"] and not same["samples_differ"] and same["worst"] == []
    assert same["topics"]["state"]["matched"] == 500
    diff = compare(a, c)
    assert diff["exceeds"]
    sig = diff["signals"]
    assert sig["command.voltage[0]"]["exceeds"] and sig["command.voltage[0]"]["max_abs"] > 0
    assert sig["state.axis_position[0]"]["exceeds"]
    assert not sig["setpoint.position[0]"]["exceeds"] and sig["setpoint.position[0]"]["max_abs"] == 0.0
    assert sig["state.x[0]"]["rms"] <= sig["state.x[0]"]["max_abs"]
    # a loose absolute tolerance on positions would pass them, not the voltage
    loose = compare(a, c, tolerance=1e-3, absolute=True)
    assert not loose["signals"]["state.axis_position[0]"]["exceeds"]
    assert loose["signals"]["command.voltage[0]"]["exceeds"]


def test_compare_counts_samples_of_one_run_only(servo, tmp_path):
    cfg, _, bag = servo
    _, _, short = _run(tmp_path, SERVO, "short", duration=0.3)
    out = compare(short, bag)
    assert out["exceeds"] and out["samples_differ"]
    assert out["topics"]["state"] == {"matched": 300, "only_a": 0, "only_b": len(range(3090)) - 300}
    assert not out["signals"]["state.axis_position[0]"]["exceeds"]   # the common part is identical
    # a share of samples in one run only may be allowed (a realtime run's caught-up ticks)
    missing = (3090 - 300) / 3090
    assert not compare(short, bag, missing=missing + 1e-6)["exceeds"]
    assert compare(short, bag, missing=missing - 1e-3)["samples_differ"]


# --- FRF --------------------------------------------------------------------------------------------------

def test_h1_estimate_recovers_a_known_filter():
    from scipy import signal
    rng = np.random.default_rng(1)
    fs, n = 1000.0, 2**16
    u = rng.standard_normal(n)
    b, a = signal.butter(2, 100.0, fs=fs)
    y = signal.lfilter(b, a, u) + 1e-3 * rng.standard_normal(n)     # output noise: H1 is unbiased
    f, H, coh = h1_estimate(u, y, fs, 512)
    _, ref = signal.freqz(b, a, worN=f, fs=fs)
    band = f < 200
    np.testing.assert_allclose(H[band], ref[band], atol=0.03)
    assert coh[band].min() > 0.98
    with pytest.raises(ValueError):
        h1_estimate(u, y[:-1], fs, 512)


def test_streaming_welch_equals_h1_estimate():
    rng = np.random.default_rng(2)
    u = np.cumsum(rng.standard_normal(5000))
    y = np.convolve(u, [0.5, 0.3, 0.2])[:5000]
    w = WelchH1(1000.0, 256, detrend="linear")
    i = 0
    for n in [10, 300, 1, 2048, 1000, 1641]:
        w.feed(u[i:i + n], y[i:i + n])
        i += n
    f, H, coh = w.result()
    f2, H2, coh2 = h1_estimate(u, y, 1000.0, 256, detrend="linear")
    np.testing.assert_allclose(f, f2)
    np.testing.assert_allclose(H, H2, rtol=1e-10)
    np.testing.assert_allclose(coh, coh2, rtol=1e-10)
    assert w.segments == (5000 - 256) // 128 + 1


def test_analyze_frf_of_the_servo_cycle(servo):
    cfg, res, bag = servo
    full = analyze(bag, frf=True)
    json.dumps(full, allow_nan=False)                  # strict JSON: no NaN / inf anywhere
    got = full["frf"]
    (ax,) = got["axes"]
    assert got["nperseg"] == 256 and got["fs_hz"] == 1000.0     # largest power of 2 <= fs / 2
    assert ax["segments"] == (3090 - 256) // 128 + 1
    assert len(ax["f_hz"]) == 129
    # a position loop follows slow setpoints: |H| ~ 1 and coherent at the lowest bins
    assert ax["magnitude"][1] == pytest.approx(1.0, abs=0.05)
    assert ax["coherence"][1] > 0.95
    # the stream estimate equals the pure function on the whole signals
    sp = np.array([s.position[0] for s in res.records["setpoint"]])
    load = np.array([s.load_position[0] for s in res.records["state"]])
    f, H, coh = h1_estimate(sp, load, 1000.0, 256, detrend="linear")
    # (to rounding: the FFT's last bits depend on the memory layout; the Nyquist bin of a
    # detrended position signal is nearly empty and shows it most)
    np.testing.assert_allclose(ax["magnitude"], np.abs(H), rtol=1e-6)
    np.testing.assert_allclose(ax["coherence"], coh, rtol=1e-6)


def test_not_a_bag_is_a_bag_error(tmp_path):
    from feed_axis_sim.bag.errors import BagError
    with pytest.raises(BagError):
        analyze(tmp_path)


def test_three_axes_are_analysed_per_axis():
    """Per-axis arrays (X, Y, Z) of synthetic records with known moves and energy, through the same code."""
    from feed_axis_sim.basics.records import DeviationSample, SetpointSample, StateSample
    n, ax = 2000, ("x", "y", "z")
    t = np.arange(n) * 1e-3
    sp_pos = np.stack([0.1 * np.clip(t - 0.2, 0, 0.5), 0.05 * np.clip(t - 0.4, 0, 0.5), 0 * t], axis=1)
    sp_vel = np.gradient(sp_pos, 1e-3, axis=0)
    sp_vel[np.abs(sp_vel) < 1e-9] = 0.0
    lag = np.roll(sp_pos, 3, axis=0)
    sps = [SetpointSample(k * 10**6, k, ax, tuple(sp_pos[k]), tuple(sp_vel[k]), (0.0,) * 3) for k in range(n)]
    one = np.ones(3)
    power = np.array([5.0, -1.0, 0.0])
    extra = {"energy_motoring": None} if "energy_motoring" in StateSample.__dataclass_fields__ else {}
    sts = [StateSample(k * 10**6, k, "gantry", np.zeros(18), lag[k], sp_vel[k], one, 2 * one, 3 * one, lag[k],
                       power, **{f: np.array([5.0e-3 * k, 0.0, 0.0]) for f in extra}) for k in range(n)]
    devs = [DeviationSample(k * 10**6, k, (0.0,) * 3, (0.0,) * 3, tuple(lag[k] - sp_pos[k]), (0.0,) * 3,
                            (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 1e-5, False) for k in range(n)]
    info = RunInfo(machine="gantry", rates={"control_hz": 1000, "setpoint_hz": 1000, "monitor_hz": 1000})
    got = analyze_records({"setpoint": sps, "state": sts, "tcp_deviation": devs}, info).result
    fe = sp_pos - lag
    assert got["axes"] == ["x", "y", "z"]
    assert got["following_error"]["peak_m"] == np.abs(fe).max(axis=0).tolist()
    assert got["moves"]["count"] == [1, 1, 0]
    # the plant's running total (first to last state) where recorded, else the sampled power
    total = 5.0e-3 * (n - 1) if extra else 5.0e-3 * n
    assert got["energy"]["motoring_per_motor_J"] == pytest.approx([total, 0.0, 0.0])
    assert got["energy"]["motoring_sampled_J"] == pytest.approx(5.0e-3 * n)
    assert got["drive"]["current_peak_A"] == [2.0, 2.0, 2.0]
    assert len(got["tcp_deviation"]["peak_m"]) == 3


def test_bulk_cdr_decoding_matches_rosbags_and_falls_back(servo):
    """Blocks of equal-layout messages are decoded with numpy views; a block whose layout
    differs (here: a setpoint with 3 axes among 1-axis ones) is decoded message by message."""
    from feed_axis_sim.bag.typestore import typestore
    from feed_axis_sim.bag.writer import record_to_message
    ts = typestore()
    t = "feed_axis_sim/msg/AxisSetpoint"
    _, res, _ = servo
    recs = res.records["setpoint"][:50]
    raws = [RawMessage(t, bytes(ts.serialize_cdr(record_to_message(ts, t, r), t)), ts) for r in recs]
    dec = BlockDecoder()
    blk = dec.block(raws)
    assert blk.bulk                                            # the bulk path
    np.testing.assert_array_equal(blk.col("position")[:, 0], [r.position[0] for r in recs])
    np.testing.assert_array_equal(blk.stamps(), [r.stamp_ns for r in recs])
    odd = replace(recs[7], axis_names=("x", "y", "z"), position=(1.0, 2.0, 3.0), velocity=(0.0,) * 3,
                  acceleration=(0.0,) * 3)
    raws[7] = RawMessage(t, bytes(ts.serialize_cdr(record_to_message(ts, t, odd), t)), ts)
    blk = dec.block(raws)
    assert not blk.bulk                                        # message by message
    assert blk.col("position").shape == (50, 3) and blk.col("position")[7].tolist() == [1.0, 2.0, 3.0]


def test_a_killed_run_with_its_custom_data_sidecar_knows_its_length(servo, tmp_path):
    """With custom_data.yaml (written at open; metadata.yaml comes only at close) a cut bag
    still knows its machine, rates and length, so the loss at the end is counted."""
    import yaml
    cfg, res, bag = servo
    data = next(bag.glob("*.mcap")).read_bytes()
    cut = tmp_path / "killed"
    cut.mkdir()
    (cut / "killed_0.mcap").write_bytes(data[: len(data) // 2])
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())
    (cut / "custom_data.yaml").write_text(yaml.safe_dump(meta["rosbag2_bagfile_information"]["custom_data"]))
    got = analyze(cut)
    st = got["messages"]["/state"]
    assert got["truncated"] and got["clock_mode"] == "batch" and got["moves"]["band_m"] == 50e-6
    assert st["expected"] == len(res.records["state"])
    assert st["missing_at_end"] == st["expected"] - st["received"] > 0
