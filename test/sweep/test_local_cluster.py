"""The engine's local cluster: how it hands out tasks, and ``feed-axis-sim sweep`` through
the installed command on a cluster of its own (the workers it spawns import the command's
script again and must not rerun it)."""
from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import pytest
from installed import package_prefix

ROOT = Path(__file__).resolve().parents[2]


def _queue(dask_scheduler) -> tuple[int, int]:
    """(tasks waiting on the scheduler, tasks on the workers)."""
    return len(dask_scheduler.queued), sum(len(ws.processing) for ws in dask_scheduler.workers.values())


def test_the_local_cluster_gives_a_worker_its_next_task_as_its_last_one_ends():
    # placed on the workers all at once, a sweep's shrinking chunks would be split by count
    # (to Dask they are alike) and one worker would idle at the end; queued, each goes to
    # the first worker that frees up. Each one-thread worker holds the task it runs and the next
    from feed_axis_sim.sweep.engine import Engine
    with Engine(None, 2) as eng:
        futures = [eng.client.submit(time.sleep, 20.0, pure=False) for _ in range(8)]
        deadline = time.monotonic() + 15.0
        while (state := eng.client.run_on_scheduler(_queue)) != (4, 4) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert state == (4, 4)
        eng.client.cancel(futures, force=True)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_installed_command_sweeps_on_its_own_local_cluster(tmp_path: Path) -> None:
    exe = package_prefix() / "bin" / "feed-axis-sim"
    out = tmp_path / "sweep"
    proc = subprocess.run(
        [str(exe), "sweep", str(ROOT / "config" / "servo_axis.yaml"), "--run", "--workers", "1",
         "--grid", "controller.kv_per_min=1000,2000", "--duration", "0.05", "--out", str(out),
         "--no-plots", "--json"],
        capture_output=True, text=True, timeout=540, cwd=tmp_path, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout)
    assert summary["engine"]["local"] is True
    assert (summary["ran"], summary["counts"], summary["complete"]) == (2, {"ok": 2}, True)
    assert (out / "results.parquet").exists()
