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
  written last. A run that does not finish removes what it wrote (and only the temporaries this
  process made, by name), and the folder if it made it.
- ``--force`` removes a file only if it is one of the run's own output names *and* its bytes
  match the digest the manifest recorded; a manifest that is not a small regular JSON file is
  refused in one line.
- The lock is an OS advisory lock (``fcntl.flock``; ``msvcrt.locking`` on Windows) held for the
  run's life: the kernel drops it when its holder dies, so a lock file left behind is simply
  taken over; a lock is unlinked only by its holder.
- A run may also add its files to a folder another run wrote (``OutputFolder(adding=True)``:
  ``qnav view`` writes ``mission.html`` into a mission's folder): everything else there stays,
  manifest entries included, and its own file is replaced only as ``--force`` replaces any.
- A name may be ``SUB/FILE`` (a team's ``NAME/report.json``): the subfolder is made by the
  write, held by the one lock and manifest of the run's folder, and removed with its files.
- An output must be a regular file or a new name (never a device, a FIFO, a socket, a link):
  ``refuse_special`` is the one check, used by every writer here and by ``check_output_file``.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import stat
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import BinaryIO

from .errors import QnavError

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None  # type: ignore[assignment]
    import msvcrt

MANIFEST = ".qnav-manifest.json"
LOCK = ".qnav.lock"
MAX_MANIFEST_BYTES = 1 << 20
"""A manifest names a dozen files in a few hundred bytes: anything bigger is not qnav's."""
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_WINDOWS_LOCK_OFFSET = 1 << 30
"""Where msvcrt locks its byte (beyond the pid text, which Windows' mandatory lock would hide)."""
_TEMPORARIES: set[Path] = set()
"""The temporary files this process has made and not yet renamed or removed (by exact name)."""


class OutputError(QnavError):
    """An output that cannot be written as asked (one line naming the path and why)."""


def write_atomic(path: str | Path, write: Callable[[BinaryIO], None]) -> None:
    """Call ``write(handle)`` on a temporary file beside ``path``, then rename it into place.
    A symbolic link at ``path`` is refused, not followed."""
    path = Path(path)
    refuse_special(path)
    temporary = _write_temporary(path, write)
    try:
        os.replace(temporary, path)
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from None
    finally:
        _forget_temporary(temporary)


def _write_temporary(path: Path, write: Callable[[BinaryIO], None]) -> Path:
    """A temporary file beside ``path`` holding what ``write`` wrote, flushed to the disk; it is
    on the books (``_TEMPORARIES``) until renamed or removed."""
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from None
    temporary = Path(name)
    _TEMPORARIES.add(temporary)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # as open() would have made it, not mkstemp's 0600
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
    except OSError as err:
        _forget_temporary(temporary)
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from None
    except BaseException:
        _forget_temporary(temporary)
        raise
    return temporary


def _forget_temporary(temporary: Path) -> None:
    """Remove one of this process's temporaries (if still there) and take it off the books."""
    temporary.unlink(missing_ok=True)
    _TEMPORARIES.discard(temporary)


def write_new_file(path: str | Path, data: bytes) -> None:
    """Write ``data`` as ``path`` atomically, only if no file of that name exists (FileExistsError
    otherwise, whatever the race): a hard link of a temporary, never a replace."""
    path = Path(path)
    temporary = _write_temporary(path, lambda handle: handle.write(data))
    try:
        os.link(temporary, path)
    except FileExistsError:
        raise
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from None
    finally:
        _forget_temporary(temporary)


def keep_backup(path: str | Path) -> Path:
    """Copy the regular file ``path`` to the first free name of ``NAME.bak``, ``NAME.1.bak``,
    ``NAME.2.bak``, ...: an existing backup is never overwritten."""
    path = Path(path)
    refuse_special(path)
    data = path.read_bytes()
    for n in range(10_000):
        backup = path.with_name(f"{path.name}.bak" if n == 0 else f"{path.name}.{n}.bak")
        try:
            write_new_file(backup, data)
        except FileExistsError:
            continue
        return backup
    raise OutputError(f"{path}: 10,000 backups are already there; remove some")


def write_text_atomic(path: str | Path, text: str) -> None:
    write_atomic(path, lambda handle: handle.write(text.encode("utf-8")))


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    write_atomic(path, lambda handle: handle.write(data))


def _kind(mode: int) -> str:
    """What a file that is not a regular one is, in a user's words."""
    for test, name in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a directory"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def refuse_special(path: str | Path) -> None:
    """The one rule for an output's path: a regular file or a new name. A link is never followed,
    and a device, a FIFO or a socket is neither replaced by a file nor read or written (which
    could hang or never end)."""
    if str(path) == "":  # before Path(), which makes it "."
        raise OutputError("'': empty output path")
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):  # a new name (its folder is checked apart)
        return
    except OSError as err:
        raise OutputError(f"{path}: cannot use ({err.strerror or err})") from None
    if stat.S_ISLNK(mode):
        raise OutputError(f"{path} is a symbolic link: refusing to write through it")
    if stat.S_ISDIR(mode):
        raise OutputError(f"{path} is a directory: give a file name")
    if not stat.S_ISREG(mode):
        raise OutputError(f"{path} is {_kind(mode)}, not a regular file: refusing to use it"
                          " as an output")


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
    input, its folder there and writable, a regular file (``refuse_special``), and replaced only
    with ``force``."""
    refuse_special(path)
    path = Path(path)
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


class OutputFolder:
    """The folder one run writes its named files into (see the module docstring). Use as a
    context manager around the whole run: ``open`` checks, locks and clears; ``write`` each
    file; ``finish`` once everything is written (then the manifest); leaving without ``finish``
    removes this run's files (and the folder if this run made it)."""

    def __init__(self, path: str | Path, names: Iterable[str], *, force: bool = False,
                 inputs: Iterable[str | Path] = (), adding: bool = False):
        if str(path) == "":
            raise OutputError("'': empty output path")
        self.path = Path(path)
        self.names = set(names)
        """Every file name this kind of run may write (its own, and an earlier run's)."""
        self.force = force
        self.inputs = [Path(p) for p in inputs if p]
        self.adding = adding
        """This run adds its files to a folder another run wrote (``qnav view`` into a mission's
        folder): the folder must exist, every other file in it stays, and so does its entry in
        the manifest; a file of this run's names already there is replaced only with ``force``,
        and only if qnav wrote it (the manifest's digest)."""
        self.kept: dict[str, str] = {}
        """The manifest's entries of the other runs' files (``adding``), written back with ours."""
        self.created = False
        self.written: dict[str, str] = {}
        self._lock_fd: int | None = None
        self._finished = False

    @property
    def _locked(self) -> bool:
        return self._lock_fd is not None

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
        if self.adding and not path.is_dir():
            raise OutputError(f"{path}: no such folder")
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
        """Hold the folder's lock for the run's life, or say who holds it. A lock file whose
        holder died is no one's lock (the kernel let go of it with the process): taken over."""
        lock = self.path / LOCK
        try:
            for _ in range(10):
                fd = _open_lock(lock)
                if _hold_lock(fd, lock, self.path):
                    break
            else:
                raise OutputError(f"{self.path}: cannot lock (another run keeps taking it)")
        except BaseException:
            self._unlock()  # the folder this run made goes with it
            raise
        self._lock_fd = fd
        try:
            _write_holder(fd)
        except OSError as err:
            self._unlock()
            raise OutputError(f"{lock}: cannot write the lock ({err.strerror or err})") from None

    def _unlock(self) -> None:
        fd, self._lock_fd = self._lock_fd, None
        if fd is not None:
            lock = self.path / LOCK
            if fcntl is not None:  # unlinked while held: no one else can hold this file now
                if _is_file_at(fd, lock):
                    lock.unlink(missing_ok=True)
                os.close(fd)
            else:  # Windows: an open file cannot be unlinked (another run's is not either)
                os.close(fd)
                try:
                    lock.unlink(missing_ok=True)
                except OSError:
                    pass
        if self.created and self.path.is_dir() and not any(self.path.iterdir()):
            self.path.rmdir()  # a run that wrote nothing leaves no empty folder it made

    def _clear_last_run(self) -> None:
        """Refuse a folder with files of the user's; with ``force``, remove qnav's own earlier
        outputs (the report first, so that no report outlives its files)."""
        if self.adding:
            self._clear_own_files()
            return
        present = [p for p in self.path.iterdir() if p.name not in (LOCK,)]
        if not present:
            return
        if not self.force:
            raise OutputError(f"{self.path} exists and is not empty; pass --force to write into it")
        owned = self.owned(every=True)
        strangers = sorted(name for name in self.names
                           if os.path.lexists(self.path / name) and name not in owned)
        if strangers:
            raise OutputError(f"{self.path / strangers[0]} was not written by qnav (or was changed"
                              " since): refusing to replace it, even with --force")
        reports_first = sorted(owned, key=lambda n: (n != "report.json", Path(n).name != "report.json", n))
        for name in reports_first:
            (self.path / name).unlink(missing_ok=True)
        (self.path / MANIFEST).unlink(missing_ok=True)
        self._remove_empty_subfolders(owned)

    def _remove_empty_subfolders(self, removed: Iterable[str] = ()) -> None:
        """A name ``SUB/FILE`` (a team's ``NAME/report.json``) lives in a subfolder that its
        write made: once its files are gone, an empty one goes too (never a link, never one
        holding anything else)."""
        names = {*self.names, *removed}
        for sub in sorted({Path(name).parent for name in names} - {Path(".")}):
            folder = self.path / sub
            if folder.is_dir() and not folder.is_symlink() and not any(folder.iterdir()):
                folder.rmdir()

    def _clear_own_files(self) -> None:
        """``adding``: keep the other runs' manifest entries; refuse a file of this run's names
        unless ``force`` is given and qnav wrote it, and then remove it (and its entry)."""
        manifest = _read_manifest(self.path / MANIFEST)
        self.kept = {name: digest for name, digest in manifest.items() if name not in self.names}
        present = sorted(name for name in self.names if os.path.lexists(self.path / name))
        if not present:
            return
        if not self.force:
            raise OutputError(f"{self.path / present[0]} exists; pass --force to replace it")
        strangers = [name for name in present if name not in self.owned()]
        if strangers:
            raise OutputError(f"{self.path / strangers[0]} was not written by qnav (or was changed"
                              " since): refusing to replace it, even with --force")
        self._write_manifest({})
        for name in present:
            (self.path / name).unlink()

    def owned(self, every: bool = False) -> set[str]:
        """The files here that this run may replace: its own output names (``every``: also the
        last run's files of the same kinds in other subfolders, ``SUB/FILE`` with ``FILE`` one
        of this run's ``SUB/...`` files: the drones a team re-run no longer has), regular files
        (not links, not inputs) whose bytes match the digest the manifest recorded. OutputError
        if the manifest is not a small regular JSON file."""
        files = _read_manifest(self.path / MANIFEST)
        in_subfolders = {Path(n).name for n in self.names if len(Path(n).parts) == 2}
        out = set()
        for name, digest in files.items():
            if not isinstance(name, str):
                continue
            parts = Path(name).parts
            other_drone = (every and len(parts) == 2 and parts[1] in in_subfolders
                           and _plain_relative(name))
            if name not in self.names and not other_drone:
                continue
            target = self.path / name
            if not isinstance(digest, str) or not _is_regular(target):
                continue
            if any(_same_file(target, given) for given in self.inputs):
                continue
            if _digest(target) == digest:
                out.add(name)
        return out

    def file(self, name: str) -> Path:
        """Where ``name`` goes (for writers that need a path, e.g. a plot's ``savefig``); record
        it with ``wrote`` once it is there."""
        if name not in self.names:
            raise ValueError(f"{name} is not one of this run's outputs")  # a programming error
        return self.path / name

    def write(self, name: str, write: Callable[[BinaryIO], None]) -> Path:
        """Write one of the run's files atomically, and record it."""
        target = self.file(name)
        if target.parent != self.path:  # a subfolder of the run's (``SUB/FILE``)
            if target.parent.is_symlink():
                raise OutputError(f"{target.parent} is a symbolic link: refusing to write"
                                  " through it")
            try:
                target.parent.mkdir(exist_ok=True)
            except OSError as err:
                raise OutputError(f"{target.parent}: cannot create ({err.strerror or err})"
                                  ) from None
        write_atomic(target, write)
        self.wrote(name)
        return target

    def write_text(self, name: str, text: str) -> Path:
        return self.write(name, lambda handle: handle.write(text.encode("utf-8")))

    def wrote(self, name: str) -> None:
        """Record a file now at ``file(name)``: the manifest gets its digest at once, so that a
        run that dies after it still owns it (the next ``--force`` may replace it)."""
        self.written[name] = _digest(self.path / name)
        self._write_manifest(dict(self.written))

    def _write_manifest(self, files: dict[str, str | None]) -> None:
        from .. import __version__

        files = {**self.kept, **files}
        write_text_atomic(self.path / MANIFEST,
                          json.dumps({"qnav_version": __version__, "files": files}, indent=1) + "\n")

    def finish(self) -> None:
        """Everything is written: the manifest gets every file's hash."""
        self._write_manifest(dict(self.written))
        self._finished = True

    def _discard(self) -> None:
        """The run did not finish: remove what it wrote (a report first) and the temporaries
        this process made here (by name: a user's own ``.*.tmp`` stays), leaving the folder as
        a run that wrote nothing would."""
        for name in sorted(self.written, key=lambda n: n != "report.json"):
            (self.path / name).unlink(missing_ok=True)
        for temporary in [t for t in _TEMPORARIES if t.parent == self.path]:
            _forget_temporary(temporary)
        if self.adding and self.kept:  # the other runs' files stay on the books
            self._write_manifest({})
        else:
            (self.path / MANIFEST).unlink(missing_ok=True)
        self._remove_empty_subfolders()


def _is_regular(path: Path) -> bool:
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False


def _plain_relative(name: str) -> bool:
    """A manifest name qnav could have written: a relative path of plain parts (no ``..``, no
    root), so that no entry, however made, points outside its folder."""
    parts = Path(name).parts
    return bool(parts) and not Path(name).is_absolute() and all(
        part not in ("", ".", "..") for part in parts)


def _read_manifest(path: Path) -> dict:
    """The manifest's ``files`` (empty when there is none or it names none), read without
    following a link or blocking; OutputError if it is not a small regular JSON file."""
    def refuse(problem: str) -> OutputError:
        return OutputError(f"{path} {problem}, not qnav's manifest: remove it (or choose"
                           " another folder)")

    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return {}
    except OSError as err:
        raise OutputError(f"{path}: cannot read ({err.strerror or err})") from None
    if not stat.S_ISREG(mode):
        raise refuse(f"is {_kind(mode)}")
    try:
        fd = os.open(path, os.O_RDONLY | _NOFOLLOW | _NONBLOCK)
    except OSError as err:
        raise OutputError(f"{path}: cannot read ({err.strerror or err})") from None
    with os.fdopen(fd, "rb") as handle:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise refuse("is not a regular file")
        data = handle.read(MAX_MANIFEST_BYTES + 1)
    if len(data) > MAX_MANIFEST_BYTES:
        raise refuse(f"is more than {MAX_MANIFEST_BYTES:,} bytes")
    try:
        manifest = json.loads(data)
    except RecursionError:
        raise refuse("is nested too deep") from None
    except ValueError:
        raise refuse("is not JSON") from None
    files = manifest.get("files") if isinstance(manifest, dict) else None
    return {k: v for k, v in files.items() if isinstance(k, str)} if isinstance(files, dict) else {}


def _open_lock(lock: Path) -> int:
    """The lock file, opened (made if missing) without following a link, blocking or opening
    anything but a regular file (a device's open may act)."""
    try:
        mode = os.lstat(lock).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as err:
        raise OutputError(f"{lock}: cannot lock ({err.strerror or err})") from None
    if mode is not None and not stat.S_ISREG(mode):
        raise OutputError(f"{lock} is {_kind(mode)}, not qnav's lock: remove it")
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | _NOFOLLOW | _NONBLOCK, 0o644)
    except OSError as err:
        raise OutputError(f"{lock}: cannot lock ({err.strerror or err})") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise OutputError(f"{lock} is not a regular file, not qnav's lock: remove it")
    return fd


