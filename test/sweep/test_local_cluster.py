"""``feed-axis-sim sweep`` through the installed command on a local cluster of its own: the
workers it spawns import the command's script again and must not rerun it."""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest
from installed import package_prefix

ROOT = Path(__file__).resolve().parents[2]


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
