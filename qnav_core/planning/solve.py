"""The one way to plan: ``solve(problem, options, progress)``. It runs the chosen search between
the two classified ends, shortens the path and puts the end legs back on, inside one margin
policy (``solve``'s docstring) that decides what to do when no path exists at the margins
asked for."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..base.errors import OptionsError, PlanningError, WorldError
from ..base.status import Status
from ..world.endpoints import EndKind, Endpoint, same_point
from ..world.margins import ALLOWANCE_LADDER
from ..world.space import World
from .common import Progress, SearchRecord, path_length
from .options import PlannerOptions
from .problem import PlanningProblem, PlanResult
from .registry import first_solution_planner, planner_name, search_function
from .shortcut import shorten

AUTO_PROBES = 6
"""``--margin auto``'s bisection steps between the drone's half-size and the margin asked for."""

AUTO_RESTARTS = 4
"""RRT-Connect restarts (new seeds) per probe: its time to a solution in a narrow gap is
heavy-tailed, so several short runs beat one long one."""

AUTO_MIN_PROBE_S = 0.25
"""Least wall time a probe gets (with a small budget, a probe of a quarter would prove nothing)."""


def solve(problem: PlanningProblem, options: PlannerOptions | None = None,
          progress: Progress | None = None) -> PlanResult:
    """Plan ``problem`` with ``options`` under the margin policy:

    1. **Allowance ladder.** Plan at the problem's margins; while there is no path (or an end
       cannot be used at that margin), lower the tracking allowance down
       ``margins.ALLOWANCE_LADDER`` (3 cm, 1.5 cm, 0) and plan again, with a note. The end
       legs keep leaving the margin by the allowance asked for, where there is room.
    2. **--margin auto** (``margins.auto``), at each rung: bisect the planning margin between
       the drone's half-size and the margin asked for: the upper bound is probed first, then
       ``AUTO_PROBES`` halvings; each probe is up to ``AUTO_RESTARTS`` runs of the
       first-solution planner sharing ``max(AUTO_MIN_PROBE_S, B / 4)`` seconds, so that a
       margin can be judged blocked when it is merely hard (the answer is a lower bound). Then
       the chosen planner runs with the full budget at the largest margin found.

    Worst-case wall time, for a time budget of B seconds (shortcutting aside): 3 B without
    ``auto`` (every rung fails), 3 (B + 7 max(0.25, B / 4)) with it: 3 s and 8.25 s for the
    default 1 s. With an iteration budget N instead, the same counts of searches, each probe
    at most max(500, N / 4) iterations.

    The result's ``spaces`` holds the margins it ended with (the verdict uses their judged
    margin) and what its ends rest on."""
    options = options or PlannerOptions()
    margins = problem.spaces.margins
    ladder = [a for a in ALLOWANCE_LADDER if a <= margins.allowance] or [margins.allowance]
    problem = replace(problem, end_depth=problem.depth)  # the legs keep the allowance asked for
    for allowance in ladder:
        rung = problem.with_margins(margins.with_allowance(allowance))
        try:
            result = (_largest_margin(rung, options, progress) if margins.auto
                      else _plan_once(rung, options, progress))
        except (WorldError, PlanningError):
            if allowance == ladder[-1]:
                raise
            continue
        if result.ok:
            break
    final = rung.spaces.margins.chosen(result.margin) if margins.auto else rung.spaces.margins
    notes = result.notes
    if result.ok and allowance < margins.allowance:
        notes += (f"no path with the {margins.allowance:g} m tracking allowance: planned with"
                  f" {allowance:g} m",)
    return replace(result, notes=notes, spaces=result.spaces.with_margins(final))


def _largest_margin(problem: PlanningProblem, options: PlannerOptions,
                    progress: Progress | None) -> PlanResult:
    """``--margin auto`` at one rung of the ladder (see ``solve``)."""
    probe_options = replace(
        options, planner=first_solution_planner(),
        time_budget=max(AUTO_MIN_PROBE_S, (options.time_budget or PlannerOptions().time_budget) / 4)
        / AUTO_RESTARTS,
        max_iterations=(max(500, options.max_iterations // 4) // AUTO_RESTARTS
                        if options.max_iterations else None),
    )
    margins = problem.spaces.margins
    found: dict[float, PlanResult] = {}

    def feasible(margin: float) -> bool:
        probe = replace(problem.with_margins(replace(margins, planning=margin)), end_depth=0.0)
        for k in range(AUTO_RESTARTS):
            try:
                result = _plan_once(probe, replace(probe_options, seed=options.seed + k))
            except (WorldError, PlanningError):
                return False
            if result.ok:
                found[margin] = result
                return True
        return False

    # Invariant: ``high`` failed. ``low`` is the floor, taken as workable without a probe (a
    # probe's failure there would prove nothing): the final run has the full budget.
    high, low = margins.planning, margins.body
    if feasible(high):
        low = high
    else:
        for _ in range(AUTO_PROBES):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if feasible(middle) else (low, middle)
    result = _plan_once(problem.with_margins(replace(margins, planning=low)), options, progress)
    if not result.ok and low in found:
        result = found[low]  # the probe's path at this margin beats none at all
    note = (f"--margin auto: {low:.3f} m, the largest in [{margins.body:g}, {margins.planning:g}] m"
            " found to admit a path")
    return replace(result, notes=result.notes + (note,))


def _plan_once(problem: PlanningProblem, options: PlannerOptions,
               progress: Progress | None = None) -> PlanResult:
    """One search at the problem's margins: end legs, search, shortcutting."""
    world = problem.world
    _check_step(world, options)
    ends = problem.endpoints
    spaces = problem.resting
    common = dict(planner=planner_name(options.planner), seed=options.seed, margin=world.margin,
                  start=problem.start, goal=problem.goal, endpoints=ends, spaces=spaces,
                  notes=tuple(end.note for end in ends if end.kind != EndKind.FREE))
    if same_point(problem.start, problem.goal):
        return _hover_plan(problem.start, common)
    rng = np.random.default_rng(options.seed)
    record = search_function(options.planner)(world, ends[0].plan_point, ends[1].plan_point,
                                              options, rng, progress)
    common.update(tree_nodes=record.tree_nodes, tree_parents=record.tree_parents,
                  iterations=record.iterations)
    if record.path is None:
        return _no_path(options, record, common)
    t0 = time.perf_counter()
    short = shorten(world, record.path, np.random.default_rng([options.seed, 1]),
                    options.shortcut_iterations)
    raw = _with_legs(ends, record.path)
    waypoints = straighten_end_legs(world, spaces.legs, ends, _with_legs(ends, short))
    return PlanResult(
        status=Status.SUCCESS,
        message=f"path of {path_length(waypoints):.2f} m through {len(waypoints)} waypoints",
        waypoints_raw=raw, waypoints=waypoints,
        planning_time_s=record.time_s + (time.perf_counter() - t0),
        time_to_first_s=record.time_to_first_s,
        cost_m=path_length(raw), shortcut_cost_m=path_length(waypoints),
        cost_history=np.asarray(record.cost_history, dtype=float).reshape(-1, 3), **common,
    )


