"""The one way to plan: ``solve(problem, options, progress)``. It runs the chosen search between
the two classified ends, shortens the path and puts the end legs back on, inside one margin
policy (``solve``'s docstring) that decides what to do when no path exists at the margins
asked for."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..base.errors import OptionsError, PlanningError, WorldError
from ..base.status import Status
from ..world.endpoints import EndKind, Endpoint, same_point
from ..world.margins import allowance_ladder
from ..world.space import World
from . import compiled
from .common import Progress, SearchRecord, Stop, path_length
from .hint import spliced_hint
from .neighbors import kdtree_class
from .options import PlannerOptions
from .problem import PlanningProblem, PlanResult
from .registry import first_solution_planner, planner_for, planner_name
from .shortcut import shorten

AUTO_PROBES = 6
"""``--margin auto``'s bisection steps between the drone's half-size and the margin asked for."""

AUTO_RESTARTS = 4
"""RRT-Connect restarts (new seeds) per probe: its time to a solution in a narrow gap is
heavy-tailed, so several short runs beat one long one."""

AUTO_MIN_PROBE_S = 0.25
"""Least wall time a probe gets when the budget allows it (with a small budget, a probe of a
quarter would prove nothing); never more than the probes' share of the one deadline."""

AUTO_PROBE_SHARE = 0.5
"""Fraction of a time budget that ``--margin auto``'s probes may use together: the final run
at the margin found keeps at least the rest, within the one deadline."""

SHORTCUT_SHARE = 0.2
"""Fraction of a search's time budget kept for shortening its path (which stops at the
deadline): the path's greedy passes take up to about 0.15 s on the bundled maps."""

MIN_SEARCH_S = 1e-3
"""A search is not started with less than this left before the deadline (it could not find
anything): the policy stops with the result it has."""


class Deadline:
    """The one wall-clock deadline that every search of one ``solve`` call shares (None: the
    options have no time budget, and every search keeps its iteration budget), so that
    ``--time-budget`` bounds the whole policy, ladder and probes included."""

    def __init__(self, options: PlannerOptions):
        self.end = (time.perf_counter() + options.time_budget
                    if options.time_budget is not None else None)

    def left(self) -> float:
        """Seconds before the deadline (infinite without a time budget)."""
        return float("inf") if self.end is None else self.end - time.perf_counter()

    def expired(self) -> bool:
        return self.left() < MIN_SEARCH_S

    def bounded(self, options: PlannerOptions, share: float | None = None) -> PlannerOptions:
        """``options`` with a time budget of at most ``share`` seconds and never past the
        deadline (unchanged without a time budget)."""
        if self.end is None:
            return options
        budget = self.left() if share is None else min(share, self.left())
        return replace(options, time_budget=max(budget, MIN_SEARCH_S))


def solve(problem: PlanningProblem, options: PlannerOptions | None = None,
          progress: Progress | None = None) -> PlanResult:
    """Plan ``problem`` with ``options`` under the margin policy:

    1. **Allowance ladder.** Plan at the problem's margins; while there is no path (or an end
       cannot be used at that margin), lower the tracking allowance down
       ``margins.allowance_ladder`` (the drone's allowance, half of it, 0) and plan again,
       with a note. The end
       legs keep leaving the margin by the allowance asked for, where there is room.
    2. **--margin auto** (``margins.auto``), at each rung: bisect the planning margin between
       the drone's half-size and the margin asked for: the upper bound is probed first, then
       ``AUTO_PROBES`` halvings; each probe is up to ``AUTO_RESTARTS`` runs of the
       first-solution planner, so that a margin can be judged blocked when it is merely hard
       (the answer is a lower bound). Then the chosen planner runs at the largest margin found.

    **Time.** A time budget of B seconds is one deadline for all of it: every search gets what
    is left before it, the probes together at most ``AUTO_PROBE_SHARE`` B (each at most
    ``max(AUTO_MIN_PROBE_S, B / 4)``, shared by its restarts); the policy stops at the
    deadline with what it has (a rung whose search used the whole budget leaves none for the
    next); each search stops ``SHORTCUT_SHARE`` of its share early, and the shortening of its
    path stops at its deadline. Worst-case wall time: B plus one greedy line-of-sight pass, a
    relaxation sweep and the worlds' set-up, with or without ``auto`` (measured within
    10 % + 0.2 s on the bundled maps). With an iteration budget N and no time budget, nothing
    changes: every rung's search gets N iterations, each probe at most max(500, N / 4) shared
    by its restarts, and shortening always runs to the end.

    The result's ``spaces`` holds the margins it ended with (the verdict uses their judged
    margin) and what its ends rest on."""
    options = options or PlannerOptions()
    kdtree_class()  # its import before the clock starts: no part of the search's budget
    compiled.prepare()  # QNAV_JIT=1: numba and the compiled planners too, for the same reason
    deadline = Deadline(options)
    margins = problem.spaces.margins
    ladder = allowance_ladder(margins.allowance)
    problem = replace(problem, end_depth=problem.depth)  # the legs keep the allowance asked for
    for allowance in ladder:
        rung = problem.with_margins(margins.with_allowance(allowance))
        try:
            result = (_largest_margin(rung, options, progress, deadline) if margins.auto
                      else _plan_once(rung, deadline.bounded(options), progress))
        except (WorldError, PlanningError):
            if allowance == ladder[-1] or deadline.expired():
                raise
            continue
        if result.ok or deadline.expired():
            break
    final = rung.spaces.margins.chosen(result.margin) if margins.auto else rung.spaces.margins
    notes = result.notes
    if result.ok and allowance < margins.allowance:
        notes += (f"no path with the {margins.allowance:g} m tracking allowance: planned with"
                  f" {allowance:g} m",)
    elif not result.ok:
        # The budget the user gave, not the share of it that the last search had left.
        result = replace(result, message=_no_path_message(options, result.iterations))
        if allowance > ladder[-1]:
            notes += (f"the {options.time_budget:g} s time budget ran out at the {allowance:g} m"
                      " tracking allowance: lower allowances were not tried",)
    return replace(result, notes=notes, spaces=result.spaces.with_margins(final))


