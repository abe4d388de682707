"""The project's launcher: every node its own process, supervised (``feed-axis-sim launch``).

It does what ``ros2 launch feed_axis_sim <machine>.launch.py`` does on a regular ROS 2
install (launch/ holds those files), for machines without ros2cli/launch: starts the node
executables with the parameter file, sets the DDS discovery range to localhost, watches
the processes, stops the run when one dies, and reports.
"""
from __future__ import annotations

import functools
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import yaml

from feed_axis_sim import exit_codes
from feed_axis_sim.bag.selection import TopicSelection, absolute_namespace, resolve
from feed_axis_sim.bag.writer import check_record_dir
from feed_axis_sim.graph import CONTAINER, NODES, OFF_CRITICAL_PATH, RECORDER, nodes_of_run
from feed_axis_sim.params import ParameterError, RunConfig
from feed_axis_sim.sim.machine import Machine
from feed_axis_sim.sim.machines import build_machine, topic_types
from feed_axis_sim.sim.runtime.watchdog import LOCKSTEP_STALL_S

__all__ = ["LaunchError", "LaunchResult", "launch", "select_nodes", "NODES", "ros_environment", "STALL_S", "FIRST_TICK_STALL_S", "DEATH_GRACE_S",
           "TEARDOWN_S"]

#: lockstep: a run whose simulated time does not advance for this long has stalled
STALL_S = 1.0
#: lockstep: the bound on the first round trip instead (tick 0: the generator starts on the
#: plant's RUNNING, and every node runs its first message paths; a loaded machine takes seconds)
FIRST_TICK_STALL_S = LOCKSTEP_STALL_S
#: realtime: after a node died, the others run this long before they are stopped, so that
#: its consumers detect the silence themselves (100 ms), go to their safe state and say so,
#: and the recorder keeps that in the bag. 2.5 s: a writer whose shared-memory delivery to
#: the dead process blocks waits up to 1 s (Fast DDS's lock timeout on the dead reader's
#: port, docs/faults.md) before it carries on, and a consumer may meet that twice (its
#: stream to the dead node, then its report on run_status), and its report has still to
#: reach the recorder: 4 s (2.5 s lost the report in 1 of 5 runs of the kill test)
DEATH_GRACE_S = 4.0

#: the nodes' startup_timeout under the launcher [s]: it supervises the start itself (a
#: node that dies stops the run) and a loaded machine starts five Python processes slowly;
#: a node started by hand (ros2 run / ros2 launch) keeps its default (60 s)
LAUNCH_STARTUP_TIMEOUT_S = 300.0

#: a node that wrote its report (it finished) and is still alive this long after is killed,
#: and its reported exit code stands: its DDS teardown hangs (nodes.run.run_nodes)
TEARDOWN_S = 5.0



class LaunchError(RuntimeError):
    """A node failed; the message names it and quotes the end of its log. ``code``: the exit
    status of ``feed-axis-sim launch`` (the node's own 2, 3 or 4; else 1)."""

    def __init__(self, message: str, node_code: int | None = None) -> None:
        super().__init__(message)
        passed = (exit_codes.PARAMETER, exit_codes.BAG, exit_codes.DIVERGED)
        self.code = node_code if node_code in passed else exit_codes.FAILED


@dataclass
class LaunchResult:
    mode: str
    sim_time_s: float
    wall_time_s: float
    startup_s: float
    bag: str | None
    exit_codes: dict[str, int] = field(default_factory=dict)
    loop: dict[str, Any] | None = None
    nodes: dict[str, dict[str, Any]] = field(default_factory=dict)   # each node's own report (cpu, loop, ...)


def ros_environment(domain_id: int | None = None) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"       # DDS stays on loopback
    prefix = sys.prefix
    ament = env.get("AMENT_PREFIX_PATH", "")
    if prefix not in ament.split(os.pathsep):
        env["AMENT_PREFIX_PATH"] = prefix + (os.pathsep + ament if ament else "")
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("PYTHONUNBUFFERED", "1")
    # a node that dies of a fatal signal (SIGSEGV in a native library) leaves its Python
    # traceback in its log, which the launcher's message quotes
    env.setdefault("PYTHONFAULTHANDLER", "1")
    # each node is one thread of small matrix products: BLAS threads only contend on 2 cores
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def _tail(path: Path, n: int = 12) -> str:
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join("    " + ln for ln in lines[-n:])


