"""The executor seam on an existing Dask cluster (``dask scheduler`` and ``dask worker``, started
with Dask's own commands; the optional extra ``cluster`` installs Dask and ``distributed``).

Each job is one task. Its payload carries what it needs (a map's bytes, not a path only the
client can read) and its result comes back to the client, which writes every file: workers need
qnav installed, not a shared file system. A worker lost mid-task is Dask's to handle: the
scheduler runs the task again on another worker (up to ``distributed.scheduler.allowed-failures``
times, then ``KilledWorker``, which becomes a ``Crashed`` result); ``retried`` counts the tasks
that had to run again, read from the scheduler's own record of them (``TaskState.suspicious``).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..base.errors import QnavError
from .crashed import Crashed

CONNECT_TIMEOUT_S = 10.0
"""How long a client tries to reach the scheduler, and then waits for a first worker."""


class ClusterError(QnavError):
    """The cluster cannot be used: Dask missing, the scheduler unreachable, no workers, or
    workers without qnav."""


def _dask():
    try:
        import distributed
    except ImportError:
        raise ClusterError("--scheduler needs Dask: pip install 'qnav[cluster]'") from None
    return distributed


def connect(scheduler: str, timeout: float = CONNECT_TIMEOUT_S) -> Any:
    """A ``distributed.Client`` of the scheduler at ``scheduler`` with at least one worker, each
    with qnav installed; ClusterError (one line) otherwise."""
    distributed = _dask()
    from distributed.comm.addressing import parse_address, parse_host_port

    try:  # a malformed address fails here, in one line (the Client would fail late and loudly)
        scheme, location = parse_address(scheduler)
        if scheme == "tcp":
            parse_host_port(location)
    except (ValueError, TypeError) as err:
        raise ClusterError(f"{scheduler!r} is not a Dask scheduler address (tcp://HOST:PORT):"
                           f" {err}") from None
    try:
        client = distributed.Client(scheduler, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ClusterError(f"cannot reach the Dask scheduler at {scheduler}: {reason}") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
        versions = client.run(_qnav_version)
    except (OSError, TimeoutError) as err:
        client.close()
        raise ClusterError(f"the Dask scheduler at {scheduler} has no workers ({err})") from None
    missing = sorted(worker for worker, version in versions.items() if version is None)
    if missing:
        client.close()
        raise ClusterError(f"Dask worker {missing[0]} cannot import qnav_core: install qnav on"
                           " every worker")
    return client


def _qnav_version() -> str | None:
    """Run on each worker: its qnav version, or None where qnav is not installed."""
    try:
        from qnav_core import __version__
    except ImportError:
        return None
    return __version__


class DaskExecutor:
    """Each job a task on the Dask cluster at ``scheduler``; results in completion order. It
    connects when made (so that an unreachable cluster is found before any work) and lets go of
    the cluster when ``submit_all`` ends, or on ``close``."""

    def __init__(self, scheduler: str):
        self.scheduler = scheduler
        self.client = connect(scheduler)
        self.retried = 0
        """Tasks that ran again on another worker because theirs was lost mid-task."""

    @property
    def slots(self) -> int:
        """The cluster's worker threads, now."""
        return sum(self.client.nthreads().values())

    def close(self) -> None:
        """Let go of the cluster without running anything (a bench that found its CSV unusable)."""
        self.client.close()

    def submit_all(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        distributed = _dask()
        client = self.client
        batch = uuid.uuid4().hex[:8]
        futures: dict[Any, Any] = {}
        try:
            for k, job in enumerate(jobs):
                future = client.submit(fn, job, key=f"qnav-{batch}-{k}", pure=False)
                futures[future] = job
            for future in distributed.as_completed(list(futures), loop=client.loop):
                job = futures.pop(future)
                result = _result(future, distributed)
                self.retried += _was_retried(client, future.key)
                future.release()
                yield job, result
        finally:
            if futures:
                client.cancel(list(futures))
            client.close()


def _result(future, distributed) -> Any:
    """The task's result; a task Dask gave up on (its workers kept dying) or one that raised
    becomes ``Crashed`` with the reason."""
    try:
        return future.result()
    except distributed.KilledWorker:
        return Crashed(message="task lost with its Dask worker too many times (KilledWorker)")
    except distributed.client.FutureCancelledError:
        return Crashed(message="task cancelled by the Dask cluster")
    except Exception as err:  # noqa: BLE001 - a task's own failure is its result, not the batch's
        return Crashed(message=f"task failed on the Dask cluster: {type(err).__name__}: {err}")


def _was_retried(client, key: str) -> bool:
    """Whether the scheduler had to run ``key`` again (a worker died while running it)."""

    def suspicious(dask_scheduler=None) -> int:  # nested: pickled by value for the scheduler
        task = dask_scheduler.tasks.get(key)
        return 0 if task is None else int(task.suspicious)

    try:
        return client.run_on_scheduler(suspicious) > 0
    except Exception:  # noqa: BLE001 - the count is a courtesy; never lose a result over it
        return False


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on (now)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextmanager
def local_cluster(workers: int = 2, *, env: dict | None = None,
                  cwd: str | Path | None = None) -> Iterator[str]:
    """A real Dask cluster on this machine, as a user would start one with Dask's own commands
    (``dask scheduler``, ``dask worker``) on 127.0.0.1 and a free port: ``workers`` single-thread
    workers without nannies (a killed worker stays dead), one BLAS thread each. Yields the
    scheduler's address; every process is ended by its own pid afterwards. For tests, benchmarks
    and trying a cluster out; a real cluster is started by its owner."""
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        raise ClusterError(f"{dask} is missing: pip install 'qnav[cluster]'")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    child_env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", **(env or {})}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": child_env,
             "cwd": cwd}
    processes = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port",
                                   str(port), "--no-dashboard"], **quiet)]
    try:
        for _ in range(workers):
            processes.append(subprocess.Popen(
                [str(dask), "worker", address, "--host", "127.0.0.1", "--nworkers", "1",
                 "--nthreads", "1", "--no-nanny", "--no-dashboard"], **quiet))
        client = connect(address, timeout=60)
        try:
            client.wait_for_workers(workers, timeout=60)
        finally:
            client.close()
        yield address
    finally:
        for process in processes:
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 20
        for process in processes:
            try:
                process.wait(max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
