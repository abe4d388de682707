"""``feed-axis-sim sweep``: the command's arguments and body (cli.py only registers it).

    feed-axis-sim sweep CONFIG --study NAME|--run
        [--grid NAME=a:b:step | NAME=v1,v2,...]... [--random NAME=dist(args)]... [--samples N] [--seed S]
        [--metrics m1,m2,...] [--out DIR] [--scheduler ADDRESS] [--workers N] [--chunk N] [--no-plots]
        [--set NAME=VALUE]... [--params-file FILE]... [--duration S] [--json]
    feed-axis-sim sweep --resume DIR [--scheduler ADDRESS] [--workers N] [--json]

Exit status: 0 the sweep is complete (a variant that diverged or was refused is a row, not a
failure), 1 tasks were lost with their workers (``--resume`` runs them), 2 a bad parameter,
130 interrupted (the rows done are kept).
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from feed_axis_sim import exit_codes
from feed_axis_sim.params import ParameterError, RunConfig

if TYPE_CHECKING:
    from feed_axis_sim.sweep.plan import SweepPlan

__all__ = ["add_arguments", "cmd_sweep", "versions"]


def add_arguments(sp: argparse.ArgumentParser) -> None:
    """The sweep's arguments on its sub-parser."""
    sp.add_argument("config", nargs="?", help="ROS 2 parameter file of the machine (config/*.yaml)")
    what = sp.add_mutually_exclusive_group()
    what.add_argument("--study", metavar="NAME", help="each variant runs this study (feed-axis-sim study NAME)")
    what.add_argument("--run", action="store_true", help="each variant is a batch run (feed-axis-sim simulate)")
    sp.add_argument("--grid", action="append", default=[], metavar="NAME=a:b:step|NAME=v1,v2,...",
                    help="a grid axis of a dotted parameter (repeatable; the axes are crossed)")
    sp.add_argument("--random", action="append", default=[], metavar="NAME=dist(args)",
                    help="a random axis: uniform(a,b), normal(mu,sigma), loguniform(a,b), integers(a,b), "
                         "choice(v1,...); arguments in %% are relative to the file's value (repeatable)")
    sp.add_argument("--samples", type=int, help="random draws (every grid point runs the same draws)")
    sp.add_argument("--seed", type=int, help="seed of the draws (default: a new one, recorded)")
    sp.add_argument("--metrics", help="comma-separated metric columns to keep (default: all)")
    sp.add_argument("--out", metavar="DIR", help="the sweep's directory (default: sweeps/<machine>_<what>_<time>)")
    sp.add_argument("--resume", metavar="DIR", help="complete the sweep in DIR: run only its missing variants")
    sp.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:PORT "
                    "(default: a local cluster on 127.0.0.1)")
    sp.add_argument("--workers", type=int, help="workers of the local cluster (default: one per core)")
    sp.add_argument("--chunk", type=int, help="variants per task (default: about 2 tasks per worker, at most 64)")
    sp.add_argument("--no-plots", action="store_true", help="write no plots")
    sp.add_argument("--json", action="store_true", help="one JSON object on stdout (the summary), no progress")
    sp.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="override a parameter of the base by its dotted name (repeatable)")
    sp.add_argument("--params-file", action="append", metavar="FILE",
                    help="a parameter file applied over CONFIG (repeatable)")
    sp.add_argument("--duration", type=float, help="run length of every variant [s] (default: the file's)")


def versions() -> dict[str, str]:
    """The versions a sweep ran with: this package (and its git commit), Python, the libraries."""
    import importlib.metadata as md
    from feed_axis_sim import __version__
    out = {"feed_axis_sim": __version__, "python": platform.python_version()}
    for name in ("numpy", "scipy", "numba", "dask", "distributed", "pyarrow"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "absent"
    try:
        root = Path(__file__).resolve().parents[2]
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10)
        if rev.returncode == 0:
            out["git_commit"] = rev.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return out


class _Progress:
    """One self-overwriting line on a terminal's stderr; silent otherwise and with --json."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.monotonic()
        self._last = 0.0

    def __call__(self, done: int, total: int, failed: int) -> None:
        now = time.monotonic()
        if not self.enabled or (now - self._last < 0.2 and done < total):
            return
        self._last = now
        rate = done / (now - self.t0) if now > self.t0 else 0.0
        eta = (total - done) / rate if rate > 0 else float("nan")
        sys.stderr.write(f"\r  sweep {done}/{total} variants, {failed} failed, {rate:.3g}/s, eta {eta:.0f} s   ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\r" + " " * 78 + "\r")


def _rerun(plan: SweepPlan, config: str, out: str) -> list[str]:
    """The command line that reruns ``plan`` from its directory's config.yaml into ``out``."""
    cmd = ["feed-axis-sim", "sweep", config]
    cmd += ["--run"] if plan.study is None else ["--study", plan.study]
    for g in plan.space.grid:
        cmd += ["--grid", f"{g.name}={g.spec}"]
    for r in plan.space.random:
        cmd += ["--random", f"{r.name}={r.spec}"]
    if plan.space.random:
        cmd += ["--samples", str(plan.space.samples), "--seed", str(plan.space.seed)]
    if plan.metrics:
        cmd += ["--metrics", ",".join(plan.metrics)]
    if plan.chunk:
        cmd += ["--chunk", str(plan.chunk)]
    return cmd + ["--out", out]


