"""Progress of long work, and the diagnostics' logging, as every ``phmarl`` command shows them.

``Progress`` is a tqdm bar (rate and time left) on a terminal. Elsewhere (a log file, CI) it writes a
plain line every ``interval_s`` seconds, and one at the end, with the same figures. ``-q`` silences it.
Diagnostics go through :mod:`logging` under the ``phmarl`` logger: INFO by default, DEBUG with ``-v``,
WARNING with ``-q``.

A stream whose reader has gone (a closed pipe: ``phmarl train ... | tee log`` with tee killed, a study's process killed
with its workers' output) ends the progress, not the work: the first broken write points the stream's file at
/dev/null, so that this and every later write, the interpreter's last flush included, succeeds and is lost. The work
goes on and saves what it saves (a training its state, its checkpoints and its logs).
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Callable
from typing import TextIO

from tqdm import tqdm

LOGGER_NAME = "phmarl"
_quiet = {"on": False}


def configure_logging(verbose: int = 0, quiet: bool = False) -> None:
    """Levels for the ``phmarl`` loggers (see the module docstring), written to stderr."""
    level = logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO
    logger = logging.getLogger(LOGGER_NAME)
    logger.setLevel(level)
    if not logger.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        logger.addHandler(handler)
        logger.propagate = False
    _quiet["on"] = quiet


def logger(name: str) -> logging.Logger:
    """The logger of a module: ``phmarl.<name>``."""
    return logging.getLogger(f"{LOGGER_NAME}.{name}")


def _clock(seconds: float) -> str:
    seconds = max(0, int(seconds))
    return f"{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}" if seconds >= 3600 else f"{seconds // 60:02d}:{seconds % 60:02d}"


def discard_broken_stream(stream: TextIO) -> None:
    """Point ``stream``'s file descriptor at /dev/null (its reader has gone) and drop what it still buffers, so that no
    later write or flush raises; a stream without a descriptor is left as it is."""
    try:
        descriptor = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, descriptor)
    finally:
        os.close(null)
    try:
        stream.flush()  # the buffered rest now goes to /dev/null
    except (OSError, ValueError):
        pass


class Progress:
    """``with Progress(total, "cosim", "tick") as bar: bar.update_to(n, "success 0.75")``."""

    def __init__(self, total: int, description: str, unit: str, stream: TextIO = sys.stderr, interval_s: float = 5.0,
                 initial: int = 0):
        self.total, self.description, self.unit, self.stream = total, description, unit, stream
        self.interval_s, self.n, self.note = interval_s, initial, ""
        self.printed: tuple[int, str] | None = None
        self.started = self.last_line = time.monotonic()
        self.initial = initial
        self.silent = _quiet["on"]
        self.bar = None
        if not self.silent and getattr(stream, "isatty", lambda: False)():
            self.bar = tqdm(total=total, desc=description, unit=unit, file=stream, initial=initial, dynamic_ncols=True,
                            mininterval=0.5)

    def _guarded(self, write: Callable[[], None]) -> None:
        """``write()``; on a broken pipe, the stream goes to /dev/null and this bar falls silent (module docstring)."""
        try:
            write()
        except BrokenPipeError:
            self.silent, self.bar = True, None
            discard_broken_stream(self.stream)

    def update_to(self, n: int, note: str = "") -> None:
        """The work done so far is ``n`` of ``total``; ``note`` follows the figures."""
        bar = self.bar
        if bar is not None:
            def advance() -> None:
                bar.update(max(0, n - bar.n))
                if note != self.note:
                    bar.set_postfix_str(note, refresh=False)
            self._guarded(advance)
        self.n, self.note = n, note
        if self.bar is None and not self.silent and time.monotonic() - self.last_line >= self.interval_s:
            self._guarded(self._line)

    def update(self, done: int = 1, note: str = "") -> None:
        self.update_to(self.n + done, note)

    def _line(self) -> None:
        elapsed = time.monotonic() - self.started
        rate = (self.n - self.initial) / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.n) / rate if rate > 0 else float("nan")
        eta = _clock(left) if left == left else "?"
        note = f" | {self.note}" if self.note else ""
        print(f"{self.description}: {self.n}/{self.total} {self.unit} ({100 * self.n / max(self.total, 1):.0f}%, "
              f"{rate:.1f} {self.unit}/s, {_clock(elapsed)} elapsed, {eta} left){note}", file=self.stream, flush=True)
        self.last_line, self.printed = time.monotonic(), (self.n, self.note)

    def write(self, line: str) -> None:
        """A line of its own, above the bar (a result, a warning)."""
        bar = self.bar
        if bar is not None:
            self._guarded(lambda: bar.write(line, file=self.stream))
        elif not self.silent:
            self._guarded(lambda: print(line, file=self.stream, flush=True))

    def close(self) -> None:
        bar = self.bar
        if bar is not None:
            self._guarded(bar.close)
        elif not self.silent and self.printed != (self.n, self.note):
            self._guarded(self._line)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
