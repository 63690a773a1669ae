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
from typing import Self

from qnav_core.mission.replan import Preview, Replanned, preview, replan, verdict_cache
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
    previous: Mission | None = None
    """The mission drawn before an edit of the scene's map: re-planned from (``replan``: kept,
    repaired or planned again) rather than from nothing."""

    @property
    def incremental(self) -> bool:
        """Whether the job re-plans from the mission before the edit (one drone, the scene's
        map)."""
        return self.previous is not None and self.team is None and isinstance(self.source, Map)

    def replan(self, progress: Progress | None = None) -> Replanned:
        """The edited map's mission from the one before the edit (``qnav_core.mission.replan``)."""
        replanned = replan(self.previous, self.source, self.options, start=self.start,
                           goal=self.goal, progress=progress, warm=False)
        if self.note:
            replanned.mission.notes.append(self.note)
        return replanned

    def preview(self, budget_s: float) -> Preview:
        """A quick look at the edited map's path while the user drags (``preview``)."""
        return preview(self.previous, self.source, self.options, budget_s=budget_s,
                       start=self.start, goal=self.goal)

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


class _Worker:
    """Work in a daemon thread (``_run``): started, polled and waited for by the main thread."""

    def __init__(self) -> None:
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> Self:
        """Start the work in the background; returns the run itself."""
        self._thread.start()
        return self

    @property
    def alive(self) -> bool:
        """Whether the worker is still at it (so nothing of the outcome is final yet)."""
        return self._thread.is_alive()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the worker (up to ``timeout`` s); whether it has ended (a run never
        started counts as ended: there is nothing to wait for)."""
        if self._thread.ident is not None:
            self._thread.join(timeout)
        return not self.alive

    def _run(self) -> None:
        raise NotImplementedError


class FlightRun(_Worker):
    """One flight of a job in a daemon thread. The worker writes, the main thread reads:
    ``fraction`` (over the whole run) and ``text`` at each progress report, then exactly one
    of ``mission``, ``stopped`` (``cancel`` was called and the mission ended at its next report)
    or ``error`` (one line for the UI, never a traceback)."""

    def __init__(self, job: FlightJob, signature: bytes | None = None) -> None:
        self.job = job
        self.signature = signature
        """The scene map's signature the job was read at (``replan``), if any."""
        self._bar = RunProgress()
        self.mission: Mission | TeamMission | None = None
        self.replanned: Replanned | None = None
        """What an incremental job's re-plan did (its kind, reason and time), else None."""
        self.stopped = False
        self.error: str | None = None
        self._cancel = threading.Event()
        super().__init__()

    def cancel(self) -> None:
        """Ask the mission to stop at its next progress report (a newer run, Esc)."""
        self._cancel.set()

    @property
    def cancelled(self) -> bool:
        """Whether ``cancel`` was called (the run may still have finished its mission)."""
        return self._cancel.is_set()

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
            if self.job.incremental:
                self.replanned = self.job.replan(progress=self._progress)
                self.mission = self.replanned.mission
            else:
                self.mission = self.job.fly(progress=self._progress)
        except _Stopped:
            self.stopped = True
        except Exception as err:  # noqa: BLE001 - reported in the UI, never a traceback
            self.error = f"{type(err).__name__}: {err}"


class PreviewRun(_Worker):
    """One preview of an edited map's path in a daemon thread (while a block is dragged): the
    worker writes ``preview`` or ``error`` and publishes the preview; the main thread's timer
    draws it if that has not (``shown``)."""

    def __init__(self, job: FlightJob, budget_s: float,
                 publish: Callable[[PreviewRun], None] | None = None) -> None:
        self.job, self.budget_s, self._publish = job, budget_s, publish
        self.preview: Preview | None = None
        self.error: str | None = None
        self.shown = False
        """Whether ``publish`` (called by the worker once the preview is made: it puts it in
        the viewport's overlay, plain data, without waiting for the main thread's timer) did."""
        super().__init__()

    def _run(self) -> None:
        try:
            self.preview = self.job.preview(self.budget_s)
        except Exception as err:  # noqa: BLE001 - a preview that fails shows nothing
            self.error = f"{type(err).__name__}: {err}"
            return
        if self._publish is not None:
            self._publish(self)


def warm_in_background(mission: Mission) -> None:
    """Make a drawn mission's caches for the next edit's re-plan (``verdict_cache``: 0.2 s on
    the city) in a daemon thread, after the drawing rather than before it."""
    if mission.flight is not None and mission.spaces is not None:
        threading.Thread(target=verdict_cache, args=(mission,), daemon=True).start()
