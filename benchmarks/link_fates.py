"""The link fates of a co-simulation against what its impairment profile makes one expect.

    .venv/bin/python benchmarks/link_fates.py [runs/cosim/<run>] [--out RUN_DIR]     # default: the newest run folder

Reads the run's ``run.mcap`` (every link decision of every agent) and ``experiment.json``. With the
paper profile a link is lost for a whole policy step in both directions (one draw per pair and
step), and a robot that lost a link in round 1 sends no round 2 on it, so the expected counts are
built from the run's own pairs and steps: lost pair-steps ~ Binomial(pair-steps, p_loss), each
giving its decisions of rounds 1 and 3; of the messages not lost, a fraction p_delay is delayed (and
then ``delayed``, ``delayed_disturbed`` or ``stale``) and a fraction p_disturbance disturbed. Each line
prints the expected count with its standard deviation and the observed one.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from configuration.benchmark_record import BenchmarkRecord, add_out_argument  # noqa: E402
from bus import codec  # noqa: E402
from bus.impairment.profile_files import load_profile  # noqa: E402
from bus.recording import read_recording  # noqa: E402


def model_parameter(profile, kind: str, name: str, default: float = 0.0) -> float:
    return next((getattr(model, name) for k, model in profile.models if k == kind), default)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", nargs="?", type=Path, default=None, help="a co-simulation's run folder (default: the newest)")
    add_out_argument(parser)
    args = parser.parse_args(argv)
    runs = sorted(Path("runs/cosim").glob("*/run.mcap"), key=lambda p: p.stat().st_mtime)
    run_dir = args.run if args.run is not None else (runs[-1].parent if runs else None)
    if run_dir is None or not (run_dir / "run.mcap").is_file():
        print("no run folder with run.mcap (run `make demo` first or pass a folder)", file=sys.stderr)
        return 2
    experiment = json.loads((run_dir / "experiment.json").read_text())
    profile = load_profile(experiment["profile"])
    decisions = read_recording(run_dir / "run.mcap").link_decisions(codec.run_id(experiment["run"]))
    fates = Counter(codec.FATES[int(f)] for f in decisions["fate"])
    first_round = decisions[decisions["round"] == 1]
    pair_steps = {(int(d["tick"]), *sorted((int(d["sender"]), int(d["receiver"])))) for d in first_round}
    lost_pair_steps = {(int(d["tick"]), *sorted((int(d["sender"]), int(d["receiver"]))))
                       for d in first_round if codec.FATES[int(d["fate"])] == "dropped"}
    p_loss = model_parameter(profile, "bernoulli_loss", "probability")
    p_delay = model_parameter(profile, "delay", "probability")
    p_noise = model_parameter(profile, "gaussian_disturbance", "probability")
    kept = len(decisions) - fates["dropped"]
    delayed = fates["delayed"] + fates["delayed_disturbed"] + fates["stale"]
    noisy = fates["disturbed"] + fates["delayed_disturbed"]
    record = BenchmarkRecord.from_arguments(__file__, __doc__, args.out, argv)
    table = record.table(f"run {run_dir} ({experiment['robots']} robots, profile {profile.name}, "
                         f"{experiment['world']['ticks']} ticks): {len(decisions)} link decisions",
                         ["count", "of", "expected", "std", "observed"])
    rows = [("lost pair-steps", len(pair_steps), p_loss, len(lost_pair_steps)),
            ("delayed messages (delayed + delayed_disturbed + stale), of those not lost", kept, p_delay, delayed),
            ("disturbed messages (disturbed + delayed_disturbed), of those used", kept - fates["stale"], p_noise, noisy)]
    for label, trials, p, observed in rows:
        table.row(label, trials, f"{trials * p:.1f}", f"{math.sqrt(trials * p * (1 - p)):.1f}", observed)
    table.note(f"Fates: {dict(sorted(fates.items()))}. Decisions with fate dropped: {fates['dropped']}; 4 per lost "
               f"pair-step (rounds 1 and 3, both directions; no round 2 on a lost link): {4 * len(lost_pair_steps)}.")
    record.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
