"""The trajectory as the CSV of Crazyswarm's ``uav_trajectory`` (what ``uploadTrajectory`` sends to
the Crazyflie's high-level commander): a header row, then one row per polynomial piece,
``duration, x^0..x^7, y^0..y^7, z^0..z^7, yaw^0..yaw^7``, coefficients in ascending powers of the
piece's local time (0 to duration), metres and radians.

qnav's trajectory is stored the same way (``Trajectory.coeffs``: ascending powers of local time),
so positions are copied, only shifted to the room's origin. qnav's yaw is a quintic smootherstep
between the knots' headings (``trajectory.yaw``), which is itself a polynomial of local time:
``yaw(tau) = y0 + d (10 u^3 - 15 u^4 + 6 u^5)``, ``u = tau / T``, so it is exact too.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..base.outputs import write_text_atomic
from ..base.settings import check_all, replace_setting, setting
from ..mission.run import MissionOptions
from ..world.maps import Map
from ..world.space import format_point
from .exporter import Export
from .mission_files import ExportError, MissionFiles
from .refit import refit, yaw_at_knots

FIRMWARE_MAX_PIECES = 31
"""Pieces the Crazyflie's trajectory memory holds: crazyflie-firmware
``src/modules/interface/crtp_commander_high_level.h``, ``TRAJECTORY_MEMORY_SIZE 4096`` ("4k allows
us to store 31 poly4d pieces"; a poly4d is 4 x 8 float32 coefficients and a float32 duration,
132 bytes)."""
HEADER = ["Duration"] + [f"{axis}^{k}" for axis in ("x", "y", "z", "yaw") for k in range(8)]


def yaw_coeffs(knots: np.ndarray, yaw_at_knots: np.ndarray) -> np.ndarray:
    """(M, 8) ascending local-time coefficients of qnav's smootherstep yaw on each piece."""
    durations = np.diff(np.asarray(knots, dtype=float))
    start = np.asarray(yaw_at_knots, dtype=float)[:-1]
    delta = np.diff(np.asarray(yaw_at_knots, dtype=float))
    out = np.zeros((len(durations), 8))
    out[:, 0] = start
    out[:, 3] = 10.0 * delta / durations**3
    out[:, 4] = -15.0 * delta / durations**4
    out[:, 5] = 6.0 * delta / durations**5
    return out


def crazyflie_rows(knots: np.ndarray, coeffs: np.ndarray, yaw_at_knots: np.ndarray,
                   origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(M, 33) CSV rows: each piece's duration, then x, y, z and yaw coefficients; positions
    relative to ``origin`` (the room's origin in qnav's world frame). ExportError where the
    firmware could not take them."""
    coeffs = np.array(coeffs, dtype=float)
    coeffs[:, :, 0] -= np.asarray(origin, dtype=float)
    durations = np.diff(np.asarray(knots, dtype=float))
    if not np.all(durations > 0):
        raise ExportError("the trajectory has an empty piece: the firmware needs durations > 0")
    rows = np.column_stack([durations, coeffs.reshape(len(coeffs), 24),
                            yaw_coeffs(knots, yaw_at_knots)])
    if not np.all(np.isfinite(rows)):
        raise ExportError("the trajectory has a non-finite coefficient")
    return rows


def crazyflie_csv(rows: np.ndarray) -> str:
    """The CSV's text, with full float precision (``repr`` round-trips exactly)."""
    lines = [",".join(HEADER)] + [",".join(repr(float(v)) for v in row) for row in rows]
    return "\n".join(lines) + "\n"


def write_crazyflie_csv(path: Path, rows: np.ndarray) -> None:
    """Write the rows atomically (an interrupted export never leaves half a CSV)."""
    write_text_atomic(Path(path), crazyflie_csv(rows))


@dataclass(frozen=True)
class CrazyflieOptions:
    """``qnav export --crazyflie``'s options, each default stated once here."""

    frame_origin: tuple = setting(
        (0.0, 0.0, 0.0), "--frame-origin", "the room's origin in qnav's world frame (CSV positions"
        " are relative to it)", unit="m", size=3, metavar=("X", "Y", "Z"))
    yaw: float | str = setting(
        "mission", "--yaw", "CSV yaw: the mission's, facing along the path ('follow'), or a"
        " constant angle in degrees (a map is flown with yaw following the path for 'follow',"
        " else constant)", words=("mission", "follow"), metavar="mission|follow|DEG")
    max_pieces: int = setting(
        FIRMWARE_MAX_PIECES, "--max-pieces", "pieces the Crazyflie's 4 KB trajectory memory"
        " holds", integer=True, minimum=1, metavar="N")
    refit: bool = setting(
        False, "--refit", "if over --max-pieces, re-fit with fewer, longer pieces (flown in"
        " simulation before it is written)")

    def __post_init__(self) -> None:
        check_all(self)


class CrazyflieExporter:
    """``--crazyflie FILE.csv``: the trajectory's pieces, re-fitted on request to fit the
    firmware's memory."""

    name = "crazyflie"
    flag = "--crazyflie"
    metavar = "FILE.csv"
    help = "write the Crazyswarm CSV here"
    options = CrazyflieOptions

    def prepare(self, map_: Map, mission: MissionOptions,
                options: CrazyflieOptions) -> tuple[Map, MissionOptions]:
        """A map flown for export flies with the yaw the CSV asks for: following the path for
        ``follow``, else constant (a constant angle is set in the CSV, not flown)."""
        return map_, replace_setting(mission, yaw="follow" if options.yaw == "follow" else "constant")

    def build(self, files: MissionFiles, path: Path, options: CrazyflieOptions) -> Export:
        """The CSV rows (re-fitted if asked and needed), and what to say about them."""
        trajectory, notes = files.trajectory, []
        if options.refit and trajectory.n_segments > options.max_pieces:
            trajectory = refit(files, options.max_pieces)
            notes.append(f"note: re-fitted to {trajectory.n_segments} pieces (from"
                         f" {files.trajectory.n_segments}), {trajectory.duration:.2f} s; flown in"
                         " simulation without collision")
        rows = crazyflie_rows(trajectory.knots, trajectory.coeffs,
                              yaw_at_knots(trajectory, options.yaw), options.frame_origin)
        first = rows[0, [1, 9, 17]]
        messages = [f"qnav export: {path}: {len(rows)} pieces, {rows[:, 0].sum():.2f} s,"
                    f" origin {format_point(options.frame_origin)}; it starts at"
                    f" {format_point(first)} m in the room (go there before startTrajectory)"]
        if len(rows) > options.max_pieces:
            messages.append(f"qnav export: warning: {len(rows)} pieces, but the Crazyflie's trajectory"
                            f" memory holds {FIRMWARE_MAX_PIECES} (4096 bytes, 132 a piece): upload"
                            f" will fail; rerun with --refit to fit it in {options.max_pieces}")
        return Export(path, rows, tuple(notes), tuple(messages))

    def write(self, path: Path, content: object) -> None:
        """The rows as the CSV, atomically."""
        write_crazyflie_csv(path, content)
