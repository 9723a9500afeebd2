"""Thread counts for the project's child processes."""

from __future__ import annotations

ONE_BLAS_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""Environment for a child process whose numpy work is small (an agent, the world, a package's main.py): one BLAS
thread. With more BLAS threads than free cores, OpenBLAS's waiting worker and the main thread starve each other:
beside two busy loops on this 2-core machine a package rehearsal's main.py got 1% of a core, both threads runnable
(docs/bus.md, "A busy machine")."""
