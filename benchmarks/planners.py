"""qnav's planners against OMPL's, side by side, on every bundled map.

    python benchmarks/planners.py [--maps forest,window | --maps all] [--seeds 10 | --quick]
                                  [--budget 2.0] [--early 0.5] [--json FILE] [--reference-cache FILE]
                                  [--planners LABEL,...] [--first [--before CHECKOUT]]

``--first``: time to the first solution and path length only, qnav informed and rrtconnect
against OMPL RRTConnect (``--planners`` overrides), with ``--before CHECKOUT`` adding qnav's
planners from another checkout (e.g. a git worktree of the code before a change), run in the same
sweep, so that before, after and OMPL share the machine's state. ``--maps all`` is every bundled
map and every map of ``tests/data/real_maps`` that its authors' mission says has a path (with
that mission's start and goal).

Planners: qnav's informed, rrtstar and rrtconnect, and OMPL's (PyPI ``ompl`` 2.0) RRTstar,
InformedRRTstar, BITstar and RRTConnect. OMPL is given qnav's problem exactly: the shrunk free box
as the state space bounds, ``World.point_free`` as the state validity checker, ``World.segment_free``
as an exact motion validator (no sampling at a resolution), path length as the objective, and
qnav's 0.6 m RRT* step as the range of OMPL's RRTstar and InformedRRTstar (BITstar has none).
RRTConnect keeps OMPL's default range, a fifth of the space's diagonal, which qnav's RRT-Connect
also uses. Other settings are each library's defaults.

Each (map, planner, seed) is one run of ``--budget`` seconds in a fresh process of its own, run
one after another: OMPL's random generator can only be seeded before its first use, and a fresh
process also keeps every run's timing clean. OMPL gets seed + 1, as it refuses a seed of 0.

Measured per run: success (an exact solution by the end of the budget), the time to the first
solution, the best raw (tree) cost at ``--early`` seconds and at the end of the budget, and the
final cost after qnav's shortcutting or, for OMPL, ``PathSimplifier.simplifyMax`` (both run after
the budget, for every planner). The table gives per map and planner the success rate and medians
over the seeds; a run without a solution counts as infinitely slow and costly, so a median shows
"-" when half or more of the runs lack one. "final/ref" is the median final cost over the
reference length: a near-optimal path from ``qnav_core/references.py`` (a grid Dijkstra pulled
taut), computed once per map and cached in ``--reference-cache``. RRT-Connect (both libraries)
stops at its first solution, so its raw costs are that solution's.

A default run (7 maps, 7 planners, 10 seeds, 2 s) takes about 16 minutes on a 2-core machine,
half a minute of it the references when they are not cached yet.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np

import qnav_core.world.references
from qnav_core.base.resources import bundled_maps
from qnav_core.planning import PlannerOptions, PlanningProblem, registry, solve
from qnav_core.world.maps import read_map
from qnav_core.world.references import reference_length
from qnav_core.world.space import World

QNAV_PLANNERS = {f"qnav {name}": name for name in registry.PLANNERS}
OMPL_PLANNERS = {
    "OMPL RRTstar": "RRTstar",
    "OMPL InformedRRTstar": "InformedRRTstar",
    "OMPL BITstar": "BITstar",
    "OMPL RRTConnect": "RRTConnect",
}
PLANNERS = [*QNAV_PLANNERS, *OMPL_PLANNERS]
STOPS_AT_FIRST = {label for label, name in QNAV_PLANNERS.items()
                  if not registry.PLANNERS[name].refines} | {"OMPL RRTConnect"}
"""Planners whose run ends at the first solution (qnav's declare it in its registry)."""

OMPL_RANGE_M = {"RRTstar": 0.6, "InformedRRTstar": 0.6}
"""qnav's RRT* step as the range of OMPL's RRT* planners; others keep OMPL's default."""
REFERENCE_CELLS = {"city": 1_000_000}
"""Grid cells for the reference path where the default 300,000 is too coarse (city is 163 m wide)."""
DEFAULT_REFERENCE_CELLS = 300_000
RESULT_PREFIX = "TRIAL-RESULT "
"""Marks the child's result line on its stdout (OMPL may print there too)."""
CHECKOUT = Path(__file__).resolve().parents[1]
"""The checkout this script belongs to: its qnav_core is the one measured (children get it on
PYTHONPATH, ahead of any installed qnav), unless a run names another (``--before``)."""
REAL_MAPS = CHECKOUT / "tests" / "data" / "real_maps"
"""Map files as their authors wrote them, with the authors' missions (``missions.toml``)."""
FIRST_PLANNERS = ["qnav informed", "qnav rrtconnect", "OMPL RRTConnect"]
"""``--first``'s default planners: qnav's default and its first-solution planner, OMPL's."""
BEFORE = "before "
"""Prefix of the labels of qnav planners run from ``--before``'s checkout."""


# ---------------------------------------------------------------------------------------- one run


def _outcome(
    success: bool,
    history: list[tuple[float, float]],
    early: float,
    cost_raw: float | None,
    cost_final: float | None,
    valid: bool,
) -> dict:
    """The measured quantities of a run from its cost history: (seconds, best cost) at each drop."""
    at_early = [cost for t, cost in history if t <= early]
    return {
        "success": success,
        "time_to_first_s": history[0][0] if success and history else None,
        "cost_early_m": at_early[-1] if success and at_early else None,
        "cost_raw_m": cost_raw if success else None,
        "cost_final_m": cost_final if success else None,
        "path_valid": valid if success else None,
    }


def run_qnav(world: World, start, goal, planner: str, seed: int, budget: float, early: float) -> dict:
    """One run of a qnav planner (``informed``, ``rrtstar`` or ``rrtconnect``). The modules a
    search may import on first use (scipy.spatial, for a tree past a thousand nodes: 0.3-0.5 s
    in a fresh process here) are imported first, as OMPL's are before its run: a process's
    one-time imports are not a plan's time to its first solution. The compiled RRT-Connect
    (numba, a kernel in numba's cache) is loaded the same way, where this checkout has it: qnav
    searches on it where numba is loaded (the add-on, bench workers), on its plain twin else."""
    import scipy.spatial  # noqa: F401

    try:
        from qnav_core.mission.kernels import preload_kernels
    except ImportError:  # a checkout from before the compiled planners
        preload_kernels = None
    if preload_kernels is not None:
        preload_kernels()

    r = solve(PlanningProblem.in_world(world, start, goal),
              PlannerOptions(planner=planner, time_budget=budget, seed=seed))
    history = [(float(t), float(cost)) for t, _, cost in r.cost_history]
    out = _outcome(r.ok, history, early, r.cost_m, r.shortcut_cost_m, r.ok and _qnav_valid(world, r))
    out["time_to_first_s"] = r.time_to_first_s
    out["iterations"] = r.iterations
    out["stop"] = getattr(r, "stop", None)  # which rule ended the search (absent in older code)
    return out


def _qnav_valid(world: World, r) -> bool:
    """A qnav path is free in ``world``, but for its first (last) segment from an end in the
    margin, which is free in the end legs' world (the drone's own size) instead."""
    path, ends = r.waypoints, r.endpoints
    legs = r.spaces.legs if r.spaces is not None else world
    last = len(path) - 2

    def free(k: int) -> bool:
        in_leg = (k == 0 and ends[0].kind != "free") or (k == last and ends[1].kind != "free")
        return (legs if in_leg else world).segment_free(path[k], path[k + 1])

    return all(free(k) for k in range(last + 1)) if last >= 0 else legs.point_free(path[0])


def ends_of(world: World, start, goal) -> tuple:
    """The points qnav's search plans between (an end in the margin is left by its end leg
    first) and the end legs' total length: OMPL plans between the same points."""
    ends = PlanningProblem.in_world(world, start, goal).endpoints
    return ends[0].plan_point, ends[1].plan_point, ends[0].leg_length + ends[1].leg_length


def ompl_space(world: World) -> tuple:
    """OMPL's (state space, space information, motion validator) for qnav's problem: the shrunk
    free box as the bounds, ``World.point_free`` as the state validity checker and
    ``World.segment_free`` as an exact motion validator. The caller keeps the validator alive
    while OMPL uses it."""
    import ompl.base as ob

    class ExactMotionValidator(ob.MotionValidator):
        """A motion is valid when qnav's exact segment test says so."""

        def checkMotion(self, s1, s2) -> bool:
            return world.segment_free((s1[0], s1[1], s1[2]), (s2[0], s2[1], s2[2]))

    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for axis in range(3):
        bounds.setLow(axis, float(world.bound_lo[axis]))
        bounds.setHigh(axis, float(world.bound_hi[axis]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: world.point_free((s[0], s[1], s[2])))
    validator = ExactMotionValidator(si)
    si.setMotionValidator(validator)
    si.setup()
    return space, si, validator


def run_ompl(world: World, start, goal, planner: str, seed: int, budget: float, early: float) -> dict:
    """One run of an OMPL geometric planner (its class name in ``ompl.geometric``).

    Must run in a fresh process: OMPL's global random generator is seeded here, which only
    works before anything in the process has drawn from it.
    """
    import ompl.base as ob
    import ompl.geometric as og
    import ompl.util as ou

    ou.setLogLevel(ou.LOG_WARN)
    ou.RNG.setSeed(seed + 1)  # OMPL refuses 0
    space, si, _validator = ompl_space(world)  # _validator: kept alive while OMPL uses it
    start, goal, legs = ends_of(world, start, goal)  # OMPL's costs get the legs' length added

    start_state, goal_state = space.allocState(), space.allocState()
    for axis in range(3):
        start_state[axis] = float(start[axis])
        goal_state[axis] = float(goal[axis])
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start_state, goal_state)
    pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    algorithm = getattr(og, planner)(si)
    if planner in OMPL_RANGE_M:
        algorithm.setRange(OMPL_RANGE_M[planner])
    algorithm.setProblemDefinition(pdef)
    algorithm.setup()

    # The intermediate-solution callback does not take Python callables, so the termination
    # condition, polled every iteration, records the best cost each time it drops.
    history: list[tuple[float, float]] = []
    best_cost: Callable[[], float] | None = (
        (lambda: algorithm.bestCost().value()) if hasattr(algorithm, "bestCost") else None
    )
    t0 = time.perf_counter()

    def done() -> bool:
        elapsed = time.perf_counter() - t0
        if best_cost is not None:
            cost = best_cost()
            if np.isfinite(cost) and (not history or cost + legs < history[-1][1]):
                history.append((elapsed, cost + legs))
        return elapsed >= budget

    algorithm.solve(ob.PlannerTerminationCondition(done))
    solve_s = time.perf_counter() - t0
    success = pdef.hasExactSolution()
    cost_raw = cost_final = None
    valid = False
    if success:
        path = pdef.getSolutionPath()
        cost_raw = path.length() + legs
        if best_cost is None:  # RRT-Connect: solve() returns at the first solution
            history = [(solve_s, cost_raw)]
        og.PathSimplifier(si).simplifyMax(path)
        cost_final = path.length() + legs
        valid = world.path_free(np.array([[s[0], s[1], s[2]] for s in path.getStates()]))
    out = _outcome(success, history, early, cost_raw, cost_final, valid)
    out["iterations"] = algorithm.numIterations() if hasattr(algorithm, "numIterations") else None
    return out


def run_trial(spec: dict) -> dict:
    """One (map, planner, seed) run in this process: ``spec`` has map (a path), start and goal
    (None: the map's), planner (a label of PLANNERS, or one with the ``BEFORE`` prefix), seed,
    budget and early."""
    m = read_map(spec["map"])
    world = World(m)
    label = spec["planner"].removeprefix(BEFORE)
    if label in QNAV_PLANNERS:
        runner, name = run_qnav, QNAV_PLANNERS[label]
    else:
        runner, name = run_ompl, OMPL_PLANNERS[label]
    start = m.start if spec.get("start") is None else np.asarray(spec["start"], dtype=float)
    goal = m.goal if spec.get("goal") is None else np.asarray(spec["goal"], dtype=float)
    return runner(world, start, goal, name, spec["seed"], spec["budget"], spec["early"])


def run_trial_in_child(spec: dict, checkout: Path = CHECKOUT) -> dict:
    """``run_trial`` in a fresh Python process (this script with ``--one-trial``), with the
    qnav_core of ``checkout``."""
    command = [sys.executable, str(Path(__file__).resolve()), "--one-trial", json.dumps(spec)]
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=spec["budget"] + 300,
                              env=env)
    except subprocess.TimeoutExpired:
        return {"success": False, "error": "timed out"}
    for line in reversed(done.stdout.splitlines()):
        if line.startswith(RESULT_PREFIX):
            return json.loads(line[len(RESULT_PREFIX):])
    # No result: the child failed. Its stderr also carries nanobind's harmless exit-time leak
    # report, so it is only shown here.
    sys.stderr.write(done.stderr)
    return {"success": False, "error": f"child exited with {done.returncode}"}


