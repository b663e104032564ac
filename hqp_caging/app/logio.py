"""Crash-safe output files: an MCAP log written as it goes, an append-only line log, atomic files.

Shared by ``hqp-caging run`` (:mod:`hqp_caging.app.runner`), the on-board node
(``boats.node``) and the vehicle simulator (``boats.vehicle_sim``), so that a
process killed at any moment (SIGKILL, a crash) leaves readable records of
everything up to about its last second:

* :class:`McapStream`: an MCAP file in small chunks; a chunk is closed and
  handed to the operating system at least every ``flush_s`` of wall time
  (and on every :meth:`McapStream.flush`). A file cut anywhere reads back,
  up to its last complete chunk, with the standard reader in stream mode
  (:func:`read_mcap`: ``mcap.reader.NonSeekingReader`` without log-time
  ordering); a file closed normally also has the index and summary;
* :class:`LineLog`: one JSON object per line, each line flushed as written;
  :func:`read_lines` drops a partial last line;
* :func:`write_json_atomic` and :func:`atomic_file`: the file is written under
  a temporary name in the same directory, synced, then renamed over the
  target, so a reader sees the old file or the new one, never a part.

The data reach the operating system (they survive the process), not
necessarily the disk (a power cut may lose the last seconds). Imports no
simulator module.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import struct
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.writer import CompressionType, Writer

__all__ = [
    "LineLog",
    "McapMessage",
    "McapStream",
    "atomic_file",
    "finite_json",
    "json_default",
    "read_lines",
    "read_mcap",
    "write_json_atomic",
]

#: Largest uncompressed chunk of a :class:`McapStream` [bytes].
CHUNK_BYTES = 32 * 1024
#: Longest time a written message stays in the process [s, wall].
FLUSH_S = 1.0


def json_default(x: object) -> object:
    """JSON fallback: numpy scalars as Python numbers, enums by name, others by ``str``."""
    item = getattr(x, "item", None)
    if callable(item):
        value = item()
        if isinstance(value, float) and not math.isfinite(value):
            return None
        return value
    name = getattr(x, "name", None)
    if isinstance(name, str):
        return name
    return str(x)


def finite_json(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (strict JSON), containers copied."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_json(v) for v in obj]
    return obj


class McapStream:
    """An MCAP file written incrementally (see the module docstring).

    Args:
        path: the file (its directory is created; an existing file is replaced).
        chunk_size: largest uncompressed chunk [bytes].
        flush_s: a chunk is closed at least this often [s, wall].
        library: the writer name in the MCAP header.
        clock: wall clock [s] (for tests).
    """

    def __init__(
        self,
        path: Path,
        chunk_size: int = CHUNK_BYTES,
        flush_s: float = FLUSH_S,
        library: str = "hqp-caging",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._fh: IO[bytes] = path.open("wb")
        self.writer = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self.writer.start(profile="", library=library)
        self.flush_s = flush_s
        self._clock = clock
        self._last_flush = clock()
        self._pending = 0
        self.closed = False
        self.messages = 0

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema; returns its id."""
        return int(self.writer.register_schema(name, encoding, data))

    def register_channel(self, topic: str, encoding: str, schema_id: int) -> int:
        """Register a channel; returns its id."""
        return int(self.writer.register_channel(topic, encoding, schema_id))

    def add(self, channel: int, log_ns: int, data: bytes) -> None:
        """Add one message (log and publish time ``log_ns`` [ns]); flushes when one is due."""
        self.writer.add_message(channel, log_ns, data, log_ns)
        self._pending += 1
        self.messages += 1
        self.poll()

    def poll(self) -> None:
        """Flush if messages have waited ``flush_s`` or longer (call it regularly)."""
        if self._pending and self._clock() - self._last_flush >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the operating system."""
        if self.closed:
            return
        self.writer.flush()  # type: ignore[no-untyped-call]
        self._pending = 0
        self._last_flush = self._clock()

    def close(self) -> None:
        """Write the index and summary and close the file (idempotent)."""
        if self.closed:
            return
        self.writer.finish()  # type: ignore[no-untyped-call]
        self._fh.close()
        self.closed = True

    def __enter__(self) -> McapStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class McapMessage:
    """One message read back from an MCAP file.

    Attributes:
        topic: channel topic.
        log_time_ns: log time [ns].
        data: message bytes.
    """

    topic: str
    log_time_ns: int
    data: bytes


def read_mcap(path: Path) -> tuple[list[McapMessage], bool]:
    """Every message of an MCAP file in file order, also from a file cut anywhere.

    Uses the standard reader in stream mode (``NonSeekingReader``, no log-time
    ordering), which needs neither the index nor the summary.

    Returns:
        (messages, complete): ``complete`` is False when the file ended inside a
        record (a process killed while writing); the messages of every
        complete chunk before the cut are returned.
    """
    out: list[McapMessage] = []
    with path.open("rb") as fh:
        try:
            for _, channel, message in NonSeekingReader(fh).iter_messages(log_time_order=False):
                out.append(McapMessage(channel.topic, int(message.log_time), bytes(message.data)))
        except (McapError, struct.error, EOFError, ValueError):
            return out, False
    return out, True


class LineLog:
    """An append-only file of JSON lines, each flushed as written (non-finite numbers as null).

    Args:
        path: the file (its directory is created; an existing file is truncated).
    """

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._fh: IO[str] | None = path.open("w", encoding="utf-8")
        self.lines = 0

    def write(self, record: Mapping[str, Any]) -> None:
        """Append ``record`` as one line and flush it (no-op once closed)."""
        if self._fh is None:
            return
        self._fh.write(json.dumps(finite_json(record), default=json_default) + "\n")
        self._fh.flush()
        self.lines += 1

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def read_lines(path: Path) -> list[dict[str, Any]]:
    """The records of a :class:`LineLog`; a partial last line (a killed writer) is dropped."""
    out: list[dict[str, Any]] = []
    with path.open(encoding="utf-8") as fh:
        for line in fh:
            if not line.endswith("\n"):
                break
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                break
            if isinstance(record, dict):
                out.append(record)
    return out


@contextlib.contextmanager
def atomic_file(path: Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; on success sync it and rename it over ``path``.

    On an exception the temporary file is removed and ``path`` is left as it was.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_file mode must be 'w' or 'wb', not {mode!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fh: IO[Any] = tmp.open(mode) if mode == "wb" else tmp.open(mode, encoding="utf-8")
    try:
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json_atomic(
    path: Path,
    data: object,
    indent: int | None = None,
    default: Callable[[object], object] = json_default,
) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (see :func:`atomic_file`); returns ``path``."""
    text = json.dumps(data, indent=indent, default=default) + "\n"
    with atomic_file(path, "w") as fh:
        fh.write(text)
    return path
