"""A joint plan for a team: prioritised planning with start delays.

The published basis:

- **Prioritised planning** (Erdmann & Lozano-Pérez 1987; van den Berg & Overmars, "Prioritized
  motion planning for multiple robots", IROS 2005): the drones are planned one at a time in a
  priority order, each against the trajectories of the drones planned before it, which it treats
  as moving obstacles.
- **Path-velocity decomposition** (Kant & Zucker, "Toward efficient trajectory planning: the
  path-velocity decomposition", IJRR 1986): each drone's path is planned among the static blocks
  alone (qnav's single-drone planner and minimum-snap trajectory, unchanged); the moving
  obstacles are then avoided in time only, here by the simplest velocity profile there is: a
  start delay, the drone hovering at its start until it sets off.

For drone k: the smallest delay on a grid (``DELAY_STEP_S`` up to ``max_delay_s``) such that at
every sampled time (``CHECK_RATE_HZ``) its normalised ellipsoid distance to every earlier drone
is at least ``factor`` (above 1: room for the tracking error of both), each drone hovering at
its start before its delay and at its goal after its trajectory ends. If no delay works, its
path is re-planned with extra static blocks where the earlier drones were at the worst conflict
and where they rest at their goals (boxes of the ellipsoid's half-sizes times ``factor``,
inflated by the planning margin to that size, leaving out any that would cover its own start or
goal), for ``replan_rounds`` rounds;
then the drone is moved to the front of the order (else one place earlier, else a seeded random
order: Bennewitz et al. 2002's randomised restarts) and the team planned again, each order once,
up to ``MAX_ORDERS`` orders and the team's time budget.
The usual limits of prioritised planning hold: it is not complete (a joint plan may exist that
no order and delay finds), and the answer depends on the order.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..base.errors import QnavError, TeamPlanningError
from ..mission.options import MissionOptions
from ..mission.run import Progress, build_flight_trajectory
from ..planning import PlanningProblem, PlanResult, solve
from ..trajectory import Trajectory
from ..world.free_spaces import FreeSpaces, free_spaces
from ..world.maps import Map
from ..world.space import Obstacles
from .limits import TEAM_BUDGET_S_PER_DRONE
from .roster import TeamMember
from .separation import Separation

DELAY_STEP_S = 0.25
"""The start delays tried are multiples of this, seconds."""

CHECK_RATE_HZ = 100.0
"""Samples per second at which the plan's separation is checked (at 4 m/s apart, 4 cm between
samples: well inside the room that ``PLANNING_FACTOR`` leaves). A whole number of samples per
``DELAY_STEP_S``, so that a delayed trajectory's samples are its undelayed ones, shifted."""

PLANNING_FACTOR = 1.3
"""The planned trajectories keep a normalised distance of at least this (the flown ones must
keep 1): 30 % of the ellipsoid for the tracking error of two drones."""

MAX_DELAY_S = 30.0
"""Longest start delay tried, seconds."""

BOX_SLACK_M = 0.02
"""Room added to a planning-only block around another drone, metres: the curve, checked at
discrete samples, may graze the block's inflated surface."""

MAX_ORDERS = 24
"""Priority orders tried at most (the team budget bounds the time as well)."""

REPLAN_ROUNDS = 3
"""Re-plans of a drone with extra blocks at its conflicts before it is moved to the front."""

EXTRA_BLOCK_COLOR = (255.0, 0.0, 255.0)
"""Colour of the planning-only blocks around other drones (never shown in a mission's map)."""


@dataclass(frozen=True, eq=False)
class PlannedDrone:
    """One drone's part of the joint plan."""

    member: TeamMember
    plan: PlanResult
    trajectory: Trajectory
    """Its own trajectory, from its start at t = 0 (before the delay)."""
    delay_s: float
    spaces: FreeSpaces
    """The free spaces its flight is judged in: its map without the planning-only blocks, with
    the margins and resting surfaces its plan ended with."""
    extra_blocks: int = 0
    """Planning-only blocks it was planned around (0: its own path as a single mission)."""

    @property
    def name(self) -> str:
        return self.member.name

    @property
    def end_s(self) -> float:
        return self.delay_s + self.trajectory.duration

    def positions(self, t: np.ndarray) -> np.ndarray:
        """(N, 3) where the plan puts it at team times ``t`` (hovering before and after)."""
        return self.trajectory.positions(np.asarray(t, float) - self.delay_s)