# ------------------------------------------------------------------------------------ references


def map_missions() -> dict[str, dict]:
    """Every map this benchmark knows by name: the bundled maps (their own start and goal) and
    the real maps whose authors' mission has a path, as {map, start, goal} (None: the map's)."""
    out = {p.stem: {"map": str(p), "start": None, "goal": None} for p in bundled_maps()}
    if (REAL_MAPS / "missions.toml").is_file():
        for mission in tomllib.loads((REAL_MAPS / "missions.toml").read_text())["mission"]:
            if mission["expected"] == "success":
                out[Path(mission["file"]).stem] = {"map": str(REAL_MAPS / mission["file"]),
                                                   "start": mission["start"], "goal": mission["goal"]}
    return out


def reference_lengths(missions: dict[str, dict], cache: Path) -> dict[str, float | None]:
    """A near-optimal path length per map (``map_missions``' entries): between the ends' plan
    points, plus the end legs; from the cache when the map, its start and goal, the margin, the
    grid size and the reference code all match."""
    code = hashlib.sha1(Path(qnav_core.world.references.__file__).read_bytes()).hexdigest()
    stored = json.loads(cache.read_text()) if cache.exists() else {}
    out: dict[str, float | None] = {}
    for name, mission in missions.items():
        path = Path(mission["map"])
        m = read_map(path)
        world = World(m)
        start = m.start if mission["start"] is None else np.asarray(mission["start"], dtype=float)
        goal = m.goal if mission["goal"] is None else np.asarray(mission["goal"], dtype=float)
        key = {
            "sha1": hashlib.sha1(path.read_bytes()).hexdigest(),
            "code_sha1": code,
            "margin": world.margin,
            "max_cells": REFERENCE_CELLS.get(name, DEFAULT_REFERENCE_CELLS),
            "ends": [start.tolist(), goal.tolist()],
        }
        entry = stored.get(name)
        if entry is None or any(entry.get(k) != v for k, v in key.items()):
            t0 = time.perf_counter()
            a, b, legs = ends_of(world, start, goal)
            length = reference_length(world, a, b, max_cells=key["max_cells"])
            length = None if length is None else length + legs
            print(f"reference {name}: {length} m in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
            entry = stored[name] = {**key, "length": length}
            cache.write_text(json.dumps(stored, indent=1))
        out[name] = entry["length"]
    return out


# ------------------------------------------------------------------------------------------ table


def median(values: list[float | None]) -> float:
    """Median with missing values (no solution) counted as +inf."""
    return float(np.median([np.inf if v is None else v for v in values])) if values else np.inf


def summary_row(trials: list[dict], reference: float | None) -> list[str]:
    """The table cells for one map and planner."""

    def fmt(value: float, spec: str) -> str:
        return format(value, spec) if np.isfinite(value) else "-"

    final = median([t.get("cost_final_m") for t in trials])
    ratio = final / reference if reference else np.inf
    return [
        f"{sum(bool(t['success']) for t in trials)}/{len(trials)}",
        fmt(median([t.get("time_to_first_s") for t in trials]), ".3f"),
        fmt(median([t.get("cost_early_m") for t in trials]), ".2f"),
        fmt(median([t.get("cost_raw_m") for t in trials]), ".2f"),
        fmt(final, ".2f"),
        fmt(ratio, ".3f"),
    ]


def print_table(
    results: list[dict], references: dict[str, float | None], budget: float, early: float
) -> None:
    """One row per map and planner, the map's name and reference length on its first row."""
    headers = ["map", "ref m", "planner", "success", "first s", f"raw@{early:g}s", f"raw@{budget:g}s",
               "final m", "final/ref"]
    widths = [9, 7, 29, 8, 8, 9, 9, 8, 9]
    aligns = ["<", ">", "<", ">", ">", ">", ">", ">", ">"]

    def line(cells: list[str]) -> str:
        return " ".join(f"{c:{a}{w}}" for c, a, w in zip(cells, aligns, widths)).rstrip()

    print(line(headers))
    print("-" * (sum(widths) + len(widths) - 1))
    labels = list(dict.fromkeys(r["planner"] for r in results))
    for map_name, reference in references.items():
        for i, label in enumerate(labels):
            trials = [r for r in results if r["map"] == map_name and r["planner"] == label]
            if not trials:
                continue
            ref = "" if i else ("-" if reference is None else f"{reference:.2f}")
            name = label + (" *" if label.removeprefix(BEFORE) in STOPS_AT_FIRST else "")
            print(line([map_name if not i else "", ref, name, *summary_row(trials, reference)]))
    print()
    print("Medians over seeds; a run without a solution counts as +inf ('-' when half or more lack one).")
    print(f"raw@: best tree cost at {early:g} s and at the end of the {budget:g} s budget; final: after")
    print("qnav's shortcutting or OMPL's PathSimplifier.simplifyMax; ref: near-optimal length (grid + taut).")
    print("* stops at its first solution, so its raw costs are that solution's.")


def print_first_table(results: list[dict], references: dict[str, float | None]) -> None:
    """``--first``: per map, each planner's median time to the first solution (ms) and median
    final path length over the reference; qnav's runs also give their most common stop rule."""
    labels = list(dict.fromkeys(r["planner"] for r in results))
    cells = [f"{label.replace('qnav ', '').replace('OMPL ', 'OMPL-'):>22}" for label in labels]
    print(f"{'map':<28} {'ref m':>7} " + " ".join(cells))
    print(f"{'':<28} {'':>7} " + " ".join(f"{'first ms  final/ref':>22}" for _ in labels))
    for map_name, reference in references.items():
        row = [f"{map_name:<28}", f"{reference:7.2f}" if reference else f"{'-':>7}"]
        for label in labels:
            trials = [r for r in results if r["map"] == map_name and r["planner"] == label]
            first = 1e3 * median([t.get("time_to_first_s") for t in trials])
            final = median([t.get("cost_final_m") for t in trials])
            ratio = final / reference if reference else np.inf
            stops = [t.get("stop") for t in trials if t.get("stop")]
            stop = max(set(stops), key=stops.count)[:4] if stops else ""
            row.append(f"{first:9.2f} {ratio:7.3f} {stop:>4}" if np.isfinite(first)
                       else f"{'-':>9} {'-':>7} {stop:>4}")
        print(" ".join(row))
    print()
    print("Medians over seeds (a run without a solution counts as +inf, '-'); first: time to the")
    print("first solution as each planner records it (qnav: from its search's start, after the")
    print("problem's set-up; OMPL: from solve(), after setup()); final/ref: after qnav's shortcutting")
    print("or OMPL's simplifyMax, over the near-optimal reference; last column: qnav's usual stop.")


# ------------------------------------------------------------------------------------------- main
# ------------------------------------------------------------------------------------------- main


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", help="comma-separated map names, or 'all' (default: every bundled map)")
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 per map and planner")
    parser.add_argument("--quick", action="store_true", help="3 seeds")
    parser.add_argument("--budget", type=float, default=2.0, help="seconds per run")
    parser.add_argument("--early", type=float, default=0.5, help="time of the early cost reading, s")
    parser.add_argument("--planners", help="comma-separated planner labels (default: all, or"
                        " --first's three)")
    parser.add_argument("--first", action="store_true",
                        help="time to first solution and path length only (see the docstring)")
    parser.add_argument("--before", type=Path,
                        help="also run qnav's planners from this checkout (labels 'before ...')")
    parser.add_argument("--json", type=Path, help="write every run's results here")
    parser.add_argument("--reference-cache", type=Path,
                        default=Path(tempfile.gettempdir()) / "qnav_reference_lengths.json",
                        help="JSON cache of reference path lengths")
    parser.add_argument("--one-trial", help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def chosen(args: argparse.Namespace) -> tuple[dict[str, dict], list[tuple[str, Path]]]:
    """The maps (name -> mission) and the (label, checkout) pairs that the arguments ask for."""
    available = map_missions()
    bundled = [p.stem for p in bundled_maps()]
    names = (list(available) if args.maps == "all" else args.maps.split(",") if args.maps
             else bundled)
    unknown = [n for n in names if n not in available]
    if unknown:
        sys.exit(f"unknown map(s) {', '.join(unknown)}; known: {', '.join(available)}")
    labels = args.planners.split(",") if args.planners else FIRST_PLANNERS if args.first else PLANNERS
    bad = [label for label in labels if label not in PLANNERS]
    if bad:
        sys.exit(f"unknown planner(s) {', '.join(bad)}; known: {', '.join(PLANNERS)}")
    runs = [(label, CHECKOUT) for label in labels]
    if args.before is not None:
        runs = [(BEFORE + label, args.before.resolve()) for label in labels
                if label in QNAV_PLANNERS] + runs
    return {n: available[n] for n in names}, runs


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    if args.one_trial:
        print(RESULT_PREFIX + json.dumps(run_trial(json.loads(args.one_trial))), flush=True)
        return
    missions, runs = chosen(args)
    seeds = range(3 if args.quick else args.seeds)
    references = reference_lengths(missions, args.reference_cache)

    results = []
    t_start = time.perf_counter()
    for name, mission in missions.items():
        for label, checkout in runs:
            t0 = time.perf_counter()
            for seed in seeds:
                spec = {**mission, "planner": label, "seed": seed, "budget": args.budget,
                        "early": args.early}
                result = run_trial_in_child(spec, checkout)
                if result.get("success") and not result.get("path_valid"):
                    print(f"warning: {name} {label} seed {seed}: path not collision-free", file=sys.stderr)
                results.append({"map": name, "planner": label, "seed": seed, **result})
            print(f"{name:<9} {label:<29} {len(seeds)} runs in {time.perf_counter() - t0:6.1f} s"
                  f"  (total {time.perf_counter() - t_start:6.0f} s)", file=sys.stderr)

    print(f"{len(seeds)} seeds, {args.budget:g} s budget per run\n")
    if args.first:
        print_first_table(results, references)
    else:
        print_table(results, references, args.budget, args.early)
    if args.json:
        args.json.write_text(json.dumps({"budget_s": args.budget, "early_s": args.early,
                                         "references_m": references, "runs": results}, indent=1))


if __name__ == "__main__":
    main()
