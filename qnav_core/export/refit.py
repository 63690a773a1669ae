"""Fewer pieces for the Crazyflie's memory: re-fit the minimum-snap trajectory through the
path's corners with longer pieces, then fly the result in the simulation and judge it as a
mission would (a re-fit that has not been flown is not exported)."""

from __future__ import annotations

import math

import numpy as np

from ..base.errors import QnavError
from ..mission.run import fly_and_judge
from ..trajectory import Limits, Trajectory, TrajectoryOptions, build_trajectory
from ..trajectory.yaw import YawProfile
from ..world.geometry import polyline_corners
from .mission_files import ExportError, MissionFiles

LEG_GROWTH = 1.25
"""Longest piece tried: from the mission's 1 m up by this factor until one piece per straight
leg; the first that fits keeps the most pieces, so the least time is lost."""


def refit(files: MissionFiles, max_pieces: int) -> Trajectory:
    """The smoothest trajectory of at most ``max_pieces`` pieces that still flies the mission."""
    params = files.report.parameters
    corners = files.trajectory.waypoints[polyline_corners(files.trajectory.waypoints)]
    if len(corners) - 1 > max_pieces:
        raise ExportError(f"the path has {len(corners) - 1} straight legs, so even unsplit the"
                          f" trajectory needs more than {max_pieces} pieces")
    spaces = files.spaces
    curve = spaces.curve  # the mission's curve world: what the re-fit's curve keeps to as well
    relaxed = ~curve.segments_free(corners[:-1], corners[1:])
    limits = Limits(v_max=float(params.get("v_max") or Limits().v_max),
                    a_max=float(params.get("a_max") or Limits().a_max)).for_vehicle(files.vehicle)
    longest = float(np.linalg.norm(np.diff(corners, axis=0), axis=1).max())
    ladder = [LEG_GROWTH**k for k in range(1, 1 + math.ceil(math.log(max(longest, 1.0), LEG_GROWTH)))]
    for max_leg in [*ladder, None]:
        options = TrajectoryOptions(limits=limits, yaw=params.get("yaw") or "constant",
                                    max_leg=max_leg)
        try:
            trajectory = build_trajectory(corners, curve, options, relaxed_legs=relaxed,
                                          relaxed_world=spaces.legs)
        except QnavError:
            continue
        if trajectory.n_segments <= max_pieces:
            break
    else:
        raise ExportError(f"no collision-free re-fit with at most {max_pieces} pieces")
    flight, verdict = fly_and_judge(trajectory, spaces, files.vehicle)
    if verdict.collision or not flight.held:
        raise ExportError(f"the re-fit with {trajectory.n_segments} pieces does not fly the mission"
                          f" safely in simulation (min clearance {verdict.min_clearance_m:.3f} m)")
    return trajectory


def yaw_at_knots(trajectory: Trajectory, choice: float | str) -> np.ndarray:
    """Yaw (rad) at the knots: ``mission`` (the trajectory's own), ``follow`` (face along the
    path) or a constant angle in degrees."""
    if choice == "mission":
        return trajectory.yaw_profile.values
    if choice == "follow":
        return YawProfile.follow(trajectory.knots, trajectory.waypoints).values
    return np.full(len(trajectory.knots), np.radians(float(choice)))
