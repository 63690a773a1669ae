"""The following camera, as numbers: a series of fixed oblique shots, each close enough that the
drone crosses it at a pace the eye follows, held while the drone crosses the frame, then cut to
the next (issue 27 item 1, where a whole-map camera cannot show the drone move: on the city's
163 m map it covers a quarter of a pixel a frame at 960x540).

A held shot is a fixed camera, so its frames are still rendered only where they change (the
windows of ``blender_addon/render/windows.py``); only a cut's frame is rendered whole.

A shot looks across the drone's way (from the side of its travel nearer the oblique camera's
south-west), so that the drone moves across the wide frame rather than into its depth, and
from high enough to see down into the streets. Pure numpy (a pinhole camera like Blender's,
sensor fitted to the width), so that the shots are tested without Blender.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .drawing import flight_frames

FOLLOW_PX_PER_FRAME = 2.0
"""The drone's pace on screen that the shots are framed for, px per frame at the flight's
typical speed: at a pixel or less a frame it reads as standing still (issue 27's measure asks
for 50 pixels changing between frames)."""
FOLLOW_KEEP = 0.7
"""A shot lasts while the drone stays inside this central fraction of the frame each way: the
ring round it stays whole, with room to see where it goes."""
FOLLOW_ELEVATION_DEG = 55.0
"""How steeply the shots look down: steep enough to see into the city's streets between
blocks, shallow enough to read the blocks' heights."""
FOLLOW_LENS_MM = 35.0
SENSOR_MM = 36.0
"""A moderately wide lens on Blender's default 36 mm sensor (fitted to the width)."""
OBLIQUE_SIDE = (-0.55, -0.85)
"""The whole-map oblique camera's side (``draw/cameras.py``): shots look from the side of the
drone's way nearer it, so that the city keeps one orientation from shot to shot."""
MIN_FLYING_SPEED_FRACTION = 0.1
"""The drone flies while its speed is above this fraction of its top speed (the holds at the
start and at the goal are not flying)."""


@dataclass(frozen=True)
class Shot:
    """One held view: from frame ``first`` (Blender's numbering), the camera at ``location``
    looking at ``target``."""

    first: int
    location: np.ndarray
    target: np.ndarray


def look_basis(location: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Rows: the camera's right, up and forward unit vectors (world z up, no roll)."""
    forward = (target - location) / np.linalg.norm(target - location)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= max(np.linalg.norm(right), 1e-12)
    return np.array([right, np.cross(right, forward), forward])


def project(points: ArrayLike, location: np.ndarray, target: np.ndarray,
            size: tuple[int, int], lens_mm: float = FOLLOW_LENS_MM) -> np.ndarray:
    """(n, 2) pixels (x right, y down from the top-left) of world ``points`` in the camera at
    ``location`` looking at ``target``, frame ``size`` (w, h): Blender's projection for a
    sensor fitted to the width."""
    rel = (np.atleast_2d(np.asarray(points, dtype=float)) - location) @ look_basis(
        location, target).T
    depth = np.maximum(rel[:, 2], 1e-9)
    f = lens_mm / SENSOR_MM * size[0]
    return np.c_[size[0] / 2 + f * rel[:, 0] / depth, size[1] / 2 - f * rel[:, 1] / depth]


def flying_span(speeds: np.ndarray) -> tuple[int, int]:
    """The first and last index at which the drone flies (``MIN_FLYING_SPEED_FRACTION``)."""
    moving = np.flatnonzero(speeds > MIN_FLYING_SPEED_FRACTION * max(float(speeds.max()), 1e-9))
    return (int(moving[0]), int(moving[-1])) if len(moving) else (0, len(speeds) - 1)


def screen_pace(pixels: np.ndarray, speeds: np.ndarray) -> float:
    """The drone's median on-screen step (px a frame) while it flies, from its per-frame
    pixels (n, 2) and speeds (n,)."""
    first, last = flying_span(speeds)
    steps = np.linalg.norm(np.diff(pixels[first:last + 1], axis=0), axis=1)
    return float(np.median(steps)) if len(steps) else 0.0


def typical_speed(t: ArrayLike, vel: ArrayLike, fps: int, speed: float = 1.0) -> float:
    """The drone's median speed (m/s) over the video's frames while it flies."""
    _, sample = flight_frames(np.asarray(t, dtype=float), fps, speed)
    speeds = np.linalg.norm(np.asarray(vel, dtype=float)[sample], axis=1)
    first, last = flying_span(speeds)
    return max(float(np.median(speeds[first:last + 1])), 1e-3)


def follow_px_per_m(t: ArrayLike, vel: ArrayLike, fps: int, speed: float = 1.0) -> float:
    """The following camera's scale at the drone (px a metre): the drone's typical speed shown
    as ``FOLLOW_PX_PER_FRAME``."""
    return FOLLOW_PX_PER_FRAME * fps / (speed * typical_speed(t, vel, fps, speed))


def follow_shots(t: ArrayLike, pos: ArrayLike, vel: ArrayLike, size: tuple[int, int],
                 fps: int, speed: float = 1.0) -> list[Shot]:
    """The shots of the following camera for the flown states (times ``t``, positions ``pos``,
    velocities ``vel``) on a video of ``size`` at ``fps`` and ``speed`` x real pace."""
    t = np.asarray(t, dtype=float)
    frames, sample = flight_frames(t, fps, speed)
    at = np.asarray(pos, dtype=float)[sample]
    typical = typical_speed(t, vel, fps, speed)
    px_per_m = follow_px_per_m(t, vel, fps, speed)
    distance = FOLLOW_LENS_MM / SENSOR_MM * size[0] / px_per_m
    half_width = FOLLOW_KEEP * size[0] / 2 / px_per_m  # m of travel a shot holds, each side
    lead = max(int(round(2 * half_width / (typical * speed) * fps)), 1)  # frames to cross
    elevation = np.radians(FOLLOW_ELEVATION_DEG)
    shots: list[Shot] = []
    i = 0
    while i < len(at):
        ahead = at[min(i + lead, len(at) - 1), :2] - at[i, :2]
        way = ahead / np.linalg.norm(ahead) if np.linalg.norm(ahead) > 1e-6 else np.array(
            (1.0, 0.0))
        side = np.array((-way[1], way[0]))  # left of the way
        if side @ OBLIQUE_SIDE < 0:
            side = -side
        reach = min(np.linalg.norm(ahead), 2 * half_width) / 2
        target = np.r_[at[i, :2] + way * reach, at[i, 2]]
        view = np.r_[side * np.cos(elevation), np.sin(elevation)]
        location = target + view * distance
        pixels = project(at[i:], location, target, size)
        inside = ((np.abs(pixels[:, 0] - size[0] / 2) <= FOLLOW_KEEP * size[0] / 2)
                  & (np.abs(pixels[:, 1] - size[1] / 2) <= FOLLOW_KEEP * size[1] / 2))
        leaves = np.flatnonzero(~inside[1:])  # the first frame of the shot always counts
        end = i + 1 + int(leaves[0]) if len(leaves) else len(at)
        shots.append(Shot(int(frames[i]), location, target))
        i = end
    return shots
