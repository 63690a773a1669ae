"""The one seam for batch work: run many independent jobs, hand back their results as they end.

Worker processes on this machine (``ProcessExecutor``), none at all (``SerialExecutor``, for
debugging and tests), or an existing Dask cluster (``DaskExecutor``, in ``qnav_core.batch.cluster``,
when a scheduler address is given). Callers only ever see ``submit_all`` and, for a job whose
worker died, ``Crashed`` (``batch.crashed``, shared with the cluster's executor); the
protocol's ``close``, ``retried`` and ``slots`` say the rest. ``make_executor`` chooses.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from multiprocessing.connection import Connection, wait
from typing import Any, Protocol

from .crashed import Crashed

_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}
_NO_JOB = object()
_PR_SET_PDEATHSIG = 1
"""Linux's prctl option: a signal the kernel sends a process when its parent dies."""


class Executor(Protocol):
    """All a caller may use, whatever runs the jobs: no caller reaches behind it (a cluster's
    client, a pool)."""

    retried: int
    """Jobs that had to run again because their worker was lost mid-task (a cluster's count;
    always 0 here, where a lost worker is a ``Crashed`` result)."""

    @property
    def slots(self) -> int:
        """How many jobs run at once (to cut work into that many pieces)."""

    def submit_all(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Yield (job, result) pairs in completion order; ``fn`` must not raise (report instead).
        A job whose worker died yields ``(job, Crashed(...))`` and the others go on. Closing the
        iterator (or an exception while waiting, such as KeyboardInterrupt) stops the jobs still
        running and starts no more."""

    def close(self) -> None:
        """Let go of what the executor holds when ``submit_all`` will not run (it lets go
        itself when it ends); calling it again does nothing."""


class SerialExecutor:
    """Every job in this process, one after the other: for debugging and tests. Nothing is
    isolated: a job that kills its process (a signal, a segfault, ``os._exit``) ends the caller
    too, and never becomes a ``Crashed`` result."""

    retried = 0
    slots = 1

    def submit_all(self, fn, jobs) -> Iterator[tuple[Any, Any]]:
        for job in jobs:
            yield job, fn(job)

    def close(self) -> None:
        """Nothing to let go of."""


class ProcessExecutor:
    """Each job in a fresh worker process on this machine, at most ``workers`` at a time, its
    result sent back through a pipe. A worker that dies becomes a ``Crashed`` result (an
    exception escaping ``fn`` too: the worker prints it and exits with code 1). Workers ignore
    SIGINT (Ctrl-C reaches the whole process group: only the caller decides) and die quietly on
    SIGTERM, which is how the jobs still running are stopped. BLAS is kept to one thread each
    (jobs are the parallelism). A process costs ~5 ms a job with fork (Linux up to Python 3.13),
    tens of ms with forkserver (``fn``'s module preloaded), but ~0.5 s with spawn (macOS,
    Windows: each job imports ``fn``'s module again)."""

    retried = 0

    def __init__(self, workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1

    @property
    def slots(self) -> int:
        return self.workers

    def close(self) -> None:
        """Nothing to let go of: workers live only inside ``submit_all``."""

    def submit_all(self, fn, jobs) -> Iterator[tuple[Any, Any]]:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        context = multiprocessing.get_context()
        if context.get_start_method() == "forkserver":  # Python 3.14's default on Linux
            context.set_forkserver_preload([fn.__module__])  # imported once, not once a job
        pending = iter(jobs)
        running: dict[Connection, tuple[Any, Any]] = {}  # result pipe -> (job, process)
        try:
            while True:
                while len(running) < self.workers and (job := next(pending, _NO_JOB)) is not _NO_JOB:
                    _start(context, fn, job, running)
                if not running:
                    return
                for reader in wait(list(running)):
                    job, process = running.pop(reader)
                    yield job, _collect(reader, process)
        finally:
            with held_signals():
                _stop(running)


def _start(context, fn, job, running: dict) -> None:
    """Start one worker; Ctrl-C and SIGTERM wait until it is on the books (and has set its own
    handlers)."""
    reader, writer = context.Pipe(duplex=False)
    parent = None if context.get_start_method() == "forkserver" else os.getpid()
    process = context.Process(target=_work, args=(fn, job, writer, parent))
    with held_signals():
        process.start()
        running[reader] = (job, process)
    writer.close()  # the worker holds the only writer: its death is the reader's end of file


def _work(fn, job, writer: Connection, parent: int | None) -> None:
    """In the worker: die with the caller, ignore Ctrl-C, die on SIGTERM, run the job and send
    its result."""
    _die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)
    writer.send(fn(job))
    writer.close()


def _die_with_parent(parent: int | None) -> None:
    """On Linux the kernel kills this worker when its parent dies, even by SIGKILL (whose
    ``finally`` never runs), so that no orphan flies its whole mission for nobody. ``parent``:
    the caller's pid, if it is this worker's parent (with forkserver the server is, and it exits
    with the caller); a caller already gone by now ends the worker at once."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # no prctl: nothing more to do here
    if parent is not None and os.getppid() != parent:
        os._exit(1)


def _collect(reader: Connection, process) -> Any:
    """The job's result, or ``Crashed`` if its worker ended without sending one."""
    try:
        result = reader.recv()
    except (EOFError, OSError):  # no result, or half of one: the worker died
        result = None
        crashed = True
    else:
        crashed = False
    reader.close()
    process.join()
    return Crashed.from_exitcode(process.exitcode) if crashed else result


def _stop(running: dict) -> None:
    """Terminate the workers still running and wait for them (kill any that lingers)."""
    for _, process in running.values():
        process.terminate()
    for reader, (_, process) in running.items():
        process.join(5)
        if process.is_alive():
            process.kill()
            process.join()
        reader.close()
    running.clear()


@contextmanager
def held_signals() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends (then they arrive); a fork started inside
    inherits the mask. A no-op where the platform has no signal masks."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def usable_cores() -> int:
    """The cores this process may run on (its affinity, where the platform says)."""
    if hasattr(os, "sched_getaffinity"):
        return max(len(os.sched_getaffinity(0)), 1)
    return os.cpu_count() or 1


def local_workers(requested: int, oversubscribe: bool = False) -> tuple[int, str | None]:
    """How many local worker processes to start, and a note if fewer than ``requested``: at most
    one per core unless ``oversubscribe``, since more only share the cores and turn every
    mission's wall-clock budget into less planning (no_path rows that are the machine's)."""
    cores = usable_cores()
    if requested <= cores or oversubscribe:
        return requested, None
    return cores, (f"--jobs {requested} is more than the {cores} cores here: running {cores}"
                   " at once (pass --oversubscribe to run more)")


def make_executor(jobs: int, scheduler: str | None = None) -> Executor:
    """Local processes (``jobs`` at once; in this process for 1), or the Dask cluster at
    ``scheduler`` (``tcp://HOST:PORT``), which then decides how many run at once."""
    if scheduler is not None:
        from .cluster import DaskExecutor  # Dask is an optional extra, imported only here

        return DaskExecutor(scheduler)
    return SerialExecutor() if jobs <= 1 else ProcessExecutor(jobs)
