"""Results over the bus: what each member leaves for the run's owner, and the round trips it measured.

A run whose members sit on several hosts has no shared folder. At the end each member puts its
result on ``phmarl-results/<run>/<member>`` (bus/keys.py): the world its poses and report (the
``.npz`` bytes of ``python -m world --result``), each agent its summary (JSON), the recorder its
closing counts (JSON); it then asks the owner (a ping, below) until the reply lists it. The run's owner, the process that holds the router (the launcher, or
``phmarl host --role router``), collects them (:class:`ResultCollector`) and writes the run folder as
for a run on one host. Only members may put there, each on its own key (bus/access.py).

**Network delay.** The owner answers queries on ``phmarl/<run>/ping``. Before its first round each
agent asks it PING_COUNT times (:func:`measure_round_trips`); half the median round trip is its
measured one-way delay to the router, which the run's metrics report beside the impairment layer's
(``metrics.json`` ``network``). No clock is shared: a round trip is timed on the agent's own clock.
"""

from __future__ import annotations

import json
import statistics
import threading
import time

import zenoh

from bus.keys import RunKeys

PING_COUNT = 20
PING_TIMEOUT_S = 2.0
RESULT_TIMEOUT_S = 30.0


def publish_result(session: zenoh.Session, run: str, member: str, payload: bytes,
                   timeout_s: float = RESULT_TIMEOUT_S) -> bool:
    """Put ``member``'s result for the owner and wait until the owner says it holds it (a put has no
    acknowledgement, and one still in flight when the process exits is lost). Returns whether it was
    acknowledged; False also when no owner answers (a run without one)."""
    keys = RunKeys(run)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        session.put(keys.result(member), payload, congestion_control=zenoh.CongestionControl.BLOCK)
        replies = [reply.ok for reply in session.get(keys.ping, timeout=PING_TIMEOUT_S) if reply.ok is not None]
        if not replies:
            return False
        if member in json.loads(replies[0].payload.to_bytes() or b"[]"):
            return True
        time.sleep(0.1)
    return False


class ResultCollector:
    """The owner's side: every member's result as it arrives (the last one of each member kept)."""

    def __init__(self, session: zenoh.Session, run: str):
        self.keys = RunKeys(run)
        self._results: dict[str, bytes] = {}
        self._arrived = threading.Condition()
        self._subscriber = session.declare_subscriber(self.keys.all_results, self._on_sample)
        self._queryable = session.declare_queryable(self.keys.ping, self._on_query)

    def _on_query(self, query: zenoh.Query) -> None:
        """A ping: the reply lists the members whose results are here (a member's acknowledgement)."""
        with self._arrived:
            held = sorted(self._results)
        query.reply(self.keys.ping, json.dumps(held).encode())

    def _on_sample(self, sample: zenoh.Sample) -> None:
        member = str(sample.key_expr).rsplit("/", 1)[1]
        with self._arrived:
            self._results[member] = bytes(sample.payload.to_bytes())
            self._arrived.notify_all()

    def get(self, member: str) -> bytes | None:
        with self._arrived:
            return self._results.get(member)

    def wait_for(self, members: list[str], timeout_s: float) -> list[str]:
        """Wait until every one of ``members`` has left its result, or ``timeout_s``; returns those missing."""
        deadline = time.monotonic() + timeout_s
        with self._arrived:
            while True:
                missing = [m for m in members if m not in self._results]
                remaining = deadline - time.monotonic()
                if not missing or remaining <= 0:
                    return missing
                self._arrived.wait(remaining)

    def close(self) -> None:
        self._subscriber.undeclare()
        self._queryable.undeclare()


def measure_round_trips(session: zenoh.Session, run: str, count: int = PING_COUNT) -> dict | None:
    """Round trips (ms) of ``count`` queries to the run's router; None when nothing answers there."""
    key = RunKeys(run).ping
    round_trips_ms = []
    for _ in range(count):
        start = time.monotonic()
        replies = list(session.get(key, timeout=PING_TIMEOUT_S))
        if not any(reply.ok is not None for reply in replies):
            break  # no owner answers (a run without one, or it is gone): do not wait out every query
        round_trips_ms.append((time.monotonic() - start) * 1e3)
    if not round_trips_ms:
        return None
    median = statistics.median(round_trips_ms)
    return {"pings": len(round_trips_ms), "round_trip_ms_median": median, "round_trip_ms_min": min(round_trips_ms),
            "round_trip_ms_max": max(round_trips_ms), "one_way_ms": median / 2}
