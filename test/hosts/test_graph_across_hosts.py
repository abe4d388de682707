"""One machine's nodes on two hosts (network namespaces joined by a link), as a user starts
them: ``feed-axis-sim launch`` on each host with the same command line and its own
``--nodes``; the plant and the controller on host a, the generator, the monitor and the
recorder on host b. DDS over UDP on the link only (conftest.dds_env)."""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from conftest import CONFIG, RUN_TIMEOUT_S, cli, dds_env, discovery_server, finish
from hostnet import Host

#: each wait inside is bounded (RUN_TIMEOUT_S); a test holds a few of them in a row
pytestmark = [pytest.mark.slow, pytest.mark.ros, pytest.mark.timeout(900)]

SERVO = str(CONFIG / "servo_axis.yaml")
ON_A = "plant_integrator,axis_controller"
ON_B = "setpoint_generator,tcp_deviation_monitor,recorder"
#: the session's ROS domain (test/conftest.py), whose RTPS ports the link tap tells apart
DOMAIN = int(os.environ["ROS_DOMAIN_ID"])


def start_split(a: Host, b: Host, env_a: dict[str, str], env_b: dict[str, str], tmp: Path, *args: str,
                name: str = "split", timeout: float = RUN_TIMEOUT_S - 30,
                split: tuple[str, str] = (ON_A, ON_B)) -> list[tuple[subprocess.Popen[str], Path]]:
    """``feed-axis-sim launch SERVO ARGS --record ... --nodes ...`` on host a and on host b
    at once: the same command line but for ``--nodes`` (``split``: a's and b's nodes); the
    processes and their stderr logs."""
    common = ["launch", SERVO, *args, "--record", str(tmp / "bags"), "--name", name, "--json",
              "--timeout", str(timeout)]
    procs = []
    for host, nodes, env in ((a, split[0], env_a), (b, split[1], env_b)):
        log = tmp / f"{name}_{host.name}.log"
        procs.append((host.popen(*cli(*common, "--nodes", nodes), env=env, stdout=subprocess.PIPE,
                                 stderr=open(log, "w"), text=True, cwd=tmp), log))
    return procs


def launch_split(a: Host, b: Host, env_a: dict[str, str], env_b: dict[str, str], tmp: Path,
                 *args: str, split: tuple[str, str] = (ON_A, ON_B)) -> tuple[dict, dict, int]:
    """:func:`start_split` to the end of both launches (exit 0); both summaries and the
    bytes of RTPS user traffic (samples) on host a's link meanwhile."""
    tap = a.rtps_tap(DOMAIN)
    (pa, la), (pb, lb) = start_split(a, b, env_a, env_b, tmp, *args, split=split)
    sa, sb = json.loads(finish(pa, la)), json.loads(finish(pb, lb))
    return sa, sb, tap.stop()


def crossed(bag: str, recorder_host_nodes: str) -> int:
    """[bytes] The payload of the recorded samples whose producer runs on the other host
    than the recorder: each crossed the link at least once (RTPS headers come on top)."""
    from feed_axis_sim.bag.reader import iter_raw
    from feed_axis_sim.graph import PRODUCERS
    here = recorder_host_nodes.split(",")
    return sum(len(data) for topic, _, _, data in iter_raw(bag)
               if (stream := topic.rsplit("/", 1)[-1]) in PRODUCERS and PRODUCERS[stream] not in here)


