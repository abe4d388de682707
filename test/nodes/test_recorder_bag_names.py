"""The recorder's bag path: a named bag that exists is refused with one line and exit code 3,
before anything is created; without a run name every bag gets a fresh name."""
from __future__ import annotations

import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from feed_axis_sim.launcher import ros_environment

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
#: a guard against a hang only, not a timing requirement
HANG_S = 120.0


def _recorder(record_dir: Path, *extra: str) -> subprocess.Popen:
    from ament_index_python.packages import get_package_prefix
    exe = Path(get_package_prefix("feed_axis_sim")) / "lib/feed_axis_sim/recorder"
    return subprocess.Popen([str(exe), "--ros-args", "--params-file", str(ROOT / "config/servo_axis.yaml"),
                             "-p", f"record_dir:={record_dir}",
                             # alone, no run comes: it waits as long as the test needs (not the timeout tested)
                             "-p", f"startup_timeout:={3 * HANG_S}", *extra],
                            env=ros_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _bag_started(record_dir: Path, proc: subprocess.Popen, known: set[Path]) -> Path:
    """The bag ``proc`` started beside ``known`` (its description is written on creation)."""
    deadline = time.monotonic() + HANG_S
    while time.monotonic() < deadline and proc.poll() is None:
        new = {p.parent for p in record_dir.glob("*/custom_data.yaml")} - known
        if new:
            return new.pop()
        time.sleep(0.1)
    raise AssertionError(f"no bag started (exit {proc.poll()}):\n{proc.stdout.read() if proc.poll() is not None else ''}")


def _stop(proc: subprocess.Popen) -> int:
    proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=HANG_S)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_named_bag_that_exists_is_refused_with_one_line_and_exit_3(tmp_path):
    first = _recorder(tmp_path, "-p", "run_name:=run1")
    try:
        bag = _bag_started(tmp_path, first, set())
        before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
        second = _recorder(tmp_path, "-p", "run_name:=run1")
        out, _ = second.communicate(timeout=HANG_S)
        assert second.returncode == 3, out
        errors = [ln for ln in out.splitlines() if "ERROR" in ln or "Error" in ln or "Traceback" in ln]
        assert len(errors) == 1 and f"bag '{bag}' exists already" in errors[0], out
        # nothing created, the first recording untouched
        assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    finally:
        assert _stop(first) == 0
    # no run came (a recorder alone): the handshake's bag is removed, the name free again
    assert not bag.exists()


def test_without_a_run_name_every_bag_gets_a_fresh_name(tmp_path):
    bags: set[Path] = set()
    procs = []
    try:
        for _ in range(2):          # side by side: the second sees the first's bag
            procs.append(_recorder(tmp_path))
            bags.add(_bag_started(tmp_path, procs[-1], bags))
    finally:
        assert all(_stop(p) == 0 for p in procs)
    assert len(bags) == 2
    assert all(re.fullmatch(r"servo_axis_\d{8}_\d{6}(_\d+)?", b.name) for b in bags)


def test_a_default_name_taken_already_gets_a_suffix(tmp_path, monkeypatch):
    from feed_axis_sim.nodes import recorder
    monkeypatch.setattr(recorder.time, "strftime", lambda fmt: fmt.replace("%Y%m%d_%H%M%S", "20250101_120000"))
    (tmp_path / "servo_axis_20250101_120000").mkdir()
    (tmp_path / "servo_axis_20250101_120000_2").mkdir()
    assert recorder.bag_path(str(tmp_path), "", "servo_axis").name == "servo_axis_20250101_120000_3"
    assert recorder.bag_path(str(tmp_path), "mine", "servo_axis") == tmp_path / "mine"
