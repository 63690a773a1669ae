"""A flown mission as the exports need it: the trajectory, the waypoints and the world, from the
folder ``qnav fly`` wrote (read by ``mission.folder``, the module that writes it) or from a
``Mission`` just flown; and what an export demands of it beyond that: success, and a report
whose margins, limits and drone can be relied on."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from ..base.errors import ExportError, QnavError
from ..mission.folder import MissionFolder
from ..mission.results import MissionReport
from ..mission.run import Mission
from ..trajectory import Trajectory
from ..trajectory.yaw import YAW_MODES
from ..vehicles import DEFAULT_VEHICLE, Vehicle, load_vehicle, vehicle_names
from ..world.endpoints import resting_on
from ..world.free_spaces import FreeSpaces, free_spaces
from ..world.maps import Map
from ..world.margins import Margins
from .check import check_against_mission


@dataclass(frozen=True)
class MissionFiles:
    """The mission to export. Its free spaces and drone are built once, on first use (a frozen
    dataclass without slots lets ``cached_property`` store them in ``__dict__``), or are the
    mission's own when it was just flown."""

    report: MissionReport
    trajectory: Trajectory
    map: Map
    margin: float
    """The judged margin (m): what every exported straight move must keep from the blocks."""
    source: str
    flown_in: FreeSpaces | None = None
    """The mission's own free spaces, when the mission was flown in this process."""

    @cached_property
    def vehicle(self) -> Vehicle:
        """The drone the mission was flown with."""
        drone = self.report.drone or self.report.parameters.get("drone")
        return load_vehicle(drone or DEFAULT_VEHICLE)

    @cached_property
    def spaces(self) -> FreeSpaces:
        """The mission's free spaces: its own, or made again from the margins its report
        records and what the flight's ends rest on."""
        if self.flown_in is not None:
            return self.flown_in
        judged = self.margin
        planning = self.report.planning_margin_m
        planning = judged if planning is None else float(planning)
        margins = Margins(judged=judged, planning=planning, body=self.vehicle.half_size,
                          allowance=planning - judged)
        recorded = self.report.curve_margin_m
        if recorded is not None and abs(recorded - margins.curve) > 1e-9:
            raise ExportError(f"{self.source}: curve_margin_m {recorded:g} is not halfway between"
                              f" margin_m {judged:g} and planning_margin_m {planning:g}")
        ends = self.trajectory.waypoints[[0, -1]]
        return free_spaces(self.map, margins).resting_on(
            tuple(resting_on(self.map, point) for point in ends))

    @classmethod
    def from_mission(cls, mission: Mission, source: str = "<mission>") -> MissionFiles:
        if not mission.report.ok or mission.trajectory is None:
            raise ExportError(f"{source}: the mission ended in {mission.status}"
                              f" ({mission.report.message}); only a successful mission is exported")
        return cls(mission.report, mission.trajectory, mission.map, float(mission.report.margin_m),
                   source, mission.spaces)


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_report(report: MissionReport, path: Path) -> MissionReport:
    """What an export relies on in a successful mission's report, beyond what
    ``MissionReport.from_dict`` checks: ExportError ``FILE: key: problem``."""
    if not _finite(report.margin_m) or report.margin_m < 0:
        raise ExportError(f"{path}: margin_m: {report.margin_m!r}, expected a finite number >= 0")
    for key in ("planning_margin_m", "curve_margin_m"):
        value = getattr(report, key)
        if value is not None and not (_finite(value) and value >= report.margin_m):
            raise ExportError(f"{path}: {key}: {value!r}, expected a finite number >="
                              f" margin_m ({report.margin_m:g})")
    params = report.parameters
    for key in ("v_max", "a_max"):
        if params.get(key) is not None and not (_finite(params[key]) and params[key] > 0):
            raise ExportError(f"{path}: parameters.{key}: {params[key]!r}, expected a number > 0")
    if params.get("yaw") is not None and params["yaw"] not in YAW_MODES:
        raise ExportError(f"{path}: parameters.yaw: {params['yaw']!r}, expected one of"
                          f" {', '.join(YAW_MODES)}")
    for key, drone in (("drone", report.drone), ("parameters.drone", params.get("drone"))):
        if drone is not None and drone not in vehicle_names():
            raise ExportError(f"{path}: {key}: unknown drone {drone!r} (known:"
                              f" {', '.join(vehicle_names())})")
    return report


def load_mission_files(folder: str | Path) -> MissionFiles:
    """Read a mission folder of ``qnav fly`` for export; ExportError names what is wrong (the
    folder reader's own line, or why this mission cannot be exported)."""
    try:
        found = MissionFolder.open(folder)
        report = found.read_report()
    except QnavError as err:  # not a folder, a file missing, report.json unreadable
        raise ExportError(str(err)) from None
    if not report.ok:
        raise ExportError(f"{found.path}: the mission ended in {report.status}"
                          f" ({report.message}); only a successful mission is exported")
    check_report(report, found.report_path)
    try:
        arrays = found.read_arrays()
        trajectory, map_ = found.flight_of(arrays, report)
    except QnavError as err:  # mission.npz broken, or without a trajectory
        raise ExportError(str(err)) from None
    files = MissionFiles(report, trajectory, map_, float(report.margin_m), str(found.path))
    try:  # before anything goes to a drone: the trajectory is the one this mission flew
        check_against_mission(trajectory, arrays, files.spaces, report, str(found.arrays_path))
    except ExportError:
        raise
    except QnavError as err:  # the free spaces of a map that the margins leave none of
        raise ExportError(f"{found.arrays_path}: {err}") from None
    return files
