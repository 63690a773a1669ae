"""Trajectories: minimum-snap polynomials with optimised, limit-scaled times, collision repair
and yaw."""

from .build import TrajectoryError, TrajectoryOptions, build_trajectory, colliding_segments, fit
from .minsnap import minimum_snap
from .polynomial import FlatOutputs, Trajectory, chain
from .timing import GRAVITY, TIME_METHODS, Limits, allocate_times, scale_to_limits
from .yaw import YAW_MODES, YawProfile

__all__ = [
    "GRAVITY",
    "TIME_METHODS",
    "YAW_MODES",
    "FlatOutputs",
    "Limits",
    "Trajectory",
    "TrajectoryError",
    "TrajectoryOptions",
    "YawProfile",
    "allocate_times",
    "build_trajectory",
    "chain",
    "colliding_segments",
    "fit",
    "minimum_snap",
    "scale_to_limits",
]
