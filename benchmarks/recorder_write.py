"""How fast the recorder writes a run, with and without chunk compression, against the run's own time.

Reads the raw bus samples of a run's ``run.mcap`` (default: the newest under runs/cosim, from
``make demo``) and writes them again through ``bus.recorder.McapRecording`` (raw, decoded and scene
channels) with zstd, lz4 and no compression. Prints, with the machine it ran on: samples, write time,
samples per second, file size, and the write time as a fraction of the run's simulated duration.
The recorder keeps up when that fraction is well under 1.

Usage: python benchmarks/recorder_write.py [RUN_MCAP] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mcap.writer import CompressionType  # noqa: E402

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from bus.recorder import McapRecording  # noqa: E402
from bus.recording import read_recording  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path, nargs="?", default=None)
    add_out_argument(parser)
    args = parser.parse_args()
    path = args.recording or max(Path("runs/cosim").glob("*/run.mcap"), key=lambda p: p.stat().st_mtime)
    run = json.loads((path.parent / "experiment.json").read_text())["run"]
    recording = read_recording(path)
    ticks = recording.ticks()
    duration_s = float(ticks["time_s"][-1] - ticks["time_s"][0])
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table(f"{path} written again: {len(recording.samples)} samples, {duration_s:.1f} s of robot time",
                         ["compression", "write s", "samples/s", "MB", "of run time"])
    for compression in (CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE):
        with tempfile.TemporaryDirectory() as work:
            out = Path(work) / "rewritten.mcap"
            started = time.perf_counter()
            writer = McapRecording(out, run, 0.033, compression=compression)
            for log_time, key, payload in recording.samples:
                writer.write(key, payload, log_time)
            writer.close()
            seconds = time.perf_counter() - started
            size_mb = out.stat().st_size / 1e6
        table.row(compression.name.lower(), f"{seconds:.2f}", f"{len(recording.samples) / seconds:.0f}", f"{size_mb:.2f}",
                  f"{seconds / duration_s:.1%}")
    record.finish()


if __name__ == "__main__":
    main()
