"""The bus for several hosts: mutual TLS with a run's own CA, passwords, and an ACL that asks for both names.

A real Zenoh router (in this process) with the run's certificates (phmarl bus-credentials) and access
control, and real client sessions: what each may open, and what of its puts arrives.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
import zenoh

from bus.access import RunAccess
from bus.credentials import make_credentials, member_credentials, read_passwords
from bus.keys import RunKeys
from bus.session import BusConfig, free_tcp_endpoint, open_session, router_config, zenoh_config
from configuration import ConfigError

pytestmark = pytest.mark.integration  # runs over mutual TLS: make test-all

RUN, ROBOTS = "secured", 2


@pytest.fixture(scope="module")
def credentials(tmp_path_factory) -> Path:
    return make_credentials(tmp_path_factory.mktemp("bus") / "creds", ROBOTS, ["127.0.0.1"])


@pytest.fixture
def router(credentials):
    endpoint = free_tcp_endpoint().replace("tcp/", "tls/")
    access = RunAccess(RUN, ROBOTS, credentials=credentials, tls=True)
    arrived: list[tuple[str, bytes]] = []
    with access, open_session(router_config(endpoint, credentials), access.router_settings()) as session:
        subscriber = session.declare_subscriber(RunKeys(RUN).everything,
                                                lambda s: arrived.append((str(s.key_expr), s.payload.to_bytes())))
        yield endpoint, arrived
        subscriber.undeclare()


def client(endpoint: str, folder: Path, user: str | None, certificate_of: str | None) -> zenoh.Session:
    tls = {"root_ca": str(folder / "ca.pem")}
    if certificate_of is not None:
        tls.update(certificate=str(folder / f"{certificate_of}.pem"), private_key=str(folder / f"{certificate_of}.key"))
    password = member_credentials(folder, user).password if user else ""
    config = zenoh_config(BusConfig(mode="client", listen=(), connect=(endpoint,), user=user or "", password=password,
                                    **tls))
    config.insert_json5("connect/timeout_ms", "3000")
    return zenoh.open(config)


def put_and_collect(session: zenoh.Session, key: str, arrived: list, payload: bytes = b"x") -> bool:
    session.put(key, payload)
    time.sleep(0.5)
    return any(k == key and p == payload for k, p in arrived)


def test_a_member_with_its_own_certificate_and_password_publishes_on_its_keys(router, credentials):
    endpoint, arrived = router
    with client(endpoint, credentials, "robot0", "robot0") as session:
        assert put_and_collect(session, RunKeys(RUN).command(0), arrived)


def test_a_robots_credentials_cannot_publish_another_robots_command(router, credentials):
    endpoint, arrived = router
    with client(endpoint, credentials, "robot1", "robot1") as session:
        assert not put_and_collect(session, RunKeys(RUN).command(0), arrived)
        assert put_and_collect(session, RunKeys(RUN).command(1), arrived)  # its own still goes through


def test_a_password_with_another_members_certificate_is_denied_everything(router, credentials):
    endpoint, arrived = router
    with client(endpoint, credentials, "robot0", "robot1") as session:  # robot0's password, robot1's certificate
        assert not put_and_collect(session, RunKeys(RUN).command(0), arrived)
        assert not put_and_collect(session, RunKeys(RUN).command(1), arrived)


@pytest.mark.parametrize("user, certificate", [(None, "robot0"), ("robot0", None), (None, None)],
                         ids=["certificate without password", "password without certificate", "neither"])
def test_a_client_missing_a_credential_is_refused(router, credentials, user, certificate):
    endpoint, _ = router
    with pytest.raises(zenoh.ZError):
        client(endpoint, credentials, user, certificate).close()


def test_a_plain_tcp_client_cannot_reach_a_tls_router(router):
    endpoint, _ = router
    config = zenoh_config(BusConfig(mode="client", listen=(), connect=(endpoint.replace("tls/", "tcp/"),)))
    config.insert_json5("connect/timeout_ms", "2000")
    with pytest.raises(zenoh.ZError):
        zenoh.open(config).close()


def test_a_certificate_of_another_ca_is_refused(router, credentials, tmp_path):
    endpoint, _ = router
    stranger = make_credentials(tmp_path / "other", ROBOTS, ["127.0.0.1"])
    for name in ("robot0.pem", "robot0.key"):
        (tmp_path / name).write_bytes((stranger / name).read_bytes())
    config = zenoh_config(BusConfig(mode="client", listen=(), connect=(endpoint,), user="robot0",
                                    password=member_credentials(credentials, "robot0").password,
                                    root_ca=str(credentials / "ca.pem"), certificate=str(tmp_path / "robot0.pem"),
                                    private_key=str(tmp_path / "robot0.key")))
    config.insert_json5("connect/timeout_ms", "2000")
    with pytest.raises(zenoh.ZError):
        zenoh.open(config).close()


def test_credentials_files_are_private_and_cover_every_member(credentials):
    assert sorted(read_passwords(credentials)) == ["recorder", "robot0", "robot1", "world"]
    for path in credentials.iterdir():
        if path.suffix in (".key", ".password") or path.name == "users.txt":
            assert path.stat().st_mode & 0o077 == 0, path
    assert credentials.stat().st_mode & 0o077 == 0


def test_credentials_are_never_written_into_a_folder_that_holds_something(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    tmp_path.chmod(0o755)
    with pytest.raises(ConfigError, match="not an empty folder"):
        make_credentials(tmp_path, ROBOTS, ["127.0.0.1"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    assert tmp_path.stat().st_mode & 0o777 == 0o755  # left as it was, not made private


def test_a_folder_made_for_fewer_robots_is_a_clear_error(credentials):
    with pytest.raises(ConfigError, match="robot2"):
        RunAccess(RUN, 3, credentials=credentials)


def test_a_tls_router_in_the_experiment_without_credentials_names_the_key(tmp_path):
    from agents.experiment import RunBusConfig
    from configuration import from_mapping

    with pytest.raises(ConfigError, match="bus.credentials"):
        from_mapping(RunBusConfig, {"router": "tls/10.0.0.1:7447"})
    with pytest.raises(ConfigError, match="bus.router"):
        from_mapping(RunBusConfig, {"router": "10.0.0.1:7447"})
    assert json.dumps(from_mapping(RunBusConfig, {"router": "tcp/10.0.0.1:7447"}).listen_endpoints) == '["tcp/10.0.0.1:7447"]'


def test_signed_messages_over_several_hosts_are_refused_naming_the_key(tmp_path):
    from agents.hosts import run_host
    from configuration import ConfigError
    experiment = tmp_path / "hosts.toml"
    experiment.write_text('[bus]\nrouter = "tcp/127.0.0.1:7447"\nsigned = true\n')
    with pytest.raises(ConfigError, match="bus.signed"):
        run_host(experiment, ["agents"], None, None)
