"""A benchmark's figures as a run folder, so that ``phmarl report`` makes its results page as it does a study's.

A benchmark script prints its tables as it measures them (a row at a time, so that a long one shows progress) and,
given ``--out DIR``, also writes them there:

- ``benchmark.json``: the script, what it measures (its docstring's first paragraph), and every table with its
  title, column names, formatted cells and notes;
- ``provenance.json``: the exact command, the project's commit, the machine, the date and the wall time
  (configuration/provenance.py).

Usage in a script::

    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table("World steps per second", ["backend", "robots", "steps/s"])
    table.row("kinematic", 4, f"{rate:.0f}")
    record.finish()
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path

from configuration.machine import describe_machine
from configuration.provenance import PROJECT_ROOT, ProvenanceClock

BENCHMARK_FILE = "benchmark.json"


def add_out_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--out DIR`` every benchmark takes: the run folder its figures are written to (none: print only)."""
    parser.add_argument("--out", type=Path, default=None,
                        help="run folder for benchmark.json and provenance.json, for `phmarl report` (default: print only)")


@dataclass
class BenchmarkTable:
    """One table of a benchmark: printed row by row, kept for the run folder."""

    title: str
    columns: list[str]
    rows: list[list[str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    stream: object = None

    def __post_init__(self) -> None:
        self._widths = [max(len(c), 8) for c in self.columns]
        print(f"\n{self.title}", file=self.stream)
        print("  ".join(c.rjust(w) for c, w in zip(self.columns, self._widths)), file=self.stream, flush=True)

    def row(self, *cells) -> None:
        if len(cells) != len(self.columns):
            raise ValueError(f"{self.title}: a row of {len(cells)} cells for {len(self.columns)} columns")
        text = [str(c) for c in cells]
        self.rows.append(text)
        print("  ".join(c.rjust(w) for c, w in zip(text, self._widths)), file=self.stream, flush=True)

    def note(self, text: str) -> None:
        """A line printed under the table and kept beside it on the page (a target, a caveat)."""
        self.notes.append(text)
        print(f"  {text}", file=self.stream, flush=True)


class BenchmarkRecord:
    """A benchmark run's tables, printed as measured and written to ``out`` (when given) by :meth:`finish`."""

    def __init__(self, script: str, description: str, out: Path | None, command: str, stream=None):
        self.script, self.description, self.out = script, description, out
        self.stream = stream if stream is not None else sys.stdout
        self.tables: list[BenchmarkTable] = []
        self.clock = ProvenanceClock(command)
        print(f"machine: {describe_machine()}", file=self.stream, flush=True)

    @classmethod
    def from_arguments(cls, script_file: str, docstring: str, out: Path | None,
                       argv: list[str] | None = None) -> "BenchmarkRecord":
        """The record of the running script, its command as typed (python, the script's path, its arguments:
        ``argv``, or the process's own)."""
        script = Path(script_file).resolve()
        try:
            shown = script.relative_to(PROJECT_ROOT)
        except ValueError:
            shown = script
        command = shlex.join(["python", str(shown), *(sys.argv[1:] if argv is None else argv)])
        return cls(str(shown), first_paragraph(docstring), out, command)

    def table(self, title: str, columns: list[str]) -> BenchmarkTable:
        table = BenchmarkTable(title, list(columns), stream=self.stream)
        self.tables.append(table)
        return table

    def finish(self) -> Path | None:
        """Writes benchmark.json and provenance.json into ``out``; returns the folder (None when printing only)."""
        if self.out is None:
            return None
        if not any(table.rows for table in self.tables):
            raise ValueError(f"{self.script}: no figures to write")
        out = Path(self.out)
        out.mkdir(parents=True, exist_ok=True)
        record = {"script": self.script, "description": self.description,
                  "tables": [{"title": t.title, "columns": t.columns, "rows": t.rows, "notes": t.notes}
                             for t in self.tables]}
        (out / BENCHMARK_FILE).write_text(json.dumps(record, indent=2) + "\n")
        self.clock.write(out)
        print(f"wrote {out / BENCHMARK_FILE}", file=self.stream, flush=True)
        return out


def first_paragraph(docstring: str | None) -> str:
    """The text up to the docstring's first blank line, joined into one line."""
    lines = []
    for line in (docstring or "").strip().splitlines():
        if not line.strip():
            break
        lines.append(line.strip())
    return " ".join(lines)


def read_benchmark(folder: Path) -> dict | None:
    path = Path(folder) / BENCHMARK_FILE
    return json.loads(path.read_text()) if path.is_file() else None
