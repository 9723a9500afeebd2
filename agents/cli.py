"""The ``phmarl`` console script: each subcommand parses its arguments and calls one function of the owner.

Subcommands arrive with the issues that build them (train, eval, cosim, sweep, export, rehearse,
replay); today: ``rollout``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {value}")
    return value


def _rollout(args: argparse.Namespace) -> int:
    from controllers.rollout_report import report_rollout

    summary = report_rollout(args.checkpoint, args.robots, args.steps, args.seed, args.r_comm,
                             out=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(summary))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="phmarl", description="pH-MARL co-simulation testbed")
    commands = parser.add_subparsers(dest="command", required=True)
    rollout = commands.add_parser("rollout", help="roll a team out in-process with the robots' three-round numpy runtime")
    rollout.add_argument("--checkpoint", type=Path, default=None, help="checkpoint folder (default: random weights)")
    rollout.add_argument("--robots", type=_positive_int, default=4)
    rollout.add_argument("--steps", type=_positive_int, default=100, help="steps of the policy's dt (0.1 s for VMAS)")
    rollout.add_argument("--seed", type=int, default=0, help="seeds the team layout and, without a checkpoint, the weights")
    rollout.add_argument("--r-comm", type=_positive_float, default=0.45, help="communication radius in m (paper: 0.45)")
    rollout.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")
    rollout.set_defaults(handler=_rollout)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except (ValueError, FileNotFoundError) as error:
        print(f"phmarl {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
