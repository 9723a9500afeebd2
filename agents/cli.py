"""The ``phmarl`` console script: each subcommand parses its arguments and calls one function of the owner.

Subcommands: ``rollout``, ``train``, ``eval``, ``transfer``, ``cosim``, ``replay``, ``sweep``, ``export``
and ``rehearse``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from configuration import project_path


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


def _robot_list(text: str) -> list[int]:
    try:
        robots = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected team sizes like 4,8,12,16, got {text!r}") from None
    if not robots or min(robots) < 1:
        raise argparse.ArgumentTypeError(f"expected positive team sizes like 4,8,12,16, got {text!r}")
    return robots


def _train(args: argparse.Namespace) -> int:
    from controllers.training import train_from_file

    result = train_from_file(args.config, args.run_dir)
    print(json.dumps({"run_dir": str(result.run_dir), "steps": result.steps, "updates": result.updates,
                      "wall_minutes": round(result.wall_minutes, 2), "stopped_because": result.stopped_because,
                      "last_evaluation": result.evaluations[-1] if result.evaluations else None}))
    return 0


def _eval(args: argparse.Namespace) -> int:
    from controllers.eval_report import evaluate_checkpoint

    report = evaluate_checkpoint(args.checkpoint, args.robots, args.episodes, seed=args.seed, scenario=args.scenario,
                                 out_dir=args.out, out=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(report))
    return 0


def _transfer(args: argparse.Namespace) -> int:
    from controllers.transfer import write_transferred_checkpoint

    folder = write_transferred_checkpoint(args.checkpoint, args.out, args.scenario, args.length_scale, args.r_comm,
                                          args.time_scale)
    print(json.dumps({"checkpoint": str(folder)}) if args.json else f"wrote {folder}")
    return 0


def _cosim(args: argparse.Namespace) -> int:
    from agents.launcher import run_cosim

    overrides = {"robots": args.robots, "profile": args.profile, "seed": args.seed, "checkpoint": args.checkpoint,
                 "backend": args.backend, "mode": args.mode, "ticks": args.ticks,
                 "barrier_certificate": False if args.no_barrier_certificate else None}
    if args.run is not None:
        overrides["run"] = args.run
    metrics = run_cosim(args.experiment, overrides, out=sys.stderr)
    summary = {k: metrics[k] for k in ("run_dir", "robots", "ticks", "success_rate", "collisions", "boundary_errors",
                                       "deadline_misses", "failed_robots", "travel_distance_mean_m", "time_to_goal_mean_s",
                                       "final_distance_mean_m", "link_fates")}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"\nrun folder {metrics['run_dir']}: success rate {metrics['success_rate']:.2f}, collisions "
              f"{metrics['collisions']}, boundary errors {metrics['boundary_errors']}, deadline misses "
              f"{metrics['deadline_misses']}, failed robots {metrics['failed_robots']}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from agents.launcher import replay

    metrics = replay(args.recording, run=args.run)
    if args.json:
        print(json.dumps(metrics))
    else:
        print(f"{args.recording}: {metrics['robots']} robots, {metrics['ticks']} ticks, success rate "
              f"{metrics['success_rate']:.2f}, collisions {metrics['collisions']}, boundary errors "
              f"{metrics['boundary_errors']}; plot {metrics['plot']}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from agents.sweep import load_study, run_study

    study, text = load_study(args.study)
    folder = args.out or Path(os.environ.get("PHMARL_RUNS", "runs")) / "sweep" / study.name
    result = run_study(study, text, folder, out=sys.stderr, workers=args.workers)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{result['finished']}/{result['cells']} cells in {result['folder']}: results.csv, summary.md, plots")
        print(Path(result["folder"], "summary.md").read_text() if result["summary"] else "")
    return 0


def _export(args: argparse.Namespace) -> int:
    from robotarium_bridge.export import export_package

    archive = export_package(args.checkpoint, args.robots, args.out, profile=args.impairment, seed=args.seed,
                             r_comm_m=args.r_comm, certificate=args.certificate)
    print(json.dumps({"package": str(args.out), "zip": str(archive)}) if args.json else f"wrote {args.out} and {archive}")
    return 0


def _rehearse(args: argparse.Namespace) -> int:
    from robotarium_bridge.rehearse import rehearse_package

    report = rehearse_package(args.package, backend=args.backend, environment=args.environment, seed=args.seed)
    if args.json:
        print(json.dumps({k: v for k, v in report.items() if k != "log"}))
    elif "error" in report:
        print(f"the package's main script failed:\n{report['error']}")
    else:
        print(report["log"])
        print(f"accepted: {report['accepted']}; too close {report['robots_too_close']}, outside boundaries "
              f"{report['robots_outside_boundaries']}, actuator limits {report['exceeded_actuator_limits']}; success rate "
              f"{report['success_rate']:.2f}; {report['duration_s']:.0f} s of Robotarium time, "
              f"{report['initialization_iterations']} iterations of them initializing; Python {report['python']} "
              f"({report['environment']})")
        for warning in report["warnings"]:
            print(f"warning: {warning}")
    return 0 if report.get("accepted") else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="phmarl", description="pH-MARL co-simulation testbed")
    commands = parser.add_subparsers(dest="command", required=True)
    rollout = commands.add_parser("rollout", help="roll a team out in-process with the robots' three-round numpy runtime")
    rollout.add_argument("--checkpoint", type=project_path, default=None, help="checkpoint folder (default: random weights)")
    rollout.add_argument("--robots", type=_positive_int, default=4)
    rollout.add_argument("--steps", type=_positive_int, default=100, help="steps of the policy's dt (0.1 s for VMAS)")
    rollout.add_argument("--seed", type=int, default=0, help="seeds the team layout and, without a checkpoint, the weights")
    rollout.add_argument("--r-comm", type=_positive_float, default=0.45, help="communication radius in m (paper: 0.45)")
    rollout.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")
    rollout.set_defaults(handler=_rollout)

    train = commands.add_parser("train", help="train a policy with SAC from a TOML config (resumes an interrupted run)")
    train.add_argument("config", type=Path, help="training config, e.g. experiments/train/robotarium_navigation.toml")
    train.add_argument("--run-dir", type=Path, default=None, help="run folder (default runs/train/<config name>)")
    train.set_defaults(handler=_train)

    evaluation = commands.add_parser("eval", help="evaluate a checkpoint at several team sizes")
    evaluation.add_argument("checkpoint", type=project_path)
    evaluation.add_argument("--robots", type=_robot_list, default=[4, 8, 12, 16], help="team sizes, e.g. 4,8,12,16")
    evaluation.add_argument("--episodes", type=_positive_int, default=10)
    evaluation.add_argument("--seed", type=int, default=20_251_212, help="seeds the episodes' starts and goals")
    evaluation.add_argument("--scenario", default=None, help="default: the checkpoint's training scenario")
    evaluation.add_argument("--out", type=Path, default=None, help="folder for eval.json and eval.png")
    evaluation.add_argument("--json", action="store_true", help="print the results as one JSON object on stdout")
    evaluation.set_defaults(handler=_eval)

    transfer = commands.add_parser("transfer", help="write a checkpoint of a policy deployed on another scenario "
                                                    "(its robot model, a length scale, a radius)")
    transfer.add_argument("checkpoint", type=project_path)
    transfer.add_argument("--scenario", required=True, help="the deployment scenario, e.g. robotarium_navigation")
    transfer.add_argument("--length-scale", type=_positive_float, default=1.0,
                          help="lengths the policy sees are multiplied by this (training robot radius / deployed radius)")
    transfer.add_argument("--r-comm", type=_positive_float, default=None,
                          help="deployment radius in metres (default: the scenario's)")
    transfer.add_argument("--time-scale", type=_positive_float, default=1.0,
                          help="a policy step lasts this times dt deployed, and the velocity is sent divided by it "
                               "(default: %(default)s)")
    transfer.add_argument("--out", type=Path, required=True, help="the new checkpoint folder")
    transfer.add_argument("--json", action="store_true")
    transfer.set_defaults(handler=_transfer)

    cosim = commands.add_parser("cosim", help="run world, agents and recorder as processes over Zenoh (the main job)")
    cosim.add_argument("experiment", type=Path, nargs="?", default=None,
                       help="experiment TOML (default: the shipped robotarium_navigation policy, 8 robots, paper profile)")
    cosim.add_argument("--robots", type=_positive_int, default=None)
    cosim.add_argument("--profile", default=None, help="impairment profile: perfect, paper, heavy or a TOML file")
    cosim.add_argument("--backend", choices=("pybullet", "kinematic"), default=None)
    cosim.add_argument("--mode", choices=("lockstep", "realtime"), default=None)
    cosim.add_argument("--seed", type=int, default=None)
    cosim.add_argument("--ticks", type=_positive_int, default=None)
    cosim.add_argument("--checkpoint", default=None)
    cosim.add_argument("--run", default=None, help="run name (the bus namespace)")
    cosim.add_argument("--no-barrier-certificate", action="store_true",
                       help="send the policy's commands unfiltered (default: each agent runs its share of the certificate)")
    cosim.add_argument("--json", action="store_true", help="print the team metrics as one JSON object on stdout")
    cosim.set_defaults(handler=_cosim)

    replay = commands.add_parser("replay", help="recompute a run's metrics and plot from its run.mcap alone")
    replay.add_argument("recording", type=Path)
    replay.add_argument("--run", default=None, help="run name (default: from experiment.json beside the recording)")
    replay.add_argument("--json", action="store_true")
    replay.set_defaults(handler=_replay)

    sweep = commands.add_parser("sweep", help="run a study: team sizes x impairment profiles x seeds (x checkpoints)")
    sweep.add_argument("study", type=Path, help="study TOML, e.g. experiments/paper_comm_study.toml")
    sweep.add_argument("--out", type=Path, default=None, help="study folder (default runs/sweep/<name>); resumes there")
    sweep.add_argument("--workers", type=_positive_int, default=None, help="cells at once in fast mode")
    sweep.add_argument("--json", action="store_true")
    sweep.set_defaults(handler=_sweep)

    export = commands.add_parser("export", help="write a Robotarium submission package (folder and zip)")
    export.add_argument("checkpoint", type=project_path)
    export.add_argument("--robots", type=_positive_int, required=True)
    export.add_argument("--impairment", default="perfect", help="impairment profile each robot's view goes through")
    export.add_argument("--seed", type=int, default=0, help="initial conditions, goals and impairment decisions")
    export.add_argument("--r-comm", type=_positive_float, default=None, help="default: the checkpoint's deployment radius")
    export.add_argument("--certificate", choices=("joint", "shares"), default="joint",
                        help="one barrier-certificate QP for the team (cvxopt), or each robot's share (default: %(default)s)")
    export.add_argument("--out", type=Path, required=True)
    export.add_argument("--json", action="store_true")
    export.set_defaults(handler=_export)

    rehearse = commands.add_parser("rehearse", help="run a package headless against the local Robotarium stand-in")
    rehearse.add_argument("package", type=Path)
    rehearse.add_argument("--backend", choices=("standin", "pybullet"), default="standin",
                          help="standin: exact unicycle kinematics; pybullet: the PyBullet world (in the project's Python)")
    rehearse.add_argument("--environment", choices=("server", "project"), default="server",
                          help="server: Python 3.10 with the servers' libraries (built once, cached); project: this Python")
    rehearse.add_argument("--seed", type=int, default=0, help="the stand-in's charger slots and waypoints")
    rehearse.add_argument("--json", action="store_true")
    rehearse.set_defaults(handler=_rehearse)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except (ValueError, FileNotFoundError, RuntimeError) as error:
        print(f"phmarl {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"phmarl {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
