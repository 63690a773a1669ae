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

from pathlib import Path

import numpy as np

from .mission_files import ExportError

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


def write_crazyflie_csv(path: Path, rows: np.ndarray) -> None:
    """Write the rows with full float precision (``repr`` round-trips exactly)."""
    lines = [",".join(HEADER)] + [",".join(repr(float(v)) for v in row) for row in rows]
    Path(path).write_text("\n".join(lines) + "\n")
