"""Who may do what on a run's bus: every process a member with its own password, every key its owner's.

The launcher's router admits only the run's members (Zenoh's user-password authentication): ``world``,
``recorder`` and ``robot<i>`` for each robot, each with a random password made for this run. Its access
control (Zenoh's ACL, default deny) then lets each member publish only on its own keys:

    world      phmarl/<run>/world/**                 and its liveliness token
    robot<i>   phmarl/<run>/robot/<i>/**, .../net/links, and its liveliness token
    recorder   nothing but its liveliness token

while every member may subscribe to, and be delivered, anything of the run. A process without the
run's credentials cannot connect at all; a member cannot speak for another. So the key a sample
arrives on says who sent it (what bus/admission.py relies on), and what a member sends on its own
keys is still judged there.

The passwords travel to each child in its environment (``PHMARL_BUS_USER``, ``PHMARL_BUS_PASSWORD``;
readable only by the same user, unlike a command line) and in a dictionary file in a private folder
(mode 0700) that lives as long as the run.
"""

from __future__ import annotations

import os
import secrets
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from bus.keys import RunKeys

USER_VARIABLE, PASSWORD_VARIABLE = "PHMARL_BUS_USER", "PHMARL_BUS_PASSWORD"
MEMBER_RECEIVES = ["put", "delete", "reply", "query", "declare_subscriber", "declare_queryable", "liveliness_token",
                   "declare_liveliness_subscriber", "liveliness_query"]
"""What a member may be delivered (egress), and ask for (ingress), within the run's prefix."""
MEMBER_ASKS = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"]


def credentials_from_environment() -> tuple[str, str] | None:
    user, password = os.environ.get(USER_VARIABLE), os.environ.get(PASSWORD_VARIABLE)
    return (user, password) if user and password else None


@dataclass
class RunAccess:
    """The members of a run, their passwords, and the router's authentication and ACL for them."""

    run: str
    robots: int
    passwords: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.keys = RunKeys(self.run)
        for member in self.members:
            self.passwords.setdefault(member, secrets.token_urlsafe(24))
        self.folder = Path(tempfile.mkdtemp(prefix="phmarl-bus-"))  # 0700
        self.dictionary = self.folder / "users.txt"
        self.dictionary.touch(mode=0o600)
        self.dictionary.write_text("".join(f"{user}:{password}\n" for user, password in self.passwords.items()))

    @property
    def members(self) -> list[str]:
        return ["world", "recorder", *(f"robot{i}" for i in range(self.robots))]

    def owned_keys(self, member: str) -> list[str]:
        prefix = self.keys.prefix
        if member == "world":
            return [f"{prefix}/world/**", self.keys.liveliness("world")]
        if member == "recorder":
            return [self.keys.liveliness("recorder")]
        robot = int(member.removeprefix("robot"))
        return [f"{prefix}/robot/{robot}/**", self.keys.links, self.keys.liveliness("robot", robot)]

    def environment(self, member: str) -> dict[str, str]:
        """The variables a member's process needs to join the bus (bus.session.client_config reads them)."""
        return {USER_VARIABLE: member, PASSWORD_VARIABLE: self.passwords[member]}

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
            subjects.append({"id": member, "usernames": [member]})
            policies.append({"rules": ["receive", "ask", f"own_{member}"], "subjects": [member]})
        return {"transport/auth/usrpwd": {"dictionary_file": str(self.dictionary)},
                "access_control": {"enabled": True, "default_permission": "deny", "rules": rules,
                                   "subjects": subjects, "policies": policies}}

    def close(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> RunAccess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
