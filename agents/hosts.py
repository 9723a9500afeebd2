"""``phmarl host``: one host's share of an experiment that spans several hosts.

Every host holds the same experiment file, whose ``[bus]`` table names the router and the credentials
folder (bus/credentials.py), and starts its share:

    phmarl host exp.toml --role router --role world          # the run's owner: router, run folder, metrics
    phmarl host exp.toml --role recorder                     # run.mcap on this host
    phmarl host exp.toml --role agents --robots 0:4          # robots 0..3
    phmarl host exp.toml --role agents --robots 4:8 --connect tls/10.0.0.9:7448   # through another address

The host with ``router`` owns the run: it opens the router, starts what else it was given, waits for
the members on other hosts (``[bus] join_timeout_s``), gathers their results over the bus
(bus/results.py) and writes the run folder and ``metrics.json`` as ``phmarl cosim`` does. A host
without ``router`` starts its members as processes, each with its own credentials from the folder,
waits for them and reports how each ended; its logs go to ``runs/hosts/<run>-<roles>-<time>/``.

Clocks: lockstep needs none (the world waits for every command). In real-time mode the world's
monotonic clock alone paces the run; agents act on each tick when it arrives and no two hosts'
clocks are compared. Network delay is measured as round trips (bus/results.py).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from typing import TextIO

from agents.launcher import Launcher, LocalShare, load_experiment, member_commands, preflight, runs_folder
from bus.access import member_environment
from bus.session import CONNECT_TIMEOUT_VARIABLE, ENDPOINT_VARIABLE
from configuration import ConfigError
from configuration.threads import ONE_BLAS_THREAD
from configuration.child_processes import terminate_with_parent

ROLES = ("router", "world", "recorder", "agents")


def robot_range(text: str) -> tuple[int, int]:
    """``"0:4"`` -> (0, 4), robots 0..3; ``"5"`` -> (5, 6)."""
    try:
        if ":" in text:
            first, last = (int(part) for part in text.split(":", 1))
        else:
            first = int(text)
            last = first + 1
    except ValueError:
        raise ValueError(f"--robots: expected FIRST:END like 0:4, got {text!r}") from None
    if not 0 <= first < last:
        raise ValueError(f"--robots: {text!r} is an empty range (FIRST:END, END exclusive)")
    return first, last


def run_host(experiment: Path, roles: list[str], robots: tuple[int, int] | None = None, connect: str | None = None,
             out: TextIO = sys.stderr, runs_root: Path | None = None, recording: Path | None = None) -> dict:
    """Start this host's share; returns the run's metrics (router) or each process's exit code (other hosts)."""
    config, text = load_experiment(experiment, {})
    unknown = sorted(set(roles) - set(ROLES))
    if unknown or not roles:
        raise ValueError(f"--role: {', '.join(unknown) or 'none given'}; choose among {', '.join(ROLES)}")
    if "agents" in roles and robots is None:
        robots = (0, config.robots)
    if robots is not None and robots[1] > config.robots:
        raise ValueError(f"--robots: {robots[0]}:{robots[1]} goes beyond the run's {config.robots} robots")
    if not config.bus.router:
        raise ConfigError("bus.router: a run over several hosts needs the router's endpoint in the [bus] table")
    if config.bus.signed:
        raise ConfigError("bus.signed: signed messages run on one host for now (each member's key comes from the "
                          "launcher that starts it); leave it false over several hosts")
    preflight(config)
    runs_root = runs_root or runs_folder().parent
    stamp = time.strftime("%Y%m%d-%H%M%S")
    share = LocalShare(world="world" in roles, recorder="recorder" in roles,
                       robots=robots if "agents" in roles else (0, 0))
    if "router" in roles:
        launcher = Launcher(config, runs_root / "cosim" / f"{config.run}-{stamp}", text, out=out, share=share)
        return launcher.run()
    folder = (runs_root / "hosts" / f"{config.run}-{'-'.join(sorted(roles))}-{stamp}-{os.getpid()}").resolve()
    (folder / "logs").mkdir(parents=True, exist_ok=True)
    endpoint = connect or config.bus.router
    mcap = (recording or folder / "run.mcap").resolve()
    commands = member_commands(config, folder, mcap, folder / "world.npz")
    members = (["world"] if share.world else []) + (["recorder"] if share.recorder else []) + [
        f"robot{i}" for i in share.robot_indices(config.robots)]
    if share.recorder:
        commands["recorder"].append("--until-world-ends")
    os.environ[CONNECT_TIMEOUT_VARIABLE] = repr(config.bus.join_timeout_s)  # the router's host may start later
    processes = {member: _start_member(member, commands[member], config.bus.credentials, folder, endpoint) for member in members}
    print(f"phmarl host: started {', '.join(members)} for run {config.run!r} on {endpoint}; logs in {folder / 'logs'}",
          file=out, flush=True)
    codes = {}
    try:
        for member, popen in processes.items():
            codes[member] = popen.wait()
    except KeyboardInterrupt:
        for popen in processes.values():
            popen.terminate()
        raise
    for member, code in codes.items():
        print(f"phmarl host: {member} exited with code {code}", file=out)
    return {"folder": str(folder), "exit_codes": codes, "recording": str(mcap) if share.recorder else None}


