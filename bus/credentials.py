"""A run's certificates and passwords in one folder, for a bus that spans several hosts.

    phmarl bus-credentials --robots 8 --host 10.0.0.1 --out bus-credentials/

makes, for every member of the run (``world``, ``recorder``, ``robot<i>``, and ``router``):

    ca.pem                  the run's own certificate authority (self-signed, ECDSA P-256)
    ca.key                  its private key (keep it, or delete it once the certificates are made)
    router.pem, router.key  the router's certificate, valid for every ``--host`` name or address
    <member>.pem/.key       a client certificate per member (mutual TLS: the router admits only these)
    <member>.password       the member's password (Zenoh user-password authentication)
    users.txt               ``member:password`` lines: the router's dictionary

Every file is readable by its owner only (0600). Give each host the CA, its own members' files and,
on the router's host, users.txt and the router's pair; the experiment file's ``[bus] credentials``
names the folder. The certificates are for rehearsing on one's own hosts; a lab with its own PKI
puts its certificates in the same places.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from configuration import ConfigError

ROUTER = "router"
VALIDITY_DAYS = 30


def members(robots: int) -> list[str]:
    """The run's members: the world, the recorder and each robot (bus/access.py)."""
    return ["world", "recorder", *(f"robot{i}" for i in range(robots))]


def _name(common_name: str):
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "phmarl-testbed"),
                      x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _write_private(path: Path, data: bytes) -> None:
    path.touch(mode=0o600)
    os.chmod(path, 0o600)
    path.write_bytes(data)


def _alternative_names(hosts: list[str]):
    from cryptography import x509

    names = []
    for host in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(names)


def make_credentials(folder: Path, robots: int, hosts: list[str]) -> Path:
    """Write the folder described in the module docstring; ``hosts``: the router's names and addresses."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec

    if not hosts:
        raise ConfigError("--host: give the router's address or name (several --host for several)")
    folder = Path(folder)
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise ConfigError(f"--out: {folder} exists and is not an empty folder; the credentials go into a new one "
                          f"(nothing there is overwritten or made private)")
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    now = datetime.datetime.now(datetime.timezone.utc) - datetime.timedelta(minutes=5)
    until = now + datetime.timedelta(days=VALIDITY_DAYS)

    def pem_key(key) -> bytes:
        return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                 serialization.NoEncryption())

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = _name("phmarl-testbed run CA")
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(now).not_valid_after(until)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                       content_commitment=False, key_encipherment=False, data_encipherment=False,
                                       key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    (folder / "ca.pem").write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    _write_private(folder / "ca.key", pem_key(ca_key))

    def issue(common_name: str, alternative_names, server: bool) -> None:
        key = ec.generate_private_key(ec.SECP256R1())
        usage = x509.oid.ExtendedKeyUsageOID.SERVER_AUTH if server else x509.oid.ExtendedKeyUsageOID.CLIENT_AUTH
        certificate = (x509.CertificateBuilder().subject_name(_name(common_name)).issuer_name(ca_name)
                       .public_key(key.public_key()).serial_number(x509.random_serial_number())
                       .not_valid_before(now).not_valid_after(until)
                       .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                       .add_extension(alternative_names, critical=False)
                       .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
                       .sign(ca_key, hashes.SHA256()))
        (folder / f"{common_name}.pem").write_bytes(certificate.public_bytes(serialization.Encoding.PEM))
        _write_private(folder / f"{common_name}.key", pem_key(key))

    issue(ROUTER, _alternative_names(hosts), server=True)
    passwords = {}
    for member in members(robots):
        issue(member, x509.SubjectAlternativeName([x509.DNSName(member)]), server=False)
        passwords[member] = secrets.token_urlsafe(24)
        _write_private(folder / f"{member}.password", (passwords[member] + "\n").encode())
    _write_private(folder / "users.txt", "".join(f"{m}:{p}\n" for m, p in passwords.items()).encode())
    return folder


@dataclass(frozen=True)
class MemberCredentials:
    """What one member needs to join a run's bus: its name, password and, for TLS, its files."""

    member: str
    password: str
    root_ca: Path | None = None
    certificate: Path | None = None
    private_key: Path | None = None


def member_credentials(folder: Path, member: str) -> MemberCredentials:
    """A member's credentials from a folder of :func:`make_credentials` (an error names the missing file)."""
    folder = Path(folder)
    password_file = folder / f"{member}.password"
    if not password_file.is_file():
        raise ConfigError(f"bus.credentials: {password_file} is missing (make the folder with phmarl bus-credentials)")
    tls = [folder / "ca.pem", folder / f"{member}.pem", folder / f"{member}.key"]
    present = [path.is_file() for path in tls]
    if any(present) and not all(present):
        missing = [str(path) for path, here in zip(tls, present) if not here]
        raise ConfigError(f"bus.credentials: {', '.join(missing)} missing for member {member!r}")
    return MemberCredentials(member, password_file.read_text().strip(), *(tls if all(present) else (None, None, None)))


def read_passwords(folder: Path) -> dict[str, str]:
    """The router's dictionary (users.txt) as member -> password."""
    path = Path(folder) / "users.txt"
    if not path.is_file():
        raise ConfigError(f"bus.credentials: {path} is missing (the router's host needs users.txt)")
    passwords = {}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip():
            user, separator, password = line.partition(":")
            if not separator or not user or not password:
                raise ConfigError(f"bus.credentials: {path} line {number} is not member:password")
            passwords[user] = password
    return passwords