def niced_nodes(cfg: RunConfig, machine: Machine, namespace: str) -> set[str]:
    """The nodes started at a lower priority: in lockstep the listeners off the critical path
    (the plant waits for their readers, so they cost the run nothing but its pace); the
    recorder only while it records the suite's streams alone: another topic publishes on its
    own clock, and a starved reader loses what a keep-last writer drops before delivery."""
    if cfg.clock_mode != "lockstep":
        return set()
    ns = absolute_namespace(namespace)
    own = [resolve(t, ns) for t in topic_types(machine)]
    if TopicSelection.from_params(cfg.recording, ns).only(own):
        return set(OFF_CRITICAL_PATH)
    return set(OFF_CRITICAL_PATH) - {RECORDER}


def _child_setup(nice: int) -> None:
    """In the node's process before exec: lower priority if asked, and SIGTERM when the
    launcher dies (even by SIGKILL), so no node outlives its launcher."""
    if nice:
        os.nice(nice)
    try:
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _proc_state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "?"


def _stall_message(procs: dict[str, subprocess.Popen[bytes]], status: dict[str, Any], age: float) -> str:
    k = status.get("ticks", 0)
    stopped = [n for n, p in procs.items() if _proc_state(p.pid) == "T"]
    who = (f"node '{stopped[0]}' is stopped (SIGSTOP)" if stopped else
           f"the plant integrator waits for command {k} from 'axis_controller' (or is itself hung)")
    return (f"the lockstep run stalled: no progress for {age:.1f} s at tick {k}; {who}. "
            "The run was stopped.")


def select_nodes(only: Sequence[str] | None, record: bool) -> list[str]:
    """The nodes a launch starts here: ``only`` (in the run's start order), or every node of
    the run (the machine's nodes, and the recorder when the run records) when None.

    Raises
    ------
    ParameterError
        ``only`` is empty or names a node that is not one of the run's.
    """
    run = nodes_of_run(record)
    if only is None:
        return list(run)
    unknown = [n for n in only if n not in run]
    if unknown or not only:
        hint = " (the recorder runs where --record is given)" if RECORDER in unknown else ""
        what = f"{', '.join(unknown)} is not a node of this run{hint}" if unknown else "no node given"
        raise ParameterError("--nodes", f"{what}; its nodes: {', '.join(run)}")
    return [n for n in run if n in only]


