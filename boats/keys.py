"""Shared secrets: one key file for the boat-to-boat link, one for MAVLink 2 signing.

A key file holds either 64 hexadecimal characters (32 random bytes, as
written by :func:`generate_key`) or a passphrase; a passphrase is turned into
32 bytes with SHA-256, the way MAVProxy's ``signing setup PASSPHRASE`` derives
the MAVLink signing key, so the same file can set up an autopilot from
MAVProxy and sign this node's traffic.

The boat-to-boat link does not use the file's bytes directly: it uses
``HMAC-SHA256(file key, "hqp-caging link v1")`` (:func:`link_key`), so one
file may serve both purposes without the two MACs ever sharing a key.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import os
import secrets
import stat
import string
from pathlib import Path

from hqp_caging.errors import ConfigError

__all__ = ["KEY_BYTES", "generate_key", "link_key", "load_key"]

log = logging.getLogger(__name__)

#: Length of a key [bytes] (MAVLink 2 signing keys are 32 bytes).
KEY_BYTES = 32
_LINK_LABEL = b"hqp-caging link v1"


def generate_key(path: str | Path) -> bytes:
    """Write a new random key to ``path`` (hex, mode 0600) and return its bytes."""
    p = Path(path)
    key = secrets.token_bytes(KEY_BYTES)
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(key.hex() + "\n")
    return key


def load_key(path: str | Path, field: str = "--key") -> bytes:
    """Read a key file: 64 hex characters, or a passphrase (SHA-256 of it).

    Args:
        path: the key file.
        field: option name used in error messages.

    Returns:
        The 32-byte key.

    Raises:
        ConfigError: unreadable or empty file.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
        mode = p.stat().st_mode
    except OSError as exc:
        raise ConfigError(field, str(p), f"cannot read key file: {exc.strerror}") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        log.warning("key file %s is readable by other users (chmod 600 it)", p)
    text = raw.strip()
    if not text:
        raise ConfigError(field, str(p), "key file is empty")
    decoded = text.decode("ascii", errors="replace")
    if len(decoded) == 2 * KEY_BYTES and all(c in string.hexdigits for c in decoded):
        return bytes.fromhex(decoded)
    return hashlib.sha256(text).digest()


def link_key(key: bytes) -> bytes:
    """The HMAC key of the boat-to-boat link, derived from a key file's bytes."""
    return hmac.new(key, _LINK_LABEL, hashlib.sha256).digest()
