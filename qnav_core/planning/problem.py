"""A planning problem end to end: validate start and goal, leave the margin if need be, search,
shorten, and report. This is the one entry point the command line and the mission call."""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import PlanningError, WorldError
from ..margins import ALLOWANCE_LADDER, Margins
from ..vehicles import load_vehicle
from ..world import World, format_point
from .registry import planner_name, search_function
from .search import PlannerOptions, Progress, SearchRecord, path_length
from .shortcut import shorten

ESCAPE_TOLERANCE = 1e-6
"""How far past the margin's surface an escape leg ends, metres (free space is open)."""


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
            out[key] = value.tolist() if isinstance(value, np.ndarray) else value
        out["notes"] = list(self.notes)
        out["node_count"] = self.node_count
        return out


def _directions() -> np.ndarray:
    d = np.array([v for v in itertools.product((-1, 0, 1), repeat=3) if any(v)], dtype=float)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _ray_exit(world: World, p: np.ndarray, u: np.ndarray, limit: float) -> float:
    """Distance along unit ``u`` from ``p`` to the first point outside every inflated block and
    inside the shrunk boundary (inf if beyond ``limit``)."""
    t = 0.0
    for _ in range(64):
        q = p + t * u
        advance = 0.0
        inside = np.all((q >= world.lo) & (q <= world.hi), axis=1)
        if inside.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                per_axis = np.where(u > 0, (world.hi[inside] - q) / u,
                                    np.where(u < 0, (world.lo[inside] - q) / u, np.inf))
            advance = float(per_axis.min(axis=1).max())
        for axis in range(3):
            if q[axis] <= world.bound_lo[axis]:
                if u[axis] <= 0:
                    return np.inf
                advance = max(advance, (world.bound_lo[axis] - q[axis]) / u[axis])
            elif q[axis] >= world.bound_hi[axis]:
                if u[axis] >= 0:
                    return np.inf
                advance = max(advance, (world.bound_hi[axis] - q[axis]) / u[axis])
        if advance == 0.0 and world.point_free(q):
            return t
        t += advance + ESCAPE_TOLERANCE
        if t > limit:
            return np.inf
    return np.inf


def escape_leg(world: World, point, name: str, body_half_size: float) -> tuple[np.ndarray, str]:
    """For a point inside the inflated margin: the nearest free point along the shortest
    straight way out (26 directions tried), and a note saying so. Raises PlanningError when the
    point cannot be used."""
    check = world.classify(point, name)
    if check.status in ("outside", "in_obstacle"):
        raise PlanningError(check.message)
    p = np.asarray(point, dtype=float)
    if check.ok:
        return p, ""
    if check.clearance <= body_half_size:
        raise PlanningError(
            f"{check.message}; closer than the drone's half-size {body_half_size:g} m,"
            " so no way out is safe"
        )
    body = world.obstacles.free_space(body_half_size)
    exits = sorted(
        (t, tuple(u)) for u in _directions()
        if np.isfinite(t := _ray_exit(world, p, u, limit=4.0 * world.margin + 1.0))
    )
    for t, u in exits:
        q = p + t * np.asarray(u)
        if body.segment_free(p, q) and world.point_free(q):
            verb = "leaves" if name == "start" else "enters"
            return q, (
                f"{check.message}; the path {verb} the margin along the shortest straight way,"
                f" {t:.3f} m to {format_point(np.round(q, 4))}"
            )
    raise PlanningError(f"{check.message}; no straight way out of the margin is clear")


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
) -> PlanResult:
    """Plan from ``start`` to ``goal`` in ``world``: escape legs, search, shortcutting.
    ``body_half_size``: the drone's (default: the default drone's, from ``vehicles.toml``)."""
    options = options or PlannerOptions()
    if body_half_size is None:
        body_half_size = load_vehicle().half_size
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    s_free, s_note = escape_leg(world, start, "start", body_half_size)
    g_free, g_note = escape_leg(world, goal, "goal", body_half_size)
    notes = tuple(n for n in (s_note, g_note) if n)
    record = search(world, s_free, g_free, options, progress)
    t0 = time.perf_counter()
    common = dict(
        planner=planner_name(options.planner), seed=options.seed, margin=world.margin, start=start, goal=goal,
        tree_nodes=record.tree_nodes, tree_parents=record.tree_parents,
        iterations=record.iterations, notes=notes,
    )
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
    raw = _with_legs(start, record.path, goal, s_free, g_free)
    waypoints = _with_legs(start, short, goal, s_free, g_free)
    return PlanResult(
        status="success",
        message=f"path of {path_length(waypoints):.2f} m through {len(waypoints)} waypoints",
        waypoints_raw=raw, waypoints=waypoints,
        planning_time_s=record.time_s + (time.perf_counter() - t0),
        time_to_first_s=record.time_to_first_s,
        cost_m=path_length(raw), shortcut_cost_m=path_length(waypoints),
        cost_history=np.asarray(record.cost_history, dtype=float).reshape(-1, 3), **common,
    )


def _with_legs(start, path, goal, s_free, g_free) -> np.ndarray:
    parts = [path]
    if not np.array_equal(start, s_free):
        parts.insert(0, start[None])
    if not np.array_equal(goal, g_free):
        parts.append(goal[None])
    return np.vstack(parts)


def plan_auto_margin(
    world: World,
    start,
    goal,
    options: PlannerOptions | None = None,
    progress: Progress | None = None,
    *,
    body_half_size: float | None = None,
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
                  body_half_size=body_half_size)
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
            result = planner(world, start, goal, options, progress, body_half_size=margins.body)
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
