"""Re-planning after a map edit: keep what the edit did not touch, re-plan only what it cut.

``replan(previous, map_, options)`` answers an edit of the blocks (moved, scaled, added,
removed, recoloured) in one of three ways (``Kind``):

- **kept**: the path, the trajectory and the flown states are still free in the new worlds;
  only the verdict is re-run, incrementally (``incremental.py``: the changed blocks only);
- **repaired**: blocks cut the path, so each cut stretch is re-planned between the nearest
  waypoints still free (a short ``solve``), spliced in and shortened, and the whole path flown
  again; or only the trajectory is cut, and it is re-fitted on the same path;
- **full**: ``run_mission`` on the new map, whenever the edit is more than blocks (start, goal,
  boundary, margin or options changed), a changed block lies near the start or goal (their end
  legs and what they rest on were decided on the old blocks), or a repair fails. Its informed
  search starts from the previous path where that still splices into a free path between the
  new ends (``planning.hint``), so a moved start is refined from the old route, not searched
  from nothing.

``preview`` is the same check for while a block is dragged: the cut flags of the path and, if
it fits in a small budget, the repaired path, with its trajectory where the fit is quick
(``PREVIEW_TRAJECTORY_MAX_SEGMENTS``), without flying it.

The planner is not seeded with the previous tree (its searches start from their roots); the
repaired plan's drawn tree is the previous tree's edges still free plus the repairs' trees.
"""

from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from ..base.errors import QnavError
from ..base.settings import parameters
from ..planning import PlanningProblem, PlanResult, path_length, solve
from ..planning.options import PlannerOptions
from ..planning.registry import first_solution_planner
from ..planning.shortcut import shorten
from ..vehicles import load_vehicle
from ..world.endpoints import EndKind, Support
from ..world.free_spaces import FreeSpaces, free_spaces
from ..world.maps import Map
from .incremental import (
    BlockEdit,
    VerdictCache,
    block_edit,
    incremental_verdict,
    segments_hit_any,
)
from .options import MissionOptions
from .results import Status
from .run import (
    Mission,
    Progress,
    _fly,
    conclude,
    read_mission_map,
    run_mission,
    vehicle_trajectory,
)

REPAIR_BUDGET_S = 0.25
"""Longest planning time of one repair (the options' budget if smaller)."""

SUB_SHORTCUTS = 50
"""Shortcut attempts on a repair's own sub-path (the spliced stretch is shortened after)."""

REPAIR_ITERATIONS = 3000
"""Most iterations of one repair under an iteration budget (the options' if fewer)."""

END_CLEARANCE_M = 0.5
"""A changed block closer than this, plus the planning margin and the tracking allowance, to
the start or goal makes the re-plan a full one (the ends' legs were made for the old blocks)."""

FLOWN = (Status.SUCCESS, Status.COLLISION, Status.TIMEOUT)


class Kind(StrEnum):
    """What a re-plan did."""

    KEPT = "kept"
    """Path and trajectory still free: only the verdict and clearances re-run."""
    REPAIRED = "repaired"
    """A block cut them: the cut part re-planned locally (or the trajectory re-fitted)."""
    FULL = "full"
    """A whole new mission (``run_mission``)."""


@dataclass
class Replanned:
    """A re-plan's mission, what was done, its wall time and one line saying why."""

    mission: Mission
    kind: Kind
    seconds: float
    reason: str


@dataclass(frozen=True)
class Preview:
    """What to draw while a block is dragged."""

    path: np.ndarray
    """(N, 3) waypoints."""
    cut: np.ndarray
    """(N - 1,) True where the edit made segment i collide in the new planning world."""
    trajectory: np.ndarray | None
    """(T, 3) positions along the repaired path's trajectory (REPAIRED, where the previous one
    was short: ``PREVIEW_TRAJECTORY_MAX_SEGMENTS``), else None."""
    kind: Kind
    """KEPT: the previous path (``cut`` says where the edit blocks it); REPAIRED: a repaired
    path; FULL: the start or goal moved, only a full plan can say."""
    seconds: float


