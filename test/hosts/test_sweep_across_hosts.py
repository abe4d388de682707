"""A sweep on a Dask cluster across hosts, as its operator starts one: ``dask scheduler`` on
host a, a ``dask worker`` (one thread) on host b and one on host c, each bound to its host's
address; ``feed-axis-sim sweep --scheduler`` from host a."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Iterator

import pytest

from conftest import CONFIG, RUN_TIMEOUT_S, cli
from hostnet import Host, Hosts

#: each wait inside is bounded (RUN_TIMEOUT_S); a test holds a few of them in a row
pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]

SERVO = str(CONFIG / "servo_axis.yaml")
PORT = 8786
#: a short reference cycle (test/sweep/sweep_helpers.py SHORT): the variants run fast
SHORT = ["--set", "setpoint.waypoints=[0.45,0.4]", "--set", "setpoint.initial_dwell=0.01",
         "--set", "setpoint.dwell=0.02", "--duration", "0.1"]


def _dask(*args: str) -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    return [str(exe), *args] if exe.exists() else [sys.executable, "-m", "dask", *args]


def _client_script(address: str, body: str) -> list[str]:
    return [sys.executable, "-c", f"from distributed import Client\nc = Client({address!r}, timeout='60s')\n{body}"]


def start_worker(host: Host, address: str, tmp: Path) -> None:
    host.popen(*_dask("worker", address, "--host", host.address, "--nthreads", "1", "--no-dashboard",
                      "--dashboard-address", f"{host.address}:0", "--name", f"worker-{host.name}"),
               stdout=subprocess.DEVNULL, stderr=open(tmp / f"worker_{host.name}.log", "w"))


@pytest.fixture
def cluster(three_hosts: Hosts, tmp_path: Path) -> Iterator[tuple[Hosts, str]]:
    """The scheduler on host a, a worker on b and on c; the scheduler's address, once both
    workers are connected (bounded)."""
    a = three_hosts[0]
    address = f"tcp://{a.address}:{PORT}"
    a.popen(*_dask("scheduler", "--host", a.address, "--port", str(PORT), "--no-dashboard",
                   "--dashboard-address", f"{a.address}:0"),
            stdout=subprocess.DEVNULL, stderr=open(tmp_path / "scheduler.log", "w"))
    for h in three_hosts.hosts[1:]:
        start_worker(h, address, tmp_path)
    ready = a.run(*_client_script(address, f"c.wait_for_workers(2, timeout={RUN_TIMEOUT_S / 2})"),
                  timeout=RUN_TIMEOUT_S)
    assert ready.returncode == 0, ready.stderr[-2000:] + (tmp_path / "scheduler.log").read_text()[-2000:]
    yield three_hosts, address


def sweep_on(host: Host | None, out: Path, *args: str, **kw) -> subprocess.Popen[str]:
    """``feed-axis-sim sweep SERVO --run ... --json`` on ``host`` (None: this process's own
    namespace, on loopback)."""
    argv = cli("sweep", SERVO, "--run", *SHORT, "--metrics", "following_error_peak_m,energy_motoring_J",
               "--no-plots", "--json", "--out", str(out), *args)
    return (host.popen(*argv, **kw) if host is not None else
            subprocess.Popen(argv, start_new_session=True, **kw))


def rows(out: Path) -> list[dict]:
    from feed_axis_sim.sweep.store import read_table
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in read_table(out)]


def ended(p: subprocess.Popen[str]) -> tuple[int, str, str]:
    try:
        o, e = p.communicate(timeout=RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        p.kill()
        o, e = p.communicate()
    return p.returncode, o, e


GRID = ["--grid", "controller.k_p=4:7:0.5"]


def test_a_sweep_across_hosts_equals_the_local_clusters_row_for_row(cluster, tmp_path):
    hosts, address = cluster
    remote = sweep_on(hosts[0], tmp_path / "remote", *GRID, "--scheduler", address,
                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    local = sweep_on(None, tmp_path / "local", *GRID, "--workers", "2",
                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    (rc_r, out_r, err_r), (rc_l, _, err_l) = ended(remote), ended(local)
    assert rc_r == 0, err_r[-3000:]
    assert rc_l == 0, err_l[-3000:]
    s = json.loads(out_r)
    assert s["complete"] and s["counts"] == {"ok": 7} and s["engine"]["scheduler"] == address
    assert rows(tmp_path / "remote") == rows(tmp_path / "local")
    assert hosts[1].veth_bytes() > 0 and hosts[2].veth_bytes() > 0
    # the scheduler, the workers and their nannies listen on their host's address alone
    for h in hosts:
        listening = {ln.split()[3].rsplit(":", 1)[0] for ln in h.run("ss", "-Hntl").stdout.splitlines()}
        assert listening == {h.address}, (h.name, listening)


@pytest.mark.parametrize("cut", ["link_down", "killed"])
def test_a_worker_host_cut_off_mid_sweep_has_its_tasks_rerun_on_the_other(cluster, tmp_path, cut):
    """Once host c's worker is processing a task, c is cut off: its link taken down, or its
    processes killed. The scheduler drops the worker (a lost TCP connection: at once when
    killed, within Dask's TCP timeout when the link is down) and runs its tasks on b; the
    sweep completes with every row, exit 0, without --resume."""
    hosts, address = cluster
    a, c = hosts[0], hosts[2]
    grid = ["--grid", "controller.k_p=4:8:0.25", "--chunk", "1"]
    p = sweep_on(a, tmp_path / "cut", *grid, "--scheduler", address,
                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    prefix = f"tcp://{c.address}:"
    busy = a.run(*_client_script(address, f"""
import time
t = time.monotonic() + {RUN_TIMEOUT_S / 2}
while not any(w.startswith({prefix!r}) and v for w, v in c.processing().items()):
    if time.monotonic() > t:
        raise SystemExit(1)
    time.sleep(0.05)
"""), timeout=RUN_TIMEOUT_S)
    assert busy.returncode == 0, "host c's worker never got a task: " + busy.stderr[-2000:]
    if cut == "link_down":
        c.link(up=False)
    else:
        hosts.stop([c])
    rc, out, err = ended(p)
    assert rc == 0, err[-3000:]
    s = json.loads(out)
    assert s["complete"] and s["counts"] == {"ok": 17}, s["counts"]
    assert [r["variant"] for r in rows(tmp_path / "cut")] == list(range(17))
    assert all(r["status"] == "ok" for r in rows(tmp_path / "cut"))
    log = (tmp_path / "scheduler.log").read_text()
    assert "Remove worker" in log and c.address in log.split("Remove worker", 1)[1], log[-3000:]
