"""A team's folder: ``DIR/report.json`` (the team's report) and one ordinary mission folder per
drone, ``DIR/NAME/`` (its ``report.json`` and ``mission.npz``, as ``qnav fly`` writes them), all
under one ``OutputFolder``: one lock and one manifest for the whole team folder. Written
(``write_team_outputs``) and read back (``TeamFolder``) here."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from ..base.errors import QnavError, TeamError
from ..base.outputs import OutputFolder
from ..base.status import MISSION_STATUSES, Status
from ..mission.arrays import MissionArrays
from ..mission.folder import ARRAYS, REPORT, write_outputs
from ..mission.results import read_report_json
from .roster import NAME_PATTERN
from .run import TeamMission
from .separation import Separation

DRONE_FILES = (REPORT, ARRAYS)
"""What each drone's folder holds (the plots are the team's, in the team folder)."""


def team_outputs(names: Iterable[str]) -> list[str]:
    """Every file a team run may write: its report, its plots and each drone's files,
    ``NAME/FILE``."""
    from .plots import TEAM_PLOTS

    return [REPORT, *TEAM_PLOTS] + [f"{name}/{file}" for name in names for file in DRONE_FILES]


class _DroneFolder:
    """One drone's part of the team folder, as ``write_outputs`` writes into a mission folder:
    its names prefixed with ``NAME/``, into the team's ``OutputFolder``."""

    def __init__(self, team: OutputFolder, name: str):
        self.team, self.prefix = team, f"{name}/"

    def write(self, name: str, write: Callable[[BinaryIO], None]) -> Path:
        return self.team.write(self.prefix + name, write)

    def write_text(self, name: str, text: str) -> Path:
        return self.team.write_text(self.prefix + name, text)


def write_team_outputs(outcome: TeamMission, folder: OutputFolder,
                       plots: bool = True) -> list[str]:
    """Each drone's folder, the team's plots (where it flew, ``plots``), then the team's report
    last (the caller ``finish``es the folder); the notes saying what was written."""
    from .plots import write_team_plots

    for name, mission in outcome.missions.items():
        write_outputs(mission, _DroneFolder(folder, name), plots=False)
    notes = []
    if plots and outcome.missions:
        notes.append(write_team_plots(outcome, folder))
    folder.write_text(REPORT, json.dumps(outcome.report.to_dict(), indent=1) + "\n")
    return notes


class TeamFolderError(QnavError):
    """A folder that is not a team folder of ``qnav fly --team``, or whose report is broken: one
    line naming the file and the key."""


@dataclass(frozen=True)
class TeamFolder:
    """A team folder read back: its report's status and, for a successful team, what a reader
    relies on (the drones' names, which name their folders, their start delays and the
    separation), each checked before use: a tampered name must not lead a reader (an export)
    out of the folder. The drones' own folders are read by their own readers
    (``mission.folder``, ``export.load_mission_files``)."""

    path: Path
    status: Status
    message: str
    names: tuple[str, ...] = ()
    """In the team file's order."""
    delays: tuple[float, ...] = ()
    """Each drone's start delay (s), in the same order."""
    separation: Separation | None = None

    @staticmethod
    def holds_team(folder: str | Path) -> bool:
        """Whether ``folder`` looks like a team folder: a report.json of a team (its ``drones``
        and ``team``) and no mission.npz beside it. Never raises (a broken report is for the
        reader that opens it to name)."""
        folder = Path(folder)
        if not (folder / REPORT).is_file() or os.path.lexists(folder / ARRAYS):
            return False
        try:
            data = read_report_json(folder / REPORT)
        except QnavError:
            return False
        return isinstance(data, dict) and "drones" in data and "team" in data

    @classmethod
    def open(cls, folder: str | Path) -> TeamFolder:
        """The folder and its report; TeamFolderError (``FILE: key: problem``) if it is not one
        ``qnav fly --team`` wrote, and for a successful team if a drone's folder is missing."""
        folder = Path(folder)
        if not folder.is_dir():
            what = "not a folder" if os.path.lexists(folder) else "no such folder"
            raise TeamFolderError(f"{folder}: {what} (expected the --out folder of qnav fly"
                                  " --team)")
        path = folder / REPORT
        data = read_report_json(path)
        if not isinstance(data, dict):
            raise TeamFolderError(f"{path}: not a JSON object")
        status = data.get("status")
        if status not in MISSION_STATUSES:
            raise TeamFolderError(f"{path}: status {status!r} is not one of"
                                  f" {', '.join(s.value for s in MISSION_STATUSES)}")
        message = data.get("message")
        found = cls(folder, Status(status), message if isinstance(message, str) else "")
        if found.status != Status.SUCCESS:
            return found
        names, delays = _drones(data.get("drones"), path)
        for name in names:
            if not (folder / name).is_dir() or (folder / name).is_symlink():
                raise TeamFolderError(f"{folder / name}: missing, or not a folder (the drone"
                                      f" {name} of {path})")
        return cls(folder, found.status, found.message, names, delays,
                   _separation(data.get("separation"), path))

    def drone_folder(self, name: str) -> Path:
        return self.path / name


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _drones(rows: Any, path: Path) -> tuple[tuple[str, ...], tuple[float, ...]]:
    """The drones' names (plain folder names, each once) and start delays (finite, >= 0)."""
    if not isinstance(rows, list) or not rows:
        raise TeamFolderError(f"{path}: drones: expected a list of the drones, one or more")
    names, delays = [], []
    for k, row in enumerate(rows):
        name = _drone_name(row, k, path, names)
        delay = row.get("start_delay_s")
        if not _number(delay) or delay < 0:
            raise TeamFolderError(f"{path}: drones[{k}].start_delay_s: {delay!r}, expected a"
                                  " finite number >= 0")
        names.append(name)
        delays.append(float(delay))
    return tuple(names), tuple(delays)


