"""The team commands' fixed bounds, apart from the planner they bound, so that the command line's
parser and help can state them without importing a mission (as ``batch.limits`` does)."""

from __future__ import annotations

TEAM_BUDGET_S_PER_DRONE = 20.0
"""The joint plan's wall-time budget, seconds per drone (``--team-budget`` sets the whole):
several times a drone's plan, trajectory and delay search on the course maps (1-3 s), so that
re-plans and re-orderings fit, while a team that cannot be separated still ends."""