# ----------------------------------------------------------------------------- the caches

_CACHES: dict[int, tuple[weakref.ref, VerdictCache]] = {}
"""The last few flown missions' verdict caches, by ``id``, each with a weak reference to its
mission (an entry whose mission is gone, or whose id now names another, is not used)."""

_CACHE_SIZE = 8


def verdict_cache(mission: Mission) -> VerdictCache:
    """The incremental verdict's data for ``mission`` (computed on first use: a full pass, as
    costly as one ``judge``; ``replan`` makes it for the missions it flies, so that the next
    edit's re-plan is fast)."""
    entry = _CACHES.get(id(mission))
    if entry is not None and entry[0]() is mission:
        return entry[1]
    cache = VerdictCache.of(mission.spaces, mission.flight)
    _remember(mission, cache)
    if mission.trajectory is not None:
        _curve_steps(mission.trajectory)
    return cache


def _warmed(done: Replanned) -> Replanned:
    """``done`` with its mission's caches made (when it flew), its time counted in."""
    t0 = time.perf_counter()
    if done.mission.flight is not None and done.mission.status in FLOWN:
        verdict_cache(done.mission)
    return replace(done, seconds=done.seconds + time.perf_counter() - t0)


def _remember(mission: Mission, cache: VerdictCache) -> None:
    _CACHES[id(mission)] = (weakref.ref(mission), cache)
    while len(_CACHES) > _CACHE_SIZE:
        _CACHES.pop(next(iter(_CACHES)))


# ----------------------------------------------------------------------------- eligibility

def _full_reason(previous: Mission | None, map_: Map, options: MissionOptions) -> str | None:
    """Why the edit needs a whole new mission (None: only blocks changed)."""
    if previous is None or previous.map is None:
        return "full plan: no previous mission"
    if previous.status not in FLOWN or previous.plan is None or previous.flight is None \
            or previous.trajectory is None or previous.spaces is None:
        return f"full plan: the previous mission was not flown ({previous.status})"
    if parameters(options) != previous.report.parameters:
        return "full plan: the options changed"
    old = previous.map
    same = {"the start moved": _same(old.start, map_.start),
            "the goal moved": _same(old.goal, map_.goal),
            "the boundary changed": _same(old.boundary, map_.boundary),
            "the map's margin changed": old.margin == map_.margin}
    for what, ok in same.items():
        if not ok:
            return f"full plan: {what}"
    if previous.spaces.margins.auto:
        return "full plan: --margin auto searches its margin on the whole map"
    return None


def _same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    return (a is None and b is None) or (a is not None and b is not None
                                         and np.array_equal(a, b))


def _near_ends(previous: Mission, map_: Map, edit: BlockEdit) -> str | None:
    """Why a changed block makes the ends' legs stale (None: all far from both ends)."""
    margins = previous.spaces.margins
    reach = margins.planning + margins.allowance + END_CLEARANCE_M
    boxes = np.vstack([previous.map.blocks[edit.removed], map_.blocks[edit.added]])
    for name, point in (("start", map_.start), ("goal", map_.goal)):
        gap = np.maximum(np.maximum(boxes[:, :3] - point, point - boxes[:, 3:]), 0.0)
        if len(boxes) and float(np.sqrt((gap**2).sum(axis=1)).min()) < reach:
            return f"full plan: a changed block is near the {name}"
    return None


def _new_spaces(previous: Mission, map_: Map, edit: BlockEdit) -> FreeSpaces:
    """The new map's worlds at the previous margins, resting on the same (kept) blocks."""
    supports = tuple(
        s if s is None or s.block is None else Support(int(edit.old_to_new[s.block]))
        for s in previous.spaces.supports)
    return free_spaces(map_, previous.spaces.margins).resting_on(supports)


