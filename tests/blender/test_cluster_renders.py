"""Renders beyond one process: one long video rendered in chunks (local processes, a real local
Dask cluster) and joined is frame for frame the video of one process rendering the same frames,
and the picture of Blender's own encoder; render_batch.py on the cluster writes what its
workers send back."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from dask_cluster import local_cluster
from tools import decode_video, subprocess_env

from qnav_core.scene.video import chunk_ranges, encode_frames

pytest.importorskip("bpy")

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "render_mission.py"
WINDOW = ROOT / "maps" / "window.txt"
SIZE = (160, 96)
CLIP = ["--no-stills", "--frames", "30-36", "--speed", "4", "--resolution", f"{SIZE[0]}x{SIZE[1]}"]


def render(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=600, env=subprocess_env())


def frames(mp4: Path, size: tuple[int, int] = SIZE) -> np.ndarray:
    return decode_video(mp4, size)


def hashes(mp4: Path) -> list[str]:
    return [hashlib.sha256(f.tobytes()).hexdigest() for f in frames(mp4)]


@pytest.fixture(scope="module")
def mission(tmp_path_factory) -> tuple[Path, Path]:
    """A flown mission, and its clip rendered by one process as frames, encoded once."""
    base = tmp_path_factory.mktemp("split")
    done = subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly", str(WINDOW),
                           "--iterations", "300", "--no-plots", "--out", str(base / "m")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    npz = base / "m" / "mission.npz"
    one = render("--from-npz", str(npz), *CLIP, "--frame-images", "--out", str(base / "frames"))
    assert one.returncode == 0, one.stderr[-2000:]
    reference = encode_frames(base / "frames", 30, 7, 30, base / "reference.mp4")
    return npz, reference


def test_chunk_ranges_cover_every_frame_once():
    for first, last, chunks in ((1, 1, 4), (1, 10, 3), (5, 104, 7), (1, 3939, 20)):
        ranges = chunk_ranges(first, last, chunks)
        covered = [k for a, b in ranges for k in range(a, b + 1)]
        assert covered == list(range(first, last + 1))
        sizes = [b - a + 1 for a, b in ranges]
        assert len(ranges) == min(chunks, last - first + 1) and max(sizes) - min(sizes) <= 1


def test_local_chunks_join_into_the_one_process_video(mission, tmp_path):
    npz, reference = mission
    done = render("--from-npz", str(npz), *CLIP, "--jobs", "2", "--chunks", "3", "--out",
                  str(tmp_path / "split"))
    assert done.returncode == 0, done.stderr[-2000:]
    assert "in 3 chunks" in done.stderr and "joining 7 frames" in done.stderr
    assert sorted(p.name for p in (tmp_path / "split").iterdir() if not p.name.startswith(".")) \
        == ["flight_oblique.mp4"]  # no chunk or frame left behind
    joined = hashes(tmp_path / "split" / "flight_oblique.mp4")
    assert len(joined) == 7 and joined == hashes(reference)


def test_the_joined_video_shows_what_blenders_own_encoder_shows(mission, tmp_path):
    npz, reference = mission
    done = render("--from-npz", str(npz), *CLIP, "--plain", "--out", str(tmp_path / "direct"))
    assert done.returncode == 0, done.stderr[-2000:]
    direct = frames(tmp_path / "direct" / "flight_oblique.mp4").astype(float)
    joined = frames(reference).astype(float)
    assert direct.shape == joined.shape
    psnr = 10 * np.log10(255.0**2 / np.mean((direct - joined) ** 2))
    assert psnr > 40, psnr  # two H.264 encodes of the same frames


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """Two workers whose working folder is not the client's."""
    with local_cluster(workers=2, cwd=tmp_path_factory.mktemp("workers")) as running:
        yield running


def test_chunks_on_a_dask_cluster_join_into_the_same_video(mission, cluster, tmp_path):
    npz, reference = mission
    done = render("--from-npz", str(npz), *CLIP, "--scheduler", cluster.address, "--out",
                  str(tmp_path / "cluster"))
    assert done.returncode == 0, done.stderr[-2000:]
    assert "in 2 chunks on tcp://127.0.0.1:" in done.stderr
    assert hashes(tmp_path / "cluster" / "flight_oblique.mp4") == hashes(reference)


def test_a_render_batch_on_a_cluster_writes_what_the_workers_send_back(cluster, tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "room.txt").write_bytes(WINDOW.read_bytes())  # only here, relative
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "render_batch.py"), "maps/room.txt", "--seeds",
         "2", "--scheduler", cluster.address, "--iterations", "200", "--resolution", "64x48",
         "--frames", "1-3", "--no-stills", "--out", "batch"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path, env=subprocess_env())
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "2 of 2 rendered, 0 failed" in done.stdout
    for seed in (0, 1):
        sub = tmp_path / "batch" / f"room_seed{seed}"
        assert {"flight_oblique.mp4", "mission.npz", "report.json"} <= {p.name for p in sub.iterdir()}
        assert (sub / ".qnav-manifest.json").exists()  # written by this process, as its own
        report = json.loads((sub / "report.json").read_text())
        assert report["status"] == "success" and report["seed"] == seed
        assert report["map"] == "maps/room.txt"  # named as the client gave it
        assert "wrote" in (tmp_path / "batch" / f"room_seed{seed}.log").read_text()
        assert len(frames(sub / "flight_oblique.mp4", (64, 48))) == 3
