"""Zenoh sessions built from our configuration, with safe defaults.

By default a session listens on loopback only (``tcp/127.0.0.1:0``, a free port) and multicast
scouting is off, so nothing leaves the machine and two experiments never discover each other.
Several hosts: give explicit ``listen`` and ``connect`` endpoints (and run one process in router
mode, the others in client mode connected to it). Runs are separated by their key namespace
(:mod:`bus.keys`) and by the run id in every message (:mod:`bus.codec`).

A run's router admits only the run's members (bus/access.py): a client session joins with the
user and password of its member (``user``/``password``, by default from ``PHMARL_BUS_USER`` and
``PHMARL_BUS_PASSWORD``, which the launcher gives each child).

Publishers use congestion control BLOCK: DROP silently lost 3-22% of bursts on this machine
(REFERENCE.md section 5), and losses must come from the impairment layer only.
"""

from __future__ import annotations

import json
import os
import socket
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from bus.access import CREDENTIALS_VARIABLE, credentials_from_environment
from bus.credentials import member_credentials
from bus.signing import Signer, process_signer
from configuration import ConfigError, choices

CONNECT_TIMEOUT_VARIABLE = "PHMARL_BUS_CONNECT_TIMEOUT_S"
ENDPOINT_VARIABLE = "PHMARL_BUS_ENDPOINT"
"""The run's router endpoint for a member started without ``--connect``: launchers pass it in the environment, so that the
port is not on any command line (``ps`` shows those to every user)."""
ENDPOINT_HELP = f"endpoint of the run's router, e.g. tcp/127.0.0.1:7447 (default: ${ENDPOINT_VARIABLE})"


def member_endpoint(given: str | None) -> str:
    """``--connect`` as given, else the environment's ``PHMARL_BUS_ENDPOINT``; neither is a one-line error."""
    endpoint = given or os.environ.get(ENDPOINT_VARIABLE, "")
    if not endpoint:
        raise ConfigError(f"--connect: no endpoint given and ${ENDPOINT_VARIABLE} is not set")
    return endpoint


def uses_tls(endpoints) -> bool:
    """Whether any of the Zenoh ``endpoints`` is a ``tls/`` one."""
    return any(endpoint.startswith("tls/") for endpoint in endpoints)


@dataclass(frozen=True)
class BusConfig:
    mode: str = field(default="peer", metadata=choices("peer", "client", "router"))
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
    """Endpoints to listen on; loopback by default. A client listens on nothing."""
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False
    user: str = ""
    password: str = ""
    """A member's credentials for a router that authenticates (bus/access.py); empty: none."""
    connect_timeout_s: float = 0.0
    """How long opening a client session keeps trying to reach its router (0: fail at once)."""
    root_ca: str = ""
    certificate: str = ""
    private_key: str = ""
    """TLS (``tls/`` endpoints, bus/credentials.py): the run's CA and this session's certificate and key (a
    router's server pair, a client's own pair for mutual TLS); empty: no TLS."""

    def validate(self) -> None:
        for endpoint in (*self.listen, *self.connect):
            if "/" not in endpoint:
                raise ConfigError(f"listen/connect: {endpoint!r} is not a Zenoh endpoint like tcp/127.0.0.1:7447")
        if self.mode == "client" and not self.connect:
            raise ConfigError("connect: a client session needs at least one endpoint to connect to")
        if uses_tls((*self.listen, *self.connect)) and not (self.root_ca and self.certificate and self.private_key):
            raise ConfigError("credentials: a tls/ endpoint needs the run's CA, a certificate and a key "
                              "(bus.credentials, made by phmarl bus-credentials)")