def compare(a: str, b: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cli("compare", a, b, "--tolerance", "1e-9"), capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def batch_bag(tmp_path_factory) -> str:
    """The batch run of the lockstep tests' configuration."""
    d = tmp_path_factory.mktemp("batch")
    out = subprocess.run(cli("simulate", SERVO, "--duration", "0.3", "--record", str(d), "--name", "batch", "--json"),
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    bag: str = json.loads(out.stdout)["bag"]
    return bag


def test_lockstep_across_two_hosts_with_static_peers_equals_the_batch_run(two_hosts, batch_bag, tmp_path):
    a, b = two_hosts[0], two_hosts[1]
    sa, sb, link = launch_split(a, b, dds_env(a, peers=[b]), dds_env(b, peers=[a]), tmp_path,
                                "--mode", "lockstep", "--duration", "0.3")
    assert set(sa["nodes"]) == set(ON_A.split(",")) and set(sb["nodes"]) == set(ON_B.split(","))
    assert sa["bag"] is None and sa["sim_time_s"] == pytest.approx(0.3)    # the bag is on the recorder's host
    cmp = compare(sb["bag"], batch_bag)
    assert cmp.returncode == 0, cmp.stdout
    assert link > crossed(sb["bag"], ON_B) > 0         # the samples crossed the link, not shared memory


def test_lockstep_across_hosts_through_a_discovery_server_equals_the_batch_run(three_hosts, batch_bag, tmp_path):
    a, b, c = three_hosts[0], three_hosts[1], three_hosts[2]
    discovery_server(c, tmp_path)
    sa, sb, link = launch_split(a, b, dds_env(a, server=c), dds_env(b, server=c), tmp_path,
                                "--mode", "lockstep", "--duration", "0.3")
    cmp = compare(sb["bag"], batch_bag)
    assert cmp.returncode == 0, cmp.stdout
    assert link > crossed(sb["bag"], ON_B) > 0 and c.veth_bytes() > 0      # discovery through c, data a <-> b


def test_without_a_peer_the_hosts_do_not_discover_each_other(two_hosts, tmp_path):
    """The control of the tests above: LOCALHOST and no static peer on either side, the
    split run never starts and both launches stop at their bound (exit 1)."""
    a, b = two_hosts[0], two_hosts[1]
    for p, log in start_split(a, b, dds_env(a), dds_env(b), tmp_path, "--mode", "lockstep", "--duration", "0.1",
                              timeout=15):
        p.communicate(timeout=RUN_TIMEOUT_S)
        assert p.returncode == 1 and "did not finish within 15 s" in log.read_text(), log.read_text()[-2000:]


#: the realtime splits: the loop plant <-> controller on host a (the link carries the
#: setpoints and the state to the monitor and the recorder), or across the link (every state
#: to the controller on b and every command back: bench/multi_host.py's split)
REALTIME_SPLITS = {"loop_on_one_host": (ON_A, ON_B),
                   "loop_across_the_link": ("plant_integrator,recorder",
                                            "setpoint_generator,axis_controller,tcp_deviation_monitor")}


@pytest.mark.parametrize("split", sorted(REALTIME_SPLITS))
def test_realtime_across_two_hosts_records_every_state(two_hosts, tmp_path, split):
    """The realtime profile (250 Hz, d = 1: one 4 ms period covers the link's round trip,
    docs/multi_host.md) over two hosts: every state the plant published is in the
    recorder's bag; how many slots hold on a loaded machine is the benchmark's figure
    (bench/multi_host.py), not asserted."""
    a, b = two_hosts[0], two_hosts[1]
    on_a, on_b = REALTIME_SPLITS[split]
    sa, sb, link = launch_split(a, b, dds_env(a, peers=[b]), dds_env(b, peers=[a]), tmp_path,
                                "--mode", "realtime", "--duration", "2.0", split=(on_a, on_b))
    # the default deployment: each host's nodes composed in one process, those alone
    assert sorted(sa["nodes"]["suite_container"]["composed"]) == sorted(on_a.split(","))
    assert sorted(sb["nodes"]["suite_container"]["composed"]) == sorted(on_b.split(","))
    reports = {**sa["nodes"], **sb["nodes"]}
    published = reports["plant_integrator"]["published"]["state"]
    recorded = reports["recorder"]["messages"]["/state"]
    assert recorded == published > 0.5 * 2.0 * sa["control_rate_hz"], (recorded, published)
    loop = sa["loop"]
    assert loop["slots_hit"] + loop["slots_missed"] > 0
    bag = (sa if "recorder" in on_a else sb)["bag"]
    assert link > crossed(bag, on_a if "recorder" in on_a else on_b) > 0


def test_two_machines_on_two_hosts_each_record_their_own_topics(two_hosts, tmp_path):
    """Machine m1 on host a, machine m2 on host b, one domain, static peers: each launch
    runs its machine to the end and its bag holds its own namespace's topics alone."""
    a, b = two_hosts[0], two_hosts[1]
    procs = []
    for host, ns, peer in ((a, "m1", b), (b, "m2", a)):
        log = tmp_path / f"{ns}.log"
        procs.append((host.popen(*cli("launch", SERVO, "--mode", "lockstep", "--duration", "0.2", "--namespace", ns,
                                      "--record", str(tmp_path / ns), "--name", ns, "--json",
                                      "--timeout", str(RUN_TIMEOUT_S - 30)),
                                 env=dds_env(host, peers=[peer]), stdout=subprocess.PIPE, stderr=open(log, "w"),
                                 text=True), log))
    summaries = [json.loads(finish(p, log)) for p, log in procs]
    from feed_axis_sim.bag.reader import topic_types
    for s, ns in zip(summaries, ("m1", "m2")):
        topics = topic_types(s["bag"])
        assert f"/{ns}/state" in topics and all(t.startswith(f"/{ns}/") for t in topics), topics
    assert a.veth_bytes() > 0          # the hosts discovered each other over the link


def test_the_hosts_traffic_stays_on_their_loopback_and_the_tests_links(three_hosts, tmp_path):
    """No packet off the machine: each host has only its loopback and its veth to the
    tests' bridge, every route of its tables is on the tests' /24 or loopback (no default
    route: an address elsewhere is unreachable), and a DDS participant's sockets are bound
    to nothing else. The switch namespace has no interface but the bridge and its ports."""
    import ipaddress
    subnet = ipaddress.ip_network(f"{three_hosts.subnet}.0/24")
    loop = ipaddress.ip_network("127.0.0.0/8")
    a, b = three_hosts[0], three_hosts[1]
    node = a.popen(*cli("launch", SERVO, "--mode", "lockstep", "--duration", "30", "--nodes", ON_A),
                   env=dds_env(a, peers=[b]), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for h in three_hosts:
        assert {x["ifname"] for x in h.links()} == {"lo", h.veth}
        for r in h.routes():
            dst = r["dst"]
            assert dst != "default" and ":" not in dst, r
            net = ipaddress.ip_network(dst, strict=False)
            assert net.subnet_of(subnet) or net.subnet_of(loop), r
        assert h.run("ip", "route", "get", "192.0.2.1").returncode != 0      # unreachable
    sw = json.loads(subprocess.run(["ip", "-n", three_hosts.switch, "-j", "link", "show"], capture_output=True,
                                   text=True, check=True).stdout)
    assert {x["ifname"] for x in sw} == {"lo", "br0", "port0", "port1", "port2"}
    # the participant's sockets (once it is up): bound to the host's own addresses or any
    import time
    deadline = time.monotonic() + RUN_TIMEOUT_S / 2
    bound: set[str] = set()
    while not bound and time.monotonic() < deadline and node.poll() is None:
        ss = a.run("ss", "-Hnuap").stdout.splitlines()
        bound = {ln.split()[3].rsplit(":", 1)[0] for ln in ss if "python" in ln}
        time.sleep(0.5)
    assert bound and bound <= {"0.0.0.0", "127.0.0.1", a.address, "*"}, bound
