"""Real-drone exports on every bundled map: how many pieces the Crazyflie would need against its
31-piece memory, what a re-fit into 31 costs in flight time, and how the Tello's straight moves
compare with the trajectory.

    .venv/bin/python benchmarks/export.py [--iterations 3000]

Each map is flown once (seed 0, a fixed iteration budget, so the table repeats on any machine up
to timing columns). ``refit`` is ``qnav export --refit``'s re-fit (longer pieces through the
path's corners, then flown in the simulation and judged); ``tello s`` is the script's own time
estimate (each move's length over its speed, take-off and landing not counted). There is no peer
exporter to run beside it; the peers' own readers (a Horner evaluator of the CSV, a replay of
the Tello moves) are in ``tests/core/test_export.py``.
"""

from __future__ import annotations

import argparse
import math
import time

from qnav_core.base.resources import maps_dir
from qnav_core.export import ExportError, MissionFiles, TelloOptions, tello_moves
from qnav_core.export.crazyflie import FIRMWARE_MAX_PIECES
from qnav_core.export.refit import refit
from qnav_core.mission.run import MissionOptions, run_mission

MAPS = ("forest", "maze", "window", "building", "slalom", "corridor", "city")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=3000)
    args = parser.parse_args()
    print(f"Crazyflie memory: {FIRMWARE_MAX_PIECES} pieces. Seed 0, {args.iterations} planner"
          " iterations.\n")
    print(f"{'map':<10} {'pieces':>6} {'traj s':>7} {'refit':>6} {'refit s':>8} {'+time':>6}"
          f" {'refit wall s':>12} {'tello moves':>11} {'tello s':>8}")
    print("-" * 84)
    for name in MAPS:
        mission = run_mission(maps_dir() / f"{name}.txt",
                              MissionOptions.of(iterations=args.iterations, time_budget=None))
        if mission.status != "success":
            print(f"{name:<10} mission {mission.status}")
            continue
        files = MissionFiles.from_mission(mission, name)
        traj = files.trajectory
        t0 = time.perf_counter()
        try:
            fitted = refit(files, FIRMWARE_MAX_PIECES) if traj.n_segments > FIRMWARE_MAX_PIECES else traj
            refit_cols = (f"{fitted.n_segments:>6} {fitted.duration:>8.2f}"
                          f" {100 * (fitted.duration / traj.duration - 1):>+5.0f}%")
        except ExportError as err:
            refit_cols = f"{'-':>6} {'-':>8} {'-':>6}  ({err})"
        wall = time.perf_counter() - t0
        try:
            moves, _ = tello_moves(traj.waypoints, traj.knots, files.spaces.judged, files.spaces.body,
                                   TelloOptions())
            tello = (f"{len(moves):>11}"
                     f" {sum(math.hypot(m.dx, m.dy, m.dz) / m.speed for m in moves):>8.1f}")
        except ExportError as err:
            tello = f"{'refused':>11} ({err})"
        print(f"{name:<10} {traj.n_segments:>6} {traj.duration:>7.2f} {refit_cols.split('  (')[0]}"
              f" {wall:>12.2f} {tello}" + (f"  {refit_cols.split('  ', 1)[1]}"
                                           if "  (" in refit_cols else ""), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
