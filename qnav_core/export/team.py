"""A team's export: ``qnav export DIR --crazyswarm OUTDIR`` (one Crazyswarm ``uav_trajectory``
CSV per drone and the swarm's ``crazyflies.yaml``) and ``--tello OUTDIR`` (one SDK script per
drone), from a team folder of ``qnav fly --team``.

Each drone's file is its single-mission export, unchanged: its folder ``DIR/NAME/`` read and
checked against its own flight by ``load_mission_files``, its file built by the single format's
``Exporter`` (``registry.EXPORTERS``) and written by that exporter's own writer. The team adds
what no single mission can check: the team's verdict (only a successful team is exported), each
drone's type (a Crazyswarm export is for Crazyflies, a Tello one for Tellos), each drone's start
delay in its trajectory, and the exported trajectories' separation from each other.

The start delay is a leading hover piece of the trajectory: the CSV is the trajectory the drone
flew in the team's simulation (``team.run.delayed``), so one broadcast ``startTrajectory`` (one
radio packet: every Crazyflie's clock starts together) starts the whole team as it was planned
and judged; per-drone start times sent one by one would start each drone a radio round trip
late, by an amount nobody checked. It costs a delayed drone one of the firmware's 31 pieces.
A Tello script cannot hold a piece: its delay is a ``delay S`` line after ``takeoff``.

Every file goes through one ``OutputFolder`` per OUTDIR (one lock, one manifest), opened before
any drone is read, written only once every file is built and checked: a failing drone leaves
nothing behind.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..base.outputs import OutputFolder
from ..base.status import Status
from ..flight.simulate import DEFAULT_SIM_RATE_HZ
from ..team.folder import TeamFolder
from ..team.separation import Separation, closest_pair
from ..world.endpoints import surface_below
from .exporter import Export, ExportRequest
from .mission_files import ExportError, MissionFiles, load_mission_files
from .registry import EXPORTERS
from .run import build_all
from .swarm import SwarmRobot, check_robot_name, crazyflies_yaml

SWARM_FILE = "crazyflies.yaml"
DELAY_TOLERANCE_S = 1e-9


@dataclass(frozen=True)
class TeamDrone:
    """One drone of the team to export: its name, its mission read back and its start delay."""

    name: str
    number: int
    """Its place in the team file, from 1."""
    files: MissionFiles
    delay_s: float


class TeamFormat:
    """A team export: ``flag OUTDIR``, one file per drone by the single format ``exporter`` (for
    drones of type ``vehicle``), named ``NAME`` + ``suffix``, and the swarm's own files."""

    name: str
    flag: str
    exporter: str
    vehicle: str
    vehicle_name: str
    suffix: str
    swarm_names: tuple[str, ...] = ()
    """The swarm's own files (``swarm_files``' names)."""

    def check_options(self, options: Any) -> None:
        """ExportError for an option the team's export cannot honour."""

    def swarm_files(self, drones: list[TeamDrone], team: TeamFolder,
                    options: Any) -> dict[str, str]:
        """The swarm's own files beside the drones' (name: text)."""
        return {}

    def messages(self, drones: list[TeamDrone], out: Path) -> list[str]:
        """Lines said once the files are written."""
        return []

    def file_name(self, name: str) -> str:
        return name + self.suffix


