"""Install size and time by role: the core install on Python 3.10 to 3.13 against ``[all]`` on 3.11.

    python -m benchmarks.install_size            # every Python found (pyenv, python3.X on the PATH)
    python -m benchmarks.install_size --only core-3.12 all-3.11
    python -m benchmarks.install_size --out RUN_DIR  # and its folder for `phmarl report`

Each target is a fresh venv in a temporary folder and one ``pip install <checkout>[extra]`` from the registries
pip is configured with (no pip cache, so each install fetches what it needs as a new machine would); the figure is
that command's wall time and the venv's size on disk afterwards (``du``). Where a Python is missing its rows say so.
Run it on an idle machine: pip's build and unpacking share the cores with anything else.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from robotarium_bridge.server_env import find_python  # noqa: E402

TARGETS = {"core-3.10": ("3.10", ""), "core-3.11": ("3.11", ""), "core-3.12": ("3.12", ""),
           "core-3.13": ("3.13", ""), "all-3.11": ("3.11", "[all]")}


def folder_mb(folder: Path) -> float:
    done = subprocess.run(["du", "-sk", str(folder)], capture_output=True, text=True, check=True)
    return int(done.stdout.split()[0]) / 1024


def measure(version: str, extra: str, work: Path) -> dict:
    python = find_python(version)
    if python is None:
        return {"missing": f"no Python {version} here"}
    venv = work / f"venv-{version}{extra.strip('[]')}"
    subprocess.run([str(python), "-m", "venv", str(venv)], check=True, capture_output=True)
    empty_mb = folder_mb(venv)
    started = time.perf_counter()
    done = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "--no-cache-dir",
                           "--disable-pip-version-check", f"{REPO}{extra}"], capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if done.returncode != 0:
        return {"missing": f"pip failed: {done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ''}"}
    size = folder_mb(venv)
    shutil.rmtree(venv, ignore_errors=True)
    return {"python": str(python), "seconds": seconds, "mb": size, "empty_mb": empty_mb}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(TARGETS), default=sorted(TARGETS))
    add_out_argument(parser)
    args = parser.parse_args(argv)
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out, argv)
    table = record.table("One pip install of the checkout into a fresh venv, no pip cache",
                         ["install", "Python", "size (MB)", "of it the empty venv (MB)", "pip install (s)",
                          "smaller than all-3.11"])
    rows = {}
    with tempfile.TemporaryDirectory(prefix="install-size-") as work:
        for name in sorted(args.only, key=lambda name: name != "all-3.11"):  # the reference first
            version, extra = TARGETS[name]
            rows[name] = row = measure(version, extra, Path(work))
            if "missing" in row:
                table.note(f"{name}: {row['missing']}")
                continue
            full = rows.get("all-3.11", {})
            smaller = f"{full['mb'] / row['mb']:.1f}x" if name.startswith("core") and "mb" in full else "-"
            table.row(name.split("-")[0], name.split("-")[1], f"{row['mb']:.0f}", f"{row['empty_mb']:.0f}",
                      f"{row['seconds']:.0f}", smaller)
    record.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