def _drone_name(row: Any, k: int, path: Path, before: list[str]) -> str:
    """Row ``k``'s drone name: a plain folder name (``roster.NAME_PATTERN``), not among the
    names ``before`` it; TeamFolderError naming the file and the key. Every reader of a team
    folder checks its names here before it opens ``DIR/NAME/``: a tampered report never leads
    out of the folder."""
    name = row.get("name") if isinstance(row, dict) else None
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise TeamFolderError(f"{path}: drones[{k}].name: {name!r} is not a drone's name"
                              " (a plain folder name)")
    if name in before:
        raise TeamFolderError(f"{path}: drones[{k}].name: {name!r} appears twice")
    return name


def _separation(value: Any, path: Path) -> Separation:
    """The ellipsoid the team was judged with (``Separation.to_dict``'s keys)."""
    radii = [value.get(key) if isinstance(value, dict) else None
             for key in ("rx_m", "ry_m", "rz_m")]
    if not all(_number(r) and r > 0 for r in radii) or radii[0] != radii[1]:
        raise TeamFolderError(f"{path}: separation: {value!r}, expected rx_m = ry_m and rz_m,"
                              " finite and > 0")
    return Separation(float(radii[0]), float(radii[2]))


@dataclass(frozen=True)
class TeamFiles:
    """A team folder as a reader takes it: the team's report and each drone's arrays (its
    ``mission.npz`` as ``MissionArrays.to_dict``), in the team file's order."""

    path: Path
    report: dict
    drones: tuple[tuple[str, dict], ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.drones)


def read_team_folder(path: str | Path) -> TeamFiles:
    """Read ``DIR/report.json`` (a team's: it lists its ``drones``) and every drone's
    ``DIR/NAME/mission.npz``; one line naming the file on anything else (TeamError, the
    report's own ReportError, a drone's name that ``_drone_name`` refuses, or the npz's
    MissionArraysError)."""
    path = Path(path)
    source = path / REPORT
    if not path.is_dir():
        raise TeamError(str(path), None, "not a folder: a team's folder (qnav fly --team"
                        " --out DIR) expected")
    if not source.is_file():
        raise TeamError(str(path), None, f"no {REPORT}: not a team's folder (qnav fly --team"
                        " --out DIR writes one)")
    report = read_report_json(source)
    rows = report.get("drones") if isinstance(report, dict) else None
    if not isinstance(rows, list) or "team" not in report:
        raise TeamError(str(source), None, "not a team's report (no team and drones): for one"
                        " mission's folder, render its mission.npz")
    if not rows:
        status = report.get("status", "?")
        raise TeamError(str(source), None,
                        f"no drone flew ({status}: {report.get('message', '')})")
    names: list[str] = []
    for k, row in enumerate(rows):
        names.append(_drone_name(row, k, source, names))
    drones = tuple((name, MissionArrays.load(path / name / ARRAYS).to_dict()) for name in names)
    return TeamFiles(path, report, drones)
