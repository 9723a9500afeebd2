"""The ``phmarl`` console script: each subcommand parses its arguments and calls one function of the owner.

Subcommands: ``rollout``, ``train``, ``eval``, ``transfer``, ``cosim``, ``host``, ``bus-credentials``,
``ros2-driver``, ``replay``, ``sweep``, ``reproduce``, ``export`` and ``rehearse``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from agents.failure import RunFailed
from configuration.progress import configure_logging, discard_broken_stream
from configuration import project_path
from controllers.architecture import INTERACTION_GRAPHS, PAIR_ENERGY_GRAPHS

BROKEN_PIPE_EXIT = 141
"""The exit status of a command whose output's reader went away (128 + SIGPIPE, as a shell reports a writer killed by it)."""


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


def _non_negative_float(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {value}")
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
    from training.loop import train_from_file

    result = train_from_file(args.config, args.run_dir)
    print(json.dumps({"run_dir": str(result.run_dir), "steps": result.steps, "updates": result.updates,
                      "wall_minutes": round(result.wall_minutes, 2), "stopped_because": result.stopped_because,
                      "last_evaluation": result.evaluations[-1] if result.evaluations else None}))
    return 0


def _eval(args: argparse.Namespace) -> int:
    from training.eval_report import evaluate_checkpoint

    report = evaluate_checkpoint(args.checkpoint, args.robots, args.episodes, seed=args.seed, scenario=args.scenario,
                                 out_dir=args.out, out=sys.stderr if args.json else sys.stdout,
                                 mask_neighbours=args.mask_neighbours, flat_pair_energy=args.flat_pair_energy)
    if args.json:
        print(json.dumps(report))
    return 0


def _transfer(args: argparse.Namespace) -> int:
    from controllers.transfer import write_transferred_checkpoint

    changes = {key: value for key, value in (("interaction_graph", args.interaction_graph),
                                             ("separation_gain", args.separation_gain),
                                             ("separation_distance_m", args.separation_distance),
                                             ("observed_point_m", args.observed_point),
                                             ("pair_energy_graph", args.pair_energy_graph)) if value is not None}
    folder = write_transferred_checkpoint(args.checkpoint, args.out, args.scenario, args.length_scale, args.r_comm,
                                          args.time_scale, changes)
    print(json.dumps({"checkpoint": str(folder)}) if args.json else f"wrote {folder}")
    return 0


def _classical(args: argparse.Namespace) -> int:
    from controllers.classical_checkpoint import write_classical_checkpoint

    folder = write_classical_checkpoint(args.out, args.scenario, args.goal_stiffness, args.goal_damping, args.separation_gain,
                                        args.separation_distance, args.time_scale, args.r_comm, args.interaction_graph,
                                        observed_point_m=args.observed_point)
    print(json.dumps({"checkpoint": str(folder)}) if args.json else f"wrote {folder}")
    return 0


def _checkpoints(args: argparse.Namespace) -> int:
    from controllers.model_card import catalogue

    rows = catalogue(args.root)
    if args.json:
        print(json.dumps(rows))
        return 0
    for row in rows:
        success = row["success"]
        sizes = "/".join(str(n) for n in success)
        rates = f"success {'/'.join(f'{rate:.2f}' for rate in success.values())} at n = {sizes}" if success else "no eval.json"
        print(f"{row['name']}  [{row['role']}]  {rates}")
        print(f"    {row['purpose']}")
        print(f"    recipe: {', '.join(row['recipe']) or 'none (hand-set)'}")
    return 0


def _cosim(args: argparse.Namespace) -> int:
    from agents.experiment import DEFAULT_EXPERIMENT
    from agents.launcher import run_cosim

    overrides = {"robots": args.robots, "profile": args.profile, "seed": args.seed, "checkpoint": args.checkpoint,
                 "backend": args.backend, "mode": args.mode, "ticks": args.ticks,
                 "barrier_certificate": False if args.no_barrier_certificate else None}
    if args.run is not None:
        overrides["run"] = args.run
    experiment = args.experiment if args.experiment is not None else Path(DEFAULT_EXPERIMENT)
    metrics = run_cosim(experiment, overrides, out=sys.stderr)
    summary = {k: metrics[k] for k in ("run_dir", "robots", "ticks", "success_rate", "collisions", "boundary_errors",
                                       "deadline_misses", "failed_robots", "travel_distance_mean_m", "time_to_goal_mean_s",
                                       "final_distance_mean_m", "link_fates", "problems")}
    if args.json:
        print(json.dumps(summary))
    else:
        failed = metrics["failed_robots"]
        print(f"\nrun folder {metrics['run_dir']}: success rate {metrics['success_rate']:.2f}, collisions "
              f"{metrics['collisions']}, boundary errors {metrics['boundary_errors']}, deadline misses "
              f"{metrics['deadline_misses']}, " + (f"FAILED ROBOTS {failed}" if failed else "no failed robots"))
    if metrics["problems"]:
        print(f"phmarl cosim: error: {'; '.join(metrics['problems'])}", file=sys.stderr)
        return 1
    return 0


def _host(args: argparse.Namespace) -> int:
    from agents.hosts import robot_range, run_host

    robots = robot_range(args.robots) if args.robots is not None else None
    result = run_host(args.experiment, args.role, robots, args.connect, out=sys.stderr, recording=args.recording)
    if args.json:
        print(json.dumps(result))
    if "exit_codes" in result:
        return 0 if all(code == 0 for code in result["exit_codes"].values()) else 1
    if not args.json:
        print(f"\nrun folder {result['run_dir']}: success rate {result['success_rate']:.2f}, collisions {result['collisions']}, "
          f"network one-way delay (mean) {result['network']['one_way_delay_ms_mean']} ms")
    if result["problems"]:
        print(f"phmarl host: error: {'; '.join(result['problems'])}", file=sys.stderr)
        return 1
    return 0


def _ros2_driver(args: argparse.Namespace) -> int:
    from agents.hosts import run_ros2_driver

    result = run_ros2_driver(args.experiment, args.connect, args.result)
    print(json.dumps(result))
    return 0


def _bus_credentials(args: argparse.Namespace) -> int:
    from bus.credentials import make_credentials

    folder = make_credentials(args.out, args.robots, args.host)
    print(f"{folder}: ca.pem, router.pem/.key, users.txt and a certificate, key and password per member "
          f"(world, recorder, robot0..robot{args.robots - 1})")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from agents.launcher import replay

    metrics = replay(args.recording, run=args.run)
    if metrics["incomplete"]:
        expected = metrics["expected_ticks"]
        print(f"phmarl replay: warning: the recording is incomplete: it holds {metrics['recorded_ticks']} ticks"
              + (f" of {expected}" if expected is not None else "") + "; the figures below cover only those",
              file=sys.stderr)
    if metrics["refused"]:
        print("phmarl replay: warning: the recording holds samples no live receiver would admit, left out of the figures: "
              + ", ".join(f"{count} {reason}" for reason, count in sorted(metrics["refused"].items())), file=sys.stderr)
    if args.json:
        print(json.dumps(metrics))
    else:
        print(f"{args.recording}: {metrics['robots']} robots, {metrics['ticks']} ticks, success rate "
              f"{metrics['success_rate']:.2f}, collisions {metrics['collisions']}, boundary errors "
              f"{metrics['boundary_errors']}; plot {metrics['plot']}")
    return 1 if metrics["incomplete"] or metrics["refused"] else 0


def _sweep(args: argparse.Namespace) -> int:
    from agents.sweep import load_study, run_study

    study, text = load_study(args.study)
    folder = args.out or Path(os.environ.get("PHMARL_RUNS", "runs")) / "sweep" / study.name
    command = " ".join(["phmarl sweep", str(args.study), *(["--out", str(args.out)] if args.out else []),
                        *(f"--reuse-cells {source}" for source in args.reuse_cells)])
    result = run_study(study, text, folder, out=sys.stderr, workers=args.workers, command=command,
                       reuse_from=tuple(args.reuse_cells))
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{result['finished']}/{result['cells']} cells in {result['folder']}: results.csv, summary.md, plots")
        print(Path(result["folder"], "summary.md").read_text() if result["summary"] else "")
    return 0


def _rank(args: argparse.Namespace) -> int:
    from agents.rank import Slice, agreement, merged_slice_runs, pick, rank_checkpoints, ranking_text, slice_runs

    where = Slice(args.robots, args.profile, args.certificate == "on")
    runs = slice_runs(args.study, where, args.metric)
    ranked = rank_checkpoints(runs, args.metric)
    picked = pick(ranked, args.min_success)
    against = agreement(runs, merged_slice_runs(args.against, where, args.metric), args.metric) if args.against else None
    if args.json:
        print(json.dumps({"metric": args.metric, "slice": where.__dict__, "min_success": args.min_success,
                          "ranked": [r.__dict__ for r in ranked], "picked": picked.checkpoint if picked else None,
                          "against": None if against is None else against.__dict__}))
    else:
        print(ranking_text(ranked, args.metric, picked, args.min_success, against))
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from agents.converge_table import load_study, run_converge_table, ship_trainings

    study, text = load_study(args.study)
    folder = args.out or Path(os.environ.get("PHMARL_RUNS", "runs")) / "reproduce" / study.name
    if args.ship:
        written = ship_trainings(study, folder)
        print("\n".join(f"shipped {path}" for path in written) or f"nothing to ship from {folder}")
        return 0
    command = " ".join(["phmarl reproduce converge-table", *([str(args.study)] if args.study else []),
                         *(["--out", str(args.out)] if args.out else [])])
    report = run_converge_table(study, text, folder, out=sys.stderr, command=command)
    if args.json:
        print(json.dumps({"folder": str(folder), "wall_minutes": report["wall_minutes"]}))
    else:
        print(Path(folder, "table.md").read_text())
    return 0


def _report(args: argparse.Namespace) -> int:
    from agents.report import write_results_page

    page = write_results_page(args.run_dir, args.out, title=args.title)
    print(f"wrote {page}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from robotarium_bridge.export import export_package

    archive = export_package(args.checkpoint, args.robots, args.out, profile=args.impairment, seed=args.seed,
                             r_comm_m=args.r_comm, certificate=args.certificate, force=args.force)
    print(json.dumps({"package": str(args.out), "zip": str(archive)}) if args.json else f"wrote {args.out} and {archive}")
    return 0


def _rehearse(args: argparse.Namespace) -> int:
    from robotarium_bridge.rehearse import rehearse_package

    report = rehearse_package(args.package, backend=args.backend, environment=args.environment, seed=args.seed,
                              show_progress=not args.json)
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


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Every option with its default; examples (the epilog) kept as written."""


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("phmarl-testbed")
    except metadata.PackageNotFoundError:
        return "unknown (not installed: pip install -e .)"


def _command(commands, name: str, help_text: str, examples: list[str]) -> argparse.ArgumentParser:
    epilog = "examples:\n" + "\n".join(f"  {line}" for line in examples)
    return commands.add_parser(name, help=help_text, description=help_text, epilog=epilog, formatter_class=_HelpFormatter)


OBSERVED_POINT_HELP = ("deployed on unicycles, the policy observes the point this far ahead of each robot's centre, m: "
                       "0.05, the point its velocity drives; 0, the centre (architecture.observed_point_m)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="phmarl", description="pH-MARL co-simulation testbed", formatter_class=_HelpFormatter,
                                     epilog="examples:\n  phmarl cosim\n  phmarl sweep experiments/paper_comm_study.toml\n"
                                            "  phmarl <command> --help")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more diagnostics (-vv: debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only, no progress")
    commands = parser.add_subparsers(dest="command", required=True, metavar="command")
    rollout = _command(commands, "rollout", "roll a team out in-process with the robots' three-round numpy runtime",
                       ["phmarl rollout --checkpoint checkpoints/navigation --robots 4 --steps 100"])
    rollout.add_argument("--checkpoint", type=project_path, default=None, help="checkpoint folder (None: random weights)")
    rollout.add_argument("--robots", type=_positive_int, default=4, help="team size")
    rollout.add_argument("--steps", type=_positive_int, default=100, help="steps of the policy's dt (0.1 s for VMAS)")
    rollout.add_argument("--seed", type=int, default=0, help="seeds the team layout and, without a checkpoint, the weights")
    rollout.add_argument("--r-comm", type=_positive_float, default=0.45, help="communication radius in m (paper: 0.45)")
    rollout.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")
    rollout.set_defaults(handler=_rollout)

    train = _command(commands, "train", "train a policy with SAC from a TOML config (resumes an interrupted run)",
                     ["phmarl train experiments/train/navigation.toml               # VMAS navigation, minutes",
                      "phmarl train experiments/train/robotarium_learned_heard_pairs.toml  # the default policy's recipe, about 20 min",
                      "phmarl train experiments/train/navigation_for_robotarium.toml  # the length-scaled policy's",
                      "tensorboard --logdir runs/train                                # its curves"])
    train.add_argument("config", type=Path, help="training config (experiments/train/*.toml)")
    train.add_argument("--run-dir", type=Path, default=None, help="run folder (None: runs/train/<config name>)")
    train.set_defaults(handler=_train)

    listing = _command(commands, "checkpoints", "list the shipped checkpoints with their model cards (card.toml) and success rates",
                       ["phmarl checkpoints", "phmarl checkpoints --json"])
    listing.add_argument("--root", type=project_path, default=project_path("checkpoints"), help="folder to list")
    listing.add_argument("--json", action="store_true", help="print the cards as one JSON list on stdout")
    listing.set_defaults(handler=_checkpoints)

    evaluation = _command(commands, "eval", "evaluate a checkpoint at several team sizes",
                          ["phmarl eval checkpoints/robotarium_learned_heard_pairs --robots 4,8,12,16"])
    evaluation.add_argument("checkpoint", type=project_path, help="checkpoint folder")
    evaluation.add_argument("--robots", type=_robot_list, default=[4, 8, 12, 16], help="team sizes, e.g. 4,8,12,16")
    evaluation.add_argument("--episodes", type=_positive_int, default=10, help="episodes per team size")
    evaluation.add_argument("--seed", type=int, default=20_251_212, help="seeds the episodes' starts and goals")
    evaluation.add_argument("--scenario", default=None, help="scenario (None: the checkpoint's training scenario)")
    evaluation.add_argument("--out", type=Path, default=None, help="folder for eval.json and eval.png (None: runs/eval/<checkpoint, 'run_latest' for a run's weights, and the scenario, masking, flat pair energy asked for>)")
    evaluation.add_argument("--mask-neighbours", action="store_true",
                            help="every robot's neighbourhood is itself alone: what the policy does without its "
                                 "inter-robot terms")
    evaluation.add_argument("--flat-pair-energy", action="store_true",
                            help="the learned pair energy made constant (its last layer zeroed), neighbours kept: what "
                                 "the policy does without its learned inter-robot energy")
    evaluation.add_argument("--json", action="store_true", help="print the results as one JSON object on stdout")
    evaluation.set_defaults(handler=_eval)

    transfer = _command(commands, "transfer", "write a checkpoint of a policy deployed on another scenario "
                                              "(its robot model, a length scale, a radius)",
                        ["phmarl transfer checkpoints/navigation --scenario robotarium_navigation --length-scale 1.6 "
                         "--r-comm 0.28125 --out runs/transferred"])
    transfer.add_argument("checkpoint", type=project_path, help="checkpoint folder of the trained policy")
    transfer.add_argument("--scenario", required=True, help="the deployment scenario, e.g. robotarium_navigation")
    transfer.add_argument("--length-scale", type=_positive_float, default=None,
                          help="lengths the policy sees are multiplied by this (training robot radius / deployed radius) "
                               "(None: the source's)")
    transfer.add_argument("--r-comm", type=_positive_float, default=None,
                          help="deployment radius in metres (None: the source's deployment radius, or for a training "
                               "checkpoint the scenario's)")
    transfer.add_argument("--time-scale", type=_positive_float, default=None,
                          help="a policy step lasts this times dt deployed, and the velocity is sent divided by it "
                               "(None: the source's)")
    transfer.add_argument("--interaction-graph", choices=INTERACTION_GRAPHS, default=None,
                          help="the neighbours the policy attends to among those within r_comm: disk (all) or thinned "
                               "(those no nearer robot screens; for teams larger than the trained one) (None: the policy's)")
    transfer.add_argument("--separation-gain", type=_non_negative_float, default=None,
                          help="k_s of the separation energy in H, J/m^2 (a policy trained with a gentle one may deploy a "
                               "stiffer one) (None: the policy's)")
    transfer.add_argument("--separation-distance", type=_positive_float, default=None,
                          help="d_s of the separation energy, m in the policy's units (None: the policy's)")
    transfer.add_argument("--observed-point", type=_non_negative_float, default=None,
                          help=f"{OBSERVED_POINT_HELP} (None: the policy's)")
    transfer.add_argument("--pair-energy-graph", choices=PAIR_ENERGY_GRAPHS, default=None,
                          help="the robots a learned pair energy sums over: linked (the interaction graph's neighbours) "
                               "or heard (every robot within r_comm) (None: the policy's)")
    transfer.add_argument("--out", type=Path, required=True, help="the new checkpoint folder")
    transfer.add_argument("--json", action="store_true", help="print the folder as one JSON object on stdout")
    transfer.set_defaults(handler=_transfer)

    classical = _command(commands, "classical", "write a checkpoint of a classical baseline: PD to the goal, or PD plus a "
                                                "separation energy, hand-set in the same law and runtime as the policy",
                         ["phmarl classical --separation-gain 100 --out runs/pd_separation"])
    classical.add_argument("--scenario", default="robotarium_navigation_native",
                           help="the robot model it runs on (default robotarium_navigation_native, the shipped policies')")
    classical.add_argument("--goal-stiffness", type=_non_negative_float, default=8.0,
                           help="k_p, N/m (8: picked by experiments/classical_tuning.toml on seeds no study uses)")
    classical.add_argument("--goal-damping", type=_non_negative_float, default=None,
                           help="k_d, N s/m (None: critical damping, 2 sqrt(k_p m))")
    classical.add_argument("--separation-gain", type=_non_negative_float, default=0.0,
                           help="k_s of the separation energy, J/m^2 (0: PD alone)")
    classical.add_argument("--separation-distance", type=_positive_float, default=0.3, help="d_s, m (default 0.3)")
    classical.add_argument("--time-scale", type=_positive_float, default=2.64,
                           help="deployed time scale, as the shipped policies' (default 2.64)")
    classical.add_argument("--r-comm", type=_positive_float, default=0.75, help="deployment radius, m (default 0.75)")
    classical.add_argument("--interaction-graph", choices=INTERACTION_GRAPHS, default="disk",
                           help="the robots it keeps apart from: disk (all heard, default) or thinned")
    classical.add_argument("--observed-point", type=_non_negative_float, default=0.0,
                           help=f"{OBSERVED_POINT_HELP} (default 0)")
    classical.add_argument("--out", type=Path, required=True, help="the new checkpoint folder")
    classical.add_argument("--json", action="store_true", help="print the folder as one JSON object on stdout")
    classical.set_defaults(handler=_classical)

    cosim = _command(commands, "cosim", "run world, agents and recorder as processes over Zenoh (the main job)",
                     ["phmarl cosim                                   # the shipped policy, 8 robots, paper profile",
                      "phmarl cosim experiments/cosim_default.toml --robots 16 --profile silent --backend kinematic",
                      "phmarl cosim --no-barrier-certificate --profile perfect"])
    cosim.add_argument("experiment", type=Path, nargs="?", default=None,
                       help="experiment TOML (None: experiments/cosim_default.toml, the shipped robotarium_learned_heard_pairs "
                            "policy, 8 robots, paper profile)")
    cosim.add_argument("--robots", type=_positive_int, default=None, help="team size (None: the experiment's)")
    cosim.add_argument("--profile", default=None,
                       help="impairment profile: perfect, paper, heavy, silent, delay_only or a TOML file (None: the experiment's)")
    cosim.add_argument("--backend", choices=("pybullet", "kinematic", "external"), default=None,
                       help="world physics, or external: a driver of real robots joins (None: the experiment's)")
    cosim.add_argument("--mode", choices=("lockstep", "realtime"), default=None,
                       help="lockstep: the world waits for every command; realtime: it does not (None: the experiment's)")
    cosim.add_argument("--seed", type=int, default=None, help="starts, goals and impairment decisions (None: the experiment's)")
    cosim.add_argument("--ticks", type=_positive_int, default=None, help="world ticks of 0.033 s (None: the experiment's)")
    cosim.add_argument("--checkpoint", default=None, help="checkpoint folder (None: the experiment's)")
    cosim.add_argument("--run", default=None, help="run name, the bus namespace (None: the experiment's)")
    cosim.add_argument("--no-barrier-certificate", action="store_true",
                       help="send the policy's commands unfiltered (else each agent runs its share of the certificate)")
    cosim.add_argument("--json", action="store_true", help="print the team metrics as one JSON object on stdout")
    cosim.set_defaults(handler=_cosim)

    host = _command(commands, "host", "start one host's share of an experiment that spans several hosts "
                                      "(the [bus] table names the router and the credentials)",
                    ["phmarl host exp.toml --role router --role world   # the run's owner: router, world, run folder",
                     "phmarl host exp.toml --role recorder",
                     "phmarl host exp.toml --role agents --robots 0:4",
                     "phmarl host exp.toml --role agents --robots 4:8 --connect tls/10.0.0.9:7448"])
    host.add_argument("experiment", type=Path, help="experiment TOML with a [bus] table (the same file on every host)")
    host.add_argument("--role", action="append", choices=("router", "world", "recorder", "agents"), default=[],
                      help="what this host runs (repeat for several); router: the run's owner, which writes the run folder")
    host.add_argument("--robots", default=None, help="agents' robots FIRST:END, END exclusive (None: all)")
    host.add_argument("--connect", default=None, help="the router's endpoint as this host reaches it (None: bus.router)")
    host.add_argument("--recording", type=Path, default=None, help="recorder: the MCAP file (None: in the host's folder)")
    host.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")
    host.set_defaults(handler=_host)

    driver = _command(commands, "ros2-driver", "be the world of a run whose robots are ROS 2 robots on Zenoh "
                                               "(Twist commands out, PoseStamped or Odometry in)",
                      ["phmarl cosim exp.toml &      # [world] backend = \"external\": the run waits for its world",
                       "phmarl ros2-driver exp.toml  # [ros2] connect: the zenoh-bridge-ros2dds endpoint"])
    driver.add_argument("experiment", type=Path, help="experiment TOML with backend = \"external\", [bus] and [ros2]")
    driver.add_argument("--connect", default=None, help="the run's router as this host reaches it (None: bus.router)")
    driver.add_argument("--result", type=Path, default=None, help="also write the world's result (.npz) here")
    driver.set_defaults(handler=_ros2_driver)

    credentials = _command(commands, "bus-credentials", "make a run's certificates (mutual TLS) and passwords for "
                                                         "several hosts", ["phmarl bus-credentials --robots 8 --host 10.0.0.1 "
                                                                           "--out bus-credentials"])
    credentials.add_argument("--robots", type=_positive_int, required=True, help="team size (a certificate per robot)")
    credentials.add_argument("--host", action="append", default=[],
                             help="an address or name the router is reached at (repeat for several)")
    credentials.add_argument("--out", type=Path, required=True, help="the folder (made private, 0700)")
    credentials.set_defaults(handler=_bus_credentials)

    replay = _command(commands, "replay", "recompute a run's metrics and plot from its run.mcap alone",
                      ["phmarl replay runs/cosim/<run>/run.mcap"])
    replay.add_argument("recording", type=Path, help="the run's run.mcap")
    replay.add_argument("--run", default=None, help="run name (None: from experiment.json beside the recording)")
    replay.add_argument("--json", action="store_true", help="print the metrics as one JSON object on stdout")
    replay.set_defaults(handler=_replay)

    sweep = _command(commands, "sweep", "run a study: team sizes x impairment profiles x seeds (x checkpoints)",
                     ["phmarl sweep experiments/paper_comm_study.toml",
                      "phmarl sweep experiments/loss_threshold_study.toml --workers 2",
                      "phmarl sweep experiments/paper_comm_study.toml --reuse-cells runs/sweep/perf_vs_dist_study"])
    sweep.add_argument("study", type=Path, help="study TOML (experiments/*_study.toml)")
    sweep.add_argument("--out", type=Path, default=None, help="study folder, resumed when it exists (None: runs/sweep/<name>)")
    sweep.add_argument("--workers", type=_positive_int, default=None, help="cells at once in fast mode (None: the cores)")
    sweep.add_argument("--reuse-cells", type=Path, action="append", default=[], metavar="STUDY_DIR",
                       help="another study's folder: its finished cells that are the same runs (same cell, weights' "
                            "SHA-256, mode, world, radius and parameter) are copied, not run (repeatable)")
    sweep.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")
    sweep.set_defaults(handler=_sweep)

    rank = _command(commands, "rank", "rank a finished study's checkpoints by one team figure and pick the best that "
                                      "reaches a success floor; with --against, how far a second study ranks them alike",
                    ["phmarl rank runs/sweep/learned_avoidance_kinematic_pick_screen --robots 16 --min-success 0.95",
                     "phmarl rank runs/sweep/learned_avoidance_kinematic_proxy_screen --robots 16 "
                     "--against runs/sweep/learned_avoidance_swap_in_the_way_screen runs/sweep/learned_avoidance_in_the_way_screen"])
    rank.add_argument("study", type=Path, help="the folder of phmarl sweep")
    rank.add_argument("--robots", type=_positive_int, required=True, help="the team size whose cells are ranked")
    rank.add_argument("--profile", default="perfect", help="the impairment profile's label in the study")
    rank.add_argument("--certificate", choices=("on", "off"), default="off", help="the cells with the certificate on or off")
    rank.add_argument("--metric", default="collisions",
                      help="a team figure of the cells: collisions (too-close pair-ticks), time_to_goal_mean_s, "
                           "success_rate, ... (less is better except for success_rate and min_separation_m)")
    rank.add_argument("--min-success", type=_non_negative_float, default=0.95,
                      help="the pick is the best-ranked checkpoint whose mean success rate reaches this")
    rank.add_argument("--against", type=Path, nargs="+", default=None,
                      help="a second study of the same checkpoints (one folder or several, their cells taken together): "
                           "its figure beside each and Spearman's rho")
    rank.add_argument("--json", action="store_true", help="print the ranking as one JSON object on stdout")
    rank.set_defaults(handler=_rank)

    reproduce = _command(commands, "reproduce", "reproduce a table of the paper: converge-table trains (or takes shipped) "
                                                "pH-MARL, MLP, MSA and GSA on its three scenarios and writes Table converge_R "
                                                "and the scalability figure",
                         ["phmarl reproduce converge-table",
                          "phmarl reproduce converge-table experiments/converge_table_tiny.toml --out /tmp/tiny"])
    reproduce.add_argument("table", choices=("converge-table",), help="which: converge-table (Table converge_R, Fig. "
                                                                       "scalability_results_ablation)")
    reproduce.add_argument("study", type=Path, nargs="?", default=None,
                           help="study TOML (agents/converge_table.py ConvergeStudy; None: the defaults, 3 training seeds)")
    reproduce.add_argument("--out", type=Path, default=None,
                           help="its folder, resumed when it exists (None: runs/reproduce/<name>)")
    reproduce.add_argument("--json", action="store_true", help="print the folder as one JSON object on stdout")
    reproduce.add_argument("--ship", action="store_true",
                           help="copy the finished trainings of --out into the study's checkpoints folder, each with a "
                                "model card, and stop (the next run takes them instead of training)")
    reproduce.set_defaults(handler=_reproduce)

    report = _command(commands, "report", "write a study's, a reproduced table's or an evaluation's run folder as its results page: "
                                          "table, plots, the exact command, commit, machine and date",
                      ["phmarl report runs/sweep/paper_comm_study --out docs/results/paper_comm_study.md"])
    report.add_argument("run_dir", type=Path, help="the folder of phmarl sweep, phmarl reproduce or phmarl eval")
    report.add_argument("--out", type=Path, required=True, help="the page (its plots are written beside it)")
    report.add_argument("--title", default=None, help="the page's title (None: the study's name)")
    report.set_defaults(handler=_report)

    export = _command(commands, "export", "write a Robotarium submission package (a flat folder of files, and a zip)",
                      ["phmarl export checkpoints/robotarium_learned_heard_pairs --robots 8 --impairment paper --out runs/robotarium/pkg8"])
    export.add_argument("checkpoint", type=project_path, help="checkpoint folder of a pH-MARL policy")
    export.add_argument("--robots", type=_positive_int, required=True, help="team size, 1 to 20")
    export.add_argument("--impairment", default="perfect", help="impairment profile each robot's view goes through")
    export.add_argument("--seed", type=int, default=0, help="initial conditions, goals and impairment decisions")
    export.add_argument("--r-comm", type=_positive_float, default=None, help="radius in m (None: the checkpoint's deployment radius)")
    export.add_argument("--certificate", choices=("joint", "shares"), default="joint",
                        help="one barrier-certificate QP for the team (cvxopt), or each robot's share")
    export.add_argument("--out", type=Path, required=True, help="the package folder (the zip goes beside it); empty or new")
    export.add_argument("--force", action="store_true",
                        help="replace a previous package in --out (its own files only; nothing else there is touched)")
    export.add_argument("--json", action="store_true", help="print the paths as one JSON object on stdout")
    export.set_defaults(handler=_export)

    rehearse = _command(commands, "rehearse", "run a package as the Robotarium's servers would: Python 3.10, their "
                                              "libraries, a stand-in of the real simulator",
                        ["phmarl rehearse runs/robotarium/pkg8", "phmarl rehearse runs/robotarium/pkg8 --backend pybullet"])
    rehearse.add_argument("package", type=Path, help="package folder written by phmarl export")
    rehearse.add_argument("--backend", choices=("standin", "pybullet"), default="standin",
                          help="standin: exact unicycle kinematics; pybullet: the PyBullet world (in the project's Python)")
    rehearse.add_argument("--environment", choices=("server", "project"), default="server",
                          help="server: Python 3.10 with the servers' libraries (built once, cached); project: this Python")
    rehearse.add_argument("--seed", type=int, default=0, help="the stand-in's charger slots and waypoints")
    rehearse.add_argument("--json", action="store_true", help="print the verdict as one JSON object on stdout")
    rehearse.set_defaults(handler=_rehearse)
    return parser


EXTRA_OF_MODULE = {"torch": "train", "vmas": "train", "tensorboard": "train", "pybullet": "sim", "pybullet_utils": "sim",
                   "distributed": "studies", "dask": "studies", "scipy": "studies", "matplotlib": "studies",
                   "casadi": "studies", "cvxopt": "studies"}
"""The optional libraries and the extra of pyproject.toml that installs each (the core install has the others)."""


def missing_extra(error: ModuleNotFoundError) -> str | None:
    """The one-line error for a command that needs an extra the install lacks; None for any other missing module."""
    top = (error.name or "").split(".")[0]
    extra = EXTRA_OF_MODULE.get(top)
    if extra is None:
        return None
    return (f"this needs the [{extra}] extra ({top} is not installed): pip install 'phmarl-testbed[{extra}]' "
            f"(or [all])")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    configure_logging(args.verbose, args.quiet)
    try:
        return args.handler(args)
    except ModuleNotFoundError as error:
        message = missing_extra(error)
        if message is None:
            raise
        print(f"phmarl {args.command}: error: {message}", file=sys.stderr)
        return 2
    except (RunFailed, ValueError, FileNotFoundError, RuntimeError) as error:
        message = " ".join(str(error).split())  # one line
        print(f"phmarl {args.command}: error: {message}", file=sys.stderr)
        return 1 if isinstance(error, RunFailed) else 2  # 1: started, then failed (as a run whose metrics list problems)
    except KeyboardInterrupt:
        print(f"phmarl {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the output's reader has gone: what the command wrote to files stays, its output is lost
        for stream in (sys.stdout, sys.stderr):
            discard_broken_stream(stream)
        return BROKEN_PIPE_EXIT


if __name__ == "__main__":
    sys.exit(main())
