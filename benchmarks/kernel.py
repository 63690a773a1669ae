"""The compiled flight kernel against its plain twin, side by side, in one run.

    .venv/bin/python benchmarks/kernel.py [--maps window forest city] [--repeats 3] [--no-cold]

Needs the ``fast`` extra (numba). For each bundled map the mission's trajectory is made once
(seeded, 600 planner iterations), then ``simulate`` flies it on the plain loop (``QNAV_JIT=0``)
and on the kernel (``QNAV_JIT=1``, warm cache), alternately, ``--repeats`` times each; the table
gives the steps, the median wall time of the flight loop (``FlightLog.wall_time_s``, what
report.json's ``simulation_wall_time_s`` is), steps per second, the speed-up, and the largest
difference between the two flights' states (the twins must agree to 1e-9).

Cold cache (unless ``--no-cold``): a fresh Python with an empty ``NUMBA_CACHE_DIR`` compiles the
kernel in-process (``QNAV_JIT=1``) and flies the last map, against a fresh Python flying it
plain; and ``qnav fly`` of the last map whole (wall and CPU time, report.json's
``simulation_wall_time_s``): plain (``QNAV_JIT=0``), cold (a fresh copy of ``qnav_core`` with an
empty ``__pycache__``: the first run after install, which flies plain and compiles in the
background), plain again, and warm. Last, the size numba and llvmlite take in site-packages.

Timings are wall-clock on whatever else the machine runs: the load average is printed at the
start and the end.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from qnav_core.base.resources import maps_dir
from qnav_core.flight.simulate import simulate
from qnav_core.mission.run import MissionOptions, run_mission
from qnav_core.vehicles import load_vehicle

FIELDS = ("pos", "vel", "quat", "omega", "rotor_speeds")
ROOT = Path(__file__).resolve().parents[1]


def trajectory(name: str):
    m = run_mission(maps_dir() / f"{name}.txt", MissionOptions.of(iterations=600, time_budget=None))
    if m.trajectory is None:
        raise SystemExit(f"{name}: {m.report.message}")
    return m.trajectory


def fly(trajectory, mode: str):
    os.environ["QNAV_JIT"] = mode
    return simulate(trajectory, load_vehicle())


def warm_table(names: list[str], repeats: int) -> None:
    fly(trajectory("window"), "1")  # compiles (or loads) the kernel before any timing
    print(f"{'map':<8} {'steps':>7} {'plain s':>8} {'compiled s':>10} {'plain steps/s':>13} "
          f"{'compiled steps/s':>16} {'speed-up':>8} {'max |diff|':>10}")
    for name in names:
        path = trajectory(name)
        walls = {"0": [], "1": []}
        logs = {}
        for _ in range(repeats):
            for mode in ("0", "1"):
                logs[mode] = fly(path, mode)
                walls[mode].append(logs[mode].wall_time_s)
        plain, fast = (statistics.median(walls[m]) for m in ("0", "1"))
        steps = len(logs["0"].t)
        diff = max(float(np.abs(getattr(logs["0"], f) - getattr(logs["1"], f)).max())
                   for f in FIELDS) if steps == len(logs["1"].t) else float("nan")
        print(f"{name:<8} {steps:>7,} {plain:>8.3f} {fast:>10.4f} {steps / plain:>13,.0f} "
              f"{steps / fast:>16,.0f} {plain / fast:>7.0f}x {diff:>10.1e}")


def timed(cmd: list[str], env: dict[str, str], cwd: str) -> tuple[float, float, str]:
    """Wall and CPU seconds (user + system, of the process and those it waited for, not of a
    detached background compiler) of ``cmd``, and what it printed."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}: {done.stderr}")
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return wall, cpu, done.stdout + done.stderr


def cold(name: str) -> None:
    base = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "QNAV_JIT"))}
    code = ("import pickle, sys, time; from qnav_core.flight.simulate import simulate\n"
            "t = pickle.load(open(sys.argv[1], 'rb')); s = time.perf_counter()\n"
            "log = simulate(t); print(f'{log.engine} {time.perf_counter() - s:.2f} s', *log.notes)")
    with tempfile.TemporaryDirectory() as scratch:
        saved = Path(scratch) / "t.pkl"
        saved.write_bytes(pickle.dumps(trajectory(name)))
        for label, extra in (("plain", {"QNAV_JIT": "0"}),
                             ("cold, compiled in-process", {"QNAV_JIT": "1",
                                                            "NUMBA_CACHE_DIR": f"{scratch}/c1"}),
                             ("warm", {"QNAV_JIT": "1", "NUMBA_CACHE_DIR": f"{scratch}/c1"})):
            wall, cpu, out = timed([sys.executable, "-c", code, str(saved)],
                                   {**base, "PYTHONPATH": str(ROOT), **extra}, scratch)
            print(f"simulate({name}) in a fresh Python, {label}: {wall:.2f} s wall, {cpu:.2f} s CPU"
                  f" ({out.strip()})")
        # The first run after install: a fresh copy of qnav_core, whose __pycache__ is empty.
        fresh = Path(scratch) / "src"
        shutil.copytree(ROOT / "qnav_core", fresh / "qnav_core",
                        ignore=shutil.ignore_patterns("__pycache__"))
        runs = (("plain (QNAV_JIT=0)", ROOT, {"QNAV_JIT": "0"}),
                ("cold: the first run after install", fresh, {}),
                ("plain again", ROOT, {"QNAV_JIT": "0"}),
                ("warm (once the background compile is done)", fresh, {}))
        for label, root, extra in runs:
            if root == fresh:
                _wait_for_compiler(fresh)
            out_dir = Path(scratch) / "out"
            wall, cpu, out = timed([sys.executable, "-m", "qnav_core.cli", "fly",
                                    str(maps_dir() / f"{name}.txt"), "--no-plots", "--force",
                                    "--out", str(out_dir)],
                                   {**base, "PYTHONPATH": str(root), **extra}, scratch)
            report = json.loads((out_dir / "report.json").read_text())
            notes = [n for n in report.get("notes", []) if "kernel" in n]
            print(f"qnav fly {name} --no-plots, {label}: {wall:.2f} s wall, {cpu:.2f} s CPU,"
                  f" simulation_wall_time_s {report['simulation_wall_time_s']:.3f} {notes}")


def _wait_for_compiler(root: Path) -> None:
    deadline = time.monotonic() + 300
    while list(root.rglob("*.compiling")) and time.monotonic() < deadline:
        time.sleep(0.5)


def sizes() -> None:
    import llvmlite
    import numba

    total = 0
    for module in (numba, llvmlite):
        folder = Path(module.__file__).parent
        size = sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())
        total += size
        print(f"{module.__name__} {module.__version__}: {size / 1e6:.0f} MB ({folder})")
    print(f"numba + llvmlite: {total / 1e6:.0f} MB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=["window", "forest", "city"])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-cold", action="store_true")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}; Python {sys.version.split()[0]}, numpy {np.__version__}")
    warm_table(args.maps, args.repeats)
    if not args.no_cold:
        cold(args.maps[-1])
    sizes()
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