def launch(cfg: RunConfig, param_files: Sequence[str | Path], record_dir: str | None = None, run_name: str | None = None,
           namespace: str = "", progress: Callable[[dict[str, Any]], None] | None = None,
           timeout: float | None = None, use_sim_time: bool = False,
           overrides: Sequence[tuple[str, Any]] = (), container: bool = False,
           only: Sequence[str] | None = None) -> LaunchResult:
    """Start the suite's nodes on ``param_files`` (each applied over the ones before, as
    repeated ``--params-file``); ``overrides`` (dotted name, value) go to every
    node after the file (``-p name:=value``), as ``--set`` does for ``simulate``. ``cfg`` is
    the configuration they make, validated by the caller. ``container``: every node composed
    in one process (:mod:`feed_axis_sim.nodes.suite_container`) instead of a process each.
    ``only``: the run's nodes started here (:func:`select_nodes`); the others run on other
    hosts of the DDS domain, with the same command line but their own ``only``
    (docs/multi_host.md). The run is still the whole graph: every node waits for all of it."""
    machine = build_machine(cfg)           # refuse a bad file before any process starts
    run_nodes = list(nodes_of_run(bool(record_dir)))
    nodes = select_nodes(only, bool(record_dir))
    if record_dir and RECORDER in nodes:
        check_record_dir(record_dir)
    t_launch = time.perf_counter()
    t_launch_wall = time.time()
    workdir = Path(tempfile.mkdtemp(prefix="feed_axis_sim_"))
    status_file = workdir / "status.json"
    run_name = run_name or time.strftime(f"{cfg.machine}_%Y%m%d_%H%M%S")
    base = [
        "--ros-args", *(a for f in param_files for a in ("--params-file", str(f))),
        "-p", f"clock_mode:={cfg.clock_mode}", "-p", f"duration:={machine.duration if math.isfinite(machine.duration) else cfg.duration!r}",
        "-p", f"status_file:={status_file}", "-p", f"record:={'true' if record_dir else 'false'}",
        "-p", f"startup_timeout:={LAUNCH_STARTUP_TIMEOUT_S!r}",
    ]
    for name, value in overrides:
        # the YAML flow form of the value, as the parameter file would hold it
        base += ["-p", f"{name}:={yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()}"]
    if record_dir:
        base += ["-p", f"record_dir:={record_dir}", "-p", f"run_name:={run_name}"]
    if cfg.setpoints_from:
        base += ["-p", f"setpoints_from:={cfg.setpoints_from}"]
    if use_sim_time:
        base += ["-p", "use_sim_time:=true"]
    if namespace:
        base += ["-r", f"__ns:={namespace if namespace.startswith('/') else '/' + namespace}"]
    if container and nodes != run_nodes:
        # the container's own parameter (node-name prefix): the composed nodes do not see it
        base += ["-p", f"{CONTAINER}:nodes:={','.join(nodes)}"]
    env = ros_environment()
    procs: dict[str, subprocess.Popen[bytes]] = {}
    logs: dict[str, Path] = {}
    niced = niced_nodes(cfg, machine, namespace)
    for n in ([CONTAINER] if container else nodes):
        logs[n] = workdir / f"{n}.log"
        with open(logs[n], "w") as log:
            nice = 10 if n in niced else 0
            procs[n] = subprocess.Popen([sys.executable, "-m", f"feed_axis_sim.nodes.{n}", *base],
                                        stdout=log, stderr=subprocess.STDOUT, env=env,
                                        preexec_fn=functools.partial(_child_setup, nice))

    def stop_all(sig: int = signal.SIGINT, grace: float = 3.0) -> None:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(sig)
        deadline = time.monotonic() + grace
        for p in procs.values():
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    status: dict[str, Any] = {}

    def on_term(signum: int, frame: Any) -> None:       # SIGTERM: stop the nodes as for Ctrl-C
        raise KeyboardInterrupt

    old_term = signal.signal(signal.SIGTERM, on_term)
    reported: dict[str, float] = {}           # node -> when its report was first seen
    hung: dict[str, int] = {}                  # node -> reported exit code, killed in teardown

    def reaped_in_teardown(n: str, p: subprocess.Popen[bytes]) -> int | None:
        report = Path(f"{status_file}.{n}.json")
        if p.poll() is not None or not report.exists():
            return None
        since = reported.setdefault(n, time.monotonic())
        if time.monotonic() - since < TEARDOWN_S:
            return None
        try:
            code = int(json.loads(report.read_text()).get("exit_code", exit_codes.FAILED))
        except (OSError, ValueError):
            code = exit_codes.FAILED
        p.kill()
        p.wait()
        print(f"feed-axis-sim: warning: node '{n}' finished but its DDS teardown did not end within "
              f"{TEARDOWN_S:g} s (Fast DDS deleting its participant): killed; its own exit code {code} stands",
              file=sys.stderr)
        return code

    try:
        while True:
            for n, p in procs.items():
                if n not in hung and (c := reaped_in_teardown(n, p)) is not None:
                    hung[n] = c
            codes = {n: hung.get(n, p.poll()) for n, p in procs.items()}
            failed = [n for n, c in codes.items() if c not in (None, 0)]
            if failed:
                n = failed[0]
                if cfg.clock_mode == "realtime":
                    time.sleep(DEATH_GRACE_S)
                stop_all()
                raise LaunchError(f"node '{n}' exited with code {codes[n]}; the run was stopped.\n"
                                  f"  end of its log ({logs[n]}):\n{_tail(logs[n])}", codes[n])
            if status_file.exists():
                try:
                    status = json.loads(status_file.read_text())
                except (OSError, ValueError):
                    pass
                if progress is not None and status:
                    progress(status)
                age = time.time() - status_file.stat().st_mtime
                limit = STALL_S if status.get("ticks", 0) > 0 else FIRST_TICK_STALL_S
                if cfg.clock_mode == "lockstep" and not status.get("done") and age > limit:
                    stop_all(grace=1.0)
                    raise LaunchError(_stall_message(procs, status, age))
            if all(c == 0 for c in codes.values()):
                break
            if timeout is not None and time.perf_counter() - t_launch > timeout:
                stop_all()
                raise LaunchError(f"the run did not finish within {timeout:g} s; logs in {workdir}")
            time.sleep(0.02)
    except KeyboardInterrupt:
        stop_all()
        raise
    finally:
        signal.signal(signal.SIGTERM, old_term)
    total = time.perf_counter() - t_launch
    wall = float(status.get("wall_time_s", total))
    startup = float(status.get("started_at", t_launch_wall)) - t_launch_wall
    reports = {}
    for n in nodes + ([CONTAINER] if container else []):
        f = Path(f"{status_file}.{n}.json")
        if f.exists():
            try:
                reports[n] = json.loads(f.read_text())
            except ValueError:
                pass
    return LaunchResult(nodes=reports, mode=cfg.clock_mode, sim_time_s=float(status.get("sim_time_s", 0.0)),
                        wall_time_s=wall, startup_s=max(0.0, startup),
                        bag=str(Path(record_dir) / run_name) if record_dir and RECORDER in nodes else None,
                        exit_codes={n: hung.get(n, p.returncode) for n, p in procs.items()},
                        loop=status.get("loop"))
