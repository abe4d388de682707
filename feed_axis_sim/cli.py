"""The ``feed-axis-sim`` command: launch the node suite, simulate in one process, studies.

User errors (a bad parameter file, a bad value) end with one line naming the parameter and
the rule, and a non-zero exit status; no traceback.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from feed_axis_sim import exit_codes
from feed_axis_sim.bag.errors import BagError
from feed_axis_sim.models.base import DivergenceError
from feed_axis_sim.param_client import ANSWER_TIMEOUT_S
from feed_axis_sim.params import (ParameterError, RunConfig, load_run_config, parse_run_config,
                                  parse_value, realtime_profile, set_by_name)

if TYPE_CHECKING:
    from feed_axis_sim.bag.scene import SceneFramesLike

__all__ = ["main"]


def _overrides(args: argparse.Namespace) -> list[tuple[str, Any]]:
    """The --set NAME=VALUE items as (dotted name, value)."""
    out = []
    for item in getattr(args, "set", None) or []:
        name, sep, value = item.partition("=")
        if not sep:
            raise ParameterError(name, "--set takes NAME=VALUE")
        out.append((name.strip(), parse_value(value)))
    return out


def _param_files(args: argparse.Namespace) -> list[str]:
    """CONFIG, the machine's realtime profile (launch in realtime, unless --no-realtime-profile)
    and every --params-file, in the order they apply."""
    files = [args.config]
    if hasattr(args, "no_realtime_profile") and not args.no_realtime_profile:
        mode = args.mode or load_run_config(args.config).clock_mode
        profile = realtime_profile(args.config) if mode == "realtime" else None
        if profile is not None:
            files.append(str(profile))
    return files + list(args.params_file or [])


def _config(args: argparse.Namespace) -> RunConfig:
    files = _param_files(args)
    cfg = load_run_config(files[0], files[1:])
    sections = cfg.sections
    for name, value in _overrides(args):
        sections = set_by_name(sections, name, value)
    over: dict[str, Any] = {}
    if getattr(args, "mode", None):
        over["clock_mode"] = args.mode
    if getattr(args, "duration", None) is not None:
        over["duration"] = args.duration
    if getattr(args, "setpoints_from", None):
        over["setpoints_from"] = str(Path(args.setpoints_from).resolve())
    sections = {**sections, **over}
    return parse_run_config(sections, cfg.source)


class _Progress:
    """One self-overwriting line on a terminal; silent otherwise (and with --json)."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self._last = 0.0

    def __call__(self, sim: float, total: float, wall: float) -> None:
        now = time.monotonic()
        if not self.enabled or now - self._last < 0.2:
            return
        self._last = now
        rtf = sim / wall if wall > 0 else 0.0
        sys.stderr.write(f"\r  simulated {sim:7.2f} / {total:.2f} s   real-time factor {rtf:5.2f}")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\r" + " " * 70 + "\r")


def _summary(machine: str, mode: str, sim: float, wall: float, startup: float, rate: int,
             bag: str | None, metrics: dict[str, Any]) -> dict[str, Any]:
    return {
        "machine": machine, "mode": mode, "sim_time_s": sim, "wall_time_s": wall,
        "startup_s": startup, "real_time_factor": sim / wall if wall > 0 else math.inf,
        "control_rate_hz": rate, "bag": bag, "metrics": metrics,
    }


def _print_summary(s: dict[str, Any]) -> None:
    m = s["metrics"]
    um = 1e6
    print(f"{s['machine']} ({s['mode']}): simulated {s['sim_time_s']:.3f} s in {s['wall_time_s']:.2f} s "
          f"wall (real-time factor {s['real_time_factor']:.2f}, start-up {s['startup_s']:.1f} s, "
          f"control {s['control_rate_hz']} Hz)")
    if "following_error_peak_m" in m:
        fe = ", ".join(f"{v * um:.1f}" for v in m["following_error_peak_m"])
        print(f"  peak following error   {fe} um")
    if "tcp_deviation_peak_m" in m:
        dev = ", ".join(f"{v * um:.1f}" for v in m["tcp_deviation_peak_m"])
        print(f"  peak TCP deviation     {dev} um (x, y, z); tolerance breaches {m['tolerance_breaches']}")
    if "energy_motoring_J" in m:
        print(f"  energy (motoring)      {m['energy_motoring_J'] / 1e3:.3f} kJ")
    if m.get("saturated_ticks") or m.get("alarm_ticks"):
        print(f"  drive                  {m.get('saturated_ticks', 0)} saturated ticks, "
              f"{m.get('alarm_ticks', 0)} ticks in alarm (braking or halted)")
    if "loop" in s and s["loop"]:
        lp = s["loop"]
        print(f"  loop period            mean {lp['period_mean_s'] * 1e3:.3f} ms, p99 "
              f"{lp['period_p99_s'] * 1e3:.3f} ms, max {lp['period_max_s'] * 1e3:.3f} ms, "
              f"overruns {lp['overruns']}")
        n_slots = lp.get("slots_hit", 0) + lp.get("slots_missed", 0)
        if n_slots:
            print(f"  command slots          d = {lp['command_delay_ticks']}: {100.0 * lp['slots_hit'] / n_slots:.2f} % "
                  f"hit, {lp['slots_missed']} missed (longest run {lp['longest_miss_run']}), "
                  f"{lp['watchdog_faults']} watchdog trips")
    counts = s.get("recorded_of_published")
    if counts:
        print("  recorded / published   " + ", ".join(f"{t} {r} / {p}" for t, (r, p) in counts.items()))
    if s.get("bag"):
        print(f"  bag                    {s['bag']}")


