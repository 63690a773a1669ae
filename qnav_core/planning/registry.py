"""The tree searches by name, each with what it can do: adding a planner is one function (this
module's signature) and one line in ``PLANNERS``. As scipy's ``minimize`` takes a callable
``method``, ``PlannerOptions`` takes a search function in place of a name."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..base.errors import OptionsError
from ..world.space import World
from .common import Progress, SearchRecord
from .rrt_connect import rrt_connect
from .rrt_star import rrt_star

if TYPE_CHECKING:
    from .options import PlannerOptions

SearchFunction = Callable[[World, np.ndarray, np.ndarray, "PlannerOptions", np.random.Generator,
                           "Progress | None"], SearchRecord]
"""search(world, start, goal, options, rng, progress) -> SearchRecord, between two free points."""


@dataclass(frozen=True)
class Planner:
    """A search and its capability, declared where it is registered."""

    search: SearchFunction
    refines: bool
    """True: improves its path until the budget ends (anytime; the informed planner stops
    earlier once it is done, ``rrt_star.Done``); False: stops at its first solution (the
    fastest to answer "is there a path?", as ``--margin auto`` asks)."""
    takes_hint: bool = False
    """True: the search takes ``hint=``, a free path between its ends to start from
    (``PlanningProblem.hint``)."""


def informed_rrt_star(world: World, start, goal, options: PlannerOptions, rng: np.random.Generator,
                      progress: Progress | None = None, *, hint: np.ndarray | None = None
                      ) -> SearchRecord:
    """RRT* seeded by RRT-Connect's first solution (or by ``hint``, a free path between the
    ends, where that is shorter), refined in the informed spheroid (the default: it converges
    fastest on every bundled map)."""
    return rrt_star(world, start, goal, options, rng, progress, informed=True, hint=hint)


PLANNERS: dict[str, Planner] = {
    "informed": Planner(informed_rrt_star, refines=True, takes_hint=True),
    "rrtstar": Planner(rrt_star, refines=True),
    "rrtconnect": Planner(rrt_connect, refines=False),
}


def planner_for(planner: str | SearchFunction) -> Planner:
    """The planner a name stands for; a callable is a planner that refines unless it says
    otherwise (a ``refines = False`` attribute)."""
    if callable(planner):
        return Planner(planner, refines=getattr(planner, "refines", True),
                       takes_hint=getattr(planner, "takes_hint", False))
    try:
        return PLANNERS[planner]
    except KeyError:
        raise OptionsError(f"unknown planner {planner!r} (expected {', '.join(PLANNERS)})") from None


def search_function(planner: str | SearchFunction) -> SearchFunction:
    """The search a name (or a callable, returned as is) stands for."""
    return planner_for(planner).search


def first_solution_planner() -> str:
    """The registered planner that stops at its first solution (``--margin auto``'s probes)."""
    return next(name for name, p in PLANNERS.items() if not p.refines)


def planner_name(planner: str | SearchFunction) -> str:
    """What reports call a planner: its registry name, or a callable's own name."""
    return planner if isinstance(planner, str) else getattr(planner, "__name__", repr(planner))
