"""Bus latency on loopback with real processes (issue: the Zenoh bus).

Prints, with the machine it ran on:
- one-way latency of a policy message (round 2 to one neighbour, 24 floats): half the round trip of
  a ping-pong between two processes, median and p99;
- the time for every agent to complete the three rounds of one tick, for 4 and 16 agent processes
  that all hear each other (the worst case: |N| = n): from the world's tick message to the last
  agent's command, median and p99 over the ticks, and the CPU time all agent processes spent per tick.
  Target: 16 agents under 5 ms median.
- the same with agents that read only each message's header and wake once per complete round: the
  floor that Zenoh and Python processes set on this machine, whatever the agents do with messages;
- the cost of signed messages (bus/signing.py), A/B in one run: agents whose inbox admits each sample as a
  live agent's does (bus/admission.py), without and with every sample signed by its sender and verified.

Agents are client sessions of one router (a Python session in router mode), as in the co-simulation.
Usage: python benchmarks/bus_latency.py [--ticks 200] [--pings 500] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import statistics
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from bus import codec  # noqa: E402
from bus.admission import Admission  # noqa: E402
from bus.signing import RunKeyPairs, install_signer, take_key_from_stdin  # noqa: E402
from bus.inbox import Inbox, Slot  # noqa: E402
from bus.keys import RunKeys  # noqa: E402
from bus.session import client_config, declare_publisher, free_tcp_endpoint, open_session, router_config  # noqa: E402

RUN = "bench"
ROUND_SIZES = {1: 6, 2: 24, 3: 4}


class InboxWaits:
    """What agents do: an Inbox that decodes every sample (this robot's round-2 entry only) and keeps it."""

    def __init__(self, session, keys: RunKeys, robot: int, admission: Admission | None = None):
        self.inbox = Inbox(session, [keys.world_tick, *(keys.all_robots_round(r) for r in (1, 2, 3))], RUN,
                           receiver=robot, admission=admission)

    def tick(self, tick: int) -> float | None:
        if not self.inbox.wait_for(lambda m: Slot.world_tick(tick) in m, timeout_s=30):
            return None
        return self.inbox.take(Slot.world_tick(tick)).time_s

    def round(self, tick: int, round_index: int, others: list[int]) -> None:
        self.inbox.wait_for_all([Slot.policy_round(tick, round_index, j) for j in others], timeout_s=5)

    def done(self, tick: int) -> None:
        self.inbox.forget_before(tick + 1)

    def close(self) -> None:
        self.inbox.close()


class HeaderCounts:
    """The floor: read only each sample's header, count round messages, wake once a round is complete."""

    def __init__(self, session, keys: RunKeys, robot: int):
        self.changed = threading.Condition()
        self.counts: dict[tuple[int, int], int] = {}
        self.times: dict[int, float] = {}
        self.expected = 0
        self.subscribers = [session.declare_subscriber(keys.all_robots_round(r), self._on_round) for r in (1, 2, 3)]
        self.subscribers.append(session.declare_subscriber(keys.world_tick, self._on_tick))

    def _on_round(self, sample) -> None:
        header = codec.HEADER.unpack_from(sample.payload.to_bytes())
        slot = (header[6], header[3])  # (tick, round)
        with self.changed:
            self.counts[slot] = self.counts.get(slot, 0) + 1
            if self.counts[slot] == self.expected:
                self.changed.notify_all()

    def _on_tick(self, sample) -> None:
        message = codec.decode(sample.payload.to_bytes())
        with self.changed:
            self.times[message.tick] = message.time_s
            self.changed.notify_all()

    def tick(self, tick: int) -> float | None:
        with self.changed:
            if not self.changed.wait_for(lambda: tick in self.times, timeout=30):
                return None
            return self.times.pop(tick)

    def round(self, tick: int, round_index: int, others: list[int]) -> None:
        with self.changed:
            self.expected = len(others)
            self.changed.wait_for(lambda: self.counts.get((tick, round_index), 0) >= len(others), timeout=5)

    def done(self, tick: int) -> None:
        with self.changed:
            for slot in [slot for slot in self.counts if slot[0] <= tick]:
                del self.counts[slot]

    def close(self) -> None:
        for subscriber in self.subscribers:
            subscriber.undeclare()


RECEIVERS = {"inbox": InboxWaits, "headers": HeaderCounts,
             "admitted": InboxWaits, "signed": InboxWaits}
"""How agents receive: "admitted" and "signed" judge every sample (signed: the environment's keys verify them)."""


def agent(endpoint: str, robot: int, n: int, receiver: str) -> None:
    """One agent process: on each tick, the three rounds with every other agent, then a command."""
    keys, rid = RunKeys(RUN), codec.run_id(RUN)
    take_key_from_stdin()  # "signed": this agent's key
    with open_session(client_config(endpoint)) as session:
        admission = {"admission": Admission(RUN, n)} if receiver in ("admitted", "signed") else {}
        waits = RECEIVERS[receiver](session, keys, robot, **admission)
        publishers = {r: declare_publisher(session, keys.robot_round(robot, r)) for r in (1, 2, 3)}
        command = declare_publisher(session, keys.command(robot))
        token = session.liveliness().declare_token(keys.liveliness("robot", robot))
        others = [j for j in range(n) if j != robot]
        tick = 0
        while True:
            time_s = waits.tick(tick)
            if time_s is None or time_s < 0:
                break
            for r in (1, 2, 3):
                entries = ({j: np.full(ROUND_SIZES[2], float(robot)) for j in others} if r == 2
                           else {codec.EVERYONE: np.full(ROUND_SIZES[r], float(robot))})
                publishers[r].put(codec.encode(codec.RoundMessage(rid, tick, r, robot, entries)))
                waits.round(tick, r, others)
            command.put(codec.encode(codec.Command(rid, tick, robot, 0.0, 0.0)))
            waits.done(tick)
            tick += 1
        token.undeclare()
        waits.close()


def pong(endpoint: str) -> None:
    keys = RunKeys(RUN)
    with open_session(client_config(endpoint)) as session:
        reply = declare_publisher(session, keys.robot_round(1, 2))
        done = []

        def on_ping(sample):
            data = sample.payload.to_bytes()
            if data == b"stop":
                done.append(True)
            else:
                reply.put(data)

        session.declare_subscriber(keys.robot_round(0, 2), on_ping)
        token = session.liveliness().declare_token(keys.liveliness("robot", 1))
        while not done:
            time.sleep(0.01)
        token.undeclare()


def spawn(*arguments: str, key_pairs: RunKeyPairs | None = None, member: str = "") -> subprocess.Popen:
    """A process of this script; with ``key_pairs``, one that signs as ``member`` (its key on its standard input)."""
    if key_pairs is None:
        return subprocess.Popen([sys.executable, __file__, *arguments])
    process = subprocess.Popen([sys.executable, __file__, *arguments], stdin=subprocess.PIPE,
                               env={**os.environ, **key_pairs.environment()})
    process.stdin.write(key_pairs.private_line(member))
    process.stdin.close()
    return process


def wait_alive(session, keys: RunKeys, count: int, timeout_s: float = 60) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if len(list(session.liveliness().get(keys.all_liveliness("robot")))) >= count:
            return
        time.sleep(0.05)
    raise RuntimeError(f"only some of {count} agent processes came up")


def one_way_latency(endpoint: str, session, pings: int) -> list[float]:
    import queue

    keys, rid = RunKeys(RUN), codec.run_id(RUN)
    process = spawn("pong", endpoint)
    wait_alive(session, keys, 1)
    replies: queue.Queue = queue.Queue()
    subscriber = session.declare_subscriber(keys.robot_round(1, 2), lambda s: replies.put(time.perf_counter()))
    publisher = declare_publisher(session, keys.robot_round(0, 2))
    message = codec.encode(codec.RoundMessage(rid, 0, 2, 0, {1: np.zeros(ROUND_SIZES[2])}))
    while not publisher.matching_status.matching:
        time.sleep(0.01)
    samples = []
    for k in range(pings + 20):
        sent = time.perf_counter()
        publisher.put(message)
        arrived = replies.get(timeout=5)
        if k >= 20:
            samples.append((arrived - sent) / 2)
    publisher.put(b"stop")
    process.wait(timeout=10)
    subscriber.undeclare()
    return samples


def three_rounds(endpoint: str, session, n: int, ticks: int, receiver: str = "inbox") -> tuple[list[float], float]:
    """(durations of the ticks (s), CPU seconds the agent processes spent per tick)."""
    keys, rid = RunKeys(RUN), codec.run_id(RUN)
    pairs = RunKeyPairs(["world", *(f"robot{i}" for i in range(n))]) if receiver == "signed" else None
    processes = [spawn("agent", endpoint, str(i), str(n), receiver, key_pairs=pairs, member=f"robot{i}") for i in range(n)]
    wait_alive(session, keys, n)
    inbox = Inbox(session, [keys.all_commands], RUN,
                  admission=Admission(RUN, n, verifier=pairs.verifier) if pairs is not None else None)
    install_signer(pairs.signer("world") if pairs is not None else None)  # this process plays the world
    world = declare_publisher(session, keys.world_tick)
    poses = np.zeros((n, 3))
    time.sleep(0.5)
    durations = []
    cpu_started = [process_cpu_s(process.pid) for process in processes]
    for tick in range(ticks + 10):
        started = time.perf_counter()
        world.put(codec.encode(codec.WorldTick(rid, tick, tick * 0.033, poses, np.zeros((n, 2)), np.zeros((n, 2)),
                                               np.ones(n, dtype=bool))))
        ok = inbox.wait_for(lambda m: all(Slot.command(tick, i) in m for i in range(n)), timeout_s=10)
        if not ok:
            raise RuntimeError(f"tick {tick}: not every agent answered")
        if tick >= 10:
            durations.append(time.perf_counter() - started)
        inbox.forget_before(tick + 1)
    cpu_s = sum(process_cpu_s(process.pid) - started for process, started in zip(processes, cpu_started))
    world.put(codec.encode(codec.WorldTick(rid, ticks + 10, -1.0, poses, np.zeros((n, 2)), np.zeros((n, 2)),
                                           np.ones(n, dtype=bool))))
    for process in processes:
        process.wait(timeout=30)
    inbox.close()
    install_signer(None)
    return durations, cpu_s / (ticks + 10)


def process_cpu_s(pid: int) -> float:
    """User plus system CPU seconds of a live process, all its threads (/proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def median_p99_ms(samples: list[float]) -> tuple[str, str]:
    ms = np.array(samples) * 1000
    return f"{statistics.median(ms):.3f}", f"{np.percentile(ms, 99):.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=200)
    parser.add_argument("--pings", type=int, default=500)
    add_out_argument(parser)
    args = parser.parse_args()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    endpoint = free_tcp_endpoint()
    with open_session(router_config(endpoint)) as session:
        latency = record.table(f"One-way latency of a round-2 message, half the round trip via the router, "
                               f"{args.pings} pings", ["median ms", "p99 ms"])
        latency.row(*median_p99_ms(one_way_latency(endpoint, session, args.pings)))
        rounds = record.table(f"Three rounds of one tick, every agent hears every other, {args.ticks} ticks",
                              ["agents", "agent processes", "median ms", "p99 ms", "agents' CPU per tick (ms)"])
        for receiver, what in (("inbox", "the agents' inbox"), ("headers", "the floor: headers only"),
                               ("admitted", "admitted, unsigned"), ("signed", "admitted, signed and verified")):
            for n in (4, 16):
                durations, cpu_s = three_rounds(endpoint, session, n, args.ticks, receiver)
                rounds.row(what, n, *median_p99_ms(durations), f"{cpu_s * 1000:.1f}")
        rounds.note("Target: 16 agents under 5 ms median.")
    record.finish()

if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "agent":
        agent(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5])
    elif len(sys.argv) > 1 and sys.argv[1] == "pong":
        pong(sys.argv[2])
    else:
        main()
