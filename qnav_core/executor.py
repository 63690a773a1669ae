"""The one seam for batch work: run many independent jobs, hand back their results as they end.

Today it is a pool of worker processes on this machine (``ProcessExecutor``), or none at all
(``SerialExecutor``, for debugging and tests). A distributed engine takes over by providing the
same two-method interface; callers only ever see ``submit_all``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Protocol


class Executor(Protocol):
    def submit_all(self, fn: Callable[[Any], Any], jobs: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        """Yield (job, result) pairs in completion order; ``fn`` must not raise (report instead)."""


class SerialExecutor:
    def submit_all(self, fn, jobs) -> Iterator[tuple[Any, Any]]:
        for job in jobs:
            yield job, fn(job)


class ProcessExecutor:
    """Worker processes on this machine; BLAS kept to one thread each (jobs are the parallelism)."""

    def __init__(self, workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1

    def submit_all(self, fn, jobs) -> Iterator[tuple[Any, Any]]:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        with ProcessPoolExecutor(max_workers=self.workers) as pool:
            futures = {pool.submit(fn, job): job for job in jobs}
            for future in as_completed(futures):
                yield futures[future], future.result()


def make_executor(jobs: int) -> Executor:
    return SerialExecutor() if jobs <= 1 else ProcessExecutor(jobs)
