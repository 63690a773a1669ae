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

import argparse
from pathlib import Path

import numpy as np

from ..base.outputs import write_text_atomic
from ..world.number_types import count, number
from ..world.space import format_point
from .exporter import Export, destination, yaw_choice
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


class CrazyflieExporter:
    """``--crazyflie FILE.csv``: the trajectory's pieces, re-fitted on request to fit the
    firmware's memory."""

    name = "crazyflie"
    flag = "--crazyflie"
    metavar = "FILE.csv"
    help = "write the Crazyswarm CSV here"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--frame-origin", nargs=3, type=number, default=(0.0, 0.0, 0.0),
                            metavar=("X", "Y", "Z"),
                            help="the room's origin in qnav's world frame, m (CSV positions are"
                                 " relative to it; default 0 0 0)")
        parser.add_argument("--yaw", type=yaw_choice, default="mission", metavar="mission|follow|DEG",
                            help="CSV yaw: the mission's (default), facing along the path, or a"
                                 " constant angle in degrees (a map is flown with yaw following the"
                                 " path for 'follow', else constant)")
        parser.add_argument("--max-pieces", type=count, default=FIRMWARE_MAX_PIECES,
                            metavar="N",
                            help=f"pieces the Crazyflie holds (default {FIRMWARE_MAX_PIECES}, the"
                                 " firmware's 4 KB trajectory memory)")
        parser.add_argument("--refit", action="store_true",
                            help="if over --max-pieces, re-fit with fewer, longer pieces (flown in"
                                 " simulation before it is written)")

    def build(self, files: MissionFiles, args: argparse.Namespace) -> Export:
        path = destination(self, args)
        trajectory, notes = files.trajectory, []
        if args.refit and trajectory.n_segments > args.max_pieces:
            trajectory = refit(files, args.max_pieces)
            notes.append(f"note: re-fitted to {trajectory.n_segments} pieces (from"
                         f" {files.trajectory.n_segments}), {trajectory.duration:.2f} s; flown in"
                         " simulation without collision")
        rows = crazyflie_rows(trajectory.knots, trajectory.coeffs,
                              yaw_at_knots(trajectory, args.yaw), args.frame_origin)
        first = rows[0, [1, 9, 17]]
        messages = [f"qnav export: {path}: {len(rows)} pieces, {rows[:, 0].sum():.2f} s,"
                    f" origin {format_point(args.frame_origin)}; it starts at"
                    f" {format_point(first)} m in the room (go there before startTrajectory)"]
        if len(rows) > args.max_pieces:
            messages.append(f"qnav export: warning: {len(rows)} pieces, but the Crazyflie's trajectory"
                            f" memory holds {FIRMWARE_MAX_PIECES} (4096 bytes, 132 a piece): upload"
                            f" will fail; rerun with --refit to fit it in {args.max_pieces}")
        return Export(path, rows, tuple(notes), tuple(messages))

    def write(self, path: Path, content: object) -> None:
        write_crazyflie_csv(path, content)
