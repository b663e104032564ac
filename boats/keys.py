"""Shared secrets: one key file for the boat-to-boat link, one for MAVLink 2 signing.

A key file holds either 64 hexadecimal characters (32 random bytes, as
written by :func:`generate_key`) or a passphrase of at least
:data:`MIN_PASSPHRASE` characters; a passphrase is turned into 32 bytes with
SHA-256, the way MAVProxy's ``signing setup PASSPHRASE`` derives the MAVLink
signing key, so the same file can set up an autopilot from MAVProxy and sign
this node's traffic.

Rules (each breach is a :class:`~hqp_caging.errors.ConfigError` naming the file):

* :func:`generate_key` creates the file with mode 0600, never follows a
  symbolic link and never overwrites an existing file;
* :func:`load_key` refuses a file that is not a regular file, or that its
  group or other users may read or write (``chmod 600`` it);
* text made only of hexadecimal digits is a key and must have exactly 64 of
  them (a truncated or mistyped key is not silently taken as a passphrase);
* a passphrase shorter than :data:`MIN_PASSPHRASE` characters is refused.

The boat-to-boat link does not use the file's bytes directly: it uses
``HMAC-SHA256(file key, "hqp-caging link v1")`` (:func:`link_key`), so one
file may serve both purposes without the two MACs ever sharing a key.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import string
from pathlib import Path

from hqp_caging.errors import ConfigError

__all__ = ["KEY_BYTES", "MIN_PASSPHRASE", "generate_key", "link_key", "load_key"]

#: Length of a key [bytes] (MAVLink 2 signing keys are 32 bytes).
KEY_BYTES = 32
#: Shortest passphrase accepted [characters].
MIN_PASSPHRASE = 16
_LINK_LABEL = b"hqp-caging link v1"
_HEX = frozenset(string.hexdigits.encode())


def generate_key(path: str | Path, field: str = "key file") -> bytes:
    """Create ``path`` with a new random key (64 hex characters, mode 0600); return its bytes.

    Raises:
        ConfigError: the path exists (also as a symbolic link) or cannot be created.
    """
    p = Path(path)
    key = secrets.token_bytes(KEY_BYTES)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(p, flags, 0o600)
    except FileExistsError:
        raise ConfigError(field, str(p), "exists; a key file is never overwritten") from None
    except OSError as exc:
        raise ConfigError(field, str(p), f"cannot create key file: {exc.strerror}") from None
    with os.fdopen(fd, "w") as fh:
        os.fchmod(fh.fileno(), 0o600)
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
        ConfigError: unreadable, not a regular file, readable or writable by the
            group or others, empty, hex of the wrong length, or a passphrase
            shorter than :data:`MIN_PASSPHRASE` characters.
    """
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY)
    except OSError as exc:
        raise ConfigError(field, str(p), f"cannot read key file: {exc.strerror}") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(field, str(p), "key file is not a regular file")
        if st.st_mode & 0o077:
            raise ConfigError(
                field,
                str(p),
                f"key file mode {stat.S_IMODE(st.st_mode):04o} lets other users read or "
                "write it; chmod 600 it",
            )
        raw = fh.read()
    text = raw.strip()
    if not text:
        raise ConfigError(field, str(p), "key file is empty")
    if all(c in _HEX for c in text):
        if len(text) != 2 * KEY_BYTES:
            raise ConfigError(
                field,
                str(p),
                f"key file holds {len(text)} hex characters, expected {2 * KEY_BYTES}",
            )
        return bytes.fromhex(text.decode("ascii"))
    if len(text.decode("utf-8", errors="replace")) < MIN_PASSPHRASE:
        raise ConfigError(field, str(p), f"passphrase shorter than {MIN_PASSPHRASE} characters")
    return hashlib.sha256(text).digest()


def link_key(key: bytes) -> bytes:
    """The HMAC key of the boat-to-boat link, derived from a key file's bytes."""
    return hmac.new(key, _LINK_LABEL, hashlib.sha256).digest()
