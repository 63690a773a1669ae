"""qnav's own errors: one base, one subclass per stage, each a one-line message for the user.

The mission and the command line catch ``QnavError`` and nothing wider, so that a programming
error inside qnav surfaces as what it is (a traceback) instead of passing for bad input. None of
these subclasses ``ValueError`` for the same reason.
"""

from __future__ import annotations


class QnavError(Exception):
    """A problem the user can fix or must be told about, as one line naming its cause."""


class OptionsError(QnavError):
    """A setting outside its range or of the wrong kind (named, with the range)."""


class MapError(QnavError):
    """A map file that cannot be read; ``str(err)`` is ``FILE:LINE: problem``."""

    def __init__(self, source: str, line: int | None, problem: str):
        self.source = source
        self.line = line
        self.problem = problem
        where = f"{source}:{line}" if line is not None else source
        super().__init__(f"{where}: {problem}")


class TeamError(MapError):
    """A team file (TEAM.csv) that cannot be flown as written: ``FILE:LINE: problem``, as a
    map's, so that the command line refuses both the same way (exit 2)."""


class WorldError(QnavError):
    """A world that cannot be built from a map, e.g. a margin that leaves no free space."""


class PlanningError(QnavError):
    """A start or goal that no planner can use (outside, in an obstacle, or too close to one)."""


class TeamPlanningError(QnavError):
    """No joint plan keeps the named drones apart within the budget (exit 3, as no path)."""

    def __init__(self, drones: tuple[str, ...], problem: str):
        self.drones = tuple(drones)
        super().__init__(problem)


class TrajectoryError(QnavError):
    """No trajectory within the limits and free space could be made."""


class SimulationError(QnavError):
    """A flight that cannot be simulated as asked (e.g. longer than the step cap)."""


class ExportError(QnavError):
    """A mission that cannot be exported as asked, or mission files that are not qnav's."""
