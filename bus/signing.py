"""Signed messages: each member signs what it publishes with a key only its own process holds, receivers verify.

The router's access control already makes a key say which member sent a sample (bus/access.py). What it cannot
tell apart is two processes holding that member's password: a process that read robot 1's environment can write
robot 1's slots ahead of robot 1's agent (docs/bus.md, "What parsing cannot do"). With ``[bus] signed = true``:

- the launcher makes an Ed25519 key pair per member for the run;
- each member's private key reaches its process on its standard input, once, at start, and stays in its memory
  only (never in its environment, on its command line or on disk);
- every member gets all public keys in its environment (``PHMARL_BUS_VERIFY_KEYS``, JSON member -> base64),
  and the run folder keeps them (``signing_keys.json``) for replay;
- ``bus.session.declare_publisher`` appends the 64-byte signature of the payload to every sample the process
  publishes, and ``bus.admission.Admission`` verifies it against the public key of the member the key names
  before it decodes anything (``unsigned``: no valid signature; the sample is dropped and counted).

Results and liveliness tokens are not signed (they go to the run's owner, or carry nothing).
"""

from __future__ import annotations

import base64
import json
import os
import sys
from pathlib import Path
from typing import BinaryIO

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

SIGNATURE_BYTES = 64
SIGNED_VARIABLE = "PHMARL_BUS_SIGNED"
"""Set to 1 in a member's environment when the run is signed: its private key then waits on its standard input."""
VERIFY_KEYS_VARIABLE = "PHMARL_BUS_VERIFY_KEYS"
KEYS_FILE = "signing_keys.json"
"""The run folder's copy of the members' public keys."""


def unsigned_part(sample: bytes) -> bytes:
    """A signed sample's payload: all but its last SIGNATURE_BYTES (``Signer.sign`` appends the signature)."""
    return sample[:-SIGNATURE_BYTES]


def _raw_public(key: Ed25519PublicKey) -> bytes:
    return key.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)


class Signer:
    """One member's private key: ``sign(payload)`` is the payload with its signature appended."""

    def __init__(self, key: Ed25519PrivateKey):
        self._key = key

    def sign(self, payload: bytes) -> bytes:
        return payload + self._key.sign(payload)


class Verifier:
    """Every member's public key: ``verify(member, sample)`` is the payload when ``member`` signed it, else None."""

    def __init__(self, keys: dict[str, Ed25519PublicKey]):
        self.keys = keys

    def verify(self, member: str, sample: bytes) -> bytes | None:
        key = self.keys.get(member)
        if key is None or len(sample) < SIGNATURE_BYTES:
            return None
        payload, signature = unsigned_part(sample), sample[-SIGNATURE_BYTES:]
        try:
            key.verify(signature, payload)
        except InvalidSignature:
            return None
        return payload

    def as_json(self) -> str:
        return json.dumps({member: base64.b64encode(_raw_public(key)).decode() for member, key in sorted(self.keys.items())})

    @classmethod
    def from_json(cls, text: str) -> "Verifier":
        return cls({member: Ed25519PublicKey.from_public_bytes(base64.b64decode(value))
                    for member, value in json.loads(text).items()})

    @classmethod
    def from_environment(cls) -> "Verifier | None":
        text = os.environ.get(VERIFY_KEYS_VARIABLE)
        return cls.from_json(text) if text else None

    @classmethod
    def from_run_folder(cls, folder: Path) -> "Verifier | None":
        path = Path(folder) / KEYS_FILE
        return cls.from_json(path.read_text()) if path.is_file() else None


class RunKeyPairs:
    """A run's key pairs, made by its launcher: what each member's process is handed, and what everyone verifies."""

    def __init__(self, members: list[str]):
        self._private = {member: Ed25519PrivateKey.generate() for member in members}
        self.verifier = Verifier({member: key.public_key() for member, key in self._private.items()})

    def private_line(self, member: str) -> bytes:
        """What the launcher writes to ``member``'s standard input: its raw private key in base64, one line."""
        raw = self._private[member].private_bytes(serialization.Encoding.Raw, serialization.PrivateFormat.Raw,
                                                  serialization.NoEncryption())
        return base64.b64encode(raw) + b"\n"

    def environment(self) -> dict[str, str]:
        return {SIGNED_VARIABLE: "1", VERIFY_KEYS_VARIABLE: self.verifier.as_json()}

    def signer(self, member: str) -> Signer:
        return Signer(self._private[member])


_process_signer: Signer | None = None


def process_signer() -> Signer | None:
    """This process's signer, once :func:`take_key_from_stdin` has read it (None: the run is not signed)."""
    return _process_signer


def install_signer(signer: Signer | None) -> None:
    global _process_signer
    _process_signer = signer


def take_key_from_stdin(stream: BinaryIO | None = None) -> None:
    """In a member of a signed run (``PHMARL_BUS_SIGNED=1``): read its private key from standard input, once, and sign
    everything it publishes from now on. Does nothing in an unsigned run."""
    if os.environ.get(SIGNED_VARIABLE) != "1":
        return
    stream = stream or sys.stdin.buffer
    line = stream.readline().strip()
    if not line:
        raise RuntimeError(f"{SIGNED_VARIABLE}=1 but no signing key on standard input (start members through the launcher)")
    install_signer(Signer(Ed25519PrivateKey.from_private_bytes(base64.b64decode(line))))
