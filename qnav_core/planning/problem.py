"""What to plan and what a plan produced: ``PlanningProblem`` (start, goal, the drone's size and
the tracking allowance in one mission's free spaces, each end classified once; as OMPL's
``ProblemDefinition`` beside its ``SpaceInformation``) and ``PlanResult``, one result for every
planner. ``solver.py`` turns the one into the other."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from ..base.errors import PlanningError
from ..base.status import Status
from ..vehicles import load_vehicle
from ..world.endpoints import EndKind, Endpoint, classify_endpoints
from ..world.free_spaces import FreeSpaces
from ..world.margins import Margins
from ..world.space import World
from .common import Stop


@dataclass(frozen=True, eq=False)
class PlanningProblem:
    """A start and a goal in ``spaces``: planned in ``spaces.planning``, with ``spaces.margins``'
    body half-size. ``endpoints`` classifies both ends on first use (``PlanningError`` if the
    drone cannot be at one)."""

    spaces: FreeSpaces
    start: np.ndarray
    goal: np.ndarray
    end_depth: float | None = None
    """How much further than the margin an end leg leaves it where there is room: the tracking
    allowance asked for (None: ``spaces.margins.allowance``), kept when ``solve`` lowers the
    allowance for a narrow gap elsewhere, so that the legs keep their room."""
    hint: np.ndarray | None = None
    """An earlier plan's waypoints (a re-plan after the ends moved): a planner that can
    (``Planner.takes_hint``) starts from them where they still splice into a free path between
    the new ends (``hint.spliced_hint``); None: plan from nothing."""

    @classmethod
    def of(cls, spaces: FreeSpaces, start, goal, *, hint: np.ndarray | None = None
           ) -> PlanningProblem:
        return cls(spaces, _point(start, "start"), _point(goal, "goal"),
                   hint=None if hint is None else np.asarray(hint, dtype=float))

    @classmethod
    def in_world(cls, world: World, start, goal, *, body_half_size: float | None = None
                 ) -> PlanningProblem:
        """Planned in ``world`` as it is, with no allowance (tests, benchmarks, references);
        the body's half-size defaults to the default drone's (``vehicles.toml``)."""
        body = load_vehicle().half_size if body_half_size is None else body_half_size
        return cls.of(FreeSpaces(world.obstacles, Margins.exact(world.margin, body)), start, goal)

    @property
    def world(self) -> World:
        return self.spaces.planning

    @property
    def body_half_size(self) -> float:
        return self.spaces.margins.body

    @property
    def depth(self) -> float:
        return self.spaces.margins.allowance if self.end_depth is None else self.end_depth

    @cached_property
    def endpoints(self) -> tuple[Endpoint, Endpoint]:
        return classify_endpoints(self.world, self.start, self.goal, self.body_half_size,
                                  self.depth)

    @property
    def resting(self) -> FreeSpaces:
        """The spaces with what the ends rest on known (the end legs' world leaves it out)."""
        return self.spaces.resting_on(tuple(end.support for end in self.endpoints))

    def with_margins(self, margins: Margins) -> PlanningProblem:
        return replace(self, spaces=self.spaces.with_margins(margins))


@dataclass(frozen=True)
class PlanResult:
    """Everything a plan produced. ``waypoints_raw`` is the tree's path, ``waypoints`` the
    shortcut one; both start at ``start`` and end at ``goal`` (end legs included)."""

    status: Status
    """``Status.SUCCESS`` or ``Status.NO_PATH``."""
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
    stop: Stop | None = None
    """Which rule ended the search (``common.Stop``: solved, converged, stalled, budget,
    iterations); None where no search ran."""
    endpoints: tuple = field(default=(), compare=False, repr=False)
    """The classified start and goal (``endpoints.Endpoint``), with their end legs."""
    spaces: FreeSpaces | None = field(default=None, compare=False, repr=False)
    """The free spaces the plan ended with: its margins (after the allowance ladder and
    ``--margin auto``) and what its ends rest on; every later stage works in them."""

    @property
    def ok(self) -> bool:
        return self.status == Status.SUCCESS

    @property
    def node_count(self) -> int:
        return len(self.tree_nodes)

    @property
    def rest_stops(self) -> tuple[int, ...]:
        """Indices into ``waypoints`` where the drone comes to rest on the way: the top of a
        take-off climb and the top of a landing descent (a drone takes off, then sets off, as
        Crazyswarm's ``takeOff`` then ``goTo`` and Tello's ``takeoff`` do). Without the stop the
        minimum-snap curve carries the climb's speed round the corner and ripples up and down
        along a cruise that lies just above the floor's margin (an empty room's floor-to-floor
        mission dipped 4 cm under its trajectory, into the margin)."""
        last = len(self.waypoints) - 1
        stops = []
        for end, index in zip(self.endpoints, (1, last - 1)):
            if end.kind == EndKind.ON_SURFACE and 0 < index < last:
                stops.append(index)
        return tuple(sorted(set(stops)))

    def to_dict(self) -> dict:
        """JSON-ready: arrays as nested lists."""
        out = {}
        for key, value in self.__dict__.items():
            if key not in ("endpoints", "spaces"):
                out[key] = value.tolist() if isinstance(value, np.ndarray) else value
        out["status"] = str(self.status)
        out["stop"] = None if self.stop is None else str(self.stop)
        out["notes"] = list(self.notes)
        out["node_count"] = self.node_count
        return out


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
