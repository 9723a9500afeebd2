"""Zenoh sessions built from our configuration, with safe defaults.

By default a session listens on loopback only (``tcp/127.0.0.1:0``, a free port) and multicast
scouting is off, so nothing leaves the machine and two experiments never discover each other.
Several hosts: give explicit ``listen`` and ``connect`` endpoints (and run one process in router
mode, the others in client mode connected to it). Runs are separated by their key namespace
(:mod:`bus.keys`) and by the run id in every message (:mod:`bus.codec`).

Publishers use congestion control BLOCK: DROP silently lost 3-22% of bursts on this machine
(REFERENCE.md section 5), and losses must come from the impairment layer only.
"""

from __future__ import annotations

import json
import socket
from dataclasses import dataclass, field

import zenoh

from configuration import ConfigError, choices


@dataclass(frozen=True)
class BusConfig:
    mode: str = field(default="peer", metadata=choices("peer", "client", "router"))
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
    """Endpoints to listen on; loopback by default. A client listens on nothing."""
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False

    def validate(self) -> None:
        for endpoint in (*self.listen, *self.connect):
            if "/" not in endpoint:
                raise ConfigError(f"listen/connect: {endpoint!r} is not a Zenoh endpoint like tcp/127.0.0.1:7447")
        if self.mode == "client" and not self.connect:
            raise ConfigError("connect: a client session needs at least one endpoint to connect to")


def free_tcp_endpoint(host: str = "127.0.0.1") -> str:
    """A loopback endpoint on a port that is free now (for routers of tests and local runs)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        return f"tcp/{host}:{probe.getsockname()[1]}"


def zenoh_config(config: BusConfig) -> zenoh.Config:
    zconfig = zenoh.Config()
    zconfig.insert_json5("mode", json.dumps(config.mode))
    listen = [] if config.mode == "client" else list(config.listen)
    zconfig.insert_json5("listen/endpoints", json.dumps(listen))
    zconfig.insert_json5("connect/endpoints", json.dumps(list(config.connect)))
    zconfig.insert_json5("scouting/multicast/enabled", json.dumps(config.multicast_scouting))
    return zconfig


def open_session(config: BusConfig = BusConfig()) -> zenoh.Session:
    """An open Zenoh session; close it (``with open_session(...) as session:``)."""
    return zenoh.open(zenoh_config(config))


def router_config(endpoint: str) -> BusConfig:
    return BusConfig(mode="router", listen=(endpoint,))


def client_config(endpoint: str) -> BusConfig:
    return BusConfig(mode="client", listen=(), connect=(endpoint,))


def declare_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
