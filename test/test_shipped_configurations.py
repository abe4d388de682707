"""The shipped parameter files run their reference cycles without a warning: every tunnel is
set as a machine's contour monitoring is commissioned (1.5 x the deviation of its fastest correct
move, the config files' comments), so a breach means a fault, never the default run."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

CONFIG = Path(__file__).resolve().parents[1] / "config"


def _metrics(*files: Path) -> dict:
    over = [a for f in files[1:] for a in ("--params-file", str(f))]
    out = subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", "simulate", str(files[0]), *over, "--json"],
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)["metrics"]


@pytest.mark.parametrize("machine", ["servo_axis", "stepper_stage",
                                     pytest.param("gantry", marks=pytest.mark.slow)])
@pytest.mark.parametrize("profile", [False, True], ids=["file", "realtime_profile"])
def test_the_reference_cycle_stays_inside_the_tolerance_tunnel(machine, profile):
    files = [CONFIG / f"{machine}.yaml", *([CONFIG / "realtime" / f"{machine}.yaml"] if profile else [])]
    m = _metrics(*files)
    assert m["tolerance_breaches"] == 0, (m["tcp_deviation_peak_m"], m["tolerance_breaches"])
    assert m["alarm_ticks"] == 0 and m["saturated_ticks"] == 0
