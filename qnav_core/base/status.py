"""How a mission, a plan or a bench row ends, and the exit code each stands for: stated once,
at the bottom, so that the planner, the mission, the bench and the command line share it."""

from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    """Every status a mission can end with, in the order they are decided."""

    INVALID_INPUT = "invalid_input"
    NO_PATH = "no_path"
    INFEASIBLE = "infeasible"
    """No trajectory within the limits and free space."""
    COLLISION = "collision"
    TIMEOUT = "timeout"
    """Never settled at the goal."""
    SUCCESS = "success"

    @property
    def exit_code(self) -> int:
        """What ``qnav fly`` exits with: 0 success, 2 bad input, 3 no path or infeasible,
        4 collision or timeout."""
        return _EXIT_CODES[self]


_EXIT_CODES = {Status.SUCCESS: 0, Status.INVALID_INPUT: 2, Status.NO_PATH: 3,
               Status.INFEASIBLE: 3, Status.COLLISION: 4, Status.TIMEOUT: 4}
