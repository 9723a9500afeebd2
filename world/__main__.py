"""``python -m world``: the world server as its own process (world/contract.py)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from bus.results import publish_result
from bus.signing import take_key_from_stdin
from bus.session import ENDPOINT_HELP, client_config, member_endpoint, open_session
from configuration import ConfigError, from_mapping, to_mapping
from configuration.toml_files import read_toml
from world.contract import WorldConfig
from world.server import WorldRun, WorldServer


def result_archive(result: WorldRun, config: WorldConfig) -> bytes:
    """The run's poses and report as ``.npz`` bytes (what ``--result`` writes and the run's owner receives)."""
    import io

    import numpy as np

    buffer = io.BytesIO()
    np.savez(buffer, poses=result.poses, goals=result.goals, alive=result.alive, commands=result.commands,
             report=json.dumps({"config": to_mapping(config), "ticks": result.ticks, "accounting": result.accounting,
                                "failed_robots": result.failed_robots, "inbox_drops": result.inbox_drops}))
    return buffer.getvalue()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m world", description="the world server of a co-simulation")
    parser.add_argument("--connect", default=None, help=ENDPOINT_HELP)
    parser.add_argument("--config", type=Path, default=None, help="TOML table of WorldConfig fields")
    parser.add_argument("--config-json", default=None, help="the same as a JSON object (what the launcher passes)")
    parser.add_argument("--run", default=None)
    parser.add_argument("--robots", type=int, default=None)
    parser.add_argument("--backend", choices=("pybullet", "kinematic"), default=None)
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default=None)
    parser.add_argument("--ticks", type=int, default=None)
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--gui", action="store_true")
    parser.add_argument("--result", type=Path, default=None, help="write the run's poses and report here (.npz)")
    args = parser.parse_args(argv)
    data = read_toml(args.config) if args.config else {}
    if args.config_json:
        data.update(json.loads(args.config_json))
    overrides = {"run": args.run, "n_robots": args.robots, "backend": args.backend, "mode": args.mode,
                 "ticks": args.ticks, "seed": args.seed, "gui": args.gui or None}
    data.update({k: v for k, v in overrides.items() if v is not None})
    try:
        config = from_mapping(WorldConfig, data)
    except ConfigError as error:
        print(f"python -m world: error: {error}", file=sys.stderr)
        return 2
    take_key_from_stdin()  # a signed run: the world's key, from its launcher
    with open_session(client_config(member_endpoint(args.connect))) as session:
        server = WorldServer(config, session)
        signal.signal(signal.SIGTERM, lambda *_: server.stop_requested.set())
        signal.signal(signal.SIGINT, lambda *_: server.stop_requested.set())
        result = server.run()
        archive = result_archive(result, config)
        publish_result(session, config.run, "world", archive)
    if args.result is not None:
        args.result.write_bytes(archive)
    print(json.dumps({"ticks": result.ticks, "accounting": result.accounting, "failed_robots": result.failed_robots}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
