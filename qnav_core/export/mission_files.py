"""A flown mission as the exports need it: the trajectory, the waypoints and the world, from the
files ``qnav fly`` wrote (``report.json``, ``mission.npz``) or from a ``Mission`` just flown."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..maps import Map
from ..mission import Mission
from ..report import ARRAYS, REPORT, read_arrays
from ..trajectory import Trajectory
from ..trajectory.yaw import YawProfile
from ..vehicles import DEFAULT_VEHICLE, Vehicle, load_vehicle
from ..world import World


class ExportError(Exception):
    """A mission that cannot be exported as asked: one line for the user."""


@dataclass(frozen=True)
class MissionFiles:
    report: dict
    trajectory: Trajectory
    map: Map
    margin: float
    """The judged margin (m): what every exported straight move must keep from the blocks."""
    source: str

    @property
    def world(self) -> World:
        return World(self.map, self.margin)

    @property
    def vehicle(self) -> Vehicle:
        """The drone the mission was flown with."""
        drone = self.report.get("drone", self.report.get("parameters", {}).get("drone"))
        return load_vehicle(drone or DEFAULT_VEHICLE)

    @property
    def body(self) -> World:
        """The world grown by the drone's own half-size only (take-off, landing, re-fits)."""
        return World(self.map, self.vehicle.half_size)

    @classmethod
    def from_mission(cls, mission: Mission, source: str = "<mission>") -> MissionFiles:
        if mission.status != "success" or mission.trajectory is None:
            raise ExportError(f"{source}: the mission ended in {mission.status}"
                              f" ({mission.report.get('message', '')}); only a successful"
                              " mission is exported")
        return cls(mission.report, mission.trajectory, mission.map,
                   float(mission.report["margin_m"]), source)


REQUIRED = ("boundary", "blocks", "knots", "coeffs", "waypoints")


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
        report = json.loads(report_path.read_text())
    except (OSError, ValueError) as err:
        raise ExportError(f"{report_path}: not readable JSON ({err})") from None
    if report.get("status") != "success":
        raise ExportError(f"{folder}: the mission ended in {report.get('status')}"
                          f" ({report.get('message', '')}); only a successful mission is exported")
    try:
        arrays = read_arrays(arrays_path, REQUIRED)
    except ValueError as err:
        raise ExportError(str(err)) from None
    knots, waypoints = arrays["knots"], arrays["waypoints"]
    if "yaw_knots" in arrays:
        yaw = YawProfile(knots, arrays["yaw_knots"])
    elif report.get("parameters", {}).get("yaw") == "follow":
        yaw = YawProfile.follow(knots, waypoints)
    else:
        yaw = YawProfile.constant(knots)
    trajectory = Trajectory(knots, arrays["coeffs"], waypoints, yaw)
    map_ = Map(arrays["boundary"], arrays["blocks"].reshape(-1, 6),
               arrays.get("colors", np.full((len(arrays["blocks"]), 3), 128.0)).reshape(-1, 3),
               start=arrays.get("start"), goal=arrays.get("goal"), source=str(folder))
    return MissionFiles(report, trajectory, map_, float(report["margin_m"]), str(folder))
