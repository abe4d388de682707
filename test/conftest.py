"""Test session set-up: DDS on loopback only, and a ROS domain of this session's own."""
from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path

import pytest

# Before anything imports rclpy: no DDS traffic leaves loopback, and concurrent test
# sessions (or a live suite on this machine) cannot hear each other.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"


@pytest.fixture(scope="session")
def servo_config_path() -> Path:
    return CONFIG / "servo_axis.yaml"


@pytest.fixture(scope="session")
def servo_cfg(servo_config_path):
    from feed_axis_sim.params import load_run_config
    return load_run_config(servo_config_path)


_own_domains = itertools.count()


@pytest.fixture
def own_domain(monkeypatch) -> int:
    """A ROS domain of this test alone (215-232: ports above Linux's ephemeral range), for
    tests that SIGKILL DDS processes: a killed Fast DDS participant leaves its shared-memory
    segments and port locks behind, and its peers keep it until its lease expires; none of
    that may reach the session's later tests, which share the session's domain (and so its
    shared-memory ports)."""
    domain = 215 + (os.getpid() + next(_own_domains)) % 18
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    return domain
