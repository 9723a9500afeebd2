"""Who is alive: robots hold Zenoh liveliness tokens ``phmarl/<run>/alive/robot/<i>`` (bus/keys.py).

A robot is alive while its token exists; one whose token disappears after it was seen has failed,
for good (a restarted process does not rejoin the run). Tokens of a killed process vanish within
milliseconds (REFERENCE.md section 5).
"""

from __future__ import annotations

import threading

import numpy as np
import zenoh

from bus.keys import RunKeys


class LivenessWatch:
    """Tracks which robots hold their liveliness token; a robot whose token vanishes is failed for good."""

    def __init__(self, session: zenoh.Session, keys: RunKeys, n_robots: int):
        self.n_robots = n_robots
        self.present = np.zeros(n_robots, dtype=bool)
        self.failed = np.zeros(n_robots, dtype=bool)
        self._lock = threading.Lock()
        self._subscriber = session.liveliness().declare_subscriber(keys.all_liveliness("robot"), self._on_sample,
                                                                   history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            robot = int(str(sample.key_expr).rsplit("/", 1)[1])
        except ValueError:
            return
        if not 0 <= robot < self.n_robots:
            return
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.present[robot] = True
            else:
                if self.present[robot]:
                    self.failed[robot] = True
                self.present[robot] = False

    def fail(self, robots) -> None:
        """Fail ``robots`` for good, whatever their tokens say (a robot the world no longer hears from)."""
        with self._lock:
            self.failed[np.asarray(robots, dtype=int)] = True

    def failed_now(self) -> np.ndarray:
        """(n,) robots seen alive and then gone (a robot not seen yet is not failed)."""
        with self._lock:
            return self.failed.copy()

    def alive(self) -> np.ndarray:
        with self._lock:
            return self.present & ~self.failed

    def close(self) -> None:
        self._subscriber.undeclare()


class WorldPresence:
    """Whether the run's world has come (its liveliness token seen) and gone again (the token undeclared or its
    process dead): how a process that did not start the world knows the run is over."""

    def __init__(self, session: zenoh.Session, keys: RunKeys):
        self.seen = self.gone = False
        self._subscriber = session.liveliness().declare_subscriber(keys.all_liveliness("world"), self._on_sample,
                                                                   history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self.seen = True
        elif self.seen:
            self.gone = True

    def close(self) -> None:
        self._subscriber.undeclare()
