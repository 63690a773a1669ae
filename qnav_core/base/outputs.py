"""Writing files so that nothing a user made is lost and no report lies about the files beside it.

- Every file is written under a temporary name in the same folder, flushed, and renamed over the
  target (``os.replace`` is atomic within a file system): a crash, a kill or Ctrl-C leaves the
  old file or the new one, never half of one.
- An output path that is a symbolic link is refused (never followed), and so is one that is an
  input of the run (``qnav plan MAP --out MAP``).
- A run's folder (``OutputFolder``) is locked while the run writes into it, checked writable
  before any work starts, and holds a manifest (``.qnav-manifest.json``: names and hashes) of the
  files qnav wrote there: ``--force`` replaces those and only those, refuses a folder holding a
  same-named file that qnav did not write (or that was changed since), and removes the earlier
  run's outputs before the new run writes, so a failed rerun leaves no stale files; the report is
  written last. A run that does not finish removes what it wrote, and the folder if it made it.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import BinaryIO

from .errors import QnavError

MANIFEST = ".qnav-manifest.json"
LOCK = ".qnav.lock"


class OutputError(QnavError):
    """An output that cannot be written as asked (one line naming the path and why)."""


def write_atomic(path: str | Path, write: Callable[[BinaryIO], None]) -> None:
    """Call ``write(handle)`` on a temporary file beside ``path``, then rename it into place.
    A symbolic link at ``path`` is refused, not followed."""
    path = Path(path)
    if path.is_symlink():
        raise OutputError(f"{path} is a symbolic link: refusing to write through it")
    try:
        fd, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from None
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # as open() would have made it, not mkstemp's 0600
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except OSError as err:
        Path(temporary).unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    write_atomic(path, lambda handle: handle.write(text.encode("utf-8")))


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    write_atomic(path, lambda handle: handle.write(data))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_output_file(path: str | Path, force: bool, inputs: Iterable[str | Path] = ()) -> Path:
    """A single output file (``qnav plan --out``, the exports): not a link, not a folder, not an
    input, its folder there and writable, and replaced only with ``force``."""
    path = Path(path)
    if path.is_symlink():
        raise OutputError(f"{path} is a symbolic link: refusing to write through it")
    if path.is_dir():
        raise OutputError(f"{path} is a directory: give a file name")
    for given in inputs:
        if given and _same_file(path, Path(given)):
            raise OutputError(f"{path} is this run's input: refusing to overwrite it")
    parent = path.parent
    if not parent.is_dir():
        what = "is not a directory" if parent.exists() else "does not exist"
        raise OutputError(f"{parent} {what}")
    if path.exists() and not force:
        raise OutputError(f"{path} exists; pass --force to replace it")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{parent}: not writable")
    return path


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class OutputFolder:
    """The folder one run writes its named files into (see the module docstring). Use as a
    context manager around the whole run: ``open`` checks, locks and clears; ``write`` each
    file; ``finish`` once everything is written (then the manifest); leaving without ``finish``
    removes this run's files (and the folder if this run made it)."""

    def __init__(self, path: str | Path, names: Iterable[str], *, force: bool = False,
                 inputs: Iterable[str | Path] = ()):
        self.path = Path(path)
        self.names = set(names)
        """Every file name this kind of run may write (its own, and an earlier run's)."""
        self.force = force
        self.inputs = [Path(p) for p in inputs if p]
        self.created = False
        self.written: dict[str, str] = {}
        self._locked = False
        self._finished = False

    # ---------------------------------------------------------------------------- opening

    def __enter__(self) -> OutputFolder:
        if not self._locked:
            self.open()
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self.close()

    def close(self) -> None:
        """The run is over: unless it finished, remove what it wrote; release the folder."""
        if not self._finished and self._locked:
            self._discard()
        self._unlock()

    def open(self) -> None:
        """Check the folder (before any work), create it, lock it, and clear the last run's
        outputs (with ``force``)."""
        path = self.path
        if path.is_symlink():
            raise OutputError(f"{path} is a symbolic link: refusing to write through it")
        if path.exists() and not path.is_dir():
            raise OutputError(f"{path} exists and is not a directory")
        for given in self.inputs:
            if given.resolve().parent == path.resolve() and given.name in self.names:
                raise OutputError(f"{given} is this run's input and would be overwritten")
        if not path.exists():
            try:
                path.mkdir(parents=True)
            except OSError as err:
                raise OutputError(f"{path}: cannot create ({err.strerror or err})") from None
            self.created = True
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputError(f"{path}: not writable")
        self._lock()
        try:
            self._clear_last_run()
        except BaseException:
            self._unlock()
            raise

    def _lock(self) -> None:
        lock = self.path / LOCK
        for _ in range(2):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = _read_lock(lock)
                if holder is not None and _pid_alive(holder[0]):
                    raise OutputError(f"{self.path} is in use by another qnav run (pid"
                                      f" {holder[0]}, since {holder[1]})") from None
                lock.unlink(missing_ok=True)  # a run that died left it
                continue
            except OSError as err:
                raise OutputError(f"{self.path}: cannot lock ({err.strerror or err})") from None
            with os.fdopen(fd, "w") as handle:
                handle.write(f"{os.getpid()} {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
            self._locked = True
            return
        raise OutputError(f"{self.path}: cannot lock (another run keeps taking it)")

    def _unlock(self) -> None:
        if self._locked:
            (self.path / LOCK).unlink(missing_ok=True)
            self._locked = False
        if self.created and self.path.is_dir() and not any(self.path.iterdir()):
            self.path.rmdir()  # a run that wrote nothing leaves no empty folder it made

    def _clear_last_run(self) -> None:
        """Refuse a folder with files of the user's; with ``force``, remove qnav's own earlier
        outputs (the report first, so that no report outlives its files)."""
        present = [p for p in self.path.iterdir() if p.name not in (LOCK,)]
        if not present:
            return
        if not self.force:
            raise OutputError(f"{self.path} exists and is not empty; pass --force to write into it")
        owned = self.owned()
        strangers = sorted(p.name for p in present if p.name in self.names and p.name not in owned)
        if strangers:
            raise OutputError(f"{self.path / strangers[0]} was not written by qnav (or was changed"
                              " since): refusing to replace it, even with --force")
        links = sorted(p.name for p in present if p.name in self.names and p.is_symlink())
        if links:
            raise OutputError(f"{self.path / links[0]} is a symbolic link: refusing to replace it")
        for name in sorted(owned, key=lambda n: n != "report.json"):
            (self.path / name).unlink(missing_ok=True)
        (self.path / MANIFEST).unlink(missing_ok=True)

    def owned(self) -> set[str]:
        """The files here that qnav wrote and nobody changed since (by the manifest)."""
        try:
            manifest = json.loads((self.path / MANIFEST).read_text())
            files = manifest["files"]
        except (OSError, ValueError, KeyError, TypeError):
            return set()
        out = set()
        for name, digest in files.items() if isinstance(files, dict) else ():
            target = self.path / name
            if not isinstance(name, str) or "/" in name or not target.is_file() or target.is_symlink():
                continue
            if digest is None or _digest(target) == digest:
                out.add(name)
        return out

    # ---------------------------------------------------------------------------- writing

    def file(self, name: str) -> Path:
        """Where ``name`` goes (for writers that need a path, e.g. a plot's ``savefig``); record
        it with ``written`` once it is there."""
        if name not in self.names:
            raise ValueError(f"{name} is not one of this run's outputs")  # a programming error
        self._note_pending(name)
        return self.path / name

    def write(self, name: str, write: Callable[[BinaryIO], None]) -> Path:
        """Write one of the run's files atomically."""
        target = self.file(name)
        write_atomic(target, write)
        self.written[name] = _digest(target)
        return target

    def write_text(self, name: str, text: str) -> Path:
        return self.write(name, lambda handle: handle.write(text.encode("utf-8")))

    def wrote(self, name: str) -> None:
        """Record a file a writer put at ``file(name)`` itself."""
        self.written[name] = _digest(self.path / name)

    def _note_pending(self, name: str) -> None:
        """The manifest names a file before it is written (hash unknown): a run that dies after
        writing it still owns it, so the next ``--force`` may replace it."""
        if name in self.written:
            return
        self._write_manifest({**self.written, name: None})

    def _write_manifest(self, files: dict[str, str | None]) -> None:
        from .. import __version__

        write_text_atomic(self.path / MANIFEST,
                          json.dumps({"qnav_version": __version__, "files": files}, indent=1) + "\n")

    def finish(self) -> None:
        """Everything is written: the manifest gets every file's hash."""
        self._write_manifest(dict(self.written))
        self._finished = True

    def _discard(self) -> None:
        """The run did not finish: remove what it wrote (a report first), leaving the folder as
        a run that wrote nothing would."""
        for name in sorted(self.written, key=lambda n: n != "report.json"):
            (self.path / name).unlink(missing_ok=True)
        for stray in self.path.glob(".*.tmp") if self.path.is_dir() else ():
            stray.unlink(missing_ok=True)
        (self.path / MANIFEST).unlink(missing_ok=True)


def _read_lock(lock: Path) -> tuple[int, str] | None:
    try:
        pid, _, since = lock.read_text().strip().partition(" ")
        return int(pid), since
    except (OSError, ValueError):
        return None
