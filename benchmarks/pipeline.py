"""``qnav fly`` whole and per stage, this checkout against an earlier one, side by side in one run.

    python benchmarks/pipeline.py [--before PATH] [--commit 1242278] [--maps window,forest,city,maze]
                                  [--repeats 3] [--budget 0.3] [--plots] [--json FILE]

Each (map, checkout, repeat) is one ``qnav fly MAP --no-plots --time-budget B --seed 0`` in a
fresh process, the two checkouts taking turns, so that both see the same machine. The earlier
checkout is a git worktree (``--before``; made from ``--commit`` with ``git worktree add`` when
the folder does not exist yet) put first on ``PYTHONPATH``. Stages are timed in-process by
wrapping, by identity, the functions that do them (whichever of the listed names the checkout
has): imports (until the CLI's ``main`` is ready), plan, trajectory, simulate, judge, plots, write
(the mission folder's files without the plots), and "other" (wall time minus the stages). The
table gives medians over the repeats; "x" is before / after. Missions are seeded and planned
under the same budget in both checkouts, so the paths, and so the flights, may differ a little
between versions: compare the "flight s" column.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from installed import bytecode_warning, child_env

ROOT = Path(__file__).resolve().parents[1]
STAGES = {
    "plan": ["qnav_core.planning.solver:solve", "qnav_core.planning.solve:solve",
             "qnav_core.planning.problem:plan"],
    "trajectory": ["qnav_core.mission.run:build_flight_trajectory",
                   "qnav_core.trajectory.build:build_trajectory"],
    "simulate": ["qnav_core.flight.simulate:simulate", "qnav_core.simulate:simulate"],
    "judge": ["qnav_core.mission.run:judge", "qnav_core.mission:judge"],
    "plots": ["qnav_core.mission.plots:plot_mission", "qnav_core.report:plot_mission"],
    "write": ["qnav_core.mission.folder:write_outputs", "qnav_core.report:write_outputs"],
}
COLUMNS = ["wall", "imports", "plan", "trajectory", "simulate", "judge", "plots", "write", "other"]

DRIVER = r'''
import importlib, json, os, sys, time
t0 = time.perf_counter()
# Only the checkout on PYTHONPATH: an editable install's finder would lend it missing modules.
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in (
    f.__module__ if isinstance(f, type) else type(f).__module__).lower()]
stages = json.loads(sys.argv[1]); argv = sys.argv[2:]
for name in ("qnav_core.cli.commands", "qnav_core.cli.main", "qnav_core.cli"):
    try:
        main_module = importlib.import_module(name)
        break
    except ImportError:
        continue
imports = time.perf_counter() - t0
spent, depth = {}, {}

def wrap(stage, function):
    def timed(*args, **kwargs):
        depth[stage] = depth.get(stage, 0) + 1
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            depth[stage] -= 1
            if depth[stage] == 0:
                spent[stage] = spent.get(stage, 0.0) + time.perf_counter() - start
    return timed

def install(stage, candidates):
    for name in candidates:
        module_name, attr = name.split(":")
        try:
            function = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError):
            continue
        timed = wrap(stage, function)
        for module in list(sys.modules.values()):
            namespace = getattr(module, "__dict__", {})
            for key, value in list(namespace.items()):
                if value is function and (getattr(module, "__name__", "") or "").startswith("qnav"):
                    namespace[key] = timed
        return

for stage, candidates in stages.items():
    install(stage, candidates)
code = main_module.main(argv)
spent["wall"] = time.perf_counter() - t0
spent["imports"] = imports
print("PIPELINE " + json.dumps({"code": code, **spent}))
'''


def run_once(checkout: Path, map_path: Path, out: Path, budget: float, plots: bool) -> dict:
    """One mission in a fresh process with ``checkout`` first on the path: its stage times and
    report.json's figures."""
    argv = ["fly", str(map_path), "--out", str(out), "--force", "--seed", "0",
            "--time-budget", str(budget)] + ([] if plots else ["--no-plots"])
    env = child_env(PYTHONPATH=str(checkout))
    done = subprocess.run([sys.executable, "-c", DRIVER, json.dumps(STAGES), *argv],
                          capture_output=True, text=True, env=env, cwd=checkout)
    line = next((x for x in done.stdout.splitlines() if x.startswith("PIPELINE ")), None)
    if line is None:
        raise SystemExit(f"pipeline: {checkout}: {map_path.name}: {done.stderr.strip()[-500:]}")
    times = json.loads(line[len("PIPELINE "):])
    report = json.loads((out / "report.json").read_text())
    if "write" in times:
        times["write"] -= times.get("plots", 0.0)
    times["other"] = times["wall"] - sum(times.get(s, 0.0) for s in COLUMNS[1:-1])
    times["flight_s"] = report.get("flight_time_s")
    times["status"] = report.get("status")
    times["report_simulation_s"] = report.get("simulation_wall_time_s")
    return times