def _probe_options(options: PlannerOptions) -> PlannerOptions:
    """The first-solution planner with one restart's share of a probe's iterations (the time
    share is the deadline's: ``_largest_margin``)."""
    return replace(
        options, planner=first_solution_planner(),
        max_iterations=(max(500, options.max_iterations // 4) // AUTO_RESTARTS
                        if options.max_iterations else None),
    )


def _largest_margin(problem: PlanningProblem, options: PlannerOptions,
                    progress: Progress | None, deadline: Deadline) -> PlanResult:
    """``--margin auto`` at one rung of the ladder (see ``solve``)."""
    probe_options = _probe_options(options)
    margins = problem.spaces.margins
    found: dict[float, PlanResult] = {}
    budget = options.time_budget
    probes_end = (None if budget is None
                  else time.perf_counter() + min(AUTO_PROBE_SHARE * budget, deadline.left()))
    probes_left = [AUTO_PROBES + 1]

    def feasible(margin: float) -> bool:
        probe = replace(problem.with_margins(replace(margins, planning=margin)), end_depth=0.0)
        share = None
        if probes_end is not None:
            share = min(max(AUTO_MIN_PROBE_S, budget / 4),
                        (probes_end - time.perf_counter()) / probes_left[0])
        probes_left[0] -= 1
        probe_end = None if share is None else time.perf_counter() + share
        for k in range(AUTO_RESTARTS):
            if deadline.expired() or (probe_end is not None
                                      and probe_end - time.perf_counter() < MIN_SEARCH_S):
                return False
            restart = (None if probe_end is None
                       else (probe_end - time.perf_counter()) / (AUTO_RESTARTS - k))
            try:
                result = _plan_once(probe, deadline.bounded(
                    replace(probe_options, seed=options.seed + k), restart))
            except (WorldError, PlanningError):
                return False
            if result.ok:
                found[margin] = result
                return True
        return False

    low, probed = _bisect(margins, feasible)
    result = _plan_once(problem.with_margins(replace(margins, planning=low)),
                        deadline.bounded(options), progress)
    if not result.ok and low in found:
        result = found[low]  # the probe's path at this margin beats none at all
    return replace(result, notes=result.notes + (_auto_note(low, margins, result.ok, probed),))


def _bisect(margins, feasible: Callable[[float], bool]) -> tuple[float, bool]:
    """The largest margin in [body, planning] that ``feasible`` admitted (the upper bound
    first, then ``AUTO_PROBES`` halvings), and whether any probe admitted one. Invariant:
    ``high`` failed; ``low`` is the floor, taken as workable without a probe (a probe's
    failure there would prove nothing): the final run has the rest of the budget."""
    high, low = margins.planning, margins.body
    if feasible(high):
        return high, True
    admitted = False
    for _ in range(AUTO_PROBES):
        middle = 0.5 * (low + high)
        if feasible(middle):
            low, admitted = middle, True
        else:
            high = middle
    return low, admitted


def _auto_note(low: float, margins, ok: bool, admitted: bool) -> str:
    """What ``--margin auto`` found, as it is: a margin that admitted a path, the floor that
    the final run used because no probe admitted one, or no path at any margin tried."""
    span = f"[{margins.body:g}, {margins.planning:g}] m"
    if ok and admitted:
        return f"--margin auto: {low:.3f} m, the largest in {span} found to admit a path"
    if ok:
        return (f"--margin auto: {low:.3f} m, the floor of {span}: no larger margin was found"
                " to admit a path")
    return (f"--margin auto: no path found at any margin in {span} (the last tried,"
            f" {low:.3f} m, is the drone's half-size)" if low == margins.body else
            f"--margin auto: no path found at {low:.3f} m, the largest margin in {span}"
            " that a probe admitted")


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
    # With a time budget, shortcutting is inside it: the search stops SHORTCUT_SHARE early.
    deadline = (time.perf_counter() + options.time_budget if options.time_budget is not None
                else math.inf)
    search_options = (options if options.time_budget is None else replace(
        options, time_budget=max((1.0 - SHORTCUT_SHARE) * options.time_budget, MIN_SEARCH_S)))
    a, b = ends[0].plan_point, ends[1].plan_point
    planner = planner_for(options.planner)
    hint = spliced_hint(world, a, b, problem.hint) if planner.takes_hint else None
    record = planner.search(world, a, b, search_options, rng, progress,
                            **({"hint": hint} if hint is not None else {}))
    if hint is not None:
        common["notes"] += ("the search started from the previous path, spliced to the new ends",)
    common.update(tree_nodes=record.tree_nodes, tree_parents=record.tree_parents,
                  iterations=record.iterations)
    if record.path is None:
        return _no_path(options, record, common)
    t0 = time.perf_counter()
    short = shorten(world, record.path, np.random.default_rng([options.seed, 1]),
                    options.shortcut_iterations, deadline=deadline)
    raw = _with_legs(ends, record.path)
    in_margin = any(end.kind == EndKind.IN_MARGIN for end in ends)  # else no legs' world needed
    waypoints = straighten_end_legs(world, spaces.legs if in_margin else None, ends,
                                    _with_legs(ends, short))
    return PlanResult(
        status=Status.SUCCESS,
        message=f"path of {path_length(waypoints):.2f} m through {len(waypoints)} waypoints",
        waypoints_raw=raw, waypoints=waypoints,
        planning_time_s=record.time_s + (time.perf_counter() - t0),
        time_to_first_s=record.time_to_first_s,
        cost_m=path_length(raw), shortcut_cost_m=path_length(waypoints),
        cost_history=np.asarray(record.cost_history, dtype=float).reshape(-1, 3),
        stop=record.stop, **common,
    )


def _no_path_message(options: PlannerOptions, iterations: int) -> str:
    budget = [f"{options.time_budget:g} s"] if options.time_budget is not None else []
    budget.append(f"{iterations:,} samples")
    return f"no path found within {', '.join(budget)}"


def _no_path(options: PlannerOptions, record: SearchRecord, common: dict) -> PlanResult:
    empty = np.zeros((0, 3))
    return PlanResult(
        status=Status.NO_PATH, message=_no_path_message(options, record.iterations),
        waypoints_raw=empty, waypoints=empty, planning_time_s=record.time_s,
        time_to_first_s=None, cost_m=None, shortcut_cost_m=None,
        cost_history=np.zeros((0, 3)), stop=record.stop, **common,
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


def straighten_end_legs(world: World, legs: World | None, ends: tuple[Endpoint, Endpoint],
                        waypoints: np.ndarray) -> np.ndarray:
    """A start (goal) in the margin goes straight to the path's next (previous) waypoint where
    it can: the way out of the margin is then the first part of that line, up to where it enters
    free space, instead of a separate short leg whose sharp turn the trajectory would overshoot
    (and whose end, on the margin's surface, no curve could leave without touching it). Kept
    as it is where the line is not clear (in ``legs``, the drone's own size, before that point;
    in ``world``'s free space after it). Take-off and landing legs stay vertical. ``legs`` may
    be None where neither end is in the margin."""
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
        cost_m=0.0, shortcut_cost_m=0.0, cost_history=np.zeros((0, 3)), stop=Stop.CONVERGED,
        **common,
    )