def _bag_metrics(bag: str) -> dict[str, Any]:
    """The summary's metrics (:func:`feed_axis_sim.analysis.metrics.run_metrics`) of the
    recorded bag, streamed in bounded memory however long the run; a foreign writer's
    samples on the suite's topics are left out (``analyze`` counts them)."""
    from feed_axis_sim.analysis.analyzer import analyze_run
    from feed_axis_sim.analysis.metrics import run_metrics
    try:
        return run_metrics(analyze_run(bag).result)
    except BagError as err:           # the run and its bag stand; only the summary is short
        print(f"feed-axis-sim: warning: no metrics from the bag: {err}", file=sys.stderr)
        return {}


def _recorded_of_published(reports: dict[str, dict[str, Any]], namespace: str) -> dict[str, list[int]]:
    """Stream -> [samples in the bag, samples its node published] (a gap in seq that the
    producer skipped is in neither; one lost between producer and recorder shows here)."""
    recorded = reports.get("recorder", {}).get("messages", {})
    from feed_axis_sim.bag.selection import absolute_namespace
    ns = absolute_namespace(namespace)
    out = {}
    for r in reports.values():
        for topic, n in r.get("published", {}).items():
            out[topic] = [recorded.get(f"{ns}/{topic}", 0), n]
    return out if recorded else {}