def before_checkout(path: Path, commit: str) -> Path:
    if not path.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), commit],
                       check=True, capture_output=True)
    return path


def median(rows: list[dict], key: str) -> float:
    values = [r.get(key) for r in rows if r.get(key) is not None]
    return statistics.median(values) if values else float("nan")


def table(results: dict) -> str:
    head = (f"{'map':8} {'code':7} " + " ".join(f"{c:>10}" for c in COLUMNS)
            + f" {'flight s':>9} {'sim x real':>10}")
    lines = [head, "-" * len(head)]
    for name, by_code in results.items():
        for code in ("before", "after"):
            rows = by_code[code]
            sim = median(rows, "simulate")
            cells = " ".join(f"{median(rows, c):10.3f}" for c in COLUMNS)
            lines.append(f"{name:8} {code:7} {cells} {median(rows, 'flight_s'):9.1f}"
                         f" {median(rows, 'flight_s') / sim:10.0f}")
        ratio = " ".join(f"{median(by_code['before'], c) / median(by_code['after'], c):9.1f}x"
                         if median(by_code['after'], c) > 0 else f"{'-':>10}" for c in COLUMNS)
        lines.append(f"{name:8} {'x':7} {ratio}")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--before", type=Path, default=Path(tempfile.gettempdir()) / "qnav-before")
    parser.add_argument("--commit", default="1242278")
    parser.add_argument("--maps", default="window,forest,city,maze")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--budget", type=float, default=0.3)
    parser.add_argument("--plots", action="store_true", help="draw the plots too")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    checkouts = {"before": before_checkout(args.before, args.commit), "after": ROOT}
    before_name = subprocess.run(["git", "-C", str(checkouts["before"]), "rev-parse", "--short",
                                  "HEAD"], capture_output=True, text=True).stdout.strip()
    if (warning := bytecode_warning()) is not None:
        print(warning, file=sys.stderr)
    results: dict = {}
    with tempfile.TemporaryDirectory() as scratch:
        for name in args.maps.split(","):
            results[name] = {"before": [], "after": []}
            for code, checkout in checkouts.items():  # warm-up: byte-compile, fill caches
                run_once(checkout, checkout / "maps" / f"{name}.txt", Path(scratch) / code,
                         args.budget, args.plots)
            for repeat in range(args.repeats):
                for code, checkout in checkouts.items():
                    row = run_once(checkout, checkout / "maps" / f"{name}.txt",
                                   Path(scratch) / f"{code}{repeat}", args.budget, args.plots)
                    results[name][code].append(row)
                    print(f"{name} {code} {repeat}: {row['wall']:.2f} s ({row['status']})",
                          file=sys.stderr)
    print(f"qnav fly, seconds (median of {args.repeats}), --time-budget {args.budget}"
          f"{' with plots' if args.plots else ', --no-plots'}; before = {before_name or args.commit}")
    print(table(results))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
