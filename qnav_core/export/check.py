"""What an export demands of a mission read back from its folder before anything goes to a real
drone: the trajectory it would send is the mission's own. A ``mission.npz`` can be valid array by
array and still describe another flight (coefficients scaled by 1000 put a Crazyflie at
(1000, 2000, 1000) m in a 10 m room), so the polynomials are checked against the rest of the
file: they start at the start and end at the goal, pass through the waypoints at the knots,
reproduce the desired states sampled when the mission was flown (``t_des``, ``pos_des``, ...),
are followed by the flown states within the report's tracking error, and stay in the boundary
and the judged free space as the mission's verdict requires. Every failure is one ExportError
line naming the file and the key."""

from __future__ import annotations

import numpy as np

from ..base.errors import ExportError
from ..mission.arrays import MissionArrays
from ..mission.results import MissionReport
from ..trajectory import Trajectory
from ..world.free_spaces import FreeSpaces
from ..world.space import format_point

TOLERANCE_M = 1e-6
"""How far (m, or m/s, m/s^2, rad) the polynomials may be from what the file says they gave when
it was written: the same polynomials evaluated again differ only by round-off."""


def check_against_mission(trajectory: Trajectory, arrays: MissionArrays, spaces: FreeSpaces,
                          report: MissionReport, source: str) -> None:
    """ExportError (``FILE: key: problem``) where ``trajectory`` is not the mission's own."""
    _check_ends(trajectory, arrays, source)
    _check_samples(trajectory, arrays, source)
    _check_flown(trajectory, arrays, report, source)
    _check_free(trajectory, arrays, spaces, source)


def _far(a: np.ndarray, b: np.ndarray, tolerance: float = TOLERANCE_M) -> np.ndarray:
    """Where rows of ``a`` and ``b`` differ by more than ``tolerance`` (relative for big values)."""
    scale = np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))
    return np.any(np.abs(np.asarray(a) - np.asarray(b)) > tolerance * scale, axis=-1) \
        if np.ndim(a) > 1 else np.abs(np.asarray(a) - np.asarray(b)) > tolerance * scale


def _check_ends(trajectory: Trajectory, arrays: MissionArrays, source: str) -> None:
    """Start, goal and the waypoints at the knots."""
    if arrays.start is None or arrays.goal is None:
        raise ExportError(f"{source}: start: absent, so the trajectory cannot be checked against"
                          " the mission's start and goal")
    ends = trajectory.evaluate(np.array([0.0, trajectory.duration])).pos
    for key, want, got in (("start", arrays.start, ends[0]), ("goal", arrays.goal, ends[1])):
        if _far(got[None], want[None]).any():
            raise ExportError(f"{source}: coeffs: the trajectory {'starts' if key == 'start' else 'ends'}"
                              f" at {format_point(got)} m, not at the mission's {key}"
                              f" {format_point(want)} m")
    for key, k in (("start", 0), ("goal", -1)):
        if _far(arrays.waypoints[k][None], getattr(arrays, key)[None]).any():
            raise ExportError(f"{source}: waypoints: row {k % len(arrays.waypoints)} is"
                              f" {format_point(arrays.waypoints[k])} m, not the {key}")
    at_knots = trajectory.evaluate(arrays.knots).pos
    starts = np.array([piece[:, 0] for piece in arrays.coeffs])
    for got in (at_knots, np.vstack([starts, at_knots[-1:]])):
        wrong = np.flatnonzero(_far(got, arrays.waypoints))
        if len(wrong):
            i = int(wrong[0])
            raise ExportError(f"{source}: coeffs: at knot {i} ({arrays.knots[i]:g} s) the"
                              f" trajectory is at {format_point(got[i])} m, not at its waypoint"
                              f" {format_point(arrays.waypoints[i])} m")


def _check_samples(trajectory: Trajectory, arrays: MissionArrays, source: str) -> None:
    """The desired states sampled when the mission was flown: same times, same values."""
    t = arrays.t_des
    if abs(t[0]) > TOLERANCE_M or abs(t[-1] - trajectory.duration) > TOLERANCE_M:
        raise ExportError(f"{source}: t_des: from {t[0]:g} s to {t[-1]:g} s, expected 0 to the"
                          f" trajectory's duration {trajectory.duration:g} s (knots)")
    again = trajectory.evaluate(t)
    for key, got in (("pos_des", again.pos), ("vel_des", again.vel), ("acc_des", again.acc)):
        wrong = np.flatnonzero(_far(got, getattr(arrays, key)))
        if len(wrong):
            i = int(wrong[0])
            raise ExportError(f"{source}: {key}: at t_des {t[i]:g} s it says"
                              f" {format_point(getattr(arrays, key)[i])}, but the trajectory"
                              f" (knots, coeffs) gives {format_point(got[i])}")


def _check_flown(trajectory: Trajectory, arrays: MissionArrays, report: MissionReport,
                 source: str) -> None:
    """The flown positions follow the trajectory within the report's tracking error."""
    if not arrays.has_flight or report.tracking_max_m is None:
        return
    during = arrays.t <= trajectory.duration
    if not during.any():
        raise ExportError(f"{source}: t: no flight step within the trajectory's"
                          f" {trajectory.duration:g} s")
    error = np.linalg.norm(arrays.pos[during] - trajectory.evaluate(arrays.t[during]).pos, axis=1)
    worst = int(np.argmax(error))
    allowed = float(report.tracking_max_m) * (1 + 1e-6) + TOLERANCE_M
    if error[worst] > allowed:
        raise ExportError(f"{source}: pos: at t {arrays.t[during][worst]:g} s the flight is"
                          f" {error[worst]:.3g} m from the trajectory (knots, coeffs), more than"
                          f" the report's tracking_max_m {report.tracking_max_m:.3g} m")


def _check_free(trajectory: Trajectory, arrays: MissionArrays, spaces: FreeSpaces,
                source: str) -> None:
    """In the boundary and the judged free space, as the verdict judges a flight: from the
    first sample in the curve's free space to the last; the end legs outside it in ``legs``."""
    pos = trajectory.evaluate(arrays.t_des).pos
    lo, hi = arrays.boundary[:3], arrays.boundary[3:]
    outside = np.flatnonzero(np.any((pos < lo) | (pos > hi), axis=1))
    if len(outside):
        i = int(outside[0])
        raise ExportError(f"{source}: coeffs: at {arrays.t_des[i]:g} s the trajectory is at"
                          f" {format_point(pos[i])} m, outside the boundary"
                          f" {format_point(lo)} - {format_point(hi)} m")
    in_curve = spaces.curve.points_free(pos)
    if not in_curve.any():
        raise ExportError(f"{source}: coeffs: the trajectory never enters the free space")
    first, last = np.flatnonzero(in_curve)[[0, -1]]
    checked = np.zeros(len(pos), dtype=bool)
    checked[first:last + 1] = True
    both = checked[:-1] & checked[1:]
    free = np.ones(len(pos) - 1, dtype=bool)
    free[both] = spaces.judged.segments_free(pos[:-1][both], pos[1:][both])
    free[~both] = spaces.legs.segments_free(pos[:-1][~both], pos[1:][~both])
    if not free.all():
        i = int(np.flatnonzero(~free)[0])
        raise ExportError(f"{source}: coeffs: at {arrays.t_des[i]:g} s the trajectory at"
                          f" {format_point(pos[i])} m leaves the judged free space (margin"
                          f" {spaces.margins.judged:g} m)")
