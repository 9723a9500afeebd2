"""A TCP relay that delays what it forwards, and stalls it as a lost segment would: the tests' own netem.

    python -m tests.delay_relay --listen 10.1.0.1:7448 --upstream 10.1.0.1:7447 --delay-ms 20 --loss 0.02

This machine's kernel has no ``netem`` qdisc, so a link's delay and loss are made here, above TCP:
every chunk read from one side is written to the other ``delay_ms`` later (each direction, so a
round trip gains twice that). A TCP stream cannot lose bytes; what a lost segment does to the
application above TCP is to hold the stream until the retransmission arrives. So with probability
``loss`` a chunk is held ``retransmit_ms`` longer (Linux's minimum retransmission timeout is 200
ms), and what follows waits behind it: order is kept, as TCP keeps it. The relay prints one JSON
line when it is ready, and on SIGTERM one with its counts. A client that comes while the upstream
refuses (a member reconnecting after the router has gone) is closed and counted, never a crash.
"""

from __future__ import annotations

import argparse
import json
import random
import signal
import socket
import sys
import threading
import time
from collections import deque

CHUNK_BYTES = 65536


class DelayingPump:
    """One direction of one connection: reads, holds each chunk until its release time, writes."""

    def __init__(self, source: socket.socket, sink: socket.socket, delay_s: float, loss: float, retransmit_s: float,
                 rng: random.Random, counts: dict):
        self.source, self.sink = source, sink
        self.delay_s, self.loss, self.retransmit_s, self.rng, self.counts = delay_s, loss, retransmit_s, rng, counts
        self.queue: deque[tuple[float, bytes]] = deque()
        self.ready = threading.Condition()
        self.closed = False
        self.last_release = 0.0

    def read(self) -> None:
        try:
            while True:
                data = self.source.recv(CHUNK_BYTES)
                if not data:
                    break
                release = time.monotonic() + self.delay_s
                if self.rng.random() < self.loss:
                    release += self.retransmit_s
                    self.counts["stalled"] += 1
                release = max(release, self.last_release)  # a stream keeps its order
                self.last_release = release
                with self.ready:
                    self.queue.append((release, data))
                    self.counts["chunks"] += 1
                    self.ready.notify()
        except OSError:
            pass
        with self.ready:
            self.closed = True
            self.ready.notify()

    def write(self) -> None:
        try:
            while True:
                with self.ready:
                    while not self.queue and not self.closed:
                        self.ready.wait()
                    if not self.queue:
                        break
                    release, data = self.queue.popleft()
                time.sleep(max(0.0, release - time.monotonic()))
                self.sink.sendall(data)
        except OSError:
            pass
        for end in (self.sink, self.source):
            try:
                end.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass


def serve(listen: tuple[str, int], upstream: tuple[str, int], delay_s: float, loss: float, retransmit_s: float,
          seed: int) -> None:
    rng = random.Random(seed)
    counts = {"connections": 0, "refused": 0, "chunks": 0, "stalled": 0}
    server = socket.create_server(listen, reuse_port=False)
    stop = threading.Event()

    def finish(*_):
        print(json.dumps({"stopped": True, **counts}), flush=True)
        stop.set()
        server.close()
    signal.signal(signal.SIGTERM, finish)
    print(json.dumps({"ready": True, "listen": f"{listen[0]}:{listen[1]}"}), flush=True)
    while not stop.is_set():
        try:
            client, _ = server.accept()
        except OSError:
            break
        try:
            upstream_socket = socket.create_connection(upstream)
        except OSError:  # the router is gone (a member reconnecting after the run): refuse this one, serve on
            counts["refused"] += 1
            client.close()
            continue
        for end in (client, upstream_socket):
            end.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        counts["connections"] += 1
        for source, sink in ((client, upstream_socket), (upstream_socket, client)):
            pump = DelayingPump(source, sink, delay_s, loss, retransmit_s, rng, counts)
            threading.Thread(target=pump.read, daemon=True).start()
            threading.Thread(target=pump.write, daemon=True).start()


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--listen", type=_address, required=True)
    parser.add_argument("--upstream", type=_address, required=True)
    parser.add_argument("--delay-ms", type=float, default=20.0, help="added to each direction")
    parser.add_argument("--loss", type=float, default=0.0, help="probability a chunk is held as a lost segment")
    parser.add_argument("--retransmit-ms", type=float, default=200.0, help="how long a lost segment holds the stream")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    serve(args.listen, args.upstream, args.delay_ms / 1e3, args.loss, args.retransmit_ms / 1e3, args.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
