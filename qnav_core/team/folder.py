"""A team's folder: ``DIR/report.json`` (the team's report) and one ordinary mission folder per
drone, ``DIR/NAME/`` (its ``report.json`` and ``mission.npz``, as ``qnav fly`` writes them), all
under one ``OutputFolder``: one lock and one manifest for the whole team folder."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import BinaryIO

from ..base.outputs import OutputFolder
from ..mission.folder import ARRAYS, REPORT, write_outputs
from .run import TeamMission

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
