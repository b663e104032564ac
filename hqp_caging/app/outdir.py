"""Output directories that are complete or absent.

A run writes into a hidden staging directory beside its output directory
(``.<name>.<random>.partial``, on the same file system) and renames it into
place when it ends (:class:`StagedOutput`). Until then the staging directory
holds a ``summary.json`` that says ``"complete": false`` and why, so a crash
or a kill leaves nothing that reads as a finished run; an error marks the
run incomplete in the output directory itself; and an older run in the same
output directory is removed when the new one starts, so a failed run never
leaves the previous results looking current.

Only a directory that holds nothing but what a run writes
(:data:`RUN_ENTRIES`) is replaced: any other file in it refuses the output
directory, as do the current directory and its ancestors.

:func:`check_writable_dir` and :func:`check_writable_file` test an output
path (``compare --out``, ``bench --json``) by creating and removing a probe,
so a path that cannot be written is refused before any work, leaving nothing.
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from hqp_caging.errors import ConfigError

__all__ = [
    "INCOMPLETE_KEY",
    "RUN_ENTRIES",
    "StagedOutput",
    "check_run_dir",
    "check_writable_dir",
    "check_writable_file",
]

#: Key of the marker: ``summary.json`` of a run that did not finish has ``"complete": false``.
INCOMPLETE_KEY = "complete"

#: What a run writes (``hqp-caging run``, ``rehearse``): file names (``.png``: any
#: figure), and directory names. An output directory holding anything else is not replaced.
RUN_ENTRIES: dict[str, tuple[str, ...]] = {
    "files": (
        "summary.json",
        "timeseries.csv",
        "log.mcap",
        ".png",
        "vehicles.log",
        "port.log",
        "starboard.log",
    ),
    "dirs": ("port", "starboard", "vehicles", "keys"),
}


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and not p.is_symlink():
        if p.parent == p:
            break
        p = p.parent
    return p


def _probe(directory: Path, option: str, target: Path) -> None:
    """Create and remove a directory in ``directory``, or ConfigError naming ``option``."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".hqp-probe.", dir=directory))
    except OSError as exc:
        raise ConfigError(
            option, str(target), f"cannot write into {directory}: {exc.strerror or exc}"
        ) from None


def _check_ancestors(path: Path, option: str) -> Path:
    """The nearest existing ancestor of ``path``, which must be a writable directory."""
    anc = _nearest_existing(path.parent if path.parent != path else path)
    if not anc.is_dir():
        raise ConfigError(option, str(path), f"{anc} is not a directory")
    _probe(anc, option, path)
    return anc


def _check_writable_dir(path: Path, option: str) -> None:
    """An output directory that is, or can be created as, a writable directory.

    Creates nothing (the probe is removed).

    Raises:
        ConfigError: naming ``option``: an existing non-directory, an ancestor
            that is a file, or no permission.
    """
    if path.exists() and not path.is_dir():
        raise ConfigError(option, str(path), "exists and is not a directory")
    if path.is_dir():
        _probe(path, option, path)
    else:
        _check_ancestors(path, option)


def _check_writable_file(path: Path, option: str) -> None:
    """An output file that can be written (created or replaced); creates nothing.

    Raises:
        ConfigError: naming ``option``: a directory, an ancestor that is a file,
            or no permission.
    """
    if path.is_dir():
        raise ConfigError(option, str(path), "is a directory, not a file")
    if path.exists() and not path.is_file():
        raise ConfigError(option, str(path), "exists and is not a regular file")
    _check_ancestors(path, option)


def _is_run_entry(entry: Path) -> bool:
    if entry.is_symlink():
        return False
    if entry.is_dir():
        return entry.name in RUN_ENTRIES["dirs"]
    return entry.is_file() and any(
        entry.name == name or (name.startswith(".") and entry.name.endswith(name))
        for name in RUN_ENTRIES["files"]
    )


def _pid_alive(pid: object) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _remove_tree(path: Path) -> None:
    """Rename ``path`` aside (atomically gone from its name), then delete it."""
    trash = path.with_name(f".{path.name}.{os.getpid()}.{time.monotonic_ns()}.removing")
    os.rename(path, trash)
    shutil.rmtree(trash, ignore_errors=True)


def _check_run_dir(out: Path, option: str = "--out", what: str = "run") -> Path:
    """An output directory a run may fill (or replace); creates nothing.

    Returns:
        The nearest existing ancestor of ``out``'s parent (a writable directory).

    Raises:
        ConfigError: naming ``option``: ``out`` is a file or a symbolic link,
            the current directory or one of its ancestors, holds something a
            ``what`` does not write (:data:`RUN_ENTRIES`), or cannot be written.
    """
    if out.is_symlink():
        raise ConfigError(option, str(out), "is a symbolic link: give the directory itself")
    if out.exists() and not out.is_dir():
        raise ConfigError(option, str(out), "exists and is not a directory")
    resolved = out.resolve()
    cwd = Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise ConfigError(
            option, str(out), "is the current directory or contains it: give a new directory"
        )
    if out.is_dir():
        try:
            foreign = sorted(e.name for e in out.iterdir() if not _is_run_entry(e))
        except OSError as exc:
            raise ConfigError(option, str(out), f"cannot list: {exc.strerror}") from None
        if foreign:
            raise ConfigError(
                option,
                str(out),
                f"holds {foreign[0]!r}, which no {what} writes: refusing to replace it "
                "(give a new or empty directory)",
            )
    return _check_ancestors(out, option)


