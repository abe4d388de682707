"""Compile the numba kernels into their cache before the first run needs them.

    python -m feed_axis_sim.sim.warm_kernels config/servo_axis.yaml config/stepper_stage.yaml ...

The kernels are compiled on first call and cached beside their sources (``cache=True``,
``__pycache__``). Without this a fresh install compiles them in the first run of each path,
about 30 s of CPU for the three machines; a realtime node would spend it in its start-up.
``make setup`` (scripts/setup.sh) runs this after each build. Each file, and its realtime
profile where it has one (``realtime/<file>``: the drive closes the velocity loop), is run
briefly through every path that has kernels of its own: the compiled closed loop (``simulate``)
and the per-tick stages the nodes call (:func:`run_stages`).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Sequence

from feed_axis_sim.params import RunConfig, load_run_config, realtime_profile

__all__ = ["warm", "main"]

#: [s] simulated per warm-up run: a few ticks reach every kernel of the loop
WARM_DURATION_S = 0.02


def _configs(path: Path) -> list[RunConfig]:
    profile = realtime_profile(path)
    overlays: list[list[Path]] = [[]] + ([[profile]] if profile else [])
    return [load_run_config(path, o).with_overrides(duration=WARM_DURATION_S) for o in overlays]


def warm(paths: Sequence[str | Path]) -> list[tuple[str, float]]:
    """Run every kernel path of each configuration once; (configuration, seconds) each."""
    from feed_axis_sim.sim.batch import simulate
    from feed_axis_sim.sim.machines import build_machine
    from feed_axis_sim.sim.schedule import run_stages
    done = []
    for path in paths:
        for cfg in _configs(Path(path)):
            t0 = time.perf_counter()
            simulate(cfg)
            run_stages(build_machine(cfg), keep=False)
            done.append((cfg.source, time.perf_counter() - t0))
    return done


def main(argv: Sequence[str] | None = None) -> int:
    paths = list(sys.argv[1:] if argv is None else argv)
    if not paths:
        print("usage: python -m feed_axis_sim.sim.warm_kernels CONFIG.yaml ...", file=sys.stderr)
        return 2
    for source, s in warm(paths):
        print(f"[warm] {source}: {s:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