def _start_member(member: str, arguments: list[str], credentials: str, folder: Path, endpoint: str) -> subprocess.Popen:
    environment = {**ONE_BLAS_THREAD, **os.environ, **(member_environment(Path(credentials), member) if credentials else {}),
                   ENDPOINT_VARIABLE: endpoint}
    name = "agent_" + member.removeprefix("robot") if member.startswith("robot") else member
    log = (folder / "logs" / f"{name}.log").open("w")
    return subprocess.Popen([sys.executable, "-m", *arguments], stdout=log, stderr=subprocess.STDOUT, env=environment,
                            start_new_session=True, preexec_fn=terminate_with_parent)


def run_ros2_driver(experiment: Path, connect: str | None = None, result: Path | None = None) -> dict:
    """``phmarl ros2-driver``: join the run as its world and drive its ROS 2 robots (world/ros2_driver.py) until the
    run's last tick; the world's result goes to the run's owner as any world's does."""
    import dataclasses
    import signal

    from bus.results import publish_result
    from bus.session import BusConfig, client_config, open_session
    from world.__main__ import result_archive
    from world.ros2_driver import Ros2Robots
    from world.server import WorldServer

    config, _ = load_experiment(experiment, {})
    if config.world.backend != "external":
        raise ConfigError(f"world.backend: {config.world.backend!r}; the ROS 2 driver is the world of an experiment "
                          f"with backend = \"external\"")
    os.environ.update({**member_environment(Path(config.bus.credentials), "world"),
                       CONNECT_TIMEOUT_VARIABLE: repr(config.bus.join_timeout_s)})  # the run may not be up yet
    world_config = dataclasses.replace(config.world_config(), mode="realtime")  # real robots do not wait
    ros_side = BusConfig(mode="client", listen=(), connect=tuple(config.ros2.connect),
                         connect_timeout_s=config.bus.join_timeout_s)
    with open_session(client_config(connect or config.bus.router)) as bus, open_session(ros_side) as ros:
        robots = Ros2Robots(config.robots, world_config.control_period_s, config.ros2, ros, bus, config.run,
                            start_timeout_s=world_config.start_deadline_s)
        server = WorldServer(world_config, bus, backend=robots)
        signal.signal(signal.SIGTERM, lambda *_: server.stop_requested.set())
        signal.signal(signal.SIGINT, lambda *_: server.stop_requested.set())
        run = server.run()
        archive = result_archive(run, world_config)
        publish_result(bus, config.run, "world", archive)
    if result is not None:
        result.write_bytes(archive)
    return {"ticks": run.ticks, "failed_robots": run.failed_robots, "undecodable_poses": robots.undecodable.tolist(),
            "accounting": run.accounting, "ros2": robots.transport_report or robots.transport.report()}
