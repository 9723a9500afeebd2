"""A request to stop that a signal handler sets: a plain attribute, never a lock."""

from __future__ import annotations


class StopFlag:
    """Set from a SIGTERM/SIGINT handler, polled with ``is_set()`` by code that waits in steps.

    Not a ``threading.Event``: its ``set()`` takes its condition's lock, and a second signal that arrives while the
    first handler is inside ``set()`` runs the handler again on the same thread, which then waits for that lock forever.
    A world whose launcher was killed hung so, five handlers deep, with every other member of its run gone.
    """

    __slots__ = ("_requested",)

    def __init__(self) -> None:
        self._requested = False

    def set(self) -> None:
        self._requested = True

    def is_set(self) -> bool:
        return self._requested
