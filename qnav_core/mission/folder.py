"""A mission's folder, written and read here only: ``report.json`` (the contract),
``mission.npz`` (what Blender draws, and what an export reads back), the plots and the page
``mission.html`` (written by ``scene.viewer``, above this layer).

``write_outputs`` is ``qnav fly``'s writer; ``MissionFolder`` reads a folder back (``qnav
export``), checking only what the files themselves must be: what a reader does with the mission
(e.g. export only a successful one) is its own affair. The plots (``plots.py``) need
matplotlib (the ``plot`` extra); without it the mission's files are still written and
``write_outputs`` says the plots were skipped.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from ..base.errors import QnavError
from ..base.outputs import OutputFolder
from ..trajectory import Trajectory
from ..trajectory.yaw import YawProfile
from ..world.maps import Map
from .arrays import MissionArrays, write_npz
from .plots import PLOTS, write_plots
from .results import MissionReport
from .run import Mission

REPORT = "report.json"
ARRAYS = "mission.npz"
VIEW = "mission.html"
"""The mission in the browser (``scene.viewer``: plotly, the ``view`` extra), written by ``qnav
fly`` beside the plots and by ``qnav view`` into an existing folder."""
OUTPUTS = (REPORT, ARRAYS, *PLOTS, VIEW)
"""Every file ``qnav fly`` may write into its folder (``outputs.OutputFolder``'s names)."""


class MissionFolderError(QnavError):
    """A folder that is not one ``qnav fly`` wrote, or whose files are broken: one line naming
    the folder or file."""


def write_outputs(mission: Mission, folder: OutputFolder, plots: bool = True) -> list[str]:
    """Write the arrays, the plots (if matplotlib is there) and, last, the report, each
    atomically, so that a report never describes files that are not there (the caller then
    ``finish``es the folder, after any files of its own). Returns notes."""
    notes = []
    if mission.map is not None:
        arrays = MissionArrays.from_parts(mission.map, mission.report.margin_m, mission.plan,
                                          mission.trajectory, mission.flight).to_dict()
        folder.write(ARRAYS, lambda handle: write_npz(handle, arrays))
    if plots and mission.flight is not None:
        notes.append(write_plots(mission, folder))
    folder.write_text(REPORT, json.dumps(mission.report.to_dict(), indent=1) + "\n")
    return notes


@dataclass(frozen=True)
class MissionFolder:
    """A folder of ``qnav fly`` with both its files there (``open``); the report and the
    flight are read on request, so that a reader can judge the report before the arrays."""

    path: Path

    @property
    def report_path(self) -> Path:
        return self.path / REPORT

    @property
    def arrays_path(self) -> Path:
        return self.path / ARRAYS

    @classmethod
    def open(cls, folder: str | Path) -> MissionFolder:
        """The folder, if it is one with a report and arrays; MissionFolderError if not."""
        folder = Path(folder)
        if not folder.is_dir():
            what = "not a folder" if os.path.lexists(folder) else "no such folder"
            raise MissionFolderError(f"{folder}: {what} (expected the --out folder of qnav fly)")
        found = cls(folder)
        for path in (found.report_path, found.arrays_path):
            if not path.is_file():
                raise MissionFolderError(f"{path}: missing (is {folder} a folder that qnav fly"
                                         " wrote?)")
        return found

    def read_report(self) -> MissionReport:
        """report.json; ReportError (not JSON, not an object, a field of the wrong kind)."""
        return MissionReport.read(self.report_path)

    def read_arrays(self) -> MissionArrays:
        """mission.npz, checked (``MissionArrays.load``: bounded, never unpickled)."""
        return MissionArrays.load(self.arrays_path)

    def read_flight(self, report: MissionReport) -> tuple[Trajectory, Map]:
        """The trajectory (its yaw as recorded, else as the report's yaw setting makes it) and
        the map it was flown in; MissionArraysError or MissionFolderError naming the file."""
        return self.flight_of(self.read_arrays(), report)

    def flight_of(self, arrays: MissionArrays, report: MissionReport) -> tuple[Trajectory, Map]:
        """``read_flight`` from arrays already read (an export checks the trajectory against
        the rest of them)."""
        if not arrays.has_trajectory:
            raise MissionFolderError(f"{self.arrays_path}: no trajectory (knots, coeffs), though"
                                     f" {REPORT} says success")
        knots, waypoints = arrays.knots, arrays.waypoints
        if arrays.yaw_knots is not None:
            yaw = YawProfile(knots, arrays.yaw_knots)
        elif report.parameters.get("yaw") == "follow":
            yaw = YawProfile.follow(knots, waypoints)
        else:
            yaw = YawProfile.constant(knots)
        trajectory = Trajectory(knots, arrays.coeffs, waypoints, yaw)
        map_ = Map(arrays.boundary, arrays.blocks, arrays.colors, start=arrays.start,
                   goal=arrays.goal, source=str(self.path))
        return trajectory, map_