@dataclass(frozen=True, eq=False)
class TeamPlan:
    drones: tuple[PlannedDrone, ...]
    """In the team file's order."""
    order: tuple[str, ...]
    """The priority order the plan was found in."""
    separation: Separation
    factor: float
    min_planned_d: float
    """The smallest normalised distance of any pair on the plan (sampled)."""
    notes: tuple[str, ...] = field(default=())


@dataclass(frozen=True)
class TeamPlanOptions:
    """How the joint plan is searched (defaults: the module's constants)."""

    factor: float = PLANNING_FACTOR
    delay_step_s: float = DELAY_STEP_S
    max_delay_s: float = MAX_DELAY_S
    replan_rounds: int = REPLAN_ROUNDS
    check_rate_hz: float = CHECK_RATE_HZ
    max_orders: int = MAX_ORDERS
    time_budget_s: float | None = None
    """The whole joint plan's wall time (None: ``TEAM_BUDGET_S_PER_DRONE`` per drone)."""

    def budget_for(self, drones: int) -> float:
        return (self.time_budget_s if self.time_budget_s is not None
                else TEAM_BUDGET_S_PER_DRONE * drones)


class _Blocked(Exception):
    """Drone ``name`` found no delay or re-plan against ``others``."""

    def __init__(self, name: str, others: tuple[str, ...], why: str):
        self.name, self.others, self.why = name, others, why
        super().__init__(why)


def plan_team(team: list[TeamMember], map_: Map, separation: Separation,
              options: MissionOptions | None = None,
              team_options: TeamPlanOptions | None = None,
              progress: Progress | None = None) -> TeamPlan:
    """The joint plan (see the module docstring); TeamPlanningError naming the drones that
    could not be separated (or the drone that has no path at all, or the drones not yet placed
    when the team's time budget ran out). ``progress`` hears each drone's planning as
    ``plan: NAME (k of K): ...`` (k its place in the order tried)."""
    options = options or MissionOptions()
    team_options = team_options or TeamPlanOptions()
    budget = team_options.budget_for(len(team))
    clock = _Budget(time.perf_counter() + budget, budget)
    order = list(range(len(team)))
    tried: set[tuple[int, ...]] = set()
    notes: list[str] = []
    rng = np.random.default_rng(options.seed)
    while True:
        tried.add(tuple(order))
        try:
            planned = _plan_in_order(team, order, map_, separation, options, team_options,
                                     clock, progress)
            break
        except _Blocked as blocked:
            k = next(i for i in order if team[i].name == blocked.name)
            order, how = _next_order(order, k, tried, rng, team_options.max_orders)
            if order is None:
                names = (blocked.name, *blocked.others)
                raise TeamPlanningError(names, f"no joint plan separates {', '.join(names)}:"
                                        f" {blocked.why}") from None
            notes.append(f"{blocked.name} could not be separated from"
                         f" {', '.join(blocked.others)}: {how}")
    by_index = dict(zip(order, planned, strict=True))
    drones = tuple(by_index[i] for i in range(len(team)))
    t = _clock(drones, team_options.check_rate_hz)
    min_d = _min_pair_distance(t, [d.positions(t) for d in drones], separation)
    return TeamPlan(drones, tuple(team[i].name for i in order), separation, team_options.factor,
                    min_d, tuple(notes))


class _Budget:
    """The joint plan's deadline, checked before each drone, and the drones' plans so far (by
    drone and planning-only blocks: an order tried after another re-uses them, the seed being
    the drone's own, not its rank's)."""

    def __init__(self, deadline: float, budget: float):
        self.deadline, self.budget = deadline, budget
        self.plans: dict[tuple[int, bytes], PlannedDrone] = {}

    def check(self, team: list[TeamMember], order: list[int], placed: int) -> None:
        if time.perf_counter() <= self.deadline:
            return
        names = tuple(team[i].name for i in order[placed:])
        raise TeamPlanningError(names, f"the team's planning budget of {self.budget:g} s ran out"
                                f" with {', '.join(names)} not yet planned (--team-budget)")


