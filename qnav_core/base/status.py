"""How a mission, a plan or a bench row ends, and the exit code each stands for: stated once,
at the bottom, so that the planner, the mission, the bench and the command line share it."""

from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    """Every status a mission can end with, in the order they are decided, then the two only a
    bench row can have (its mission never reported a status of its own)."""

    INVALID_INPUT = "invalid_input"
    NO_PATH = "no_path"
    INFEASIBLE = "infeasible"
    """No trajectory within the limits and free space."""
    COLLISION = "collision"
    TIMEOUT = "timeout"
    """Never settled at the goal."""
    SUCCESS = "success"
    CRASHED = "crashed"
    """Bench only: the mission's worker process died before it reported (rerun by a resume)."""
    ERROR = "error"
    """Bench only: the mission raised (a bug in qnav); caught so that the other missions go on."""

    @property
    def exit_code(self) -> int:
        """What ``qnav fly`` exits with: 0 success, 2 bad input, 3 no path or infeasible,
        4 collision or timeout; a bench row's own statuses count as a failed mission (1)."""
        return _EXIT_CODES[self]


MISSION_STATUSES = tuple(s for s in Status if s not in (Status.CRASHED, Status.ERROR))
"""The statuses a mission (and so report.json) can have."""

EXIT_FAILED = 1
"""``qnav bench`` (and batch scripts): at least one mission did not succeed."""

_EXIT_CODES = {Status.SUCCESS: 0, Status.INVALID_INPUT: 2, Status.NO_PATH: 3,
               Status.INFEASIBLE: 3, Status.COLLISION: 4, Status.TIMEOUT: 4,
               Status.CRASHED: EXIT_FAILED, Status.ERROR: EXIT_FAILED}


def signal_exit_code(signum: int) -> int:
    """What a command stopped by a signal exits with, as a shell reports it: 130 for Ctrl-C
    (SIGINT), 143 for SIGTERM."""
    return 128 + int(signum)
