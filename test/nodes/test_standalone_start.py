"""A machine's nodes started one by one as `ros2 run` starts them (lib/feed_axis_sim/<node>,
separate processes, the parameter file and clock_mode alone, no launcher): they find each
other, start in step and end by themselves; a graph with a node missing stops within the
start-up timeout, naming what it waits for."""
from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from installed import package_prefix

from feed_axis_sim.graph import NODES, RECORDER
from feed_axis_sim.launcher import ros_environment

pytestmark = pytest.mark.ros

PREFIX = package_prefix()
CONFIG = Path(__file__).resolve().parents[2] / "config"


def _ros2_run(node: str, config: Path | list[Path], *params: str, cwd: Path) -> subprocess.Popen:
    args = [str(PREFIX / "lib/feed_axis_sim" / node), "--ros-args"]
    for c in (config if isinstance(config, list) else [config]):
        args += ["--params-file", str(c)]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=ros_environment(), cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _finish(procs: dict[str, subprocess.Popen], timeout: float) -> dict[str, tuple[int, str]]:
    out = {}
    try:
        for n, p in procs.items():
            log = p.communicate(timeout=timeout)[0]
            out[n] = (p.returncode, log)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    return out


# a graph per machine: the servo axis's in make test, the others' in the slow set (make test-slow, CI)
@pytest.mark.parametrize("machine, duration", [("servo_axis", "0.0"),
                                               pytest.param("stepper_stage", "0.0", marks=pytest.mark.slow),
                                               pytest.param("gantry", "0.5", marks=pytest.mark.slow)])
def test_nodes_started_one_by_one_run_a_lockstep_run_equal_to_batch(machine, duration, tmp_path):
    cfg = CONFIG / f"{machine}.yaml"
    # a loaded machine starts five Python processes slowly: longer than the default 60 s
    run = ("clock_mode:=lockstep", f"duration:={duration}", "startup_timeout:=300.0")
    # record:=true: every writer waits for the recorder before tick 0, whenever its process comes up
    procs = {n: _ros2_run(n, cfg, *run, "record:=true", cwd=tmp_path) for n in NODES}
    procs[RECORDER] = _ros2_run(RECORDER, cfg, *run, "record_dir:=bags", "run_name:=standalone", cwd=tmp_path)
    res = _finish(procs, timeout=240)
    assert all(code == 0 for code, _ in res.values()), {n: (c, log[-800:]) for n, (c, log) in res.items() if c}
    batch = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "simulate", str(cfg), "--duration", duration,
                            "--record", str(tmp_path / "bags"), "--name", "batch"], capture_output=True, text=True,
                           timeout=240)
    assert batch.returncode == 0, batch.stderr
    same = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "compare", str(tmp_path / "bags/standalone"),
                           str(tmp_path / "bags/batch"), "--tolerance", "1e-9"], capture_output=True, text=True,
                          timeout=240)
    assert same.returncode == 0, same.stdout


@pytest.mark.parametrize("machine", [pytest.param("servo_axis", marks=pytest.mark.slow),
                                     pytest.param("stepper_stage", marks=pytest.mark.slow), "gantry"])
def test_nodes_started_one_by_one_run_realtime_on_the_machines_profile_and_record_every_sample(machine, tmp_path):
    """`ros2 run` of each node with the parameter file and its realtime profile as a second
    --params-file: they start in step, end by themselves, and the bag holds every sample the
    nodes published (whether the slots hold is measured by bench/, on an idle machine)."""
    import json

    from feed_axis_sim.bag.reader import read_run
    files = [CONFIG / f"{machine}.yaml", CONFIG / "realtime" / f"{machine}.yaml"]
    run = ("clock_mode:=realtime", "duration:=2.0", f"status_file:={tmp_path / 'status'}", "startup_timeout:=300.0")
    procs = {n: _ros2_run(n, files, *run, "record:=true", cwd=tmp_path) for n in NODES}
    procs[RECORDER] = _ros2_run(RECORDER, files, *run, "record_dir:=bags", "run_name:=rt", cwd=tmp_path)
    res = _finish(procs, timeout=240)
    assert all(code == 0 for code, _ in res.values()), {n: (c, log[-800:]) for n, (c, log) in res.items() if c}
    bag = read_run(tmp_path / "bags/rt")
    hz = {"servo_axis": 250, "stepper_stage": 200, "gantry": 125}[machine]
    states = [m.seq for m in bag.messages["state"]]
    # every state the plant published is in the bag, in order (the plant publishes each
    # tick it integrates on time; a caught-up tick is a gap in seq, the plant's own; how many
    # a loaded machine catches up is bench/'s business)
    published = json.loads((tmp_path / "status.plant_integrator.json").read_text())["published"]["state"]
    assert states == sorted(set(states)) and len(states) == published and 0 < published <= 2.0 * hz