def _node_metrics(reports: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The summary's metrics of a run that was not recorded: what the nodes kept (the
    monitor's peaks, the controller's drive counts, the plant's energy), same keys as
    :func:`_bag_metrics`."""
    out: dict[str, Any] = {"source": "nodes"}
    for r in reports.values():
        out.update(r.get("metrics", {}))
    return out


def _scene(cfg: RunConfig) -> SceneFramesLike | None:
    """The frames of the bag's scene, or None with one line on stderr saying why it has none."""
    from feed_axis_sim.description.scene import run_scene
    frames, why = run_scene(cfg)
    if why:
        print(f"feed-axis-sim: warning: {why}", file=sys.stderr)
    return frames


def cmd_simulate(args: argparse.Namespace) -> int:
    from feed_axis_sim.analysis.metrics import batch_metrics
    from feed_axis_sim.sim.batch import simulate
    t0 = time.perf_counter()
    cfg = _config(args)
    bag = None
    if args.record:
        from feed_axis_sim.bag.writer import check_record_dir
        check_record_dir(args.record)
        bag = str(Path(args.record) / (args.name or time.strftime(f"{cfg.machine}_batch_%Y%m%d_%H%M%S")))
    prog = _Progress(not args.json)
    start = time.perf_counter()
    res = simulate(cfg, bag, sys.argv,
                   progress=lambda k, n: prog(k * cfg.rates.control_period, n * cfg.rates.control_period,
                                              time.perf_counter() - start),
                   scene=_scene(cfg) if bag else None)
    prog.close()
    metrics = batch_metrics(res, cfg)
    s = _summary(cfg.machine, "batch", res.ticks * cfg.rates.control_period, res.wall_time_s,
                 start - t0, cfg.rates.control_hz, bag, metrics)
    print(json.dumps(s)) if args.json else _print_summary(s)
    return 0


def _warn_delay_margin(cfg: RunConfig) -> None:
    from feed_axis_sim.sim.servo_margin import delay_margin_warning
    warning = delay_margin_warning(cfg, "the machine's realtime profile, --params-file config/realtime/servo_axis.yaml")
    if warning:
        print(f"feed-axis-sim: warning: {warning}", file=sys.stderr)


def _composed(args: argparse.Namespace, cfg: RunConfig) -> bool:
    """The deployment: as asked, else composed in realtime (one process holds the loop on a
    2-core machine where five do not: docs/performance.md) and a process per node in lockstep."""
    return cfg.clock_mode == "realtime" if args.container is None else bool(args.container)


def cmd_launch(args: argparse.Namespace) -> int:
    from feed_axis_sim.launcher import launch
    cfg = _config(args)          # --set validated here, before any process starts
    if args.use_sim_time and cfg.clock_mode != "realtime":
        raise ParameterError("--use-sim-time", "lockstep makes its own simulated time; an external "
                             "/clock drives a realtime run (--mode realtime)")
    if cfg.clock_mode == "realtime":
        _warn_delay_margin(cfg)
    prog = _Progress(not args.json)
    files = _param_files(args)
    if len(files) > 1 and not args.json:
        print(f"parameter files: {' + '.join(files)}", file=sys.stderr)
    res = launch(cfg, files, record_dir=args.record, run_name=args.name,
                 namespace=args.namespace or "", use_sim_time=args.use_sim_time,
                 overrides=_overrides(args), container=_composed(args, cfg),
                 progress=lambda st: prog(st.get("sim_time_s", 0.0),
                                          # a run with no end has none (inf: "/ inf s")
                                          (st.get("total_ticks") or math.inf) * cfg.rates.control_period,
                                          st.get("wall_time_s", 0.0)),
                 timeout=args.timeout, only=args.nodes)
    prog.close()
    metrics = _bag_metrics(res.bag) if res.bag else _node_metrics(res.nodes)
    s = _summary(cfg.machine, res.mode, res.sim_time_s, res.wall_time_s, res.startup_s,
                 cfg.rates.control_hz, res.bag, metrics)
    s["loop"] = res.loop
    s["nodes"] = res.nodes
    s["recorded_of_published"] = _recorded_of_published(res.nodes, args.namespace or "")
    print(json.dumps(s)) if args.json else _print_summary(s)
    return 0


def cmd_study(args: argparse.Namespace) -> int:
    from feed_axis_sim.analysis import studies
    cfg = _config(args)
    result = studies.run(args.name, cfg, plot_dir=args.plot)
    if args.json:
        print(json.dumps(result))
    else:
        studies.print_table(args.name, result)
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    from feed_axis_sim.analysis import studies
    cfg = _config(args)
    if args.restarts is not None:        # N starts on the sweep's engine (docs/sweep.md)
        from feed_axis_sim.sweep.restarts import format_restarts, identify_restarts
        result = identify_restarts(args.name, cfg, args.restarts, args.seed, args.scheduler, args.workers)
        print(json.dumps(result) if args.json else
              studies.format_identification(args.name, result) + "\n" + format_restarts(result))
        return 0
    result = studies.identify(args.name, cfg)
    print(json.dumps(result) if args.json else studies.format_identification(args.name, result))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from feed_axis_sim.sweep.command import cmd_sweep as sweep
    return sweep(args, _config)


def cmd_analyze(args: argparse.Namespace) -> int:
    from feed_axis_sim.analysis.analyzer import analyze
    from feed_axis_sim.analysis.formatting import format_analysis
    res = analyze(args.bag, plot_dir=args.plot, report=args.report, frf=args.frf)
    print(json.dumps(res, allow_nan=False) if args.json else format_analysis(res))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from feed_axis_sim.analysis.compare import compare
    from feed_axis_sim.analysis.formatting import format_comparison
    res = compare(args.bag_a, args.bag_b, args.tolerance, absolute=args.absolute, missing=args.missing)
    print(json.dumps(res, allow_nan=False) if args.json else format_comparison(res))
    return 1 if res["exceeds"] else 0


def cmd_replay(args: argparse.Namespace) -> int:
    """Publish a bag's topics back onto the graph (the bag_player node)."""
    import subprocess
    from feed_axis_sim.launcher import ros_environment
    cmd = [sys.executable, "-m", "feed_axis_sim.nodes.bag_player", "--ros-args", "-p", f"bag:={args.bag}",
           "-p", f"rate:={args.rate!r}", "-p", f"clock:={'true' if args.clock else 'false'}",
           "-p", f"wait:={args.wait!r}", "-p", f"linger:={args.linger!r}"]
    if args.topics:
        cmd += ["-p", "topics:=[" + ",".join(f"'{t}'" for t in args.topics) + "]"]
    if args.namespace:
        cmd += ["-r", f"__ns:=/{args.namespace.strip('/')}"]
    return subprocess.run(cmd, env=ros_environment()).returncode


def cmd_bag(args: argparse.Namespace) -> int:
    from feed_axis_sim.bag.writer import repair
    dst, counts, why = repair(args.bag, args.out)
    print(f"repaired {args.bag} -> {dst}: {sum(counts.values())} messages "
          f"({', '.join(f'{t} {n}' for t, n in counts.items())}); the original ended: {why or 'complete'}")
    return 0


def cmd_param(args: argparse.Namespace) -> int:
    from feed_axis_sim.param_client import get_parameter, set_parameter
    try:
        if args.action == "get":
            print(get_parameter(args.node, args.name, args.timeout))
            return 0
        if args.value is None:
            raise ParameterError(args.name, "param set needs a VALUE")
        ok, reason = set_parameter(args.node, args.name, args.value, args.timeout)
    except TimeoutError as err:
        print(f"feed-axis-sim: error: {err}", file=sys.stderr)
        return 1
    if not ok:
        print(f"feed-axis-sim: refused: {reason}", file=sys.stderr)
        return 1
    print(f"set {args.name} = {args.value} on {args.node}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="feed-axis-sim", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp: argparse.ArgumentParser, runs: bool = True) -> None:
        sp.add_argument("config", help="ROS 2 parameter file of the machine (config/*.yaml)")
        sp.add_argument("--json", action="store_true", help="one JSON object on stdout")
        sp.add_argument("--set", action="append", metavar="NAME=VALUE",
                        help="override a parameter by its dotted name (repeatable)")
        sp.add_argument("--params-file", action="append", metavar="FILE",
                        help="a parameter file applied over CONFIG, as a second --params-file in ROS (repeatable)")
        if runs:
            sp.add_argument("--duration", type=float, help="run length [s] (default: one reference cycle)")
            sp.add_argument("--record", metavar="DIR", help="record the run to DIR/<name>/ (rosbag2, MCAP)")
            sp.add_argument("--name", help="run name (the bag's folder)")
            sp.add_argument("--setpoints-from", metavar="BAG",
                            help="take the setpoint stream from a recorded bag instead of the generator")

    sp = sub.add_parser("launch", help="start every node as its own process and supervise the run")
    common(sp)
    sp.add_argument("--mode", choices=("lockstep", "realtime"), help="clock mode (default: the file's)")
    sp.add_argument("--namespace", help="ROS namespace of the machine's nodes and topics")
    sp.add_argument("--timeout", type=float, help="stop the run after this many wall seconds")
    sp.add_argument("--nodes", type=lambda v: [n.strip() for n in v.split(",") if n.strip()], metavar="N1,N2",
                    help="start only these of the run's nodes here; the others run on other hosts with the "
                         "same command line and their own --nodes (docs/multi_host.md)")
    dep = sp.add_mutually_exclusive_group()
    dep.add_argument("--container", action="store_true", default=None,
                     help="every node composed in one process on one executor (suite_container); "
                          "the default in realtime")
    dep.add_argument("--processes", dest="container", action="store_false",
                     help="a process per node; the default in lockstep")
    sp.add_argument("--no-realtime-profile", action="store_true",
                    help="realtime without the machine's realtime profile (config/realtime/<machine>.yaml)")
    sp.add_argument("--use-sim-time", action="store_true",
                    help="realtime on an external /clock (a cell simulator, a bag played with --clock)")
    sp.set_defaults(func=cmd_launch)

    sp = sub.add_parser("simulate", help="run the same configuration in one process (no ROS)")
    common(sp)
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("study", help="a study of a paper (servo-modal, servo-support-stiffness, ...)")
    sp.add_argument("name")
    common(sp, runs=False)
    sp.add_argument("--plot", metavar="DIR", help="write PNG figures to DIR")
    sp.set_defaults(func=cmd_study)

    sp = sub.add_parser("sweep", help="many variants of a run or a study on Dask (docs/sweep.md)")
    from feed_axis_sim.sweep.command import add_arguments as sweep_arguments
    sweep_arguments(sp)
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("analyze", help="metrics, plots and an HTML report of a recorded run")
    sp.add_argument("bag", help="a bag folder (or its .mcap file)")
    sp.add_argument("--json", action="store_true", help="one JSON object on stdout (keys: docs/analysis.md)")
    sp.add_argument("--plot", metavar="DIR", help="write PNG figures to DIR")
    sp.add_argument("--report", metavar="FILE.html", help="one self-contained HTML page")
    sp.add_argument("--frf", action="store_true", help="estimate the FRF (H1, coherence) from the run")
    sp.set_defaults(func=cmd_analyze)

    sp = sub.add_parser("compare", help="differences between two recorded runs (exit 1 beyond the tolerance)")
    sp.add_argument("bag_a")
    sp.add_argument("bag_b")
    sp.add_argument("--json", action="store_true")
    sp.add_argument("--tolerance", type=float, metavar="T", help="relative to each signal's range (default 1e-9)")
    sp.add_argument("--absolute", action="store_true", help="T in the signal's SI unit")
    sp.add_argument("--missing", type=float, default=0.0, metavar="SHARE",
                    help="share of a topic's samples that may be in one run only (a realtime run's "
                         "caught-up ticks; default 0)")
    sp.set_defaults(func=cmd_compare)

    sp = sub.add_parser("replay", help="publish a recorded bag's topics back onto the graph")
    sp.add_argument("bag")
    sp.add_argument("--topics", nargs="*", help="topics to play (default: all)")
    sp.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    sp.add_argument("--clock", action="store_true", help="also publish /clock from the recorded time")
    sp.add_argument("--namespace", help="namespace to play into")
    sp.add_argument("--wait", type=float, default=2.0,
                    help="seconds to wait for a subscriber on every played topic before playing (default 2)")
    sp.add_argument("--linger", type=float, default=0.0,
                    help="seconds the publishers stay after the last message: late-joining transient-local "
                         "readers (run_status) still receive it (default 0)")
    sp.set_defaults(func=cmd_replay)

    sp = sub.add_parser("bag", help="bag tools: repair a recording whose writer was killed")
    sp.add_argument("action", choices=("repair",))
    sp.add_argument("bag")
    sp.add_argument("--out", help="where the repaired bag goes (default: BAG_repaired)")
    sp.set_defaults(func=cmd_bag)

    sp = sub.add_parser("param", help="get or set a parameter of a running node (as ros2 param)")
    sp.add_argument("action", choices=("get", "set"))
    sp.add_argument("node", help="node name, e.g. axis_controller or /ns/axis_controller")
    sp.add_argument("name", help="dotted parameter name, e.g. controller.kv_per_min")
    sp.add_argument("value", nargs="?", help="new value (read as YAML)")
    sp.add_argument("--timeout", type=float, default=ANSWER_TIMEOUT_S, metavar="S",
                    help=f"how long the node may take to appear and to answer (default {ANSWER_TIMEOUT_S:g} s)")
    sp.set_defaults(func=cmd_param)

    sp = sub.add_parser("identify", help="identify the values a paper leaves out (servo-axis, ...)")
    sp.add_argument("name")
    common(sp, runs=False)
    sp.add_argument("--restarts", type=int, metavar="N", help="N identifications from N starts on Dask, the best kept")
    sp.add_argument("--seed", type=int, default=0, help="seed of the restarts' start values (default 0)")
    sp.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (default: a local cluster)")
    sp.add_argument("--workers", type=int, help="workers of the local cluster (default: one per core)")
    sp.set_defaults(func=cmd_identify)
    return p


def main(argv: list[str] | None = None) -> int:
    # `param` starts DDS in this process: an unset discovery range stays on this host
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    args = build_parser().parse_args(argv)
    try:
        code: int = args.func(args)
        return code
    except ParameterError as err:
        print(f"feed-axis-sim: error: {err}", file=sys.stderr)
        return exit_codes.PARAMETER
    except BagError as err:
        print(f"feed-axis-sim: error: {err}", file=sys.stderr)
        return exit_codes.BAG
    except DivergenceError as err:
        print(f"feed-axis-sim: error: the simulation diverged: {err}", file=sys.stderr)
        return exit_codes.DIVERGED
    except KeyboardInterrupt:
        print("feed-axis-sim: interrupted", file=sys.stderr)
        return exit_codes.INTERRUPTED
    except Exception as err:  # noqa: BLE001 - the launcher's failures are reported, not raised
        from feed_axis_sim.launcher import LaunchError
        if isinstance(err, LaunchError):
            print(f"feed-axis-sim: error: {err}", file=sys.stderr)
            return err.code
        raise


if __name__ == "__main__":
    raise SystemExit(main())
