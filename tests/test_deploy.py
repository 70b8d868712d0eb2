"""Across machines: hosts emulated by network namespaces joined by veth pairs on one bridge.

The hub host runs the world (a Zenoh router listening on its LAN address) and the pheromone
store; host A runs robots that connect straight to the world over the link; host B runs a
router of its own (``python -m antnav.router``) with its robots as its clients, as
docs/DEPLOY.md describes for several machines. The run must complete and give the same
results as the in-process run of the same seed.

Needs root (``ip netns add``); skipped with the reason where the machine forbids it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest
from swarm_helpers import ROOT, kill_all, load_summary, wait_until

from antnav.base.settings import load_profile
from antnav.world.results import FIELD_FILE, comparable
from antnav.world.scenario import load_scenario

PORT = 7447  # each namespace has its own ports: a fixed one cannot clash with anything


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)


class Hosts:
    """Network namespaces ``hub``, ``a`` and ``b``; hub holds bridge ``br0`` and each other
    host a veth pair to it, all on one private /24. ``close()`` deletes every namespace (and
    with them their veth ends), whatever state set-up reached."""

    def __init__(self) -> None:
        tag = f"{os.getpid() % 100000}"
        self.subnet = f"10.231.{os.getpid() % 250 + 1}"
        self.names = {h: f"antnav{tag}{h}" for h in ("hub", "a", "b")}
        self.address = {"hub": f"{self.subnet}.1", "a": f"{self.subnet}.2",
                        "b": f"{self.subnet}.3"}
        self.made: list[str] = []
        self._veths: list[str] = []

    def make(self) -> None:
        for ns in self.names.values():
            self._run("netns", "add", ns)
            self.made.append(ns)
            self._run("-n", ns, "link", "set", "lo", "up")
        hub = self.names["hub"]
        self._run("-n", hub, "link", "add", "br0", "type", "bridge")
        self._run("-n", hub, "addr", "add", f"{self.address['hub']}/24", "dev", "br0")
        self._run("-n", hub, "link", "set", "br0", "up")
        for host in ("a", "b"):
            ns, here, there = self.names[host], f"av{host}{os.getpid() % 100000}", \
                f"ah{host}{os.getpid() % 100000}"
            self._run("link", "add", here, "type", "veth", "peer", "name", there)
            self._veths.append(here)
            self._run("link", "set", here, "netns", ns)
            self._run("link", "set", there, "netns", hub)
            self._run("-n", hub, "link", "set", there, "master", "br0")
            self._run("-n", hub, "link", "set", there, "up")
            self._run("-n", ns, "addr", "add", f"{self.address[host]}/24", "dev", here)
            self._run("-n", ns, "link", "set", here, "up")

    def _run(self, *args: str) -> None:
        done = _ip(*args)
        if done.returncode != 0:
            raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")

    def start(self, host: str, *args: str) -> subprocess.Popen:
        """``python -m <args>`` inside ``host``'s namespace; its log goes to a file."""
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        return subprocess.Popen(["ip", "netns", "exec", self.names[host], sys.executable,
                                 "-m", *args], cwd=ROOT, env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def close(self) -> None:
        for ns in self.made:
            _ip("netns", "del", ns)
        for veth in self._veths:  # normally gone with its namespace; never leave one behind
            if _ip("link", "show", veth).returncode == 0:
                _ip("link", "del", veth)


@pytest.fixture
def hosts():
    if shutil.which("ip") is None:
        pytest.skip("needs the `ip` tool (Debian package iproute2) to make network namespaces")
    probe = f"antnavprobe{os.getpid()}"
    done = _ip("netns", "add", probe)
    if done.returncode != 0:
        pytest.skip(f"this machine forbids network namespaces (`ip netns add`: "
                    f"{done.stderr.strip()}); needs root")
    _ip("netns", "del", probe)
    h = Hosts()
    try:
        h.make()
        yield h
    finally:
        h.close()


def test_robots_on_other_hosts_run_the_swarm_and_reproduce_the_inprocess_run(hosts, tmp_path):
    seed, ticks, robots = "3", "300", 4
    world_at = f"tcp/{hosts.address['hub']}:{PORT}"
    config_path = tmp_path / "run_config.json"
    config_path.write_text(json.dumps(load_profile("default").run_config()))
    field = load_profile("default").run_config()["pheromone"]
    arena = load_scenario("fig4")
    out = tmp_path / "dist"
    procs = []
    try:
        world = hosts.start("hub", "antnav.world", "--listen", world_at, "--scenario", "fig4",
                            "--robots", str(robots), "--ticks", ticks, "--seed", seed,
                            "--out", str(out), "--run-config", str(config_path),
                            "--start-timeout", "60", "--insecure")  # a netns of its own
        procs.append(world)
        procs.append(hosts.start("hub", "antnav.pheromone", "--connect", world_at,
                                 "--width", str(arena.width), "--height", str(arena.height),
                                 "--cell-size", str(field["cell_size"]),
                                 "--sigma-max", str(field["sigma_max"]),
                                 "--evaporation-rate", str(field["evaporation_rate"]),
                                 "--evaporation-every", str(field["evaporation_every"])))
        # Host B: a router of its own, linked to the world; its robots talk only to it.
        local = "tcp/127.0.0.1:7448"
        procs.append(hosts.start("b", "antnav.router", "--listen", local,
                                 "--connect", world_at))
        for rid in range(robots):
            host, endpoint = ("a", world_at) if rid < 2 else ("b", local)
            procs.append(hosts.start(host, "antnav.robot", "--connect", endpoint, "--id", str(rid),
                                     "--checkpoint-dir", str(tmp_path / "robots")))
        assert wait_until(lambda: world.poll() is not None, 90, interval=0.2), \
            "the world did not finish"
        assert world.returncode == 0
    finally:
        kill_all(procs)
    summary = load_summary(out)
    assert summary["complete"] and summary["ticks"] == int(ticks)
    assert [r["robot"] for r in summary["per_robot"]] == list(range(robots))

    inproc = tmp_path / "inproc"
    done = subprocess.run([sys.executable, str(ROOT / "launch.py"), "--inprocess",
                           "--robots", str(robots), "--ticks", ticks, "--seed", seed,
                           "--scenario", "fig4", "--out", str(inproc)], cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    other = load_summary(inproc)
    summary.pop("rejections", None)
    other.pop("rejections", None)
    assert comparable(summary) == comparable(other)
    assert (out / "events.csv").read_text() == (inproc / "events.csv").read_text()
    assert (out / FIELD_FILE).read_text() == (inproc / FIELD_FILE).read_text()


def test_namespaces_are_gone_after_the_test(hosts):
    """The fixture's own clean-up, checked: close() leaves no namespace or veth behind."""
    names = list(hosts.names.values())
    hosts.close()
    hosts.made.clear()
    listed = _ip("netns", "list").stdout
    assert not [n for n in names if n in listed]