def _hold_lock(fd: int, lock: Path, folder: Path) -> bool:
    """Take the OS lock on ``fd`` without waiting: True if held and still the file at ``lock``
    (False: its holder removed it meanwhile, try again); OutputError naming the holder (or, if
    the file system cannot lock, the lock file to remove) otherwise. ``fd`` is closed unless
    True."""
    try:
        if fcntl is not None:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        else:
            os.lseek(fd, _WINDOWS_LOCK_OFFSET, os.SEEK_SET)
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
    except OSError as err:
        busy = err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES, errno.EDEADLK)
        holder = _read_holder(fd) if busy else ""
        os.close(fd)
        if busy:
            raise OutputError(f"{folder} is in use by another qnav run ({holder}; its lock is"
                              f" {lock})") from None
        raise OutputError(f"{lock}: cannot lock ({err.strerror or err}); if no qnav run is"
                          f" using {folder}, remove {lock}") from None
    if _is_file_at(fd, lock):
        return True
    os.close(fd)
    return False


def _is_file_at(fd: int, path: Path) -> bool:
    """Whether the open file ``fd`` is the file now at ``path`` (not unlinked or replaced)."""
    try:
        here, there = os.fstat(fd), os.lstat(path)
    except OSError:
        return False
    return (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino)


def _write_holder(fd: int) -> None:
    """This run's pid and start time into its held lock (for the message of a refused run)."""
    text = f"{os.getpid()} {time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode()
    os.ftruncate(fd, 0)
    os.lseek(fd, 0, os.SEEK_SET)
    if os.write(fd, text) != len(text):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    os.fsync(fd)


def _read_holder(fd: int) -> str:
    """``pid N, since T`` from a held lock, or ``pid unknown``. A holder writes its pid right
    after taking the lock: an empty lock is waited for a little (at most a second), never taken
    for a stale one."""
    for _ in range(20):
        try:
            os.lseek(fd, 0, os.SEEK_SET)
            text = os.read(fd, 100).decode("ascii")
            pid, _, since = text.strip().partition(" ")
            if text.endswith("\n"):
                return f"pid {int(pid)}, since {since}"
        except (OSError, ValueError, UnicodeDecodeError):
            break
        time.sleep(0.05)
    return "pid unknown"
