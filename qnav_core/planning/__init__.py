"""Path planning: RRT* with the connect strategy (plain or informed), RRT-Connect, shortcutting.
One problem (``PlanningProblem``), one solver (``solve``), one result (``PlanResult``)."""

from .common import path_length
from .options import PlannerOptions
from .problem import PlanningError, PlanningProblem, PlanResult
from .registry import PLANNERS, Planner, planner_for, planner_name, search_function
from .solve import solve

__all__ = [
    "PLANNERS",
    "PlanResult",
    "Planner",
    "PlannerOptions",
    "PlanningError",
    "PlanningProblem",
    "path_length",
    "planner_for",
    "planner_name",
    "search_function",
    "solve",
]