def cmd_sweep(args: argparse.Namespace, make_config: Callable[[argparse.Namespace], RunConfig]) -> int:
    """The body of ``feed-axis-sim sweep`` (``make_config``: the CLI's CONFIG + --params-file +
    --set + --duration)."""
    from feed_axis_sim.params import load_run_config
    from feed_axis_sim.sweep.plan import SweepPlan
    from feed_axis_sim.sweep.runner import CHECK_HERE, execute
    from feed_axis_sim.sweep.store import SweepDir
    if args.resume:
        given = [f for f, v in (("CONFIG", args.config), ("--study", args.study), ("--run", args.run),
                                ("--grid", args.grid), ("--random", args.random), ("--samples", args.samples),
                                ("--seed", args.seed), ("--metrics", args.metrics), ("--out", args.out),
                                ("--set", args.set), ("--params-file", args.params_file),
                                ("--duration", args.duration), ("--chunk", args.chunk)) if v]
        if given:
            raise ParameterError("--resume", f"the sweep comes from {args.resume}/sweep.json; "
                                 f"{', '.join(given)} cannot change it")
        sdir = SweepDir(args.resume)
        desc = sdir.description()
        plan = SweepPlan.from_description(desc, load_run_config(sdir.config_path))
    else:
        if not args.config:
            raise ParameterError("CONFIG", "sweep needs a parameter file (or --resume DIR)")
        if not args.run and not args.study:
            raise ParameterError("--run", "say what each variant runs: --run (a batch run) or --study NAME")
        cfg = make_config(args)
        plan = SweepPlan.make(cfg, args.study, args.grid, args.random, args.samples, args.seed,
                              args.metrics.split(",") if args.metrics else None, args.chunk)
        what = "run" if plan.study is None else plan.study
        out = args.out or str(Path("sweeps") / time.strftime(f"{cfg.machine}_{what}_%Y%m%d_%H%M%S"))
        sdir = SweepDir(out)
        rerun = _rerun(plan, str(Path(out) / "config.yaml"), out + "_rerun")
        desc = {**plan.describe(), "config": {"files": cfg.source, "set": args.set or [],
                                               "duration": args.duration, "base": "config.yaml"},
                "command_line": sys.argv, "rerun": shlex.join(rerun), "versions": versions(),
                "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        if len(plan) <= CHECK_HERE:
            plan.check(plan.variants())      # a refused variant: nothing written, nothing run
        sdir.create(desc, cfg.sections)
    if args.resume:
        desc = {**desc, "resumed_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                "resume_versions": versions()}
    prog = _Progress(not args.json)
    try:
        outcome = execute(plan, sdir, desc, args.scheduler, args.workers, progress=prog,
                          checked=not args.resume)
    except ParameterError:
        if not args.resume:
            sdir.remove_if_empty()           # refused on the cluster: leave no sweep behind
        raise
    finally:
        prog.close()
    from feed_axis_sim.sweep.report import format_summary, metric_columns, plot_sweep, summary
    s = summary(outcome, plan)
    cols = metric_columns(outcome.table, plan.space.names)
    unseen = [m for m in plan.metrics or () if not any(c == m or c.startswith(m + ".") for c in cols)]
    if unseen and any(r["status"] == "ok" for r in outcome.table):
        print(f"feed-axis-sim: warning: --metrics {', '.join(unseen)}: no such column in this sweep's "
              f"results (columns: {', '.join(cols) or 'none'})", file=sys.stderr)
    if not args.no_plots and outcome.table:
        s["plots"] = plot_sweep(outcome.table, plan, Path(sdir.path) / "plots")
    if args.json:
        print(json.dumps(_finite(s), allow_nan=False, default=str))
    else:
        print(format_summary(s, plan))
    if outcome.interrupted:
        print(f"feed-axis-sim: interrupted: {len(outcome.table)} rows kept in {sdir.path}", file=sys.stderr)
        return exit_codes.INTERRUPTED
    return 0 if outcome.complete else 1


def _finite(v: Any) -> Any:
    """NaN and infinities as null (JSON has neither)."""
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
