"""A flown mission as the exports need it: the trajectory, the waypoints and the world, from the
files ``qnav fly`` wrote (``report.json``, ``mission.npz``) or from a ``Mission`` just flown."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from ..base.errors import ExportError, QnavError
from ..mission.arrays import MissionArrays, MissionArraysError
from ..mission.report import ARRAYS, REPORT
from ..mission.results import MissionReport
from ..mission.run import Mission
from ..trajectory import Trajectory
from ..trajectory.yaw import YAW_MODES, YawProfile
from ..vehicles import DEFAULT_VEHICLE, Vehicle, load_vehicle, vehicle_names
from ..world.maps import Map
from ..world.space import World


@dataclass(frozen=True)
class MissionFiles:
    """The mission to export. Its worlds and drone are built once, on first use (a frozen
    dataclass without slots lets ``cached_property`` store them in ``__dict__``)."""

    report: MissionReport
    trajectory: Trajectory
    map: Map
    margin: float
    """The judged margin (m): what every exported straight move must keep from the blocks."""
    source: str

    @cached_property
    def world(self) -> World:
        """The map inflated by the judged margin."""
        return World(self.map, self.margin)

    @cached_property
    def vehicle(self) -> Vehicle:
        """The drone the mission was flown with."""
        drone = self.report.drone or self.report.parameters.get("drone")
        return load_vehicle(drone or DEFAULT_VEHICLE)

    @cached_property
    def body(self) -> World:
        """The world grown by the drone's own half-size only (take-off, landing, re-fits)."""
        return World(self.map, self.vehicle.half_size)

    @classmethod
    def from_mission(cls, mission: Mission, source: str = "<mission>") -> MissionFiles:
        if not mission.report.ok or mission.trajectory is None:
            raise ExportError(f"{source}: the mission ended in {mission.status}"
                              f" ({mission.report.message}); only a successful mission is exported")
        return cls(mission.report, mission.trajectory, mission.map, float(mission.report.margin_m),
                   source)


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_report(report: MissionReport, path: Path) -> MissionReport:
    """What an export relies on in a successful mission's report, beyond what
    ``MissionReport.from_dict`` checks: ExportError ``FILE: key: problem``."""
    if not _finite(report.margin_m) or report.margin_m < 0:
        raise ExportError(f"{path}: margin_m: {report.margin_m!r}, expected a finite number >= 0")
    if report.planning_margin_m is not None and not _finite(report.planning_margin_m):
        raise ExportError(f"{path}: planning_margin_m: {report.planning_margin_m!r}, expected a"
                          " finite number")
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
    """Read a mission folder of ``qnav fly``; ExportError names what is wrong."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ExportError(f"{folder}: not a folder (expected the --out folder of qnav fly)")
    report_path, arrays_path = folder / REPORT, folder / ARRAYS
    for path in (report_path, arrays_path):
        if not path.is_file():
            raise ExportError(f"{path}: missing (is {folder} a folder that qnav fly wrote?)")
    try:
        report = MissionReport.read(report_path)
    except QnavError as err:  # ReportError: not JSON, not an object, a field of the wrong kind
        raise ExportError(str(err)) from None
    if not report.ok:
        raise ExportError(f"{folder}: the mission ended in {report.status}"
                          f" ({report.message}); only a successful mission is exported")
    check_report(report, report_path)
    try:
        arrays = MissionArrays.load(arrays_path)
    except MissionArraysError as err:
        raise ExportError(str(err)) from None
    if not arrays.has_trajectory:
        raise ExportError(f"{arrays_path}: no trajectory (knots, coeffs), though {report_path.name}"
                          " says success")
    knots, waypoints = arrays.knots, arrays.waypoints
    if arrays.yaw_knots is not None:
        yaw = YawProfile(knots, arrays.yaw_knots)
    elif report.parameters.get("yaw") == "follow":
        yaw = YawProfile.follow(knots, waypoints)
    else:
        yaw = YawProfile.constant(knots)
    trajectory = Trajectory(knots, arrays.coeffs, waypoints, yaw)
    map_ = Map(arrays.boundary, arrays.blocks, arrays.colors, start=arrays.start, goal=arrays.goal,
               source=str(folder))
    return MissionFiles(report, trajectory, map_, float(report.margin_m), str(folder))
