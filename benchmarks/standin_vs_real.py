"""The stand-in against the real Robotarium V2 simulator, on the same packages (a check, by hand: never in CI).

Needs the real simulator's ``rps`` folder, from its public repository
(github.com/robotarium/robotarium_python_simulator, V2.0.0), given as ``--real-rps DIR`` (the folder that
holds ``rps/``). Exports packages of the shipped policy (paper profile), runs each unmodified ``main.py``
in the server-like venv once with the real ``rps`` (its figure off, its global random generators seeded)
and once with the stand-in, and prints per package: initialization iterations, too-close pairs, boundary
errors, actuator overruns and the success rate, for both.

Usage: python benchmarks/standin_vs_real.py --real-rps DIR [--robots 4 8] [--seeds 3] [--out RUN_DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from robotarium_bridge.export import export_package  # noqa: E402
from robotarium_bridge.rehearse import rehearse_package  # noqa: E402
from robotarium_bridge.server_env import server_environment  # noqa: E402

REAL_RUNNER = """
import json, random, runpy, sys
import numpy as np
seed, out = int(sys.argv[1]), sys.argv[2]
random.seed(seed); np.random.seed(seed)
import rps.robotarium as real
made = {}
constructor, closing = real.Robotarium.__init__, real.Robotarium.debug
def init(self, **keywords):
    keywords["show_figure"] = False
    constructor(self, **keywords)
    made["initialization_iterations"] = self._iteration
def debug(self):
    made.update(errors=dict(self._errors), total_iterations=self._iteration)
    closing(self)
real.Robotarium.__init__, real.Robotarium.debug = init, debug
runpy.run_path("main.py", run_name="__main__")
json.dump(made, open(out, "w"))
"""


def run_real(package: Path, real_rps: Path, python: Path, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as work:
        runner, out = Path(work) / "runner.py", Path(work) / "real.json"
        runner.write_text(REAL_RUNNER)
        subprocess.run([str(python), str(runner), str(seed), str(out)], cwd=package, check=True, capture_output=True,
                       env={**os.environ, "PYTHONPATH": str(real_rps), "MPLBACKEND": "Agg"}, timeout=3600)
        report = json.loads(out.read_text())
    report["success_rate"] = json.loads((package / "metrics.json").read_text())["success_rate"]
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--real-rps", type=Path, required=True, help="the folder holding the real simulator's rps/")
    parser.add_argument("--robots", type=int, nargs="*", default=[4, 8])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--checkpoint", type=Path, default=Path("checkpoints/robotarium_learned_heard_pairs"))
    add_out_argument(parser)
    args = parser.parse_args()
    environment = server_environment()
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out)
    table = record.table(f"Packages of {args.checkpoint} (paper profile) in the real simulator and in the stand-in, "
                         f"{environment.note}", ["robots", "seed", "init (real)", "too close", "outside", "actuator",
                                                 "success", "init (stand-in)", "too close", "outside", "actuator",
                                                 "success"])
    for n in args.robots:
        for seed in range(args.seeds):
            with tempfile.TemporaryDirectory() as work:
                package = export_package(args.checkpoint, n, Path(work) / "package", profile="paper", seed=seed).with_suffix("")
                real = run_real(package, args.real_rps, environment.python, seed)
                standin = rehearse_package(package, seed=seed)
            errors = real["errors"]
            table.row(n, seed, real["initialization_iterations"], errors.get("robots_too_close", 0),
                      errors.get("robots_outside_boundaries", 0), errors.get("exceeded_actuator_limits", 0),
                      f"{real['success_rate']:.2f}", standin["initialization_iterations"], standin["robots_too_close"],
                      standin["robots_outside_boundaries"], standin["exceeded_actuator_limits"],
                      f"{standin['success_rate']:.2f}")
    record.finish()


if __name__ == "__main__":
    main()
