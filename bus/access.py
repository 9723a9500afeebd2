"""Who may do what on a run's bus: every process a member with its own password, every key its owner's.

The launcher's router admits only the run's members (Zenoh's user-password authentication): ``world``,
``recorder`` and ``robot<i>`` for each robot, each with a random password made for this run. Its access
control (Zenoh's ACL, default deny) then lets each member publish only on its own keys:

    world      phmarl/<run>/world/**                 and its liveliness token
    robot<i>   phmarl/<run>/robot/<i>/** (its rounds, commands and link reports) and its liveliness token
    recorder   nothing but its liveliness token

and each its own result for the run's owner (``phmarl-results/<run>/<member>``, bus/results.py),

while every member may subscribe to, and be delivered, anything of the run. A process without the
run's credentials cannot connect at all; a member cannot speak for another. So the key a sample
arrives on says who sent it (what bus/admission.py relies on), and what a member sends on its own
keys is still judged there.

The passwords travel to each child in its environment (``PHMARL_BUS_USER``, ``PHMARL_BUS_PASSWORD``;
readable only by the same user, unlike a command line) and in a dictionary file in a private folder
(mode 0700) that lives as long as the run.

Several hosts: the passwords, and the certificates for mutual TLS, come from a folder made once by
``phmarl bus-credentials`` (bus/credentials.py) that every host holds its share of; its path
travels as ``PHMARL_BUS_CREDENTIALS``. With TLS a member is identified twice, and the ACL asks for
both: its user name and its certificate's common name must be the member's.
"""

from __future__ import annotations

import os
import secrets
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from bus.credentials import member_credentials, members, read_passwords
from bus.keys import RunKeys
from configuration import ConfigError

USER_VARIABLE, PASSWORD_VARIABLE = "PHMARL_BUS_USER", "PHMARL_BUS_PASSWORD"
CREDENTIALS_VARIABLE = "PHMARL_BUS_CREDENTIALS"
ACCEPT_TIMEOUT_MS = 2000
"""A connection that has not authenticated within this is dropped by the router (Zenoh's default: 10 s)."""
ACCEPT_PENDING = 4096
"""Connections the router holds open while they authenticate (Zenoh's default: 100, which 110 idle sockets fill)."""
MEMBER_RECEIVES = ["put", "delete", "reply", "query", "declare_subscriber", "declare_queryable", "liveliness_token",
                   "declare_liveliness_subscriber", "liveliness_query"]
"""What a member may be delivered (egress), and ask for (ingress), within the run's prefix."""
MEMBER_ASKS = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"]


def member_environment(folder: Path, member: str) -> dict[str, str]:
    """The variables a member's process needs to join a run whose credentials are in ``folder``
    (bus/credentials.py), as :meth:`RunAccess.environment` gives them to the launcher's children."""
    return {USER_VARIABLE: member, PASSWORD_VARIABLE: member_credentials(Path(folder), member).password,
            CREDENTIALS_VARIABLE: str(Path(folder).resolve())}


def credentials_from_environment() -> tuple[str, str] | None:
    user, password = os.environ.get(USER_VARIABLE), os.environ.get(PASSWORD_VARIABLE)
    return (user, password) if user and password else None


@dataclass
class RunAccess:
    """The members of a run, their passwords, and the router's authentication and ACL for them."""

    run: str
    robots: int
    passwords: dict[str, str] = field(default_factory=dict)
    credentials: Path | None = None
    """A folder of bus/credentials.py (several hosts, TLS): its passwords and certificates; None: random
    passwords for this run only, and no TLS."""
    tls: bool = False
    """The router speaks TLS (its endpoints are ``tls/``): members are then known by their certificates too."""

    def __post_init__(self) -> None:
        self.keys = RunKeys(self.run)
        if self.tls and self.credentials is None:
            raise ConfigError("bus.credentials: a tls/ router needs the run's certificates (phmarl bus-credentials)")
        if self.credentials is not None:
            self.credentials = Path(self.credentials).resolve()
            known = read_passwords(self.credentials)
            missing = [member for member in self.members if member not in known]
            if missing:
                raise ConfigError(f"bus.credentials: {self.credentials}/users.txt has no password for {', '.join(missing)} "
                                  f"(made for fewer robots?)")
            self.passwords.update({member: known[member] for member in self.members})
        for member in self.members:
            self.passwords.setdefault(member, secrets.token_urlsafe(24))
        self.folder = Path(tempfile.mkdtemp(prefix="phmarl-bus-"))  # 0700
        self.dictionary = self.folder / "users.txt"
        self.dictionary.touch(mode=0o600)
        self.dictionary.write_text("".join(f"{user}:{password}\n" for user, password in self.passwords.items()))

    @property
    def members(self) -> list[str]:
        return members(self.robots)

    def owned_keys(self, member: str) -> list[str]:
        prefix, result = self.keys.prefix, self.keys.result(member)
        if member == "world":
            return [f"{prefix}/world/**", self.keys.liveliness("world"), result]
        if member == "recorder":
            return [self.keys.liveliness("recorder"), result]
        robot = int(member.removeprefix("robot"))
        return [f"{prefix}/robot/{robot}/**", self.keys.liveliness("robot", robot), result]

    def environment(self, member: str) -> dict[str, str]:
        """The variables a member's process needs to join the bus (bus.session.client_config reads them)."""
        variables = {USER_VARIABLE: member, PASSWORD_VARIABLE: self.passwords[member]}
        if self.credentials is not None:
            variables[CREDENTIALS_VARIABLE] = str(self.credentials)
        return variables

    def router_settings(self) -> dict[str, object]:
        """Zenoh configuration entries (path -> value) for the run's router."""
        everything = f"{self.keys.prefix}/**"
        rules = [{"id": "receive", "permission": "allow", "flows": ["egress"], "messages": MEMBER_RECEIVES,
                  "key_exprs": [everything]},
                 {"id": "ask", "permission": "allow", "flows": ["ingress"], "messages": MEMBER_ASKS,
                  "key_exprs": [everything]}]
        subjects, policies = [], []
        for member in self.members:
            rules.append({"id": f"own_{member}", "permission": "allow", "flows": ["ingress"],
                          "messages": ["put", "delete", "liveliness_token"], "key_exprs": self.owned_keys(member)})
            subjects.append({"id": member, "usernames": [member], **({"cert_common_names": [member]} if self.tls else {})})
            policies.append({"rules": ["receive", "ask", f"own_{member}"], "subjects": [member]})
        return {"transport/auth/usrpwd": {"dictionary_file": str(self.dictionary)},
                "transport/unicast/accept_timeout": ACCEPT_TIMEOUT_MS, "transport/unicast/accept_pending": ACCEPT_PENDING,
                "access_control": {"enabled": True, "default_permission": "deny", "rules": rules,
                                   "subjects": subjects, "policies": policies}}

    def close(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> RunAccess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
