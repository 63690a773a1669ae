"""A real local Dask cluster for tests (``qnav_core.batch.cluster.local_cluster``: Dask's own
commands on 127.0.0.1), with a client for the test's own looks at it."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
from tools import subprocess_env


@dataclass
class LocalCluster:
    address: str

    def client(self):
        from distributed import Client

        return Client(self.address, timeout=20, set_as_default=False)


@contextmanager
def local_cluster(workers: int = 2, cwd: Path | None = None) -> Iterator[LocalCluster]:
    """Skipped without Dask, except under CI (the test extra installs it)."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        if os.environ.get("CI"):
            pytest.fail("dask is not installed, but CI must have it (the test extra)")
        pytest.skip("dask is not installed")
    from qnav_core.batch.cluster import local_cluster as start

    # The workers' environment without what bpy set in this process (see tools.subprocess_env).
    with start(workers, env=subprocess_env(), cwd=cwd) as address:
        yield LocalCluster(address)