def _next_order(order: list[int], k: int, tried: set[tuple[int, ...]],
                rng: np.random.Generator, max_orders: int) -> tuple[list[int] | None, str]:
    """The next priority order after drone ``k`` was blocked in ``order``: ``k`` moved to the
    front (the planner's usual repair), else ``k`` one place earlier, else a random order (the
    randomised restarts of Bennewitz, Burgard and Thrun, "Finding and optimizing solvable
    priority schemes for decoupled path planning", 2002), each order once; (None, why) after
    ``max_orders`` orders or when every order has been tried."""
    if len(tried) >= max_orders:
        return None, ""
    front = [k] + [i for i in order if i != k]
    if tuple(front) not in tried:
        return front, "moved to the front"
    place = order.index(k)
    if place > 0:
        earlier = order[:place - 1] + [k, order[place - 1]] + order[place + 1:]
        if tuple(earlier) not in tried:
            return earlier, "moved one place earlier"
    for _ in range(100):
        shuffled = [int(i) for i in rng.permutation(order)]
        if tuple(shuffled) not in tried:
            return shuffled, "a random order"
    return None, ""


def drone_progress(progress: Progress | None, stage: str, k: int, count: int,
                   name: str) -> Progress | None:
    """Drone ``k`` of ``count``'s share of a stage's progress, its text naming the drone."""
    if progress is None:
        return None

    def report(fraction: float, text: str) -> None:
        share = min(1.0, max(0.0, float(fraction)))
        progress((k + share) / count, f"{stage}: {name} ({k + 1} of {count}): {text}")

    return report


def _plan_in_order(team: list[TeamMember], order: list[int], map_: Map,
                   separation: Separation, options: MissionOptions,
                   team_options: TeamPlanOptions, clock: _Budget,
                   progress: Progress | None = None) -> list[PlannedDrone]:
    planned: list[PlannedDrone] = []
    for rank, k in enumerate(order):
        clock.check(team, order, rank)
        member = team[k]
        told = drone_progress(progress, "plan", rank, len(order), member.name)
        seeded = replace(options.planner, seed=options.planner.seed + k)
        extra = np.zeros((0, 6))
        why = ""
        conflicting: list[PlannedDrone] = []
        for _round in range(team_options.replan_rounds + 1):
            try:
                drone = clock.plans.get((k, extra.tobytes()))
                if drone is None:  # each drone's plan among the same blocks is made once
                    drone = _plan_alone(member, map_, extra, seeded, options, told)
                    clock.plans[(k, extra.tobytes())] = drone
            except _Blocked as blocked:
                if not len(extra):  # no path even alone: no order or delay can help
                    raise TeamPlanningError((member.name,), blocked.why) from None
                why += f"; around them, {blocked.why}"
                break
            if not planned:
                planned.append(drone)
                if told is not None:
                    told(1.0, "planned")
                break
            delay, conflict = _smallest_delay(drone, planned, separation, team_options)
            if delay is not None:
                planned.append(replace(drone, delay_s=delay))
                if told is not None:
                    told(1.0, f"planned, start delay {delay:g} s")
                break
            t_team, others = conflict
            conflicting += [p for p in others if p not in conflicting]
            why = (f"{member.name} comes within d < {team_options.factor:g} of"
                   f" {', '.join(p.name for p in others)} at every start delay up to"
                   f" {team_options.max_delay_s:g} s")
            boxes = _blocks_around(others, t_team, separation, team_options.factor, drone)
            if not len(boxes):
                break
            extra = np.vstack([extra, boxes])
        if len(planned) == rank:  # not placed
            names = tuple(p.name for p in conflicting or planned)
            raise _Blocked(member.name, names, why)
    return planned


def _plan_alone(member: TeamMember, map_: Map, extra: np.ndarray, planner_options,
                options: MissionOptions, progress: Progress | None = None) -> PlannedDrone:
    """The drone's single-drone plan and trajectory (as ``run_mission``'s stages), among the
    map's blocks and ``extra`` planning-only blocks; _Blocked if it has none."""
    spaces = member.spaces
    if len(extra):
        spaces = free_spaces(Obstacles(_with_blocks(map_, extra)), member.spaces.margins)
    try:
        result = solve(PlanningProblem.of(spaces, member.member.start, member.member.goal),
                       planner_options, progress)
        if not result.ok:
            raise _Blocked(member.name, (), f"{member.name}: {result.message}")
        limits = options.trajectory.limits.for_vehicle(member.vehicle)
        trajectory = build_flight_trajectory(result.waypoints, result.spaces,
                                             replace(options.trajectory, limits=limits),
                                             result.rest_stops)
    except QnavError as err:
        raise _Blocked(member.name, (), f"{member.name}: {err}") from None
    judged = member.spaces.with_margins(result.spaces.margins).resting_on(result.spaces.supports)
    return PlannedDrone(member, result, trajectory, 0.0, judged, len(extra))