class CrazyswarmTeam(TeamFormat):
    """``--crazyswarm OUTDIR``: NAME.csv per Crazyflie and ``crazyflies.yaml``."""

    name = "crazyswarm"
    flag = "--crazyswarm"
    exporter = "crazyflie"
    vehicle = "crazyflie"
    vehicle_name = "a Crazyflie"
    suffix = ".csv"
    swarm_names = (SWARM_FILE,)

    def check_options(self, options: Any) -> None:
        if options.refit:
            raise ExportError("--refit is not offered for a team: a re-fit changes a drone's"
                              " timing, and the team's separation was judged on the timing flown;"
                              " export one drone's folder DIR/NAME with --crazyflie to re-fit it")

    def swarm_files(self, drones: list[TeamDrone], team: TeamFolder,
                    options: Any) -> dict[str, str]:
        origin = np.asarray(options.frame_origin, dtype=float)
        robots = []
        for drone in drones:
            check_robot_name(drone.name, str(team.path))
            start = drone.files.trajectory.waypoints[0]
            standing = np.array([*start[:2], surface_below(drone.files.map, start)])
            robots.append(SwarmRobot(drone.name, drone.number, standing - origin, start - origin,
                                     drone.delay_s))
        csvs = [self.file_name(d.name) for d in drones]
        return {SWARM_FILE: crazyflies_yaml(robots, str(team.path), csvs)}

    def messages(self, drones: list[TeamDrone], out: Path) -> list[str]:
        return [f"qnav export: {out / SWARM_FILE}: {len(drones)} Crazyflies, each to take off"
                " straight up to its start, then one startTrajectory for all (start delays are"
                " the CSVs' first pieces); edit every uri before flying"]


class TelloTeam(TeamFormat):
    """``--tello OUTDIR``: NAME.txt per Tello."""

    name = "tello"
    flag = "--tello"
    exporter = "tello"
    vehicle = "tello"
    vehicle_name = "a Tello"
    suffix = ".txt"

    def messages(self, drones: list[TeamDrone], out: Path) -> list[str]:
        return [f"qnav export: warning: {out}: the {len(drones)} Tello scripts are straight moves"
                " that stop at every corner, sent one command at a time with no shared clock:"
                " they are not timed like the trajectories the team's separation was judged on"]


TEAM_FORMATS: dict[str, TeamFormat] = {f.name: f for f in (CrazyswarmTeam(), TelloTeam())}
"""Every team export, by name; each names its single-mission format (``EXPORTERS``)."""


@dataclass(frozen=True)
class TeamRequest:
    """One team output asked for: the format, the folder, and its single format's options."""

    format: TeamFormat
    out: Path
    options: Any


def export_team(source: str | Path, requests: Sequence[TeamRequest], *,
                force: bool = False) -> list[str]:
    """Export the team folder ``source`` as ``requests`` ask; the lines to say. ExportError (one
    line) and nothing written if the team did not succeed or any drone cannot be exported."""
    team = TeamFolder.open(source)
    if team.status != Status.SUCCESS:
        raise ExportError(f"{team.path}: the team ended in {team.status} ({team.message}); only"
                          " a successful team is exported")
    if not requests:
        raise ExportError("nothing to export: give " + " and/or ".join(
            f"{f.flag} OUTDIR" for f in TEAM_FORMATS.values()))
    for request in requests:
        request.format.check_options(request.options)
        _check_outside(request.out, team)
    folders = _open_folders(requests, team, force)
    try:
        drones = [TeamDrone(name, k + 1, load_mission_files(team.drone_folder(name)), delay)
                  for k, (name, delay) in enumerate(zip(team.names, team.delays, strict=True))]
        for request in requests:
            _check_vehicles(request.format, drones)
        for drone in drones:
            _check_delay(drone, team)
        _check_separation(drones, team)
        built = [(request, _build(request, drones, team)) for request in requests]
        lines = [note for _, (exports, _) in built for export in exports for note in export.notes]
        for request, (exports, extra) in built:
            folder = folders[request.out.resolve()]
            exporter = EXPORTERS[request.format.exporter]
            for export in exports:
                exporter.write(folder.file(export.path.name), export.content)
                folder.wrote(export.path.name)
                lines.extend(export.messages)
            for name, text in extra.items():
                folder.write_text(name, text)
            lines.extend(request.format.messages(drones, request.out))
        for folder in folders.values():
            folder.finish()
    finally:
        for folder in folders.values():
            folder.close()
    return lines


def _check_outside(out: Path, team: TeamFolder) -> None:
    """An OUTDIR that is the team folder or a drone's would mix its manifest with theirs."""
    inside = [team.path] + [team.drone_folder(name) for name in team.names]
    if any(out.resolve() == folder.resolve() for folder in inside):
        raise ExportError(f"{out}: the team folder (or a drone's) itself: choose another folder,"
                          f" e.g. {team.path / 'export'}")


