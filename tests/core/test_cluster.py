"""qnav bench on a real local Dask cluster: the same rows as local processes, a worker killed by
its own pid mid-run costs nothing, the map travels as bytes, and an unreachable scheduler is one
line."""

from __future__ import annotations

import csv
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from dask_cluster import local_cluster

from qnav_core.base.resources import maps_dir

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[2]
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


# ----------------------------------------------------------------------------- hostile schedulers


@contextmanager
def fake_server(answer: bytes | None) -> Iterator[str]:
    """A TCP server on 127.0.0.1 that is no Dask scheduler: to each connection it sends
    ``answer`` (None: nothing, it stays silent) and keeps it open. It stops with the block, and
    on its own after a minute whatever happens."""
    server = socket.create_server(("127.0.0.1", 0))
    server.settimeout(0.1)
    stop, conns = threading.Event(), []
    deadline = time.monotonic() + 60

    def serve() -> None:
        while not stop.is_set() and time.monotonic() < deadline:
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            conns.append(conn)
            if answer is not None:
                conn.sendall(answer)
        for conn in conns:
            conn.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        server.close()


GARBAGE = b"HTTP/1.0 200 OK\r\nContent-Type: text/plain\r\n\r\nnot a scheduler\r\n" * 20
MALFORMED_FRAME = struct.pack("Q", 4) + b"\x01\x02\x03\x04"
"""Dask's framing: 8 bytes of total length, then the frame count (8 bytes) it cannot hold."""


def bench_at(address: str, cwd: Path) -> subprocess.CompletedProcess:
    return qnav("bench", str(maps_dir() / "window.txt"), "--seeds", "1", "--scheduler", address,
                "--out", "b.csv", cwd=cwd, timeout=60)


def one_line_refusal(done: subprocess.CompletedProcess, needle: str, cwd: Path) -> None:
    errors = [line for line in done.stderr.splitlines() if "error:" in line]
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and len(errors) == 1, done.stderr
    assert errors[0].startswith("qnav bench: error: ") and needle in errors[0], done.stderr
    assert not (cwd / "b.csv").exists()


@pytest.mark.parametrize(("answer", "needle"), [
    pytest.param(GARBAGE, "not Dask's protocol", id="garbage"),
    pytest.param(MALFORMED_FRAME, "not Dask's protocol", id="malformed-frame"),
    pytest.param(None, "no answer within 10 s", id="silent"),
])
def test_a_server_that_is_no_scheduler_is_one_line(tmp_path, answer, needle):
    """Garbage, a malformed frame, or silence: exit 2, one line, no traceback (not even the
    client's finalizer's), and no hang past the connect timeout (the process's own timeout)."""
    with fake_server(answer) as address:
        one_line_refusal(bench_at(address, tmp_path), needle, tmp_path)


LONG_HOST = "h" * 300


@pytest.mark.parametrize(("address", "needle"), [
    ("tls://127.0.0.1:8786", "tls:// needs TLS certificates"),
    ("ucx://127.0.0.1:8786", "ucx:// needs UCX"),
    ("inproc://127.0.0.1/1234/1", "inproc:// names a scheduler inside one process"),
    (f"tcp://{LONG_HOST}:8786", "host of 300 characters is not a host name"),
    ("tcp://127.0.0.1:99999", "port 99999 is not in 1-65535"),
])
def test_an_address_qnav_cannot_use_is_refused_before_connecting(address, needle):
    from qnav_core.batch.cluster import ClusterError, connect

    with pytest.raises(ClusterError) as caught:
        connect(address, timeout=1)
    message = str(caught.value)
    assert "\n" not in message and len(message) < 300 and needle in message, message


def test_another_scheme_on_the_command_line_is_one_line(tmp_path):
    one_line_refusal(bench_at("tls://127.0.0.1:8786", tmp_path), "tls://", tmp_path)
    one_line_refusal(bench_at(f"tcp://{LONG_HOST}:8786", tmp_path), "300 characters", tmp_path)


def test_the_help_says_the_connect_timeout():
    from qnav_core.batch.limits import CONNECT_TIMEOUT_S, SCHEDULER_HELP

    assert f"{CONNECT_TIMEOUT_S:g} s" in SCHEDULER_HELP
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "render_batch.py"), "--help"],
                          capture_output=True, text=True, timeout=60)
    assert f"{CONNECT_TIMEOUT_S:g} s" in " ".join(done.stdout.split()), done.stdout
