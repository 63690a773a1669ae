"""Teams of drones (issue 28): the targets, the scale, and the single drone left unchanged.

Usage: ``.venv/bin/python benchmarks/team.py [--quick] [--before WORKTREE] [--seed N]``

- **Targets**: four drones swapping diagonal corners round a central cube; six Crazyflies
  crossing the course's flappy-bird map head-on (three each way, through the same gaps); nine
  Crazyflies taking off from a 3 x 3 floor grid 0.5 m apart and landing in the opposite corner
  of a room. Each must succeed with every drone within 0.1 m of its goal and no pair inside the
  ellipsoid, checked here on the flown states by a brute-force pair loop (not the team code's
  vectorised closest pair).
- **Scale**: drones crossing the bundled forest (west to east and south to north, in lanes at
  two heights) and an open 20 x 20 x 5 m map (the same lanes, all at one height, each west
  drone and its south partner reaching their crossing at the same moment), in teams of growing
  size: wall time per drone and its growth.
- **Single drone**: the bundled forest's default mission (`qnav fly`, as the README's first
  command) in this checkout and in ``--before`` (a worktree of the commit before issue 28),
  side by side in one run: with an iteration budget, the same figures to the last digit; with
  the default time budget, the wall time.

Figures go in the issue's closing note (no timed assertions anywhere).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from qnav_core.base.resources import maps_dir
from qnav_core.mission.options import MissionOptions
from qnav_core.team.run import run_team
from qnav_core.team.separation import Separation

REPO = Path(__file__).resolve().parent.parent
COURSE = REPO / "tests" / "data" / "real_maps"

CUBE = "boundary 0 0 0 6 6 3\nblock 2.5 2.5 0 3.5 3.5 3 120 120 120\n"
ROOM = "boundary 0 0 0 5 5 2.5\n"
OPEN = "boundary 0 0 0 20 20 5\n"


def team_csv(rows: list[tuple[str, tuple, tuple]], drone: str | None = None) -> str:
    """A team file of (name, start, goal) rows."""
    header = "name,sx,sy,sz,gx,gy,gz" + (",drone" if drone else "")
    lines = [header]
    for name, s, g in rows:
        lines.append(",".join([name, *(f"{v:g}" for v in (*s, *g))] + ([drone] if drone else [])))
    return "\n".join(lines) + "\n"


def swap_four() -> list:
    corners = [(1, 1), (5, 5), (1, 5), (5, 1)]
    return [(f"d{k}", (*c, 1.5), (6 - c[0], 6 - c[1], 1.5)) for k, c in enumerate(corners)]


def head_on_six() -> list:
    """Three from the west end of the flappy-bird map, three from the east, each to the other
    end at its own height and lane, so that every west drone meets every east one."""
    rows = []
    for k, (y, z) in enumerate([(1.0, 5.0), (2.5, 4.5), (4.0, 5.0)]):
        rows.append((f"w{k}", (1.5, y, z), (19.5, y + 0.4, z)))
        rows.append((f"e{k}", (19.5, y - 0.4, z), (1.5, y, z - 0.5)))
    return rows


def floor_grid_nine() -> list:
    rows = []
    for i in range(3):
        for j in range(3):
            start = (0.5 + 0.5 * i, 0.5 + 0.5 * j, 0.0)
            rows.append((f"cf{3 * i + j}", start, (5.0 - start[0], 5.0 - start[1], 0.0)))
    return rows


def crossing(n: int, size: float = 20.0, heights=(1.5, 3.5), edge: float = 0.6,
             offset: float = 0.5) -> list:
    """``n`` drones: half from the west edge to the east, half from the south to the north, in
    lanes spread over the map, alternating between the ``heights``; a south drone's lane is
    ``offset`` east of its west partner's (0: each pair reaches its crossing at the same time)."""
    half = n // 2
    lanes = np.linspace(3.0, size - 3.0, max(half, n - half))
    rows = []
    for k in range(n):
        lane, z = float(lanes[k // 2]), heights[(k // 2) % len(heights)]
        if k % 2 == 0:
            rows.append((f"x{k}", (edge, lane, z), (size - edge, lane, z)))
        else:
            rows.append((f"y{k}", (lane + offset, edge, z), (lane + offset, size - edge, z)))
    return rows


def brute_force_check(outcome, separation: Separation) -> tuple[float, float]:
    """(smallest normalised distance over every pair at every flown step, largest goal error),
    from the flights themselves: each drone's state held after its flight ended."""
    flights = list(outcome.missions.values())
    t = np.unique(np.concatenate([m.flight.t for m in flights]))
    positions = []
    for m in flights:
        idx = np.clip(np.searchsorted(m.flight.t, t, side="right") - 1, 0, len(m.flight.t) - 1)
        positions.append(m.flight.pos[idx])
    best = np.inf
    for i in range(len(positions)):
        for j in range(i + 1, len(positions)):
            delta = positions[i] - positions[j]
            d = np.sqrt((delta[:, 0] ** 2 + delta[:, 1] ** 2) / separation.rx ** 2
                        + delta[:, 2] ** 2 / separation.rz ** 2)
            best = min(best, float(d.min()))
    goal_error = max(float(np.linalg.norm(m.flight.pos[-1] - m.report.goal)) for m in flights)
    return best, goal_error


def run_case(name: str, map_text: str | Path, rows: list, drone: str | None, seed: int,
             folder: Path) -> dict:
    map_path = map_text if isinstance(map_text, Path) else folder / f"{name}.txt"
    if not isinstance(map_text, Path):
        map_path.write_text(map_text)
    team_path = folder / f"{name}.csv"
    team_path.write_text(team_csv(rows, drone))
    t0 = time.perf_counter()
    outcome = run_team(str(map_path), team_path, MissionOptions.of(seed=seed))
    wall = time.perf_counter() - t0
    r = outcome.report
    row = {"case": name, "drones": len(rows), "status": str(r.status), "wall_s": wall,
           "plan_s": r.planning_time_s, "per_drone_s": wall / len(rows), "d_min": None,
           "goal_err_m": None, "ok": sum(d["status"] == "success" for d in r.drones),
           "team_time_s": r.team_time_s, "max_delay_s": None, "message": r.message}
    if outcome.missions:
        sep = outcome.plan.separation
        row["d_min"], row["goal_err_m"] = brute_force_check(outcome, sep)
        row["max_delay_s"] = max(d.delay_s for d in outcome.plan.drones)
    return row


def single_drone(checkout: Path, folder: Path, label: str, fixed: bool) -> dict:
    """The README's first command's mission in ``checkout``: its figures and wall time.
    ``fixed``: with an iteration budget (``--iterations 3000 --seed 0``), so that the same code
    gives the same figures to the last digit; else the default time budget, for the speed."""
    out = folder / f"single_{label}_{fixed}"
    env = {"PYTHONPATH": str(checkout), "PATH": "/usr/bin:/bin"}
    extra = ["--iterations", "3000", "--seed", "0"] if fixed else []
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly", "--out", str(out),
                           "--force", "--no-plots", *extra], cwd=checkout, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        return {"label": label, "wall_s": wall, "status": done.stderr.strip().splitlines()[-1]}
    r = json.loads((out / "report.json").read_text())
    return {"label": label, "wall_s": wall, "status": r["status"],
            "path_m": r["path_length_m"], "flight_s": r["flight_time_s"],
            "goal_err_m": r["goal_error_m"], "rms_m": r["tracking_rms_m"]}


def fmt(value, spec: str = ".2f") -> str:
    return "-" if value is None else format(value, spec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="targets and the smallest teams")
    parser.add_argument("--before", type=Path, help="worktree of the commit before issue 28")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cases", help="comma-separated case names (default: all)")
    parser.add_argument("--no-single", action="store_true", help="leave out the single drone")
    args = parser.parse_args()
    cases = [("swap4", CUBE, swap_four(), None),
             ("headon6", COURSE / "ece276b_flappy_bird.txt", head_on_six(), "crazyflie"),
             ("grid9", ROOM, floor_grid_nine(), "crazyflie")]
    forest = maps_dir() / "forest.txt"
    sizes = (4, 8) if args.quick else (4, 8, 16)
    cases += [(f"forest{n}", forest, crossing(n), None) for n in sizes]
    sizes = (8,) if args.quick else (8, 16, 32)
    cases += [(f"open{n}", OPEN, crossing(n, heights=(2.5,), offset=0.0), None)  # one layer,
              for n in sizes]                                     # every pair meeting head-on
    if args.cases:
        cases = [case for case in cases if case[0] in args.cases.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        print(f"{'case':<9} {'drones':>6} {'status':<10} {'ok':>5} {'d_min':>6} {'goal_err':>9}"
              f" {'delay':>6} {'team_t':>7} {'plan_s':>7} {'wall_s':>7} {'s/drone':>8}")
        for name, map_text, team, drone in cases:
            row = run_case(name, map_text, team, drone, args.seed, folder)
            rows.append(row)
            print(f"{row['case']:<9} {row['drones']:>6} {row['status']:<10}"
                  f" {row['ok']:>2}/{row['drones']:<2} {fmt(row['d_min']):>6}"
                  f" {fmt(row['goal_err_m'], '.4f'):>9} {fmt(row['max_delay_s']):>6}"
                  f" {fmt(row['team_time_s'], '.1f'):>7} {fmt(row['plan_s'], '.1f'):>7}"
                  f" {row['wall_s']:>7.1f} {row['per_drone_s']:>8.2f}", flush=True)
            if row["status"] != "success":
                print(f"          {row['message']}")
        print("\ngrowth of the wall time per drone (each size against the smallest of its map):")
        for prefix in ("forest", "open"):
            series = [r for r in rows if r["case"].startswith(prefix)]
            if not series:
                continue
            base = series[0]["per_drone_s"]
            print(f"  {prefix}: " + ", ".join(f"{r['drones']} drones {r['per_drone_s']:.2f} s"
                                              f" ({r['per_drone_s'] / base:.2f}x)" for r in series))
        if args.no_single:
            return
        print("\nsingle drone, the bundled forest's default mission (qnav fly --no-plots):")
        checkouts = [("now", REPO)] + ([("before", args.before)] if args.before else [])
        print(f"  {'code':<7} {'budget':<16} {'status':<8} {'path_m':>9} {'flight_s':>9}"
              f" {'goal_err':>9} {'rms_m':>9} {'wall_s':>7}")
        for fixed in (True, False):
            for label, checkout in checkouts:
                s = single_drone(checkout, folder, label, fixed)
                budget = "3000 iterations" if fixed else "1 s (default)"
                print(f"  {label:<7} {budget:<16} {s['status']:<8} {fmt(s.get('path_m'), '.5f'):>9}"
                      f" {fmt(s.get('flight_s'), '.4f'):>9} {fmt(s.get('goal_err_m'), '.6f'):>9}"
                      f" {fmt(s.get('rms_m'), '.6f'):>9} {s['wall_s']:>7.1f}")


if __name__ == "__main__":
    main()