def _added_boxes(map_: Map, edit: BlockEdit, margin: float) -> tuple[np.ndarray, np.ndarray]:
    blocks = map_.blocks[edit.added]
    return blocks[:, :3] - margin, blocks[:, 3:] + margin


def _hits_added(a: np.ndarray, b: np.ndarray, map_: Map, edit: BlockEdit,
                margin: float) -> np.ndarray:
    """(N,) True where segment a-b meets an added block inflated by ``margin``."""
    return segments_hit_any(a, b, *_added_boxes(map_, edit, margin))


def path_cuts(previous: Mission, spaces: FreeSpaces, edit: BlockEdit) -> np.ndarray:
    """(N - 1,) True where a waypoint segment free in the old planning world meets an added
    block in the new one (removing blocks frees segments, never blocks them)."""
    waypoints = previous.plan.waypoints
    if len(waypoints) < 2:
        return np.zeros(0, dtype=bool)
    a, b = waypoints[:-1], waypoints[1:]
    was_free = previous.spaces.planning.segments_free(a, b)
    return was_free & _hits_added(a, b, spaces.map, edit, spaces.margins.planning)


def _trajectory_cut(previous: Mission, spaces: FreeSpaces, edit: BlockEdit) -> bool:
    """Whether the trajectory's curve, sampled as its check samples it, meets an added block in
    the curve world (its end legs included: conservative, since added blocks are never what an
    end rests on)."""
    a, b = _curve_steps(previous.trajectory)
    return bool(_hits_added(a, b, spaces.map, edit, spaces.margins.curve).any())


_STEPS: dict[int, tuple[weakref.ref, tuple[np.ndarray, np.ndarray]]] = {}
"""The last few trajectories' sampled curves as steps (a, b), by ``id`` (as ``_CACHES``)."""