def _with_blocks(map_: Map, extra: np.ndarray) -> Map:
    colors = np.tile(EXTRA_BLOCK_COLOR, (len(extra), 1))
    return Map(map_.boundary, np.vstack([map_.blocks, extra]), np.vstack([map_.colors, colors]),
               start=map_.start, goal=map_.goal, margin=map_.margin, source=map_.source,
               block_lines=tuple(map_.block_lines) + (0,) * len(extra))


def _clock(drones, rate_hz: float, horizon: float = 0.0) -> np.ndarray:
    end = max([horizon] + [d.end_s for d in drones])
    return np.arange(int(np.ceil(end * rate_hz)) + 1) / rate_hz


def _min_pair_distance(t: np.ndarray, positions: list[np.ndarray],
                       separation: Separation) -> float:
    best = np.inf
    for i in range(len(positions)):
        for j in range(i + 1, len(positions)):
            best = min(best, float(separation.distance(positions[i], positions[j]).min()))
    return best


def _smallest_delay(drone: PlannedDrone, planned: list[PlannedDrone], separation: Separation,
                    options: TeamPlanOptions):
    """``(delay, None)`` for the smallest delay that keeps ``drone`` at d >= factor from every
    planned drone, else ``(None, (t, drones))``: the worst moment of the least bad delay and
    the planned drones closer than the factor then (team time)."""
    rate = options.check_rate_hz
    n_delays = int(np.floor(options.max_delay_s / options.delay_step_s + 1e-9)) + 1
    horizon = (n_delays - 1) * options.delay_step_s + drone.trajectory.duration
    t = _clock(planned, rate, horizon)
    others = np.stack([p.positions(t) for p in planned])  # (P, N, 3)
    step = options.delay_step_s * rate  # samples per delay step
    shifts = round(step) == step  # then each delay's positions are the undelayed ones, shifted
    own_at_zero = drone.trajectory.positions(t)
    worst = (-np.inf, 0.0, 0.0)
    for n in range(n_delays):
        delay = n * options.delay_step_s
        if shifts:
            own = own_at_zero[np.clip(np.arange(len(t)) - n * round(step), 0, len(t) - 1)]
        else:
            own = drone.trajectory.positions(t - delay)
        d = separation.distance(others, own[None])  # (P, N)
        low = float(d.min())
        if low >= options.factor:
            return delay, None
        if low > worst[0]:
            worst = (low, delay, float(t[np.argmin(d.min(axis=0))]))
    _, delay, t_worst = worst
    own = drone.trajectory.positions(t_worst - delay)[0]
    near = [p for p in planned
            if separation.distance(p.positions(np.array([t_worst]))[0], own) < options.factor]
    return None, (t_worst, near)


def _blocks_around(others: list[PlannedDrone], t_team: float, separation: Separation,
                   factor: float, drone: PlannedDrone) -> np.ndarray:
    """Planning-only blocks where ``others`` are at team time ``t_team``, when ``drone`` is
    worst off, and where they rest at their goals. The blocks are inflated like any other, and
    the trajectory's curve keeps only the curve margin from them (less than the planning
    margin the path keeps), so their raw half-sizes are the ellipsoid's times ``factor`` less
    the curve margin, plus ``BOX_SLACK_M`` (at least 1 cm): a curve that grazes one still keeps
    the factor. One that would cover the drone's own start or goal in its planning world is
    left out."""
    margin = drone.spaces.margins.planning
    half = np.maximum(separation.radii * factor - drone.spaces.margins.curve + BOX_SLACK_M, 0.01)
    own_ends = np.array([drone.member.member.start, drone.member.member.goal])
    boxes = []
    for other in others:
        # Where the other drone is at the conflict, and where it rests for good (a drone
        # parked at its goal is the commonest conflict no delay resolves).
        for p in (other.positions(np.array([t_team]))[0], other.member.member.goal):
            box = np.r_[p - half, p + half]
            grown = np.r_[box[:3] - margin, box[3:] + margin]
            covers = np.all((own_ends >= grown[:3]) & (own_ends <= grown[3:]), axis=1)
            if not covers.any():
                boxes.append(box)
    return np.array(boxes).reshape(-1, 6)