def _lines_with_times(proc: subprocess.Popen, t0: float, out: list[tuple[float, str]]) -> threading.Thread:
    """Collect ``proc``'s output lines with their time since ``t0`` [s] (a thread until EOF)."""
    def read() -> None:
        for line in proc.stdout:
            out.append((time.monotonic() - t0, line.rstrip()))
    th = threading.Thread(target=read, daemon=True)
    th.start()
    return th


def test_a_lockstep_graph_with_the_controller_missing_names_it_at_once_stops_within_the_timeout_and_leaves_no_bag(
        tmp_path):
    """The generator, the monitor, the plant and the recorder started as `ros2 run` starts
    them, lockstep, servo_axis.yaml, no controller: the plant's first line names
    axis_controller within 5 s of its start; with startup_timeout:=8 it ends within 18 s,
    non-zero, and so do the others (each names what it waits for; none names a node that is
    up). The run never reached tick 0: the recorder removes what the handshake wrote, so the
    run name is free for the next try."""
    cfg = CONFIG / "servo_axis.yaml"
    timeout = 8.0
    present = [n for n in NODES if n != "axis_controller"]
    run = ("clock_mode:=lockstep", f"startup_timeout:={timeout}")
    logs: dict[str, list[tuple[float, str]]] = {n: [] for n in (*present, RECORDER)}
    t0 = time.monotonic()
    procs = {n: _ros2_run(n, cfg, *run, "record:=true", cwd=tmp_path) for n in present}
    procs[RECORDER] = _ros2_run(RECORDER, cfg, *run, "record_dir:=bags", "run_name:=never", cwd=tmp_path)
    readers = [_lines_with_times(p, t0, logs[n]) for n, p in procs.items()]
    ended: dict[str, float] = {}
    try:
        # bounded by the nodes' own timeout: 8 s from their start, and 10 s for the rest
        while len(ended) < len(procs) and time.monotonic() - t0 < timeout + 10.0:
            for n, p in procs.items():
                if n not in ended and p.poll() is not None:
                    ended[n] = time.monotonic() - t0
            time.sleep(0.05)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            p.wait()
        for th in readers:
            th.join(timeout=5)
    for n in procs:
        print(f"\n{n}: exit {procs[n].returncode} at {ended.get(n, float('nan')):.1f} s")
        for t, line in logs[n]:
            print(f"  {t:5.1f} s  {line}")
    plant = logs["plant_integrator"]
    assert plant, "the plant said nothing"
    t_first, first = plant[0]
    assert "axis_controller" in first and t_first <= 5.0, (t_first, first)
    assert "plant_integrator" in ended and ended["plant_integrator"] <= timeout + 10.0, ended
    assert procs["plant_integrator"].returncode == 1
    assert any(f"did not start within {timeout:g} s" in line and "axis_controller" in line for _, line in plant), plant
    # nothing waits forever, and nothing that did not run says it succeeded
    assert all(procs[n].returncode not in (0, None) for n in present), {n: p.returncode for n, p in procs.items()}
    assert RECORDER in ended, ended
    # only what is missing is named: after its first line (at once, before discovery) no
    # node names the monitor, the generator or the recorder (all up) as what it waits for
    for n in present:
        for _, line in logs[n][1:]:
            if "waiting for" in line:
                waited = line.split("waiting for", 1)[1].split("(arrived", 1)[0]
                assert not any(up in waited for up in ("tcp_deviation_monitor", "setpoint_generator", RECORDER)), line
    assert any("the run did not start: no bag written" in line for _, line in logs[RECORDER]), logs[RECORDER][-10:]
    assert not (tmp_path / "bags/never").exists()
