"""Child processes that never outlive the process that started them."""

from __future__ import annotations

import signal

PR_SET_PDEATHSIG = 1


def terminate_with_parent() -> None:
    """In a child (before exec, or as a process pool's initializer): SIGTERM when the parent dies, however it dies
    (Linux's parent-death signal), so that no world, recorder, agent or pool worker outlives it. What a child does
    on SIGTERM is its own: the recorder finishes its file, a training saves its state."""
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
