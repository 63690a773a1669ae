"""The tree searches by name: adding a planner is one function (this module's signature) and one
line in ``PLANNERS``. As scipy's ``minimize`` takes a callable ``method``, ``PlannerOptions``
takes a search function in place of a name."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..base.errors import OptionsError
from ..world.space import World
from .rrt_connect import rrt_connect
from .rrt_star import rrt_star
from .search import PlannerOptions, Progress, SearchRecord

SearchFunction = Callable[[World, np.ndarray, np.ndarray, PlannerOptions, np.random.Generator,
                           "Progress | None"], SearchRecord]
"""search(world, start, goal, options, rng, progress) -> SearchRecord, between two free points."""


def informed_rrt_star(world: World, start, goal, options: PlannerOptions, rng: np.random.Generator,
                      progress: Progress | None = None) -> SearchRecord:
    """RRT* seeded by RRT-Connect's first solution, refined in the informed spheroid (the
    default: it converges fastest on every bundled map)."""
    return rrt_star(world, start, goal, options, rng, progress, informed=True)


PLANNERS: dict[str, SearchFunction] = {
    "informed": informed_rrt_star,
    "rrtstar": rrt_star,
    "rrtconnect": rrt_connect,
}


def search_function(planner: str | SearchFunction) -> SearchFunction:
    """The search a name (or a callable, returned as is) stands for."""
    if callable(planner):
        return planner
    try:
        return PLANNERS[planner]
    except KeyError:
        raise OptionsError(f"unknown planner {planner!r} (expected {', '.join(PLANNERS)})") from None


def planner_name(planner: str | SearchFunction) -> str:
    """What reports call a planner: its registry name, or a callable's own name."""
    return planner if isinstance(planner, str) else getattr(planner, "__name__", repr(planner))