def _no_path(options: PlannerOptions, record: SearchRecord, common: dict) -> PlanResult:
    budget = [f"{options.time_budget:g} s"] if options.time_budget is not None else []
    budget.append(f"{record.iterations:,} samples")
    empty = np.zeros((0, 3))
    return PlanResult(
        status=Status.NO_PATH, message=f"no path found within {', '.join(budget)}",
        waypoints_raw=empty, waypoints=empty, planning_time_s=record.time_s,
        time_to_first_s=None, cost_m=None, shortcut_cost_m=None,
        cost_history=np.zeros((0, 3)), **common,
    )


def _check_step(world: World, options: PlannerOptions) -> None:
    """OptionsError for a connect step longer than the map's diagonal (the setting's own range
    only knows its 1 mm floor)."""
    boundary = world.map.boundary
    diagonal = float(np.linalg.norm(boundary[3:] - boundary[:3]))
    if options.step > diagonal:
        raise OptionsError(f"--step: {options.step:g} m is more than the map's diagonal,"
                           f" {diagonal:.4g} m")


def _with_legs(ends: tuple[Endpoint, Endpoint], path: np.ndarray) -> np.ndarray:
    """The searched path with the end legs (take-off, escapes, landing) put back on."""
    return np.vstack([ends[0].leg[:-1], path, ends[1].leg[1:]])


def straighten_end_legs(world: World, legs: World, ends: tuple[Endpoint, Endpoint],
                        waypoints: np.ndarray) -> np.ndarray:
    """A start (goal) in the margin goes straight to the path's next (previous) waypoint where
    it can: the way out of the margin is then the first part of that line, up to where it enters
    free space, instead of a separate short leg whose sharp turn the trajectory would overshoot
    (and whose end, on the margin's surface, no curve could leave without touching it). Kept
    as it is where the line is not clear (in ``legs``, the drone's own size, before that point;
    in ``world``'s free space after it). Take-off and landing legs stay vertical."""
    out = waypoints
    for end in ends:
        if end.kind != EndKind.IN_MARGIN or len(out) < 3:
            continue
        if end.name == "start":
            if _crossing(world, legs, out[0], out[2]) is not None:
                out = np.vstack([out[:1], out[2:]])
        elif _crossing(world, legs, out[-1], out[-3]) is not None:
            out = np.vstack([out[:-2], out[-1:]])
    return out


def _crossing(world: World, legs: World, p: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """The first point of segment p-q from which the rest is in ``world``'s free space (by
    bisection: the free tail only grows towards q), if the part before it is clear in ``legs``;
    else None."""
    if not world.point_free(q):
        return None
    low, high = 0.0, 1.0  # segment(low) not free to q, segment(high) free to q
    for _ in range(40):
        mid = 0.5 * (low + high)
        if world.segment_free(p + mid * (q - p), q):
            high = mid
        else:
            low = mid
    crossing = p + high * (q - p)
    return crossing if legs.segment_free(p, crossing) else None


def _hover_plan(point: np.ndarray, common: dict) -> PlanResult:
    """Start and goal are the same point: a path of one waypoint, found at once."""
    return PlanResult(
        status=Status.SUCCESS, message="start and goal are the same point: the drone hovers there",
        waypoints_raw=point[None], waypoints=point[None], tree_nodes=point[None],
        tree_parents=np.array([-1]), iterations=0, planning_time_s=0.0, time_to_first_s=0.0,
        cost_m=0.0, shortcut_cost_m=0.0, cost_history=np.zeros((0, 3)), **common,
    )