def _curve_steps(trajectory) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory's curve as consecutive sample pairs, as ``colliding_segments`` checks
    it (sampled once per trajectory: 10 ms on the city's)."""
    entry = _STEPS.get(id(trajectory))
    if entry is not None and entry[0]() is trajectory:
        return entry[1]
    from ..trajectory.build import _segment_samples

    samples = [s for s in _segment_samples(trajectory) if s is not None]
    steps = (np.concatenate([s[:-1] for s in samples]), np.concatenate([s[1:] for s in samples]))
    _STEPS[id(trajectory)] = (weakref.ref(trajectory), steps)
    while len(_STEPS) > _CACHE_SIZE:
        _STEPS.pop(next(iter(_STEPS)))
    return steps


# ----------------------------------------------------------------------------- kept

def _kept(previous: Mission, map_: Map, spaces: FreeSpaces, edit: BlockEdit) -> Mission | None:
    """The previous plan, trajectory and flight with the verdict re-run on the new map (None
    when the flight now collides: keeping it would keep a collision)."""
    verdict = incremental_verdict(verdict_cache(previous), edit, spaces, previous.flight)
    if verdict.collision:
        return None
    report = replace(previous.report, notes=list(previous.report.notes))
    report.update(collision=verdict.collision, min_clearance_m=verdict.min_clearance_m,
                  first_collision_s=verdict.first_collision_s)
    mission = Mission(report, map_, spaces, replace(previous.plan, spaces=spaces),
                      previous.trajectory, previous.flight,
                      [*previous.notes, "re-plan: the edit kept the path and the flight"])
    report.notes = mission.notes
    conclude(mission)
    _remember(mission, verdict.cache)
    return mission


# ----------------------------------------------------------------------------- repaired

def _runs(cut: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) segment index of each run of consecutive cut segments."""
    runs: list[tuple[int, int]] = []
    for k in np.flatnonzero(cut).tolist():
        if runs and runs[-1][1] == k - 1:
            runs[-1] = (runs[-1][0], k)
        else:
            runs.append((k, k))
    return runs


def _repair_options(options: PlannerOptions, budget_s: float) -> PlannerOptions:
    """A short search: the first-solution planner (a refining one spends its whole budget on a
    detour that the shortening of the spliced stretch straightens anyway: 0.25 s against
    about 0.02 s on the window map), within the repair's budget, the options' iterations
    (capped) for determinism, and a light shortening of its own (the stretch's follows)."""
    return replace(
        options, planner=first_solution_planner(), shortcut_iterations=SUB_SHORTCUTS,
        time_budget=(min(options.time_budget, budget_s) if options.time_budget is not None
                     else None),
        max_iterations=(min(options.max_iterations, REPAIR_ITERATIONS)
                        if options.max_iterations is not None else None))


@dataclass(frozen=True)
class _Repair:
    """A repaired path with what the plan result records of it."""

    waypoints: np.ndarray
    raw: np.ndarray
    tree_nodes: list[np.ndarray]
    tree_parents: list[np.ndarray]
    """The sub-plans' trees, their parents already offset past the previous tree's nodes."""
    iterations: int
    seconds: float


def _end_protected(plan: PlanResult) -> tuple[bool, bool]:
    """Whether the first / last segment is an end leg (a take-off, a landing, a way out of the
    margin), which a repair may not re-plan."""
    kinds = [end.kind for end in plan.endpoints] or [EndKind.FREE, EndKind.FREE]
    return kinds[0] != EndKind.FREE, kinds[1] != EndKind.FREE


def repair_path(plan: PlanResult, spaces: FreeSpaces, cut: np.ndarray,
                options: PlannerOptions, budget_s: float = REPAIR_BUDGET_S,
                deadline: float = math.inf) -> _Repair:
    """Re-plan each run of cut segments between its two ends (the waypoints before and after
    it, free: the edit only added blocks on segments), splice the sub-paths in and shorten the
    stretch from one waypoint before to one after (the rest is kept as it was; the shortening
    stops at ``deadline``, a ``time.perf_counter`` value). QnavError when a run touches an end
    leg or a sub-plan finds no path."""
    waypoints = plan.waypoints
    protect_first, protect_last = _end_protected(plan)
    world = spaces.planning
    parts, raw_parts, last = [], [], 0
    nodes, parents, iterations, seconds = [], [], 0, 0.0
    offset = len(plan.tree_nodes)
    runs = _runs(cut)
    for first, final in runs:
        if (first == 0 and protect_first) or (final == len(cut) - 1 and protect_last):
            raise QnavError("a block cuts an end leg of the path")
        a, b = waypoints[first], waypoints[final + 1]
        if not (world.point_free(a) and world.point_free(b)):
            raise QnavError("a waypoint beside the cut is not free")
        sub = solve(PlanningProblem.of(spaces, a, b), _repair_options(options, budget_s))
        if not sub.ok:
            raise QnavError(f"no path around the block: {sub.message}")
        parts.append(waypoints[last:first])
        raw_parts.append(waypoints[last:first])
        parts.append(sub.waypoints[:-1])
        raw_parts.append(sub.waypoints_raw[:-1])
        last = final + 1
        nodes.append(sub.tree_nodes)
        parents.append(np.where(sub.tree_parents >= 0, sub.tree_parents + offset, -1))
        offset += len(sub.tree_nodes)
        iterations += sub.iterations
        seconds += sub.planning_time_s
    parts.append(waypoints[last:])
    raw_parts.append(waypoints[last:])
    spliced = np.vstack(parts)
    shortened = _shorten_around(spliced, waypoints, runs, world, options,
                                (protect_first, protect_last), deadline)
    return _Repair(shortened, np.vstack(raw_parts), nodes, parents, iterations, seconds)


def _shorten_around(spliced: np.ndarray, old: np.ndarray, runs: list[tuple[int, int]],
                    world, options: PlannerOptions, protect: tuple[bool, bool],
                    deadline: float) -> np.ndarray:
    """Shorten the spliced path between one waypoint before the first repaired run and one
    after the last (ends kept in place; the prefix and suffix beyond them are the old ones),
    never into an end leg (a take-off's top is a rest stop: it stays)."""
    first, final = runs[0][0], runs[-1][1]
    lo = max(first - 1, int(protect[0]))
    end = min(final + 2, len(old) - 1 - int(protect[1]))  # the stretch's last, in ``old``
    hi = len(spliced) - 1 - (len(old) - 1 - end)
    stretch = shorten(world, spliced[lo:hi + 1], np.random.default_rng([options.seed, 2]),
                      options.shortcut_iterations, deadline=deadline)
    return np.vstack([spliced[:lo], stretch, spliced[hi + 1:]])


def _kept_tree(plan: PlanResult, spaces: FreeSpaces, edit: BlockEdit
               ) -> tuple[np.ndarray, np.ndarray]:
    """The previous tree with the edges that now meet an added block cut (their child made a
    root): its other edges were free in the old planning world and removals free more."""
    nodes, parents = plan.tree_nodes, plan.tree_parents.copy()
    child = np.flatnonzero(parents >= 0)
    if child.size and edit.added.size:
        hit = _hits_added(nodes[child], nodes[parents[child]], spaces.map, edit,
                          spaces.margins.planning)
        parents[child[hit]] = -1
    return nodes, parents


def _repaired_plan(previous: PlanResult, spaces: FreeSpaces, edit: BlockEdit, repair: _Repair,
                   note: str) -> PlanResult:
    """The previous plan result with the repaired path, the tree (the previous one's edges
    still free, then the repairs' trees) and the costs."""
    nodes, parents = _kept_tree(previous, spaces, edit)
    return replace(
        previous, waypoints=repair.waypoints, waypoints_raw=repair.raw,
        tree_nodes=np.vstack([nodes, *repair.tree_nodes]),
        tree_parents=np.concatenate([parents, *repair.tree_parents]),
        iterations=previous.iterations + repair.iterations, planning_time_s=repair.seconds,
        cost_m=path_length(repair.raw), shortcut_cost_m=path_length(repair.waypoints),
        message=f"path of {path_length(repair.waypoints):.2f} m through"
                f" {len(repair.waypoints)} waypoints (repaired)",
        notes=(*previous.notes, note), spaces=spaces)


def _flown(previous: Mission, map_: Map, spaces: FreeSpaces, plan: PlanResult,
           options: MissionOptions, progress: Progress | None, note: str) -> Mission | None:
    """The plan flown and judged in full as a new mission (None: infeasible or colliding)."""
    report = replace(previous.report, notes=[])
    report.update(planning_time_s=plan.planning_time_s, plan_iterations=plan.iterations,
                  plan_nodes=plan.node_count, path_length_m=plan.shortcut_cost_m)
    mission = Mission(report, map_, spaces, plan, notes=[*map_.notes, *plan.notes, note])
    report.notes = mission.notes

    def flight_progress(fraction: float, text: str) -> None:
        if progress is not None:
            progress(fraction, f"flight: {text}")

    vehicle = load_vehicle(options.flight.drone)
    if not _fly(mission, plan.waypoints, vehicle, options, flight_progress, previous.trajectory):
        return None
    conclude(mission)
    if mission.status == Status.COLLISION:
        return None
    return mission


# ----------------------------------------------------------------------------- the API

def replan(previous: Mission | None, map_: Map, options: MissionOptions, *, start=None,
           goal=None, progress: Progress | None = None, warm: bool = True) -> Replanned:
    """The mission on the edited ``map_``: kept, repaired or planned in full (module
    docstring); never raises for bad input (a full plan reports it, as ``run_mission``).
    ``warm``: make the new mission's caches for the next edit now (False: the caller does,
    with ``verdict_cache``, once the mission is drawn: 0.2 s on the city)."""
    done = _replan(previous, map_, options, start, goal, progress)
    return _warmed(done) if warm else done


def _replan(previous: Mission | None, map_: Map, options: MissionOptions, start, goal,
            progress: Progress | None) -> Replanned:
    """``replan`` without the caches for the next edit."""
    t0 = time.perf_counter()
    try:
        map_ = read_mission_map(map_, start, goal)
    except QnavError:
        return _full(previous, map_, options, start, goal, progress, t0, "full plan: the map is not usable")
    reason = _full_reason(previous, map_, options)
    edit = None if reason else block_edit(previous.map, map_)
    reason = reason or _near_ends(previous, map_, edit)
    if reason:
        return _full(previous, map_, options, None, None, progress, t0, reason)
    spaces = _new_spaces(previous, map_, edit)
    cut = path_cuts(previous, spaces, edit)
    if cut.any():
        return _repair_or_full(previous, map_, spaces, edit, cut, options, progress, t0)
    if _trajectory_cut(previous, spaces, edit):
        note = "re-plan: the path was kept and its trajectory re-fitted around the edit"
        mission = _flown(previous, map_, spaces, replace(previous.plan, spaces=spaces), options,
                         progress, note)
        if mission is not None:
            return Replanned(mission, Kind.REPAIRED, time.perf_counter() - t0,
                             "re-fitted the trajectory: a block cut it, not the path")
        return _full(previous, map_, options, None, None, progress, t0,
                     "full plan: the re-fitted trajectory did not fly clear")
    mission = _kept(previous, map_, spaces, edit)
    if mission is None:
        return _full(previous, map_, options, None, None, progress, t0,
                     "full plan: the kept flight collides in the new map")
    what = "the edit does not touch the path" if edit.changed else "no block moved"
    return Replanned(mission, Kind.KEPT, time.perf_counter() - t0, what)


def _cutter(map_: Map, edit: BlockEdit) -> str:
    """The added blocks (an edited block is one of them), named for the panel."""
    names = [str(k) for k in edit.added[:3].tolist()]
    more = ", ..." if len(edit.added) > 3 else ""
    return ("block " if len(edit.added) == 1 else "blocks ") + ", ".join(names) + more


def _repair_or_full(previous: Mission, map_: Map, spaces: FreeSpaces, edit: BlockEdit,
                    cut: np.ndarray, options: MissionOptions, progress: Progress | None, t0: float
                    ) -> Replanned:
    """The cut stretches re-planned and the whole path flown; a full plan where that fails."""
    label = f"re-planned {int(cut.sum())} of {len(cut)} segments around {_cutter(map_, edit)}"
    try:
        repair = repair_path(previous.plan, spaces, cut, options.planner)
        plan = _repaired_plan(previous.plan, spaces, edit, repair, f"re-plan: {label}")
        mission = _flown(previous, map_, spaces, plan, options, progress, f"re-plan: {label}")
    except QnavError as err:
        return _full(previous, map_, options, None, None, progress, t0, f"full plan: the repair failed"
                     f" ({err})")
    if mission is None:
        return _full(previous, map_, options, None, None, progress, t0,
                     "full plan: the repaired path did not fly clear")
    return Replanned(mission, Kind.REPAIRED, time.perf_counter() - t0, label)


def _full(previous: Mission | None, map_, options: MissionOptions, start, goal,
          progress: Progress | None, t0: float, reason: str) -> Replanned:
    """A whole mission, its search started from the previous path where that still splices
    into a free one between the new ends (``PlanningProblem.hint``): a moved start or goal
    needs no search from nothing."""
    plan = previous.plan if previous is not None else None
    hint = plan.waypoints if plan is not None and plan.ok else None
    mission = run_mission(map_, options, start=start, goal=goal, progress=progress, hint=hint)
    return Replanned(mission, Kind.FULL, time.perf_counter() - t0, reason)


def preview(previous: Mission, map_: Map, options: MissionOptions, *, budget_s: float = 0.05,
            start=None, goal=None) -> Preview:
    """The previous path against the edited map (cut flags), repaired within ``budget_s`` where
    that succeeds (kind REPAIRED, no cut flags), else as it was with its cut segments flagged.
    The repair searches with the first-solution planner (RRT-Connect: a path at once, where
    RRT* would use its whole budget converging) and its shortening stops at the deadline, so
    a preview takes about ``budget_s`` at most, plus one shortening pass. A moved start or goal
    needs a full plan: the previous path with its cut flags, kind FULL."""
    t0 = time.perf_counter()
    map_ = map_.with_mission(start=start, goal=goal)
    waypoints = previous.plan.waypoints
    edit = block_edit(previous.map, map_)
    spaces = _new_spaces(previous, map_, edit)
    cut = path_cuts(previous, spaces, edit)
    if not (_same(map_.start, previous.map.start) and _same(map_.goal, previous.map.goal)):
        return Preview(waypoints, cut, None, Kind.FULL, time.perf_counter() - t0)
    if not cut.any():
        return Preview(waypoints, cut, None, Kind.KEPT, time.perf_counter() - t0)
    repair = _quick_repair(previous, map_, spaces, edit, cut, options, t0 + budget_s)
    if repair is not None:
        path = repair.waypoints
        return Preview(path, np.zeros(len(path) - 1, dtype=bool),
                       _preview_trajectory(previous, spaces, path, options), Kind.REPAIRED,
                       time.perf_counter() - t0)
    return Preview(waypoints, cut, None, Kind.KEPT, time.perf_counter() - t0)


PREVIEW_TRAJECTORY_MAX_SEGMENTS = 100
"""A repaired preview fits its trajectory too when the previous trajectory has at most this many
segments. Re-fitted from the previous durations, after a first fit in the process, took 22 ms
(window, 17 segments), 25 ms (forest, 33), 56 ms (building, 53), 74 ms (the course's maze, 89)
and 0.30 s (city, 249), which would slow the city's previews to three a second."""

PREVIEW_TRAJECTORY_SPACING_S = 0.05
"""Time between the drawn points of a preview's trajectory."""


def _preview_trajectory(previous: Mission, spaces: FreeSpaces, path: np.ndarray,
                        options: MissionOptions) -> np.ndarray | None:
    """Positions (T, 3) along the repaired path's trajectory, fitted as the mission would
    (free in the curve's world, from the previous durations), or None where the previous
    trajectory was long (slow to fit), there was none, or no trajectory fits."""
    if (previous.trajectory is None
            or previous.trajectory.n_segments > PREVIEW_TRAJECTORY_MAX_SEGMENTS):
        return None
    stops = replace(previous.plan, waypoints=path).rest_stops
    try:
        trajectory = vehicle_trajectory(path, spaces, options, load_vehicle(options.flight.drone),
                                        stops, previous.trajectory)
    except QnavError:
        return None
    count = max(2, int(np.ceil(trajectory.duration / PREVIEW_TRAJECTORY_SPACING_S)) + 1)
    return trajectory.positions(np.linspace(0.0, trajectory.duration, count))


PREVIEW_SEARCH_SHARE = 0.6
"""Fraction of the preview's time left that its searches may use (the rest: shortening)."""


def _quick_repair(previous: Mission, map_: Map, spaces: FreeSpaces, edit: BlockEdit,
                  cut: np.ndarray, options: MissionOptions, deadline: float) -> _Repair | None:
    """The path repaired before ``deadline`` by the first-solution planner, or None (no time,
    no path, a changed block near an end)."""
    left = deadline - time.perf_counter()
    if left < 2e-3 or _near_ends(previous, map_, edit) is not None:
        return None
    quick = replace(options.planner, planner=first_solution_planner(),
                    time_budget=PREVIEW_SEARCH_SHARE * left, shortcut_iterations=50)
    try:
        return repair_path(previous.plan, spaces, cut, quick, budget_s=quick.time_budget,
                           deadline=deadline)
    except QnavError:
        return None
