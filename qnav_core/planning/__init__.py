"""Path planning: RRT* with the connect strategy (plain or informed), RRT-Connect, shortcutting."""

from .problem import PlanningError, PlanResult, plan, plan_auto_margin, plan_with_margins
from .registry import PLANNERS, planner_name, search_function
from .search import PlannerOptions, path_length

__all__ = [
    "PLANNERS",
    "PlanResult",
    "PlannerOptions",
    "PlanningError",
    "path_length",
    "plan",
    "plan_auto_margin",
    "plan_with_margins",
    "planner_name",
    "search_function",
]
