"""An intruder on a live run's bus, for the hostile-bus tests: an outsider, or an insider with a member's credentials.

The run's router endpoint and a member's credentials are in its process's environment, which a process of the
same user can read (/proc/<pid>/environ): what an attacker who has taken over one robot's computer has.
"""

from __future__ import annotations

import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

from bus.access import PASSWORD_VARIABLE, USER_VARIABLE
from bus.keys import RunKeys
from bus.session import ENDPOINT_VARIABLE, client_config, open_session


def find_agent(run: str, robot: int, timeout_s: float = 60.0, stop: threading.Event | None = None) -> tuple[str, tuple[str, str]] | None:
    """(the run's router endpoint, robot ``robot``'s credentials), once its agent process runs."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not (stop and stop.is_set()):
        listing = subprocess.run(["pgrep", "-af", f"agents.agent --run {run} "], capture_output=True, text=True).stdout
        for line in listing.splitlines():
            pid, *parts = line.split()
            if "--robot" in parts and parts[parts.index("--robot") + 1] == str(robot):
                try:
                    variables = dict(item.split("=", 1) for item in
                                     Path(f"/proc/{pid}/environ").read_bytes().decode().split("\0") if "=" in item)
                except OSError:
                    continue
                return variables[ENDPOINT_VARIABLE], (variables[USER_VARIABLE], variables[PASSWORD_VARIABLE])
        time.sleep(0.05)
    return None


class Intruder:
    """Runs ``attack(session, stop)`` in a thread, connected as robot ``robot``'s member (or with ``credentials``)."""

    def __init__(self, run: str, attack: Callable, robot: int = 1, credentials: tuple[str, str] | None = None):
        self.run, self.attack, self.robot, self.credentials = run, attack, robot, credentials
        self.stop, self.started = threading.Event(), threading.Event()
        self.error: BaseException | None = None
        self.result = None
        self.thread = threading.Thread(target=self._main, daemon=True)

    def _main(self) -> None:
        try:
            found = find_agent(self.run, self.robot, stop=self.stop)
            if found is None:
                return
            endpoint, member = found
            with open_session(client_config(endpoint, self.credentials or member)) as session:
                self.started.set()
                self.result = self.attack(session, self.stop)
        except BaseException as error:  # noqa: BLE001 - reported by the test
            self.error = error

    def __enter__(self) -> Intruder:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(10)


class WorldClock:
    """The run's world ticks as a member hears them, so that an attack is paced by the run, not by the wall clock: a
    flood repeated every k ticks weighs as much per tick on a busy machine as on an idle one, where one repeated
    every k seconds buries a slowed run under ever more messages per tick."""

    def __init__(self, session, run: str):
        self.heard = 0
        self._changed = threading.Condition()
        self._subscriber = session.declare_subscriber(RunKeys(run).world_tick, self._tick)

    def _tick(self, _sample) -> None:
        with self._changed:
            self.heard += 1
            self._changed.notify_all()

    def wait(self, ticks: int, stop: threading.Event) -> bool:
        """Block until ``ticks`` more world ticks were heard (True) or ``stop`` is set (False)."""
        with self._changed:
            until = self.heard + ticks
            while self.heard < until:
                if stop.is_set():
                    return False
                self._changed.wait(0.05)
        return not stop.is_set()

    def close(self) -> None:
        self._subscriber.undeclare()