def _open_folders(requests: Sequence[TeamRequest], team: TeamFolder,
                  force: bool) -> dict[Path, OutputFolder]:
    """One checked and locked ``OutputFolder`` per OUTDIR, holding every name written there."""
    names: dict[Path, list[str]] = {}
    for request in requests:
        fmt = request.format
        key = request.out.resolve()
        names.setdefault(key, []).extend([*(fmt.file_name(n) for n in team.names),
                                          *fmt.swarm_names])
    inputs = [team.path / "report.json"] + [team.drone_folder(n) / f for n in team.names
                                            for f in ("report.json", "mission.npz")]
    folders: dict[Path, OutputFolder] = {}
    try:
        for request in requests:
            key = request.out.resolve()
            if key not in folders:
                folders[key] = OutputFolder(request.out, names[key], force=force, inputs=inputs)
                folders[key].open()
    except BaseException:
        for folder in folders.values():
            folder.close()
        raise
    return folders


def _check_delay(drone: TeamDrone, team: TeamFolder) -> None:
    """The drone's trajectory holds still at its start for its start delay (the hover piece the
    team's flight put there), so that what is exported keeps it."""
    _, held = drone.files.trajectory.leading_hold()
    if held < drone.delay_s - DELAY_TOLERANCE_S:
        raise ExportError(f"{team.path / 'report.json'}: {drone.name}'s start delay is"
                          f" {drone.delay_s:g} s, but its trajectory ({drone.files.source}) holds"
                          f" at its start for {held:g} s")


def _check_separation(drones: list[TeamDrone], team: TeamFolder) -> None:
    """The trajectories to export keep the team's ellipsoid from each other (normalised distance
    at least 1) at the simulation's rate, each holding at its goal once it ends: the folder's
    drones are one team's, as flown."""
    separation: Separation = team.separation
    end = max(d.files.trajectory.duration for d in drones)
    t = np.arange(int(np.ceil(end * DEFAULT_SIM_RATE_HZ)) + 1) / DEFAULT_SIM_RATE_HZ
    pos = np.stack([d.files.trajectory.evaluate(t).pos for d in drones], axis=1)
    pair = closest_pair(t, pos, separation)
    if pair is not None and pair.d < 1.0:
        a, b = drones[pair.first], drones[pair.second]
        raise ExportError(f"{team.path}: the trajectories of {a.name} and {b.name} come within"
                          f" the separation ellipsoid ({separation.rx:g}, {separation.rx:g},"
                          f" {separation.rz:g} m) at t = {pair.t:.3f} s (d = {pair.d:.3f}):"
                          " not the team that was flown")


def _build(request: TeamRequest, drones: list[TeamDrone],
           team: TeamFolder) -> tuple[list[Export], dict[str, str]]:
    """Every drone's file by its single format (each checked as a single export is), and the
    swarm's own files."""
    fmt = request.format
    exporter = EXPORTERS[fmt.exporter]
    exports = []
    for drone in drones:
        path = request.out / fmt.file_name(drone.name)
        try:
            exports.extend(export for _, export in build_all(
                drone.files, [ExportRequest(exporter, path, request.options)]))
        except ExportError as err:
            text = str(err)
            raise ExportError(text if text.startswith(drone.files.source)
                              else f"{drone.files.source}: {text}") from None
    return exports, fmt.swarm_files(drones, team, request.options)


def _check_vehicles(fmt: TeamFormat, drones: list[TeamDrone]) -> None:
    """Each drone is of the format's type: a Crazyswarm export is for Crazyflies, a Tello one
    for Tellos (the team's separation was judged for the bodies it flew)."""
    for drone in drones:
        key = drone.files.vehicle.key
        if key != fmt.vehicle:
            raise ExportError(f"{drone.files.source}: {drone.name} is a {key} (its report's"
                              f" drone), not {fmt.vehicle_name}: {fmt.flag} exports a team of"
                              f" {fmt.vehicle} drones only")
