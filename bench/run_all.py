"""``make bench``: every benchmark, each line ``name: value unit (baseline: value, ratio: r)``.

Baselines are measured in the same run on the same machine (these machines are noisy:
absolute times alone mean little). ``--smoke`` runs each benchmark briefly, to check that
the scripts work (CI may run it); the figures of a smoke run mean nothing.

    .venv/bin/python bench/run_all.py [--smoke] [--only NAME ...]

``--only soak`` runs the 30-minute realtime soak (bench/soak.py), which the default set leaves out.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
PY = sys.executable


def line(name: str, value: float, unit: str, base: float, base_unit: str | None = None, note: str = "") -> None:
    ratio = value / base if base else float("nan")
    print(f"{name}: {value:.4g} {unit} (baseline: {base:.4g} {base_unit or unit}, ratio: {ratio:.3g}){note}",
          flush=True)


def run_script(*args: str, timeout: float = 900) -> None:
    out = subprocess.run([PY, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    sys.stdout.write(out.stdout)
    if out.returncode:
        sys.stdout.write(out.stderr[-2000:])
        raise SystemExit(f"{args[0]} failed")


def launch(config: str, *extra: str, timeout: float = 600) -> dict:
    out = subprocess.run([PY, "-m", "feed_axis_sim.cli", "launch", str(ROOT / "config" / config), "--json", *extra],
                         cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    if out.returncode:
        raise SystemExit(f"launch failed: {out.stderr[-2000:]}")
    return json.loads(out.stdout)


def bench_plants(smoke: bool) -> None:
    run_script("bench/plant_stepping.py", *(["--smoke"] if smoke else []))
    run_script("bench/gantry_plant.py", *(["--t0", "0.45", "--t1", "0.5", "--plant-only"] if smoke else []))


def bench_closed_loop(smoke: bool) -> None:
    run_script("bench/closed_loop.py", *(["--smoke"] if smoke else []))


def bench_tick_work(smoke: bool) -> None:
    run_script("bench/tick_work.py", *(["--ticks", "200"] if smoke else []))


def bench_studies(smoke: bool) -> None:
    if not smoke:
        run_script("bench/study_speed.py")
    sys.path.insert(0, str(ROOT))
    from feed_axis_sim.analysis.servo_studies import STUDIES
    from feed_axis_sim.params import load_run_config
    from feed_axis_sim.sim.machines import build_machine
    from feed_axis_sim.sim.schedule import run_batch
    cfg = load_run_config(ROOT / "config" / "servo_axis.yaml")
    t0 = time.perf_counter()
    res = STUDIES["servo-kv-sweep"](cfg, None)
    t_sweep = time.perf_counter() - t0
    n = len(res["rows"])
    # baseline: one scalar batch run of the same cycle, times the number of gains
    t0 = time.perf_counter()
    run_batch(build_machine(cfg))
    t_one = time.perf_counter() - t0
    line("kv_sweep_wall", t_sweep, "s", t_one * n, note=f"  [{n} gains, full reference cycle; baseline: "
         f"{n} scalar batch runs; {n / t_sweep:.1f} variants/s; target < 2 s]")
    t0 = time.perf_counter()
    rows = STUDIES["servo-support-stiffness"](cfg, None)["rows"]
    t_st = time.perf_counter() - t0
    line("stiffness_sweep_wall", t_st, "s", t_sweep, note=f"  [{len(rows)} variants, {len(rows) / t_st:.0f} variants/s]")


def bench_lockstep(smoke: bool) -> None:
    sys.path.insert(0, str(ROOT / "bench"))
    import middleware_floor
    cycles = 500 if smoke else 3000
    floor = middleware_floor.measure(cycles, recorder=True)
    with tempfile.TemporaryDirectory() as d:
        s = launch("servo_axis.yaml", "--duration", str(cycles / 1000), "--record", d, "--name", "bench")
    cycle = s["wall_time_s"] / (s["sim_time_s"] * 1000)
    line("lockstep_cycle", cycle * 1e6, "us", floor * 1e6, note="  [servo suite, 5 processes, recorder on; baseline: "
         "the same graph in bare rclpy doing no work (bench/middleware_floor.py); target ratio <= 1.5]")
    line("lockstep_real_time_factor", s["real_time_factor"], "x", 1e-3 / floor,
         note="  [1 kHz control; baseline: the floor's own real-time factor; target >= 2]")
    shares = {n: r.get("cpu_share", float("nan")) for n, r in s["nodes"].items()}
    print("lockstep_cpu_share: " + ", ".join(f"{n} {v:.2f}" for n, v in shares.items()), flush=True)


def _cores(s: dict) -> float:
    """CPU of every node process during the run over its wall time: one process's share when
    composed (each node reports its process's time), the sum otherwise."""
    runs = [r["cpu_run_s"] for n, r in s["nodes"].items() if "cpu_run_s" in r]
    composed = "suite_container" in s["nodes"]
    return (max(runs) if composed else sum(runs)) / s["wall_time_s"]


def _plain_timer(hz: float, seconds: float) -> dict:
    out = subprocess.run([PY, "bench/plain_timer.py", "--hz", str(hz), "--seconds", str(seconds)], cwd=ROOT,
                         capture_output=True, text=True, timeout=seconds + 120)
    if out.returncode:
        raise SystemExit(f"plain timer failed: {out.stderr[-1500:]}")
    return json.loads(out.stdout)


#: (machine, deployments) of the realtime benchmark: every machine on its realtime profile,
#: composed (the default); the servo axis also with a process per node, side by side
REALTIME_RUNS = (("servo_axis", ("composed", "processes")), ("stepper_stage", ("composed",)),
                 ("gantry", ("composed",)))


def bench_realtime(smoke: bool) -> None:
    """60 s of each machine's realtime profile (config/realtime/<machine>.yaml), recorded.
    Baselines: the loop's p99 against a plain rclpy timer's at the same rate and scheduling,
    measured just before (bench/plain_timer.py); slots and cores against their targets."""
    duration = 5.0 if smoke else 60.0
    for machine, deployments in REALTIME_RUNS:
        for dep in deployments:
            with tempfile.TemporaryDirectory() as d:
                s = launch(f"{machine}.yaml", "--mode", "realtime", "--duration", str(duration), "--record", d,
                           "--name", "rt", f"--{'container' if dep == 'composed' else 'processes'}",
                           timeout=duration + 180)
            tag = f"realtime_{machine}_{dep}"
            hz = s["control_rate_hz"]
            lp = s.get("loop") or {}
            anchor = _plain_timer(hz, 10.0 if smoke else 20.0)
            line(f"{tag}_plant_p99", lp["period_p99_s"] * 1e3, "ms", anchor["period_p99_s"] * 1e3,
                 note=f"  [{hz} Hz; mean {lp['period_mean_s'] * 1e3:.3f} ms, max {lp['period_max_s'] * 1e3:.1f} ms, "
                 f"caught up {lp['caught_up_periods']} of {lp['cycles']}; baseline: a plain rclpy timer at "
                 f"{hz} Hz, {anchor['scheduling']} (max {anchor['period_max_s'] * 1e3:.1f} ms); "
                 "target: within 0.2 ms of it]")
            line(f"{tag}_real_time_factor", s["real_time_factor"], "x", 1.0,
                 note=f"  [{s['sim_time_s']:.3f} s simulated in {s['wall_time_s']:.3f} s of wall time; "
                 "target: 1.0, the loop follows the wall clock]")
            n_slots = max(1, lp.get("slots_hit", 0) + lp.get("slots_missed", 0))
            line(f"{tag}_commands_in_slot", 100.0 * lp.get("slots_hit", 0) / n_slots, "%", 100.0,
                 note=f"  [d = {lp.get('command_delay_ticks')}; missed {lp.get('slots_missed')}, longest run "
                 f"{lp.get('longest_miss_run')}, watchdog trips {lp.get('watchdog_faults')}; target >= 99 %]")
            line(f"{tag}_cores", _cores(s), "cores", 1.2,
                 note="  [every node process, recorder on; baseline: the 1.2-core target]")
            got, exp = (s.get("recorded_of_published") or {}).get("state", [0, 0])
            m = s.get("metrics", {})
            line(f"{tag}_states_recorded", 100.0 * got / max(1, round(duration * hz)), "%", 99.9,
                 note=f"  [{got} recorded of {exp} published, {round(duration * hz)} ticks (a tick the plant "
                 f"caught up late is not published); alarm ticks {m.get('alarm_ticks')}, peak following error "
                 f"{[round(x * 1e6, 1) for x in m.get('following_error_peak_m', [])]} um; target >= 99.9 %]")


def bench_recording(smoke: bool) -> None:
    duration = 0.5 if smoke else 2.0
    for factor, extra in ((1, ()), (10, ())):
        with tempfile.TemporaryDirectory() as d:
            cfg = Path(d) / "servo.yaml"
            text = (ROOT / "config" / "servo_axis.yaml").read_text()
            if factor != 1:
                for key in ("base_tick_hz", "control_hz", "setpoint_hz", "monitor_hz"):
                    text = text.replace(f"      {key}: 1000 ", f"      {key}: {1000 * factor} ")
                text = text.replace("      plant_substeps: 10 ", "      plant_substeps: 1 ")
            cfg.write_text(text)
            out = subprocess.run([PY, "-m", "feed_axis_sim.cli", "launch", str(cfg), "--json", "--duration",
                                  str(duration), "--record", d, "--name", "rec", *extra], cwd=ROOT,
                                 capture_output=True, text=True, timeout=900)
            if out.returncode:
                raise SystemExit(f"recording bench failed: {out.stderr[-1500:]}")
            s = json.loads(out.stdout)
            rec = s["nodes"]["recorder"]
            lost = sum(rec["lost"].values())
            total = sum(rec["expected"].values())
            line(f"recording_{factor}x_lost", lost, "msgs", 0, note=f"  [{total} expected at {1000 * factor} Hz per "
                 f"stream, recorder cpu share {rec.get('cpu_share', 0):.2f}; target 0]")


def bench_bag_flush(smoke: bool) -> None:
    run_script("bench/bag_flush.py", *(["--chunks", "3"] if smoke else []))


def bench_analysis(smoke: bool) -> None:
    if (ROOT / "bench" / "analyze_throughput.py").exists():
        run_script("bench/analyze_throughput.py", *(["--smoke"] if smoke else []))


def bench_sweep(smoke: bool) -> None:
    run_script("bench/sweep_throughput.py", *(["--smoke"] if smoke else []))


def bench_multi_host(smoke: bool) -> None:
    """The realtime loop split over two network namespaces against one (bench/multi_host.py)."""
    run_script("bench/multi_host.py", *(["--smoke"] if smoke else []))


def bench_soak(smoke: bool) -> None:
    """30 minutes of realtime (bench/soak.py; --smoke: 1 minute). Opt-in: --only soak."""
    run_script("bench/soak.py", *(["--smoke"] if smoke else ["--minutes", "30", "--split", "60"]), timeout=3600)


BENCHES = {"plants": bench_plants, "closed_loop": bench_closed_loop, "studies": bench_studies, "tick_work": bench_tick_work, "lockstep": bench_lockstep,
           "realtime": bench_realtime, "recording": bench_recording, "bag_flush": bench_bag_flush,
           "analysis": bench_analysis,
           "sweep": bench_sweep, "multi_host": bench_multi_host}
#: not in the default set (which stays under 10 minutes): only with --only
OPT_IN = {"soak": bench_soak}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--only", nargs="*", choices=sorted({**BENCHES, **OPT_IN}))
    a = ap.parse_args()
    print(f"# machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d %H:%M')}", flush=True)
    t0 = time.perf_counter()
    for name in a.only or BENCHES:
        {**BENCHES, **OPT_IN}[name](a.smoke)
    print(f"# all benchmarks: {time.perf_counter() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
