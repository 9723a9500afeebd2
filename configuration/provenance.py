"""Where a study's figures come from: the command, the project's commit, the machine, the date and the wall time.

Written beside a study's results (``provenance.json``) as the study finishes, so that ``phmarl report`` can say on
the results page how to make the figures again and where they were made.
"""

from __future__ import annotations

import json
import subprocess
import time
from datetime import datetime, timezone
from pathlib import Path

from configuration.machine import describe_machine

PROVENANCE_FILE = "provenance.json"
PROJECT_ROOT = Path(__file__).resolve().parents[1]


def project_commit(root: Path = PROJECT_ROOT) -> str:
    """The checkout's commit, with "+ local changes" when its files differ from it: a tracked file changed, or a file
    that git does not ignore and that is not committed (a new study file, say); "unknown" outside git."""
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        changed = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=normal"],
                                 capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return f"{commit} + local changes" if changed else commit


class ProvenanceClock:
    """Started when a study starts, with the commit it runs; ``write`` records it when the study finishes, with the
    commit the checkout has then (``commit_at_finish``) where that is another (the checkout changed while it ran)."""

    def __init__(self, command: str):
        self.command = command
        self.commit = project_commit()
        self.started_utc = datetime.now(timezone.utc)
        self._started = time.perf_counter()

    def elapsed_s(self) -> float:
        return time.perf_counter() - self._started

    def write(self, folder: Path, **extra) -> dict:
        at_finish = project_commit()
        record = {"command": self.command, "commit": self.commit,
                  **({} if at_finish == self.commit else {"commit_at_finish": at_finish}), "machine": describe_machine(),
                  "started_utc": self.started_utc.isoformat(timespec="seconds"),
                  "finished_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                  "wall_s": round(self.elapsed_s(), 1), **extra}
        (Path(folder) / PROVENANCE_FILE).write_text(json.dumps(record, indent=2) + "\n")
        return record


def read_provenance(folder: Path) -> dict | None:
    path = Path(folder) / PROVENANCE_FILE
    return json.loads(path.read_text()) if path.is_file() else None