def check_writable_dir(path: Path, option: str) -> None:
    """An output directory that is, or can be created as, a writable directory.

    Creates nothing (the probe is removed).

    Raises:
        ConfigError: naming ``option``: an existing non-directory, an ancestor
            that is a file, a path the system refuses, or no permission.
    """
    with _os_errors(option, path):
        _check_writable_dir(path, option)


def check_writable_file(path: Path, option: str) -> None:
    """An output file that can be written (created or replaced); creates nothing.

    Raises:
        ConfigError: naming ``option``: a directory, an ancestor that is a file,
            a path the system refuses, or no permission.
    """
    with _os_errors(option, path):
        _check_writable_file(path, option)


def check_run_dir(out: Path, option: str = "--out", what: str = "run") -> Path:
    """An output directory a run may fill (or replace); creates nothing.

    Returns:
        The nearest existing ancestor of ``out``'s parent (a writable directory).

    Raises:
        ConfigError: naming ``option``: ``out`` is a file or a symbolic link,
            the current directory or one of its ancestors, holds something a
            ``what`` does not write (:data:`RUN_ENTRIES`), is a path the system
            refuses, or cannot be written.
    """
    with _os_errors(option, out):
        return _check_run_dir(out, option, what)


@contextlib.contextmanager
def _os_errors(option: str, path: Path) -> Iterator[None]:
    """OSError or ValueError (a NUL in the path) from a path check -> ConfigError on ``option``."""
    try:
        yield
    except ConfigError:  # a ValueError too: the check's own error, already one line
        raise
    except OSError as exc:
        raise ConfigError(option, str(path), f"unusable path: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise ConfigError(option, str(path), f"unusable path: {exc}") from None


class StagedOutput:
    """An output directory written through a staging directory beside it.

    Use :meth:`prepare` (checks and creates the staging directory), write into
    :attr:`path`, then :meth:`commit` (rename into place) or :meth:`fail`
    (mark incomplete with the reason, then rename into place).

    Attributes:
        out: the output directory.
        path: the staging directory (``out.parent / ".<name>.<random>.partial"``).
        option: the command-line option that named ``out``.
    """

    def __init__(self, out: Path, path: Path, option: str) -> None:
        self.out = out
        self.path = path
        self.option = option
        self.done = False

    @classmethod
    def prepare(cls, out: Path, option: str = "--out", what: str = "run") -> StagedOutput:
        """Check ``out``, create its staging directory and remove an older run in ``out``.

        Args:
            out: the output directory.
            option: the option that named it (for the error).
            what: the command, for the in-progress marker (``"run"``, ``"rehearse"``).

        Raises:
            ConfigError: naming ``option`` (see :func:`check_run_dir`), or when the
                staging directory cannot be created.
        """
        out = Path(out)
        anc = check_run_dir(out, option, what)
        created: list[Path] = []
        try:
            p = out.parent
            missing = []
            while p != anc and not p.exists():
                missing.append(p)
                p = p.parent
            for d in reversed(missing):
                d.mkdir()
                created.append(d)
            staging = Path(
                tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent)
            )
            os.chmod(staging, 0o777 & ~_umask())  # as mkdir would (mkdtemp makes it 0700)
        except OSError as exc:
            for d in reversed(created):
                with contextlib.suppress(OSError):
                    d.rmdir()
            raise ConfigError(
                option, str(out), f"cannot create a directory beside it: {exc.strerror or exc}"
            ) from None
        staged = cls(out, staging, option)
        staged._mark(f"{what} in progress, or interrupted: process {os.getpid()} did not finish")
        staged._remove_stale()
        if out.is_dir():
            _remove_tree(out)  # an older run must not read as this one's results
        return staged

    def _mark(self, reason: str) -> None:
        marker = {
            INCOMPLETE_KEY: False,
            "reason": reason,
            "pid": os.getpid(),
            "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        tmp = self.path / ".summary.json.tmp"
        tmp.write_text(json.dumps(marker, indent=2) + "\n")
        os.replace(tmp, self.path / "summary.json")

    def _remove_stale(self) -> None:
        """Delete staging directories of the same output whose process is gone."""
        pattern = f".{glob.escape(self.out.name)}.*.partial"
        for other in self.out.parent.glob(pattern):
            if other == self.path or not other.is_dir():
                continue
            try:
                pid = json.loads((other / "summary.json").read_text()).get("pid")
            except (OSError, ValueError, AttributeError):
                continue
            if not _pid_alive(pid):
                shutil.rmtree(other, ignore_errors=True)

    def commit(self) -> None:
        """Rename the staging directory into place (an older ``out`` is removed first)."""
        if self.done:
            return
        if self.out.is_dir() and not self.out.is_symlink():
            _remove_tree(self.out)
        os.rename(self.path, self.out)
        self.done = True

    def fail(self, reason: str) -> None:
        """Mark the run incomplete (``"complete": false`` and ``reason``) and put it in place."""
        if self.done:
            return
        with contextlib.suppress(OSError):
            self._mark(" ".join(reason.split()))
            self.commit()

    def discard(self) -> None:
        """Delete the staging directory (nothing is left at ``out``)."""
        if not self.done:
            shutil.rmtree(self.path, ignore_errors=True)
            self.done = True
