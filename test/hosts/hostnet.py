"""Hosts of the tests: Linux network namespaces on this machine, joined by veth pairs on a bridge.

A :class:`Hosts` is two or three network namespaces ("hosts") with ``lo`` up and one veth
each, whose other end sits on a bridge in a namespace of its own (the "switch"). Every
address is in a private /24 used nowhere but inside these namespaces, and no namespace has
a default route: a packet of a host reaches the other hosts, its own loopback, and nothing
else (nothing is created in the machine's own namespace). Commands run inside a host with
``ip netns exec``.

Names carry this process's pid (``fah<pid><letter>``); :func:`remove_stale` deletes the
namespaces (and kills the processes) a killed earlier session left, and :meth:`Hosts.close`
those of this one, which the fixture calls however the test ends.

Namespaces need root (CAP_SYS_ADMIN) and iproute2's ``ip``: :func:`unavailable` says why
they cannot be made here, or None.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

__all__ = ["PREFIX", "Host", "Hosts", "unavailable", "remove_stale", "netns_pids"]

#: every namespace of the tests starts with this and the pid of the session that made it
PREFIX = "fah"
_NAME = re.compile(rf"^{PREFIX}(\d+)([a-z]+)$")


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=30)


def unavailable() -> str | None:
    """Why network namespaces cannot be made here (None: they can)."""
    if shutil.which("ip") is None:
        return "no 'ip' command (iproute2) on this machine"
    if os.geteuid() != 0:
        return "network namespaces need root (CAP_SYS_ADMIN); this session runs as uid %d" % os.geteuid()
    probe = f"{PREFIX}{os.getpid()}probe"
    made = _ip("netns", "add", probe, check=False)
    if made.returncode != 0:
        return f"'ip netns add' failed: {made.stderr.strip()}"
    try:
        veth = _ip("-n", probe, "link", "add", "p0", "type", "veth", "peer", "name", "p1", check=False)
        if veth.returncode != 0:
            return f"no veth pairs: {veth.stderr.strip()}"
    finally:
        _ip("netns", "delete", probe, check=False)
    return None


def netns_pids(ns: str) -> list[int]:
    out = _ip("netns", "pids", ns, check=False)
    return [int(p) for p in out.stdout.split()]


def _kill_all(ns: str) -> None:
    """SIGKILL every process in ``ns`` (a deleted namespace would live on in them)."""
    for _ in range(50):
        pids = netns_pids(ns)
        if not pids:
            return
        for p in pids:
            try:
                os.kill(p, signal.SIGKILL)
            except ProcessLookupError:
                pass
        time.sleep(0.1)


def _delete(ns: str) -> None:
    _kill_all(ns)
    _ip("netns", "delete", ns, check=False)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale() -> list[str]:
    """Delete the test namespaces of sessions no longer running; their names."""
    out = _ip("netns", "list", check=False).stdout
    stale = []
    for line in out.splitlines():
        name = line.split()[0] if line.split() else ""
        m = _NAME.match(name)
        if m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
            _delete(name)
            stale.append(name)
    return stale


@dataclass
class Host:
    """One host: a network namespace, its address on the tests' /24 and its veth."""
    name: str           # the namespace
    address: str        # [IPv4] on the veth
    veth: str           # the interface in the namespace
    procs: list[subprocess.Popen[Any]] = field(default_factory=list)

    def cmd(self, *argv: str) -> list[str]:
        """``argv`` as run inside this host."""
        return ["ip", "netns", "exec", self.name, *argv]

    def run(self, *argv: str, timeout: float = 60.0, **kw: Any) -> subprocess.CompletedProcess[str]:
        """Run ``argv`` in this host to its end (bounded by ``timeout``), output captured."""
        return subprocess.run(self.cmd(*argv), capture_output=True, text=True, timeout=timeout, **kw)

    def popen(self, *argv: str, **kw: Any) -> subprocess.Popen[Any]:
        """Start ``argv`` in this host, in a process group of its own (killed at close)."""
        kw.setdefault("start_new_session", True)
        p = subprocess.Popen(self.cmd(*argv), **kw)
        self.procs.append(p)
        return p

    def ip(self, *args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
        return _ip("-n", self.name, *args, check=check)

    def link(self, up: bool) -> None:
        """Cut this host off the switch (its veth down), or connect it again."""
        self.ip("link", "set", self.veth, "up" if up else "down")

    def links(self) -> list[dict[str, Any]]:
        """``ip -j -s link`` of the namespace: every interface with its counters."""
        out: list[dict[str, Any]] = json.loads(self.ip("-j", "-s", "link", "show").stdout)
        return out

    def routes(self) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = json.loads(self.ip("-j", "route", "show", "table", "all").stdout)
        return out

    def rtps_tap(self, domain: int) -> "RtpsTap":
        """Count, from now on, the bytes of RTPS user traffic (samples, not discovery) on
        this host's veth, both ways (:class:`RtpsTap`)."""
        return RtpsTap(self, domain)

    def veth_bytes(self) -> int:
        """Bytes sent plus received on this host's veth."""
        link = next(x for x in self.links() if x["ifname"] == self.veth)
        return int(link["stats64"]["tx"]["bytes"]) + int(link["stats64"]["rx"]["bytes"])


#: a packet socket on the veth, counting the UDP payload bytes to RTPS user-traffic ports:
#: 7400 + 250 domain + 11 + 2 participant (odd offsets; discovery, metatraffic, uses
#: + 0 (multicast) and + 10 + 2 participant, even ones: the RTPS well-known ports)
_TAP = """
import signal, socket, struct, sys
veth, base = sys.argv[1], 7400 + 250 * int(sys.argv[2])
s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(3))
s.bind((veth, 0))
s.settimeout(0.2)
n = [0]
stop = []
signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
print("tapping", flush=True)
while not stop:
    try:
        frame = s.recv(65535)
    except socket.timeout:
        continue
    if len(frame) < 42 or frame[12:14] != b"\\x08\\x00" or frame[23] != 17:
        continue
    ihl = (frame[14] & 15) * 4
    port, length = struct.unpack("!HH", frame[14 + ihl + 2:14 + ihl + 6])      # UDP: dst port, length
    if port >= base and (port - base) % 2 == 1:
        n[0] += length - 8
print(n[0], flush=True)
"""


class RtpsTap:
    """The RTPS user-traffic bytes on a host's veth while it runs (a packet socket in the
    host's namespace): proof that samples crossed the link rather than shared memory."""

    def __init__(self, host: Host, domain: int) -> None:
        import sys
        self.proc = host.popen(sys.executable, "-c", _TAP, host.veth, str(domain),
                               stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if line.strip() != "tapping":
            raise RuntimeError(f"the tap did not start: {line!r}")

    def stop(self) -> int:
        """End the count; the bytes seen."""
        self.proc.send_signal(signal.SIGTERM)
        out, _ = self.proc.communicate(timeout=30)
        return int(out.split()[-1])


class Hosts:
    """``count`` hosts (2 or 3) on one switch, ``10.211.S.1``, ``.2``, ``.3`` (S from the pid:
    sessions are isolated anyway, it keeps their addresses apart in a capture)."""

    def __init__(self, count: int, tag: str = "") -> None:
        if count not in (2, 3):
            raise ValueError("2 or 3 hosts")
        self.tag = f"{PREFIX}{os.getpid()}{tag}"
        self.subnet = f"10.211.{os.getpid() % 250}"
        self.switch = self.tag + "s"
        self.hosts: list[Host] = []
        self._made: list[str] = []
        try:
            self._build(count)
        except BaseException:
            self.close()
            raise

    def _build(self, count: int) -> None:
        _ip("netns", "add", self.switch)
        self._made.append(self.switch)
        sw = self.switch
        _ip("-n", sw, "link", "set", "lo", "up")
        _ip("-n", sw, "link", "add", "br0", "type", "bridge")
        _ip("-n", sw, "link", "set", "br0", "up")
        for k in range(count):
            letter = "abc"[k]
            ns = self.tag + letter
            _ip("netns", "add", ns)
            self._made.append(ns)
            veth = f"eth{k}"
            # both ends made inside the namespaces: nothing touches the machine's own one
            _ip("-n", sw, "link", "add", f"port{k}", "type", "veth", "peer", "name", veth, "netns", ns)
            _ip("-n", sw, "link", "set", f"port{k}", "master", "br0")
            _ip("-n", sw, "link", "set", f"port{k}", "up")
            addr = f"{self.subnet}.{k + 1}"
            _ip("-n", ns, "link", "set", "lo", "up")
            # IPv4 only: no IPv6 link-local chatter (router solicitations) on the test's links
            subprocess.run(["ip", "netns", "exec", ns, "sysctl", "-q", "-w", "net.ipv6.conf.all.disable_ipv6=1"],
                           capture_output=True, timeout=30)
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", veth)
            _ip("-n", ns, "link", "set", veth, "up")
            self.hosts.append(Host(ns, addr, veth))
        self._wait_reachable()

    def _wait_reachable(self, timeout: float = 30.0) -> None:
        """Until every veth and bridge port has its carrier (operstate UP; bounded)."""
        deadline = time.monotonic() + timeout
        while True:
            states = [x.get("operstate") for h in self.hosts for x in h.links() if x["ifname"] == h.veth]
            states += [x.get("operstate") for x in json.loads(_ip("-n", self.switch, "-j", "link", "show").stdout)
                       if x["ifname"].startswith("port")]
            if all(s == "UP" for s in states):
                return
            if time.monotonic() > deadline:
                raise RuntimeError(f"the test's links did not come up: {states}")
            time.sleep(0.1)

    def __getitem__(self, k: int) -> Host:
        return self.hosts[k]

    def __iter__(self):  # type: ignore[no-untyped-def]
        return iter(self.hosts)

    def stop(self, hosts: Sequence[Host] | None = None) -> None:
        """SIGKILL the process groups started with :meth:`Host.popen` (and whatever else runs
        in the namespaces)."""
        for h in hosts if hosts is not None else self.hosts:
            for p in h.procs:
                if p.poll() is None:
                    try:
                        os.killpg(p.pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    pass
            _kill_all(h.name)

    def close(self) -> None:
        """Kill every process of the hosts and delete the namespaces (with their veths)."""
        self.stop()
        for ns in reversed(self._made):
            _delete(ns)
        self._made.clear()
