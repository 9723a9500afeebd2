"""One experiment over four hosts made as network namespaces, on a bus with mutual TLS and access control.

Host A holds the router and the world (the run's owner), host B the recorder, hosts C and D two robots
each. D's link has 20 ms each way and 2 % loss: from the kernel's netem where it has one, else (this
machine) through a relay that adds the delay and stalls the stream as lost segments would
(tests/delay_relay.py). The run must complete, its metrics
and poses must equal a one-host run (lockstep: delay changes when things happen, not what), and the
one-way delay each agent measured must be the one configured on its link. Needs root and ``ip netns``;
skipped with the reason otherwise. Every address is the test's own; nothing leaves the machine.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from agents.launcher import run_cosim
from bus.credentials import make_credentials
from bus.recording import read_recording

pytestmark = pytest.mark.integration  # runs over several hosts in network namespaces: make test-all

RELAY_DELAY_MS = 20.0
RELAY_LOSS = 0.02
ROBOTS, TICKS = 4, 150
REPO = Path(__file__).resolve().parents[1]
EXPERIMENT = (f'run = "hosts"\nrobots = {ROBOTS}\nprofile = "paper"\nseed = 5\nr_comm_m = 0.75\n'
              f'[world]\nbackend = "kinematic"\nticks = {TICKS}\nplacement_half_extent_m = [0.6, 0.4]\n'
              f'start_separation_m = 0.24\n')
"""Robots placed close together, within the paper's 0.75 m of each other, so that they talk and the paper profile's
impairments act."""


def _ip(*arguments: str) -> None:
    subprocess.run(["ip", *arguments], check=True, capture_output=True, text=True)


class Hosts:
    """Namespaces ``<tag>a..d`` on one bridge in ``<tag>hub``, addresses 10.<x>.<y>.1..4/24."""

    def __init__(self, names: str = "abcd"):
        self.tag = f"ph{secrets.token_hex(2)}"
        self.subnet = f"10.{200 + secrets.randbelow(50)}.{secrets.randbelow(250)}"
        self.names = names
        self.made: list[str] = []
        hub = f"{self.tag}hub"
        _ip("netns", "add", hub)
        self.made.append(hub)
        _ip("-n", hub, "link", "add", "br0", "type", "bridge")
        _ip("-n", hub, "link", "set", "br0", "up")
        for number, name in enumerate(names, 1):
            namespace, inside, outside = self.namespace(name), f"{self.tag}{name}i", f"{self.tag}{name}o"
            _ip("netns", "add", namespace)
            self.made.append(namespace)
            _ip("link", "add", inside, "type", "veth", "peer", "name", outside)
            _ip("link", "set", inside, "netns", namespace)
            _ip("link", "set", outside, "netns", hub)
            _ip("-n", hub, "link", "set", outside, "master", "br0")
            _ip("-n", hub, "link", "set", outside, "up")
            _ip("-n", namespace, "addr", "add", f"{self.address(name)}/24", "dev", inside)
            _ip("-n", namespace, "link", "set", inside, "up")
            _ip("-n", namespace, "link", "set", "lo", "up")

    def namespace(self, name: str) -> str:
        return f"{self.tag}{name}"

    def address(self, name: str) -> str:
        return f"{self.subnet}.{self.names.index(name) + 1}"

    def start(self, name: str, arguments: list[str], cwd: Path, log: Path, python: str = sys.executable,
              environment: dict[str, str] | None = None) -> subprocess.Popen:
        """``python arguments`` in host ``name``'s namespace (this Python, or another's: tests/test_light_install.py)."""
        return subprocess.Popen(["ip", "netns", "exec", self.namespace(name), python, *arguments], cwd=cwd,
                                stdout=log.open("w"), stderr=subprocess.STDOUT,
                                env=environment or {**os.environ, "PYTHONPATH": str(REPO)})

    def netem(self, name: str, delay_ms: float, loss: float) -> bool:
        """Delay and loss on host ``name``'s link, both directions, with the kernel's netem; False where the kernel
        has none (this machine's: "Specified qdisc kind is unknown"), and nothing is changed then."""
        ends = [(self.namespace(name), f"{self.tag}{name}i"), (f"{self.tag}hub", f"{self.tag}{name}o")]
        for namespace, device in ends:
            made = subprocess.run(["ip", "netns", "exec", namespace, "tc", "qdisc", "add", "dev", device, "root", "netem",
                                   "delay", f"{delay_ms}ms", "loss", f"{100 * loss}%"], capture_output=True)
            if made.returncode != 0:
                for other, other_device in ends:
                    subprocess.run(["ip", "netns", "exec", other, "tc", "qdisc", "del", "dev", other_device, "root"],
                                   capture_output=True)
                return False
        return True

    def remove(self) -> None:
        for namespace in reversed(self.made):
            subprocess.run(["ip", "netns", "del", namespace], capture_output=True)


def write_experiments(folder: Path, router: str, experiment: str, robots: int) -> None:
    """The run's credentials for a router at ``router``, its one-host twin ``single.toml`` and ``exp.toml``, the
    same experiment over several hosts (mutual TLS, the ACL)."""
    make_credentials(folder / "creds", robots, [router])
    (folder / "single.toml").write_text(experiment)
    (folder / "exp.toml").write_text(experiment + f'[bus]\nrouter = "tls/{router}:7447"\ncredentials = "creds"\n'
                                                  f'join_timeout_s = 120\n')


ONE_HOST_KEYS = ("success_rate", "collisions", "boundary_errors", "deadline_misses", "final_distance_mean_m",
                 "travel_distance_mean_m", "link_fates")
"""What a run over several hosts must share with its one-host twin (lockstep: delay changes when, not what)."""


def assert_equal_to_one_host(several: dict, single: dict) -> None:
    assert sum(several["link_fates"].values()) > 0  # the robots talked, through the impairments
    for key in ONE_HOST_KEYS:
        assert several[key] == single[key], key


def namespaces_unavailable() -> str | None:
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    probe = f"phprobe{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"cannot make a network namespace: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


@pytest.fixture(scope="module")
def four_host_run(tmp_path_factory):
    reason = namespaces_unavailable()
    if reason:
        pytest.skip(reason)
    folder = tmp_path_factory.mktemp("hosts")
    hosts = Hosts()
    processes: list[subprocess.Popen] = []
    try:
        router = hosts.address("a")
        write_experiments(folder, router, EXPERIMENT, ROBOTS)
        netem = shutil.which("tc") is not None and hosts.netem("d", RELAY_DELAY_MS, RELAY_LOSS)
        relay = None
        if not netem:  # the test's own relay: D reaches the router through it
            relay = hosts.start("a", ["-m", "tests.delay_relay", "--listen", f"{router}:7448", "--upstream",
                                      f"{router}:7447", "--delay-ms", str(RELAY_DELAY_MS), "--loss", str(RELAY_LOSS)],
                                folder, folder / "relay.log")
            processes.append(relay)
        host = ["-m", "agents.cli", "host", "exp.toml"]
        owner = hosts.start("a", [*host, "--role", "router", "--role", "world", "--json"], folder, folder / "a.log")
        processes.append(owner)
        time.sleep(3)  # the router listens before the others dial (they would retry, but the log stays clean)
        processes.append(hosts.start("b", [*host, "--role", "recorder", "--recording", str(folder / "b.mcap")], folder,
                                     folder / "b.log"))
        processes.append(hosts.start("c", [*host, "--role", "agents", "--robots", "0:2"], folder, folder / "c.log"))
        processes.append(hosts.start("d", [*host, "--role", "agents", "--robots", "2:4",
                                           *([] if netem else ["--connect", f"tls/{router}:7448"])], folder, folder / "d.log"))
        owner.wait(timeout=300)
        members = [p for p in processes if p not in (relay, owner)]
        for process in members:
            process.wait(timeout=60)
        if relay is not None:
            relay.terminate()
            relay.wait(timeout=10)
        lines = [line for line in (folder / "a.log").read_text().splitlines() if line.startswith("{")]
        assert lines, (folder / "a.log").read_text()[-2000:]
        metrics = json.loads(lines[-1])
        intruder = subprocess.run(["ip", "netns", "exec", hosts.namespace("c"), sys.executable, "-c",
                                   _INTRUDER.format(endpoint=f"tls/{router}:7447", ca=folder / "creds" / "ca.pem")],
                                  capture_output=True, text=True, timeout=60, env={**os.environ, "PYTHONPATH": str(REPO)})
        yield {"folder": folder, "metrics": metrics, "codes": [p.returncode for p in [owner, *members]],
               "intruder": intruder.stdout.strip(), "netem": netem,
               "relay": None if netem else (folder / "relay.log").read_text()}
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
        hosts.remove()


_INTRUDER = """
import zenoh, json
c = zenoh.Config()
c.insert_json5("mode", '"client"')
c.insert_json5("connect/endpoints", json.dumps(["{endpoint}"]))
c.insert_json5("connect/timeout_ms", "3000")
c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("transport/link/tls/root_ca_certificate", json.dumps("{ca}"))
try:
    zenoh.open(c).close()
    print("admitted")
except Exception:
    print("refused")
"""


def test_the_four_host_run_completes_with_every_host_ending_cleanly(four_host_run):
    assert four_host_run["codes"] == [0, 0, 0, 0], four_host_run["codes"]
    metrics = four_host_run["metrics"]
    assert metrics["problems"] == []
    assert metrics["ticks"] == TICKS and metrics["failed_robots"] == []


def test_the_four_host_run_equals_a_one_host_run(four_host_run, tmp_path):
    single = run_cosim(four_host_run["folder"] / "single.toml", {}, out=open(os.devnull, "w"), runs_root=tmp_path)
    several = four_host_run["metrics"]
    assert_equal_to_one_host(several, single)
    poses_several = np.load(Path(several["run_dir"]) / "world.npz")["poses"]
    poses_single = np.load(Path(single["run_dir"]) / "world.npz")["poses"]
    np.testing.assert_array_equal(poses_several, poses_single)


def test_each_agent_measures_the_delay_of_its_own_link(four_host_run):
    delays = four_host_run["metrics"]["network"]["one_way_delay_ms"]
    assert set(delays) == {"0", "1", "2", "3"}
    for robot in ("0", "1"):  # straight to the router
        assert delays[robot] < 5.0, delays
    for robot in ("2", "3"):  # through the relay: its delay, and a little more for TLS and the hops
        assert RELAY_DELAY_MS - 1.0 <= delays[robot] <= RELAY_DELAY_MS + 8.0, delays


def test_the_relay_really_stalled_the_delayed_link(four_host_run):
    if four_host_run["netem"]:
        pytest.skip("the kernel's netem made the delay and loss; no relay ran")
    counts = json.loads(four_host_run["relay"].strip().splitlines()[-1])
    assert counts["stopped"] and counts["connections"] >= 2 and counts["stalled"] >= 1, counts


def test_the_recording_is_written_on_the_recorders_host(four_host_run):
    recording = read_recording(four_host_run["folder"] / "b.mcap")
    assert not recording.truncated
    from bus import codec

    assert len(recording.ticks(codec.run_id("hosts"))["tick"]) == TICKS + 1
    recorder = four_host_run["metrics"]["recording"]["recorder"]
    assert recorder["world_final_report_heard"] and recorder["samples"] == len(recording.samples)


def test_a_client_with_the_ca_but_no_certificate_or_password_is_refused(four_host_run):
    assert four_host_run["intruder"] == "refused"
