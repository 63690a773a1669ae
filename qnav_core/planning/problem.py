"""A planning problem end to end: validate start and goal, leave the margin if need be, search,
shorten, and report. This is the one entry point the command line and the mission call."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..base.errors import OptionsError, PlanningError, WorldError
from ..vehicles import load_vehicle
from ..world.endpoints import EndKind, Endpoint, classify_endpoints, leg_world, same_point
from ..world.margins import ALLOWANCE_LADDER, Margins
from ..world.space import World
from .registry import planner_name, search_function
from .search import PlannerOptions, Progress, SearchRecord, path_length
from .shortcut import shorten


@dataclass(frozen=True)
class PlanResult:
    """Everything a plan produced. ``waypoints_raw`` is the tree's path, ``waypoints`` the
    shortcut one; both start at ``start`` and end at ``goal`` (escape legs included)."""

    status: str
    """``success`` or ``no_path``."""
    message: str
    planner: str
    seed: int
    margin: float
    start: np.ndarray
    goal: np.ndarray
    waypoints_raw: np.ndarray
    waypoints: np.ndarray
    tree_nodes: np.ndarray
    tree_parents: np.ndarray
    iterations: int
    planning_time_s: float
    time_to_first_s: float | None
    cost_m: float | None
    """Length of ``waypoints_raw`` (the tree's best), None without a path."""
    shortcut_cost_m: float | None
    cost_history: np.ndarray
    """(H, 3): seconds, iteration, best tree cost, each time it dropped."""
    notes: tuple[str, ...] = field(default=())
    """What the planner did on the user's behalf (e.g. left the margin at the start)."""
    endpoints: tuple = field(default=(), compare=False, repr=False)
    """The classified start and goal (``endpoints.Endpoint``), with their end legs."""

    @property
    def ok(self) -> bool:
        return self.status == "success"

    @property
    def node_count(self) -> int:
        return len(self.tree_nodes)

    def to_dict(self) -> dict:
        """JSON-ready: arrays as nested lists."""
        out = {}
        for key, value in self.__dict__.items():
            if key != "endpoints":
                out[key] = value.tolist() if isinstance(value, np.ndarray) else value
        out["notes"] = list(self.notes)
        out["node_count"] = self.node_count
        return out


def search(world: World, start, goal, options: PlannerOptions,
           progress: Progress | None = None) -> SearchRecord:
    """Run the chosen tree search between two free points."""
    rng = np.random.default_rng(options.seed)
    return search_function(options.planner)(world, start, goal, options, rng, progress)


def plan(
    world: World,
    start,
    goal,
    options: PlannerOptions | None = None,
    progress: Progress | None = None,
    *,
    body_half_size: float | None = None,
    end_depth: float = 0.0,
) -> PlanResult:
    """Plan from ``start`` to ``goal`` in ``world``: end legs, search, shortcutting.
    ``body_half_size``: the drone's (default: the default drone's, from ``vehicles.toml``);
    ``end_depth``: how much further than the margin an end leg leaves it, where there is room
    (the mission passes its tracking allowance)."""
    options = options or PlannerOptions()
    if body_half_size is None:
        body_half_size = load_vehicle().half_size
    start, goal = _point(start, "start"), _point(goal, "goal")
    _check_step(world, options)
    ends = classify_endpoints(world, start, goal, body_half_size, end_depth)
    notes = tuple(end.note for end in ends if end.kind != EndKind.FREE)
    common = dict(planner=planner_name(options.planner), seed=options.seed, margin=world.margin,
                  start=start, goal=goal, notes=notes, endpoints=ends)
    if same_point(start, goal):
        return _hover_plan(start, common)
    record = search(world, ends[0].plan_point, ends[1].plan_point, options, progress)
    t0 = time.perf_counter()
    common.update(tree_nodes=record.tree_nodes, tree_parents=record.tree_parents,
                  iterations=record.iterations)
    if record.path is None:
        budget = [f"{options.time_budget:g} s"] if options.time_budget is not None else []
        budget.append(f"{record.iterations:,} samples")
        empty = np.zeros((0, 3))
        return PlanResult(
            status="no_path", message=f"no path found within {', '.join(budget)}",
            waypoints_raw=empty, waypoints=empty, planning_time_s=record.time_s,
            time_to_first_s=None, cost_m=None, shortcut_cost_m=None,
            cost_history=np.zeros((0, 3)), **common,
        )
    rng = np.random.default_rng([options.seed, 1])
    short = shorten(world, record.path, rng, options.shortcut_iterations)
    raw = _with_legs(ends, record.path)
    waypoints = straighten_end_legs(world, ends, _with_legs(ends, short), body_half_size)
    return PlanResult(
        status="success",
        message=f"path of {path_length(waypoints):.2f} m through {len(waypoints)} waypoints",
        waypoints_raw=raw, waypoints=waypoints,
        planning_time_s=record.time_s + (time.perf_counter() - t0),
        time_to_first_s=record.time_to_first_s,
        cost_m=path_length(raw), shortcut_cost_m=path_length(waypoints),
        cost_history=np.asarray(record.cost_history, dtype=float).reshape(-1, 3), **common,
    )


def _point(value, name: str) -> np.ndarray:
    """A start or goal as three floats; PlanningError for anything else (non-finite points are
    refused, with the point, by ``endpoints.classify_endpoint``)."""
    try:
        point = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PlanningError(f"{name} {value!r:.40} is not a point (x, y, z)") from None
    if point.shape != (3,):
        raise PlanningError(f"{name}: a point has 3 coordinates (x, y, z), got shape {point.shape}")
    return point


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


def straighten_end_legs(world: World, ends: tuple[Endpoint, Endpoint], waypoints: np.ndarray,
                        body_half_size: float) -> np.ndarray:
    """A start (goal) in the margin goes straight to the path's next (previous) waypoint where
    it can: the way out of the margin is then the first part of that line, up to where it enters
    free space, instead of a separate short leg whose sharp turn the trajectory would overshoot
    (and whose end, on the margin's surface, no curve could leave without touching it). Kept
    as it is where the line is not clear (in the drone's own size before that point, in free
    space after it). Take-off and landing legs stay vertical."""
    out = waypoints
    for end in ends:
        if end.kind != EndKind.IN_MARGIN or len(out) < 3:
            continue
        legs = leg_world(world.map, body_half_size)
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
        status="success", message="start and goal are the same point: the drone hovers there",
        waypoints_raw=point[None], waypoints=point[None], tree_nodes=point[None],
        tree_parents=np.array([-1]), iterations=0, planning_time_s=0.0, time_to_first_s=0.0,
        cost_m=0.0, shortcut_cost_m=0.0, cost_history=np.zeros((0, 3)), **common,
    )


