"""The hosts harness itself (hostnet.py): what it makes is removed, with the processes in it."""
from __future__ import annotations

import subprocess

import pytest

from hostnet import PREFIX, Hosts, netns_pids, remove_stale

pytestmark = pytest.mark.slow


def _namespaces() -> set[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True).stdout
    return {ln.split()[0] for ln in out.splitlines() if ln.strip()}


def test_closing_the_hosts_kills_their_processes_and_deletes_every_namespace(netns_ok):
    hosts = Hosts(3, tag="close")
    made = {h.name for h in hosts} | {hosts.switch}
    try:
        p = hosts[1].popen("sleep", "600")
        assert made <= _namespaces() and netns_pids(hosts[1].name)
        assert hosts[0].run("ip", "route", "get", hosts[2].address).returncode == 0
    finally:
        hosts.close()
    assert p.poll() is not None and not made & _namespaces()


def test_the_namespaces_of_a_killed_session_are_removed_at_the_next_start(netns_ok):
    dead = 2 ** 22 + 1            # above the default pid_max: no process has it
    stale = f"{PREFIX}{dead}a"
    subprocess.run(["ip", "netns", "add", stale], check=True)
    try:
        assert stale in remove_stale() and stale not in _namespaces()
    finally:
        subprocess.run(["ip", "netns", "delete", stale], capture_output=True)
