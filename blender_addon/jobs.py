"""A mission as the add-on hands it between threads: a ``FlightJob`` (everything read from
Blender, on the main thread) and a ``FlightRun`` (one flight of it in a worker thread, with its
progress, result, error and cancel), shared by Plan & Fly and Re-plan on change.

No bpy here: a worker thread may touch none of Blender's data, so what it flies must already
be plain values, and the main thread reads what the run left (the drawing is ``work``'s).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

from qnav_core.mission.run import Mission, MissionOptions, run_mission
from qnav_core.team.roster import Roster
from qnav_core.team.run import TeamMission, run_team
from qnav_core.world.maps import Map

from .progress import RunProgress

Point = tuple[float, float, float]
Progress = Callable[[float, str], None]


@dataclass(frozen=True)
class FlightJob:
    """What a mission needs, read from the scene before anything flies. ``source`` is the map
    file's path, or the scene's map as edited; ``start`` and ``goal`` None mean the map's own
    lines; ``note`` (if any) is added to the report's notes. With a ``team`` (a team file's
    path, or the roster of the scene's marker pairs) every drone of it flies instead
    (``run_team``; ``start`` and ``goal`` unused)."""

    source: str | Map
    options: MissionOptions
    start: Point | None = None
    goal: Point | None = None
    note: str = ""
    team: str | Roster | None = None

    def fly(self, progress: Progress | None = None) -> Mission | TeamMission:
        """The mission itself: no Blender data touched, so it may run in a worker thread."""
        if self.team is not None:
            outcome = run_team(self.source, self.team, self.options, progress=progress)
            if self.note:
                outcome.report.notes.append(self.note)
            return outcome
        mission = run_mission(self.source, self.options, start=self.start, goal=self.goal,
                              progress=progress)
        if self.note:
            mission.notes.append(self.note)
        return mission


class _Stopped(Exception):
    """Raised from the progress callback once the run is cancelled: ends the mission there."""


class FlightRun:
    """One flight of a job in a daemon thread. The worker writes, the main thread reads:
    ``fraction`` (over the whole run) and ``text`` at each progress report, then exactly one
    of ``mission``, ``stopped`` (``cancel`` was called and the mission ended at its next report)
    or ``error`` (one line for the UI, never a traceback)."""

    def __init__(self, job: FlightJob) -> None:
        self.job = job
        self._bar = RunProgress()
        self.mission: Mission | TeamMission | None = None
        self.stopped = False
        self.error: str | None = None
        self._cancel = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> FlightRun:
        """Start flying in the background; returns the run itself."""
        self._thread.start()
        return self

    def cancel(self) -> None:
        """Ask the mission to stop at its next progress report (a newer run, Esc)."""
        self._cancel.set()

    @property
    def cancelled(self) -> bool:
        """Whether ``cancel`` was called (the run may still have finished its mission)."""
        return self._cancel.is_set()

    @property
    def alive(self) -> bool:
        """Whether the worker is still flying (so nothing of the outcome is final yet)."""
        return self._thread.is_alive()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the worker (up to ``timeout`` s); whether it has ended (a run never
        started counts as ended: there is nothing to wait for)."""
        if self._thread.ident is not None:
            self._thread.join(timeout)
        return not self.alive

    @property
    def fraction(self) -> float:
        """The whole run's share done (0-1, never decreasing over the stages)."""
        return self._bar.fraction

    @property
    def text(self) -> str:
        """The stage and its progress (``flight: 3.2 of 15.1 s``)."""
        return self._bar.text

    def _progress(self, fraction: float, text: str) -> None:
        if self.cancelled:
            raise _Stopped
        self._bar.update(fraction, text)

    def _run(self) -> None:
        try:
            self.mission = self.job.fly(progress=self._progress)
        except _Stopped:
            self.stopped = True
        except Exception as err:  # noqa: BLE001 - reported in the UI, never a traceback
            self.error = f"{type(err).__name__}: {err}"
