"""Fixtures of the tests across hosts: network namespaces joined by veth pairs (hostnet.py),
and the environment of a DDS process inside one of them.

Every test here is in the slow set (CI runs it after ``make test``: .ci/run) and skips, with
the reason, where namespaces cannot be made (not root, no iproute2).
"""
from __future__ import annotations

import atexit
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Iterator

import pytest

from hostnet import Host, Hosts, remove_stale, unavailable

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
#: bounds a start-up or a run on a loaded machine (a hang fails the test, it does not hang CI)
RUN_TIMEOUT_S = 240.0
#: the port of the tests' Fast DDS discovery server (in a namespace of its own)
DISCOVERY_PORT = 11811

_open: list[Hosts] = []


@atexit.register
def _close_left_open() -> None:          # an interrupted session (Ctrl-C past the fixtures)
    for h in _open:
        h.close()


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt              # pytest then tears the fixtures down: the hosts go


@pytest.fixture(scope="session")
def netns_ok() -> Iterator[None]:
    why = unavailable()
    if why:
        pytest.skip(why)
    remove_stale()                        # a killed earlier session's namespaces and processes
    # SIGTERM (a CI job cancelled, `timeout`) ends the session as Ctrl-C does, teardown included;
    # after SIGKILL, the next session's remove_stale() deletes what is left
    old = signal.signal(signal.SIGTERM, _interrupt) if signal.getsignal(signal.SIGTERM) == signal.SIG_DFL else None
    yield
    if old is not None:
        signal.signal(signal.SIGTERM, old)


def _hosts(count: int) -> Iterator[Hosts]:
    h = Hosts(count)
    _open.append(h)
    try:
        yield h
    finally:
        h.close()
        _open.remove(h)


@pytest.fixture
def two_hosts(netns_ok) -> Iterator[Hosts]:
    """Hosts a and b on one link."""
    yield from _hosts(2)


@pytest.fixture
def three_hosts(netns_ok) -> Iterator[Hosts]:
    """Hosts a, b and c on one bridge."""
    yield from _hosts(3)


def dds_env(me: Host, peers: list[Host] | None = None, server: Host | None = None) -> dict[str, str]:
    """The environment of a DDS process on host ``me``: this session's domain, UDP only (the
    namespaces share /dev/shm: with Fast DDS's default transports, samples would pass through
    shared memory and never touch the link), and either static peers (``peers``, with the
    discovery range LOCALHOST) or a discovery server on ``server``."""
    env = dict(os.environ)
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    env.pop("ROS_DISCOVERY_SERVER", None)
    if peers:
        env["ROS_STATIC_PEERS"] = ";".join(p.address for p in peers)
    if server is not None:
        env["ROS_DISCOVERY_SERVER"] = f"{server.address}:{DISCOVERY_PORT}"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def cli(*args: str) -> list[str]:
    """``feed-axis-sim ARGS`` as this venv runs it."""
    return [sys.executable, "-m", "feed_axis_sim.cli", *args]


def finish(proc: subprocess.Popen[str], log: Path, timeout: float = RUN_TIMEOUT_S) -> str:
    """Wait for ``proc`` (bounded), assert exit 0, return its stdout (the log holds stderr)."""
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError(f"did not end within {timeout:g} s:\n{log.read_text()[-3000:]}") from None
    assert proc.returncode == 0, f"exit {proc.returncode}:\n{log.read_text()[-3000:]}"
    return out


def discovery_server(host: Host, tmp: Path) -> subprocess.Popen[str]:
    """Fast DDS's discovery server on ``host`` (``fastdds discovery``, the tool the ROS wheels
    ship in the venv's tools/), listening on the host's address, UDP; returns once it says
    it runs (bounded)."""
    import time
    tool = Path(sys.prefix) / "tools" / "fastdds" / "fastdds.py"
    if not tool.exists():
        pytest.fail(f"Fast DDS's tool is not installed at {tool}")
    log = tmp / f"discovery_{host.name}.log"
    env = {**os.environ, "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    p = host.popen(sys.executable, str(tool), "discovery", "-i", "0", "-l", host.address, "-p", str(DISCOVERY_PORT),
                   env=env, stdout=open(log, "w"), stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + RUN_TIMEOUT_S / 4
    while f"UDPv4:[{host.address}]:{DISCOVERY_PORT}" not in log.read_text():
        if p.poll() is not None or time.monotonic() > deadline:
            raise AssertionError(f"the discovery server did not start:\n{log.read_text()[-2000:]}")
        time.sleep(0.2)
    return p
