"""The short soak (bench/soak.py, 25 s; the 10-minute one is `python bench/soak.py`): the
servo axis in realtime with no end, composed as the realtime default runs it, a move_axes
goal every 3 s, then SIGINT: every node exits 0, every goal is answered, the bag holds every
message the nodes published, no node's memory grows (bounded growth after the warm-up)."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]       # the soak: CI runs it (make test-slow)

ROOT = Path(__file__).resolve().parents[2]


def _soak_module():
    spec = importlib.util.spec_from_file_location("bench_soak", ROOT / "bench/soak.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    sys.modules[spec.name] = mod          # its dataclasses resolve their annotations there
    spec.loader.exec_module(mod)
    return mod


def test_a_realtime_run_with_no_end_serves_moves_and_records_all_it_published_until_sigint(tmp_path):
    soak = _soak_module()
    s = soak.run_soak(25.0, tmp_path, interval=2.5, move_every=3.0)
    failed = soak.verdict(s, max_slope=float("inf"), max_growth=20.0)
    assert not failed, (failed, s.log_tail)
    assert s.goals_sent >= 5 and s.bag_files >= 1
