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

import asyncio
import ipaddress
import os
import re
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
from .limits import CONNECT_TIMEOUT_S


class ClusterError(QnavError):
    """The cluster cannot be used: Dask missing, the scheduler unreachable, no workers, or
    workers without qnav."""


def _dask():
    try:
        import distributed
    except ImportError:
        raise ClusterError("--scheduler needs Dask: pip install 'qnav[cluster]'") from None
    return distributed


SCHEMES = {
    "tls": "needs TLS certificates (a Dask Security object), which qnav does not take",
    "ucx": "needs UCX (ucxx), which qnav does not use",
    "inproc": "names a scheduler inside one process, which no other process can reach",
}
"""Dask's other address schemes, and why qnav refuses each: it reaches schedulers by tcp:// only."""
_HOST_LABEL = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)")


def check_address(scheduler: str) -> str:
    """The address as Dask takes it (tcp://HOST:PORT), checked before any connection: Dask
    itself would accept some bad ones (another scheme, a host no resolver takes) and fail late,
    with a traceback from its client's finalizer. ClusterError (one line) if it is not one."""
    from distributed.comm.addressing import parse_address, parse_host_port

    def refuse(why: str) -> ClusterError:
        shown = scheduler if len(scheduler) <= 80 else scheduler[:77] + "..."
        return ClusterError(f"{shown!r} is not a Dask scheduler address (tcp://HOST:PORT): {why}")

    try:
        scheme, location = parse_address(scheduler)
        if scheme != "tcp":
            raise refuse(f"{scheme}:// {SCHEMES.get(scheme, 'is not a scheme qnav uses')}")
        host, port = parse_host_port(location)
    except (ValueError, TypeError) as err:
        raise refuse(str(err).splitlines()[0] if str(err) else type(err).__name__) from None
    if not 0 < port < 65536:
        raise refuse(f"port {port} is not in 1-65535")
    try:
        ipaddress.ip_address(host)
    except ValueError:
        if len(host) > 253 or not all(_HOST_LABEL.fullmatch(label)
                                      for label in host.removesuffix(".").split(".")):
            raise refuse(f"host of {len(host)} characters is not a host name (labels of 1-63"
                         " letters, digits or '-', 253 characters at most)") from None
    return f"tcp://{location}"


async def _identity(address: str, timeout: float) -> object:
    """What the server at ``address`` says it is, through Dask's own handshake."""
    from distributed.comm import connect as open_comm

    comm = await open_comm(address, timeout=timeout)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def probe_scheduler(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Ask the server at ``address`` what it is, all within ``timeout``, before a Client is made:
    a Client that fails halfway blocks 20 s in its finalizer and prints a traceback, and a
    stranger's bytes (garbage, a malformed frame, silence) break Dask's reader in many ways.
    ClusterError (one line) unless it answers as a Dask scheduler."""
    where = f"cannot reach the Dask scheduler at {address}"
    try:
        reply = asyncio.run(asyncio.wait_for(_identity(address, timeout), timeout))
    except TimeoutError:
        raise ClusterError(f"{where}: no answer within {timeout:g} s") from None
    except OSError as err:  # refused, reset, no such host
        raise ClusterError(f"{where}: {_first_line(err)}") from None
    except Exception as err:  # noqa: BLE001 - whatever a stranger's bytes break in Dask's reader
        raise ClusterError(f"{where}: its answer is not Dask's protocol"
                           f" ({type(err).__name__}: {_first_line(err)})") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        raise ClusterError(f"{where}: it answers, but as {kind!r}, not as a Dask scheduler")


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0][:200] if text else type(err).__name__


def connect(scheduler: str, timeout: float = CONNECT_TIMEOUT_S) -> Any:
    """A ``distributed.Client`` of the scheduler at ``scheduler`` with at least one worker, each
    with qnav installed; ClusterError (one line) otherwise, within ``timeout`` for the scheduler
    (and as long again for a first worker)."""
    distributed = _dask()
    address = check_address(scheduler)
    probe_scheduler(address, timeout)
    try:
        client = distributed.Client(address, timeout=timeout, set_as_default=False)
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
