"""qnav bench on a real local Dask cluster: the same rows as local processes, a worker killed by
its own pid mid-run costs nothing, the map travels as bytes, and an unreachable scheduler is one
line."""

from __future__ import annotations

import csv
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from dask_cluster import local_cluster

from qnav_core.base.resources import maps_dir

pytest.importorskip("distributed")

MISSION = ["--seeds", "3", "--iterations", "400"]


def qnav(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qnav_core.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout)


def rows(path: Path) -> dict[tuple[str, str], dict]:
    with open(path, newline="") as handle:
        return {(Path(r["map"]).name, r["seed"]): r for r in csv.DictReader(handle)}


def same_flight(row: dict) -> tuple:
    """What a mission's seed and iterations decide (not its timings)."""
    return (row["status"], row["path_length_m"], row["flight_time_s"], row["options"])


def kill_a_busy_worker(cluster, bench: subprocess.Popen) -> bool:
    """Kill (SIGKILL, by its own pid) a worker while it runs one of the bench's missions."""
    with cluster.client() as client:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and bench.poll() is None:
            busy = [worker for worker, keys in client.processing().items()
                    if any(str(key).startswith("qnav-") for key in keys)]
            if busy:
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                time.sleep(0.3)  # well inside the mission (each takes over a second)
                os.kill(pid, signal.SIGKILL)
                return True
            time.sleep(0.05)
    return False


def test_a_bench_on_a_cluster_loses_nothing_when_a_worker_dies(tmp_path):
    # The maps by relative paths that only the client can resolve: the workers run elsewhere.
    client_dir = tmp_path / "client"
    (client_dir / "maps").mkdir(parents=True)
    for name in ("window.txt", "forest.txt"):
        shutil.copy(maps_dir() / name, client_dir / "maps" / name)
    maps = ["maps/window.txt", "maps/forest.txt"]

    local = qnav("bench", *maps, *MISSION, "--jobs", "2", "--out", "local.csv", cwd=client_dir)
    assert local.returncode == 0, local.stderr

    (tmp_path / "workers").mkdir()
    with local_cluster(workers=2, cwd=tmp_path / "workers") as cluster:
        bench = subprocess.Popen(
            [sys.executable, "-m", "qnav_core.cli", "bench", *maps, *MISSION, "--scheduler",
             cluster.address, "--out", "cluster.csv"], cwd=client_dir, text=True,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        killed = kill_a_busy_worker(cluster, bench)
        out, err = bench.communicate(timeout=300)
        assert killed, "no mission was running on a worker to kill"

    assert bench.returncode == 0, err
    assert "Traceback" not in err
    mine, theirs = rows(client_dir / "cluster.csv"), rows(client_dir / "local.csv")
    assert len(mine) == 6 and sorted(mine) == sorted(theirs)
    assert {k: same_flight(r) for k, r in mine.items()} == {k: same_flight(r) for k, r in theirs.items()}
    retried = [line for line in out.splitlines() if "ran again on another Dask worker" in line]
    assert retried and int(retried[0].split()[0]) >= 1, out


def test_an_unreachable_scheduler_is_one_line_and_writes_nothing(tmp_path):
    from qnav_core.batch.cluster import free_port

    for address, needle in ((f"tcp://127.0.0.1:{free_port()}", "cannot reach the Dask scheduler"),
                            ("nonsense", "is not a Dask scheduler address")):
        done = qnav("bench", str(maps_dir() / "window.txt"), "--seeds", "1", "--scheduler",
                    address, "--out", "b.csv", cwd=tmp_path, timeout=60)
        errors = [line for line in done.stderr.splitlines() if "error:" in line]
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert len(errors) == 1 and needle in errors[0], done.stderr
        assert not (tmp_path / "b.csv").exists()
