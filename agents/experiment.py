"""An experiment file: everything a co-simulation run needs, validated, with the default main job.

    run = "cosim"                                   # run name: the bus namespace (A-Z a-z 0-9 _ -)
    checkpoint = "checkpoints/robotarium_learned_heard_pairs"
    robots = 8
    profile = "paper"                               # impairment profile: built-in name or TOML path
    seed = 0                                        # starts, goals and impairment decisions
    r_comm_m = 0.75                                 # default: the checkpoint's deployment radius
    round_deadline_s = 2.0                          # how long an agent waits for its peers in a round
    barrier_certificate = true                      # each agent filters its own command (decentralised certificate)
    record = true                                   # write run.mcap
    [world]                                         # world/contract.py WorldConfig (run, n_robots, seed: from above)
    backend = "pybullet"                            # or "kinematic", or "external": a driver of real robots joins
    mode = "lockstep"
    ticks = 900
    [bus]                                           # several hosts (docs/hosts.md)
    router = "tls/10.0.0.1:7447"                    # where every member connects; empty: a loopback router of the run's own
    listen = ["tls/0.0.0.0:7447"]                   # what the router listens on (empty: router)
    credentials = "bus-credentials"                 # phmarl bus-credentials' folder: passwords, and certificates for tls/
    join_timeout_s = 120                            # how long the run's owner waits for members on other hosts
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path

from bus.impairment.profile_files import load_profile
from bus.keys import check_run_name
from bus.session import uses_tls
from configuration import ConfigError, bounds, project_path
from controllers.robot_runtime import deployment_r_comm_m
from world.contract import WorldConfig
from world.ros2_driver import Ros2Config

DEFAULT_CHECKPOINT = "checkpoints/robotarium_learned_heard_pairs"
DEFAULT_EXPERIMENT = "experiments/cosim_default.toml"
"""What ``phmarl cosim`` runs with no experiment file: the main job (README), the default policy for 1800 ticks."""


@dataclass(frozen=True)
class RunBusConfig:
    """The ``[bus]`` table: where a run's router is, and how its members prove who they are."""

    router: str = ""
    """The endpoint every member connects to, e.g. ``tls/10.0.0.1:7447``; empty: the launcher opens a router
    on a free loopback port (one host)."""
    listen: tuple[str, ...] = ()
    """The router's own listen endpoints (``tls/0.0.0.0:7447``); empty: ``router``."""
    credentials: str = ""
    """A folder made by ``phmarl bus-credentials`` (bus/credentials.py): the members' passwords and, for
    ``tls/`` endpoints, the certificates for mutual TLS; empty: random passwords for this run, no TLS."""
    join_timeout_s: float = field(default=120.0, metadata=bounds(1.0, 3600.0))
    """How long the run's owner waits for the world, and for results, from members it did not start."""
    signed: bool = False
    """Every member signs what it publishes with a key only its process holds, and receivers verify (bus/signing.py):
    then not even a process with a member's password can write that member's slots. One host only, for now."""

    def validate(self) -> None:
        for endpoint in (self.router, *self.listen):
            if endpoint and not re.match(r"^(tcp|tls|udp|quic)/[^/]+:\d+$", endpoint):
                raise ConfigError(f"bus.router/listen: {endpoint!r} is not an endpoint like tls/10.0.0.1:7447")
        if self.listen and not self.router:
            raise ConfigError("bus.listen: give bus.router too (the endpoint the members connect to)")
        tls = uses_tls((self.router, *self.listen))
        if tls and not self.credentials:
            raise ConfigError("bus.credentials: a tls/ router needs the run's certificates (phmarl bus-credentials)")
        if self.credentials and not Path(self.credentials).is_dir():
            raise ConfigError(f"bus.credentials: {self.credentials!r} is not a folder (make it with phmarl bus-credentials)")
        if tls and not (Path(self.credentials) / "ca.pem").is_file():
            raise ConfigError(f"bus.credentials: {self.credentials!r} holds no ca.pem: it was made without certificates")

    @property
    def listen_endpoints(self) -> tuple[str, ...]:
        return self.listen or (self.router,)


@dataclass(frozen=True)
class ExperimentConfig:
    run: str = "cosim"
    checkpoint: str = DEFAULT_CHECKPOINT
    robots: int = field(default=8, metadata=bounds(1, 50))
    profile: str = "paper"
    seed: int = field(default=0, metadata=bounds(0, 2**31 - 1))
    r_comm_m: float | None = field(default=None, metadata=bounds(1e-3, 100.0))
    """None: the radius the checkpoint records for deployment (checkpoint.json config.deployment.r_comm_m), else 0.75."""
    round_deadline_s: float = field(default=2.0, metadata=bounds(1e-3, 600.0))
    barrier_certificate: bool = True
    """Each agent passes its command through its share of the barrier certificate, knowing every pose
    from the world's tick (``controllers.barrier_certificates.filter_robot_command``), as robots on
    the Robotarium run behind one; false: the policy's commands as they are."""
    record: bool = True
    world: WorldConfig = WorldConfig(ticks=900)
    bus: RunBusConfig = RunBusConfig()
    ros2: Ros2Config = Ros2Config()
    """Robots on ROS 2 (world.backend = "external" with ``phmarl ros2-driver``, world/ros2_driver.py)."""

    def validate(self) -> None:
        try:
            check_run_name(self.run)
        except ValueError as error:
            raise ConfigError(str(error)) from None
        load_profile(self.profile)  # a malformed or missing profile is an error here, not in every agent
        if not (project_path(self.checkpoint) / "weights.npz").is_file():
            raise ConfigError(f"checkpoint: {self.checkpoint!r} is not a checkpoint folder (no weights.npz)")
        if self.world.backend == "external" and not (self.bus.router and self.bus.credentials):
            raise ConfigError("world.backend: \"external\" needs bus.router and bus.credentials, so that the driver "
                              "knows where to join and with what (phmarl bus-credentials)")
        defaults = WorldConfig()
        for key, own in (("run", "run"), ("n_robots", "robots"), ("seed", "seed")):
            given = getattr(self.world, key)
            if given != getattr(defaults, key) and given != getattr(self, own):
                raise ConfigError(f"world.{key}: set it as the experiment's {own} instead")

    def resolved(self) -> "ExperimentConfig":
        """This config with the checkpoint's path resolved (``configuration.project_path``) and r_comm_m filled in
        from the checkpoint when it was left out."""
        checkpoint = project_path(self.checkpoint)
        r_comm_m = deployment_r_comm_m(checkpoint) if self.r_comm_m is None else self.r_comm_m
        return dataclasses.replace(self, checkpoint=str(checkpoint), r_comm_m=r_comm_m)

    def world_config(self) -> WorldConfig:
        return dataclasses.replace(self.world, run=self.run, n_robots=self.robots, seed=self.seed)
