"""A separate process for the bus tests: ``python -m tests.bus_peer COMMAND ...``.

- ``publish ENDPOINT RUN [WAIT_S]``: connects as a client, waits (up to WAIT_S) until someone subscribes, then publishes
  one message of every type on its key, a garbage sample and a message of another run on robot keys;
- ``decide PROFILE SEED ORDER``: prints the impairment decisions of a fixed grid of links as JSON,
  visiting the grid forwards or backwards (ORDER), to show that the order does not matter.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from bus import codec
from bus.impairment import ImpairmentLayer, load_profile
from bus.keys import RunKeys
from bus.session import client_config, declare_publisher, open_session


def sample_messages(run: str) -> list[tuple[str, codec.Message]]:
    keys, rid = RunKeys(run), codec.run_id(run)
    return [
        (keys.world_tick, codec.WorldTick(rid, 7, 0.231, np.array([[0.1, -0.2, 0.3], [1.0, 0.5, -3.0]]),
                                          np.array([[0.1, 0.0], [0.05, 1.5]]), np.array([[1.0, 0.5], [-1.0, 0.2]]),
                                          np.array([True, False]))),
        (keys.command(1), codec.Command(rid, 7, 1, 0.12, -0.8)),
        (keys.robot_round(0, 1), codec.RoundMessage(rid, 7, 1, 0, {codec.EVERYONE: np.arange(6.0)})),
        (keys.robot_round(0, 2), codec.RoundMessage(rid, 7, 2, 0, {1: np.linspace(0, 1, 24), 3: -np.ones(24)})),
        (keys.robot_round(0, 3), codec.RoundMessage(rid, 7, 3, 0, {codec.EVERYONE: np.array([0.5, -0.5, 1e-9, 2.0])})),
        (keys.robot_links(1), codec.LinkReport(rid, 7, np.array([(0, 1, 2, 3, 4, 3), (0, 1, 1, 0, 0, 0)],
                                                                dtype=codec.LINK_DECISION))),
        (keys.world_report, codec.Report(rid, 7, codec.WORLD_SENDER, {"boundary_violations": 0, "too_close": [[0, 1]]})),
    ]


def publish(endpoint: str, run: str, wait_s: float = 10.0) -> None:
    keys = RunKeys(run)
    with open_session(client_config(endpoint)) as session:
        garbage = declare_publisher(session, keys.robot_round(2, 1))
        deadline = time.monotonic() + wait_s
        while not garbage.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)
        garbage.put(b"\x00\x01 not a message")
        foreign = codec.RoundMessage(codec.run_id("another-run"), 7, 1, 2, {codec.EVERYONE: np.zeros(6)})
        garbage.put(codec.encode(foreign))
        for key, message in sample_messages(run):
            publisher = declare_publisher(session, key)
            publisher.put(codec.encode(message))
            publisher.undeclare()
        garbage.undeclare()
        time.sleep(0.2)


def decide(profile: str, seed: int, order: str) -> None:
    layer = ImpairmentLayer(load_profile(profile), seed, r_comm_m=0.75)
    grid = [(t, r, s, q) for t in range(60) for r in (1, 2, 3) for s in range(4) for q in range(4) if s != q]
    if order == "backwards":
        grid = grid[::-1]
    decisions = {f"{t},{r},{s},{q}": (d.fate, d.delay_ticks, d.noise_std)
                 for (t, r, s, q) in grid for d in [layer.decide(t, r, s, q, distance_m=0.1 * (1 + s + q))]}
    print(json.dumps(decisions, sort_keys=True))


if __name__ == "__main__":
    command, *arguments = sys.argv[1:]
    if command == "publish":
        publish(arguments[0], arguments[1], *(float(a) for a in arguments[2:3]))
    elif command == "decide":
        decide(arguments[0], int(arguments[1]), arguments[2])
    else:
        raise SystemExit(f"unknown command {command}")
