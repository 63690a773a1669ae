"""Batch work on local processes against a real local Dask cluster, side by side in one run.

    python benchmarks/cluster.py [--seeds 6] [--iterations 500] [--frames 60] [--resolution 1280x720]

Rows (every cluster is Dask's own ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1,
started here by ``qnav_core.batch.cluster.local_cluster``, two single-thread workers on this machine):

- overhead per task: 200 tasks that do nothing, through local processes (2 at once) and through
  the cluster (2 workers): wall time per task, in ms;
- missions: ``qnav bench`` of window and forest x ``--seeds`` seeds (fixed ``--iterations``, so
  every way flies the same missions): 1 and 2 local processes, and the cluster: missions a minute;
- video: ``--frames`` frames of the forest's flight at ``--resolution`` with Workbench: one process
  (Blender's encoder), 2 local chunks, and 2 chunks on the cluster (frames as PNGs, joined by one
  ffmpeg encode): frames a second, everything from the first chunk to the joined MP4 included.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from qnav_core.base.resources import maps_dir
from qnav_core.base.settings import replace_setting
from qnav_core.batch.bench import bench_jobs, run_bench
from qnav_core.batch.cluster import DaskExecutor, local_cluster
from qnav_core.batch.executor import ProcessExecutor
from qnav_core.mission.run import MissionOptions

ROOT = Path(__file__).resolve().parents[1]
RENDER = ROOT / "scripts" / "render_mission.py"


def nothing(job: int) -> int:
    return job


def overhead_ms(executor, tasks: int = 200) -> float:
    t0 = time.perf_counter()
    results = list(executor.submit_all(nothing, range(tasks)))
    assert len(results) == tasks
    return (time.perf_counter() - t0) / tasks * 1000


def missions_per_minute(folder: Path, name: str, seeds: int, iterations: int, **how) -> tuple:
    options = replace_setting(MissionOptions(), iterations=iterations, time_budget=None)
    jobs = bench_jobs([str(maps_dir() / "window.txt"), str(maps_dir() / "forest.txt")], seeds,
                      options)
    t0 = time.perf_counter()
    outcome = run_bench(jobs, folder / f"{name}.csv", **how)
    wall = time.perf_counter() - t0
    ok = sum(r.get("status") == "success" for r in outcome.rows)
    return len(jobs) / wall * 60, f"{ok}/{len(jobs)}", wall


def render_fps(npz: Path, out: Path, frames: int, resolution: str, *extra: str) -> float:
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, str(RENDER), "--from-npz", str(npz), "--no-stills",
                           "--frames", f"1-{frames}", "--resolution", resolution, *extra,
                           "--out", str(out)], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"render failed: {done.stderr[-2000:]}")
    # Setup (starting Python, importing bpy, building the scene) is in every row alike.
    return frames / (time.perf_counter() - t0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--iterations", type=int, default=500)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--resolution", default="1280x720")
    args = parser.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    print(f"{os.cpu_count()} cores; cluster: 2 Dask workers x 1 thread on 127.0.0.1\n")
    rows = []
    with tempfile.TemporaryDirectory() as tmp, local_cluster(2, cwd=tmp) as address:
        folder = Path(tmp)
        cluster = DaskExecutor(address)
        rows.append(("task overhead", "local, 2 processes", f"{overhead_ms(ProcessExecutor(2)):.1f} ms"))
        rows.append(("task overhead", "Dask, 2 workers", f"{overhead_ms(cluster):.1f} ms"))
        for name, how in (("local, 1 process", {"workers": 1}),
                          ("local, 2 processes", {"workers": 2}),
                          ("Dask, 2 workers", {"scheduler": address})):
            rate, ok, wall = missions_per_minute(folder, name.replace(" ", "_").replace(",", ""),
                                                 args.seeds, args.iterations, **how)
            rows.append(("missions", name, f"{rate:.1f} /min ({ok} ok, {wall:.1f} s)"))
        fly = subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly",
                              str(maps_dir() / "forest.txt"), "--iterations", "3000", "--no-plots",
                              "--out", str(folder / "forest")], capture_output=True, text=True)
        if fly.returncode != 0:
            raise SystemExit(fly.stderr)
        npz = folder / "forest" / "mission.npz"
        for name, extra in (("one process", ()), ("local, 2 chunks", ("--jobs", "2")),
                            ("Dask, 2 chunks", ("--scheduler", address))):
            fps = render_fps(npz, folder / f"video_{len(rows)}", args.frames, args.resolution,
                             *extra)
            rows.append((f"video {args.frames} frames", name, f"{fps:.2f} frames/s"))
        cluster.close()
    print(f"{'what':<18} {'how':<20} {'figure'}")
    print("-" * 66)
    for what, how, figure in rows:
        print(f"{what:<18} {how:<20} {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