def plan_auto_margin(
    world: World,
    start,
    goal,
    options: PlannerOptions | None = None,
    progress: Progress | None = None,
    *,
    body_half_size: float | None = None,
    end_depth: float = 0.0,
    probes: int = 6,
) -> PlanResult:
    """The largest margin between the drone's half-size and ``world.margin`` that admits a path.

    Bisection over the margin (``probes`` halvings), each probe up to four RRT-Connect restarts
    sharing a quarter of the budget (at least 0.25 s), so a margin can be judged blocked when it
    is merely hard: the answer is a lower bound. Then the chosen planner runs with the full
    budget at that margin.
    """
    options = options or PlannerOptions()
    if body_half_size is None:
        body_half_size = load_vehicle().half_size
    restarts = 4
    probe_options = replace(
        options, planner="rrtconnect",
        time_budget=max(0.25, (options.time_budget or PlannerOptions().time_budget) / 4) / restarts,
        max_iterations=(max(500, options.max_iterations // 4) // restarts
                        if options.max_iterations else None),
    )

    found: dict[float, PlanResult] = {}

    def feasible(margin: float) -> bool:
        # RRT-Connect's time to a solution is heavy-tailed in narrow gaps: restarts with new
        # seeds beat one long run.
        try:
            probe_world = world.obstacles.free_space(margin)
        except WorldError:
            return False
        for k in range(restarts):
            try:
                result = plan(probe_world, start, goal, replace(probe_options, seed=options.seed + k),
                              body_half_size=body_half_size)
            except PlanningError:
                return False
            if result.ok:
                found[margin] = result
                return True
        return False

    # Invariant: ``high`` failed. ``low`` is the floor, taken as workable without a probe (a
    # probe's failure there would prove nothing): the final run has the full budget.
    high, low = world.margin, body_half_size
    if feasible(high):
        low = high
    else:
        for _ in range(probes):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if feasible(middle) else (low, middle)
    chosen = low
    result = plan(world.obstacles.free_space(chosen), start, goal, options, progress,
                  body_half_size=body_half_size, end_depth=end_depth)
    if not result.ok and chosen in found:
        result = found[chosen]  # the probe's path at this margin beats none at all
    note = (f"--margin auto: {chosen:.3f} m, the largest in [{body_half_size:g}, {world.margin:g}] m"
            " found to admit a path")
    return replace(result, notes=result.notes + (note,))


def plan_with_margins(
    world_source: World,
    start,
    goal,
    margins: Margins,
    options: PlannerOptions | None = None,
    progress: Progress | None = None,
) -> tuple[PlanResult, Margins]:
    """Plan at ``margins.planning`` (or, for ``--margin auto``, the largest margin that admits
    a path), lowering the tracking allowance down its ladder while no path exists. Returns the
    plan and the margins it was made with (the judged margin is what the verdict uses).
    ``world_source``: any world of the map (its ``obstacles`` give every margin's)."""
    obstacles = world_source.obstacles
    planner = plan_auto_margin if margins.auto else plan
    base = margins.allowance
    ladder = [a for a in ALLOWANCE_LADDER if a <= base] or [base]
    for allowance in ladder:
        tried = margins.with_allowance(allowance)
        try:
            world = obstacles.free_space(tried.planning)
            result = planner(world, start, goal, options, progress, body_half_size=margins.body,
                             end_depth=margins.allowance)
        except (WorldError, PlanningError):
            if allowance == ladder[-1]:
                raise
            continue
        if result.ok:
            break
    final = tried.chosen(result.margin) if margins.auto else tried
    notes = result.notes
    if result.ok and allowance < base:
        notes += (f"no path with the {base:g} m tracking allowance: planned with {allowance:g} m",)
    return replace(result, notes=notes), final
