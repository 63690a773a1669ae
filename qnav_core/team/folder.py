"""A team's folder: ``DIR/report.json`` (the team's report) and one ordinary mission folder per
drone, ``DIR/NAME/`` (its ``report.json`` and ``mission.npz``, as ``qnav fly`` writes them), all
under one ``OutputFolder``: one lock and one manifest for the whole team folder."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from ..base.errors import TeamError
from ..base.outputs import OutputFolder
from ..mission.arrays import MissionArrays
from ..mission.folder import ARRAYS, REPORT, write_outputs
from .run import TeamMission

DRONE_FILES = (REPORT, ARRAYS)
"""What each drone's folder holds (no plots yet: the team's plots are still to come)."""


def team_outputs(names: Iterable[str]) -> list[str]:
    """Every file a team run may write: its report and each drone's files, ``NAME/FILE``."""
    return [REPORT] + [f"{name}/{file}" for name in names for file in DRONE_FILES]


class _DroneFolder:
    """One drone's part of the team folder, as ``write_outputs`` writes into a mission folder:
    its names prefixed with ``NAME/``, into the team's ``OutputFolder``."""

    def __init__(self, team: OutputFolder, name: str):
        self.team, self.prefix = team, f"{name}/"

    def write(self, name: str, write: Callable[[BinaryIO], None]) -> Path:
        return self.team.write(self.prefix + name, write)

    def write_text(self, name: str, text: str) -> Path:
        return self.team.write_text(self.prefix + name, text)


def write_team_outputs(outcome: TeamMission, folder: OutputFolder) -> None:
    """Each drone's folder, then the team's report last (the caller ``finish``es the folder)."""
    for name, mission in outcome.missions.items():
        write_outputs(mission, _DroneFolder(folder, name), plots=False)
    folder.write_text(REPORT, json.dumps(outcome.report.to_dict(), indent=1) + "\n")


MAX_REPORT_BYTES = 16 * 1024 * 1024
"""Largest team report read (a report of thousands of drones is a few MB)."""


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
    ``DIR/NAME/mission.npz``; one line naming the file on anything else (TeamError, or the
    npz's own MissionArraysError)."""
    path = Path(path)
    source = path / REPORT
    if not path.is_dir():
        raise TeamError(str(path), None, "not a folder: a team's folder (qnav fly --team"
                        " --out DIR) expected")
    try:
        with open(source, "rb") as handle:
            data = handle.read(MAX_REPORT_BYTES + 1)
        report = json.loads(data.decode("utf-8")) if len(data) <= MAX_REPORT_BYTES else None
    except FileNotFoundError:
        raise TeamError(str(path), None, f"no {REPORT}: not a team's folder (qnav fly --team"
                        " --out DIR writes one)") from None
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise TeamError(str(source), None, f"cannot read ({err})") from None
    rows = report.get("drones") if isinstance(report, dict) else None
    if not isinstance(rows, list) or "team" not in report:
        raise TeamError(str(source), None, "not a team's report (no team and drones): for one"
                        " mission's folder, render its mission.npz")
    names = [row.get("name") if isinstance(row, dict) else None for row in rows]
    if not names or not all(isinstance(n, str) and n for n in names):
        status = report.get("status", "?")
        raise TeamError(str(source), None, f"no drone flew ({status}: {report.get('message', '')})"
                        if not names else "a drone without a name")
    drones = tuple((name, MissionArrays.load(path / name / ARRAYS).to_dict()) for name in names)
    return TeamFiles(path, report, drones)