def free_tcp_endpoint(host: str = "127.0.0.1") -> str:
    """A loopback endpoint on a port that is free now (for routers of tests and local runs)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        return f"tcp/{host}:{probe.getsockname()[1]}"


def zenoh_config(config: BusConfig, settings: dict[str, object] | None = None) -> zenoh.Config:
    """``settings``: further Zenoh entries, path -> value (a router's authentication and access control)."""
    zconfig = zenoh.Config()
    zconfig.insert_json5("mode", json.dumps(config.mode))
    listen = [] if config.mode == "client" else list(config.listen)
    zconfig.insert_json5("listen/endpoints", json.dumps(listen))
    zconfig.insert_json5("connect/endpoints", json.dumps(list(config.connect)))
    zconfig.insert_json5("scouting/multicast/enabled", json.dumps(config.multicast_scouting))
    if config.connect_timeout_s > 0:
        zconfig.insert_json5("connect/timeout_ms", json.dumps(int(config.connect_timeout_s * 1e3)))
    if config.user:
        zconfig.insert_json5("transport/auth/usrpwd", json.dumps({"user": config.user, "password": config.password}))
    if config.root_ca:
        side = "listen" if config.mode == "router" else "connect"
        tls = {"root_ca_certificate": config.root_ca, f"{side}_certificate": config.certificate,
               f"{side}_private_key": config.private_key, "enable_mtls": True}
        for key, value in tls.items():
            zconfig.insert_json5(f"transport/link/tls/{key}", json.dumps(value))
    for path, value in (settings or {}).items():
        zconfig.insert_json5(path, json.dumps(value))
    return zconfig


class BusUnreachable(RuntimeError, zenoh.ZError):
    """A session that could not be opened: its router unreachable, or its credentials refused. A RuntimeError, so
    that a command reports it in one line; still a zenoh.ZError for callers that expect Zenoh's own."""


def open_session(config: BusConfig = BusConfig(), settings: dict[str, object] | None = None) -> zenoh.Session:
    """An open Zenoh session; close it (``with open_session(...) as session:``)."""
    try:
        return zenoh.open(zenoh_config(config, settings))
    except zenoh.ZError as error:
        endpoints = ", ".join(config.connect if config.mode == "client" else config.listen)
        waited = f" within {config.connect_timeout_s:g} s" if config.connect_timeout_s else ""
        raise BusUnreachable(f"cannot open a {config.mode} session on {endpoints}{waited} (router not up, address "
                             f"unreachable or taken, or credentials refused): {str(error).split(' at ')[0]}") from None


def router_config(endpoint: str | tuple[str, ...], credentials_folder: str | Path | None = None) -> BusConfig:
    """A router listening on ``endpoint`` (one or several); TLS with the router's pair of ``credentials_folder``."""
    listen = (endpoint,) if isinstance(endpoint, str) else tuple(endpoint)
    tls = {}
    if credentials_folder:
        folder = Path(credentials_folder)
        tls = {"root_ca": str(folder / "ca.pem"), "certificate": str(folder / "router.pem"),
               "private_key": str(folder / "router.key")}
    return BusConfig(mode="router", listen=listen, **tls)


def client_config(endpoint: str, credentials: tuple[str, str] | None = None) -> BusConfig:
    """A client of ``endpoint``, joining with ``credentials`` (default: the member's from the environment, and
    for TLS the member's files in the folder ``PHMARL_BUS_CREDENTIALS`` names). ``PHMARL_BUS_CONNECT_TIMEOUT_S``:
    how long to keep trying to reach the router (a member on another host may start before it)."""
    user, password = credentials or credentials_from_environment() or ("", "")
    tls = {}
    folder = os.environ.get(CREDENTIALS_VARIABLE)
    if folder and user:
        member = member_credentials(Path(folder), user)
        if member.root_ca is not None:
            tls = {"root_ca": str(member.root_ca), "certificate": str(member.certificate),
                   "private_key": str(member.private_key)}
    wait_s = float(os.environ.get(CONNECT_TIMEOUT_VARIABLE, "0") or 0)
    return BusConfig(mode="client", listen=(), connect=(endpoint,), user=user, password=password,
                     connect_timeout_s=wait_s, **tls)


class SignedPublisher:
    """A publisher that appends its process's signature to every payload (bus/signing.py)."""

    def __init__(self, publisher: zenoh.Publisher, signer: Signer):
        self._publisher, self._signer = publisher, signer

    def put(self, payload, **options) -> None:
        self._publisher.put(self._signer.sign(bytes(payload)), **options)

    def __getattr__(self, name: str):
        return getattr(self._publisher, name)


def declare_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher | SignedPublisher:
    """A publisher on ``key``; in a member of a signed run, one that signs every sample."""
    publisher = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    signer = process_signer()
    return publisher if signer is None else SignedPublisher(publisher, signer)
