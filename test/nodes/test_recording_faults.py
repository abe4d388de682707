"""The recorder never loses what it had: a SIGKILLed recorder leaves a bag that the project's
reader analyses and `feed-axis-sim bag repair` turns into a complete one; an unwritable
output directory is refused before the run starts."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from harness import HANG_S

pytestmark = pytest.mark.ros


def _cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "feed_axis_sim.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.usefixtures("own_domain")      # it SIGKILLs a DDS process
def test_killed_recorder_leaves_a_bag_that_is_analysed_and_repaired(servo_config_path, tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "feed_axis_sim.cli", "launch", str(servo_config_path),
                             "--duration", "60", "--record", str(tmp_path), "--name", "run"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        mcap = tmp_path / "run" / "run.mcap"
        deadline = time.monotonic() + 240       # a guard against a hang: start-up under load takes long
        while time.monotonic() < deadline and proc.poll() is None and \
                (not mcap.exists() or mcap.stat().st_size < 2_000_000):
            time.sleep(0.2)               # a few flushed chunks into the run
        assert mcap.exists() and mcap.stat().st_size >= 2_000_000
        rec = subprocess.run(["pgrep", "-P", str(proc.pid), "-f", "feed_axis_sim.nodes.recorder"],
                             capture_output=True, text=True).stdout.split()[0]
        os.kill(int(rec), signal.SIGKILL)
        _, err = proc.communicate(timeout=HANG_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1 and "recorder" in err
    assert not (tmp_path / "run" / "metadata.yaml").exists()      # the writer never closed
    # the project's reader takes what was flushed, with the run's description
    import json
    res = json.loads(_cli("analyze", str(tmp_path / "run"), "--json").stdout)
    n_state = res["messages"]["/state"]["received"]
    assert res["machine"] == "servo_axis" and res["truncated"] and n_state > 1000
    # repair writes a complete bag that standard readers open
    out = _cli("bag", "repair", str(tmp_path / "run"))
    assert out.returncode == 0, out.stderr
    from rosbags.highlevel import AnyReader

    from feed_axis_sim.bag.typestore import typestore
    with AnyReader([tmp_path / "run_repaired"], default_typestore=typestore()) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        seqs = [r.deserialize(raw, c.msgtype).seq for c, _, raw in r.messages(
            connections=[c for c in r.connections if c.topic == "/state"])]
    assert counts["/state"] > 1000 and seqs == list(range(len(seqs)))   # nothing missing before the cut
    assert counts["/state"] == n_state


def test_an_unwritable_record_directory_is_refused_before_the_run(servo_config_path, tmp_path):
    """A record directory under a regular file cannot be created, whoever runs the test
    (root writes through any permission bits)."""
    parent = tmp_path / "a_file"
    parent.write_text("")
    out = _cli("simulate", str(servo_config_path), "--record", str(parent / "bags"))
    assert out.returncode == 3 and "cannot record to" in out.stderr and "Traceback" not in out.stderr
    assert parent.is_file() and parent.read_text() == ""


def test_a_file_in_place_of_the_record_directory_is_refused(servo_config_path, tmp_path):
    f = tmp_path / "not_a_dir"
    f.write_text("")
    for cmd in (("simulate",), ("launch",)):
        out = _cli(*cmd, str(servo_config_path), "--record", str(f))
        assert out.returncode == 3, out.stderr
        assert "cannot record to" in out.stderr and "Traceback" not in out.stderr
