"""What the Blender scene shows, as numbers: drawn sizes, the tree's splines, the trajectory's
speed colouring, which flown state each frame shows, the chase camera's path and what the
still cameras frame.

Pure numpy, so that the layout is tested without Blender; ``blender_addon.draw`` turns these
numbers into objects. Frames: qnav's world (z up, metres), which is Blender's too. Times are
seconds of flight; frames are Blender's, numbered from 1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from qnav_core.base.errors import OptionsError
from qnav_core.world.geometry import polyline_corners

Arrays = Mapping[str, np.ndarray]
"""A mission's arrays by ``mission.npz`` key. The builders use only ``data[key]``,
``data.get(key)`` and ``key in data``, so any mapping of that shape will do."""

FPS = 30
"""Frames per second of the drone's animation (and of the videos) unless told otherwise."""
SPEED_BINS = 8
"""The trajectory is coloured by speed in this many bins, blue (slow) to red (fast)."""
DRONE_DRAWN_SIZE_M = 0.25
"""The drawn drone's span on small maps (about a Tello's 0.1 m frame with its props, made
visible); on maps over 15 m across it grows with the map, doubled, so that it still shows in a
whole-map view (0.48 m on the 30 m forest)."""
REFERENCE_EXTENT_M = 30.0
"""Lines, spheres and the drone are drawn at sizes chosen for a map this big (the forest's
diagonal), scaled with the map's diagonal so that they stay visible in a render of any map."""
CHASE_BACK_M = 2.5
CHASE_UP_M = 1.2
"""The chase camera rides this far behind (along the smoothed heading) and above the drone,
both scaled with the map's drawing scale when that is above 1."""
FRAMING_PAD = 1.06
"""Cameras frame the map's boundary grown by this factor about its centre."""
TREE_SIMPLIFY = 1e-6
TRAJECTORY_SIMPLIFY = 0.02
"""How far a drawn line may leave the points it stands for, in units of its tube's radius:
the tree's chains lose only their collinear points (the connect strategy's equal steps), the
trajectory its points closer than 2 % of its tube's radius to a straighter line (invisible at
any zoom that shows the tube, yet a tenth of the triangles for the viewport to draw)."""


def drawing_scale(boundary: ArrayLike) -> float:
    """The factor every drawn size is multiplied by: the map's diagonal over 30 m, so that a
    line or sphere covers the same share of any map's render."""
    b = np.asarray(boundary, dtype=float)
    return float(np.linalg.norm(b[3:] - b[:3])) / REFERENCE_EXTENT_M


def drone_size(boundary: ArrayLike) -> float:
    """The drawn drone's span (m): ``DRONE_DRAWN_SIZE_M``, doubled and grown with the map once
    the map is over 15 m across, so that the drone shows in a whole-map view."""
    return DRONE_DRAWN_SIZE_M * max(1.0, 2.0 * drawing_scale(boundary))


def tree_chains(parents: ArrayLike) -> list[np.ndarray]:
    """The tree's edges as chains of node indices (root side first), each edge in exactly one
    chain: one chain per leaf, walking up until the root or an edge already drawn. A handful of
    long splines draw much faster than one spline per edge."""
    parents = np.asarray(parents).astype(np.int64)
    has_child = np.zeros(len(parents), dtype=bool)
    has_child[parents[parents >= 0]] = True
    drawn = np.zeros(len(parents), dtype=bool)
    up = parents.tolist()
    chains = []
    for leaf in np.flatnonzero(~has_child).tolist() + np.flatnonzero(has_child).tolist():
        chain = [leaf]
        node = leaf
        while up[node] >= 0 and not drawn[node]:
            drawn[node] = True
            node = up[node]
            chain.append(node)
        if len(chain) >= 2:
            chains.append(np.array(chain[::-1]))
    return chains


def simplify_polyline(points: ArrayLike, tolerance: float) -> np.ndarray:
    """Indices of the points to keep (the ends always) so that every dropped point lies within
    ``tolerance`` (m) of the kept polyline's segment between its neighbours: Ramer-Douglas-
    Peucker, one vectorized distance per split."""
    p = np.asarray(points, dtype=float)
    if len(p) <= 2:
        return np.arange(len(p))
    keep = np.zeros(len(p), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(p) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        inner = p[i + 1 : j] - p[i]
        seg = p[j] - p[i]
        length2 = float(seg @ seg)
        along = np.clip(inner @ seg / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(inner))
        dist = np.linalg.norm(inner - along[:, None] * seg, axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return np.flatnonzero(keep)


BOX_CORNER_BITS = np.array([[(c >> axis) & 1 for axis in range(3)] for c in range(8)])
"""A box's 8 corners: corner c takes the max along axis k where bit k of c is set."""
BOX_EDGES = np.array([(a, b) for a in range(8) for b in range(a + 1, 8)
                      if bin(a ^ b).count("1") == 1])
"""A box's 12 edges as pairs of corner indices (``BOX_CORNER_BITS``' order)."""


def box_edge_ends(boxes: ArrayLike) -> np.ndarray:
    """Boxes (B, 6: xmin, ymin, zmin, xmax, ymax, zmax) as their 12 edges' two ends each,
    edge by edge (24 B, 3): the viewer's boundary and the viewport overlay's shells."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 6)
    corners = np.where(BOX_CORNER_BITS[None].astype(bool), boxes[:, None, 3:],
                       boxes[:, None, :3])  # (B, 8, 3)
    return corners[:, BOX_EDGES.ravel()].reshape(-1, 3)


def waypoint_corners(waypoints: np.ndarray) -> np.ndarray:
    """The waypoints that get a sphere: the path's corners and ends only, since the
    trajectory's extra waypoints on straight legs (split long legs, repairs) would bead the
    line."""
    return waypoints[polyline_corners(waypoints)]


def speed_bins(vel: np.ndarray, bins: int = SPEED_BINS) -> np.ndarray:
    """Each sample's speed bin, 0 (slowest) to bins - 1 (fastest), relative to the top speed so
    that every trajectory uses the whole colour range."""
    speed = np.linalg.norm(vel, axis=1)
    top = max(float(speed.max()), 1e-9)
    return np.minimum((speed / top * bins).astype(int), bins - 1)


def speed_runs(pos: np.ndarray, vel: np.ndarray,
               bins: int = SPEED_BINS) -> tuple[list[np.ndarray], list[int]]:
    """The trajectory cut where its speed bin changes: the runs of points (each ending on the
    next run's first point, so the drawn line has no gaps; runs of one point dropped) and each
    run's bin. One spline per run carries its bin's colour."""
    binned = speed_bins(vel, bins)
    breaks = np.flatnonzero(np.diff(binned)) + 1
    starts = np.r_[0, breaks]
    ends = np.r_[breaks, len(pos)]
    runs = [pos[a : min(b + 1, len(pos))] for a, b in zip(starts, ends)]
    runs_bins = [int(binned[a]) for a in starts]
    keep = [k for k, r in enumerate(runs) if len(r) >= 2]
    return [runs[k] for k in keep], [runs_bins[k] for k in keep]


MAX_VIDEO_FRAMES = 200_000
"""Most frames an animation may have: nearly two hours at 30 fps (every frame is an entry of
the drone's keyframes and, in a render, a picture), far beyond any mission's flight shown at a
watchable pace; past it a typo (``--fps 1e12``, ``--speed 1e-300``) is refused, not rendered."""


def flight_frames(t: np.ndarray, fps: int, speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Frame numbers (from 1), and for each the index of the flown state it shows (the first at
    or after its time), at ``speed`` x real pace; ``t`` are the states' times (s). The last
    frame shows the last state, so an animation always ends where the flight did."""
    duration = float(t[-1])
    count = math.ceil(duration * fps / speed) + 1
    if not count <= MAX_VIDEO_FRAMES:
        raise OptionsError(f"a video of {count:,} frames ({duration:.0f} s of flight at {fps} fps,"
                           f" {speed:g}x): more than {MAX_VIDEO_FRAMES:,}; raise --speed or"
                           " lower --fps")
    frames = np.arange(1, count + 1)
    times = np.minimum((frames - 1) * speed / fps, duration)
    return frames, np.minimum(np.searchsorted(t, times), len(t) - 1)


def chase_heading(at: np.ndarray, fps: int, speed: float = 1.0) -> np.ndarray:
    """Unit horizontal headings (N, 2) for the drone's per-frame positions ``at`` (N, 3): the
    velocity's x, y averaged over about a second of flight (``fps / speed`` frames), so that
    the camera does not swing with every jink; held at the last moving heading while the drone
    hovers (the first one before it moves, +x if it never does)."""
    window = max(min(int(round(fps / speed)), len(at)), 1)  # never wider than the flight
    velocity = np.gradient(at, axis=0) if len(at) > 1 else np.zeros_like(at)
    kernel = np.ones(window) / window
    heading = np.stack([np.convolve(velocity[:, i], kernel, mode="same") for i in (0, 1)], axis=1)
    norm = np.linalg.norm(heading, axis=1)
    moving = norm > 1e-6 * speed
    if not moving.any():
        heading[:] = (1.0, 0.0)
        return heading
    last = np.maximum.accumulate(np.where(moving, np.arange(len(at)), -1))
    last[last < 0] = np.flatnonzero(moving)[0]
    return heading[last] / norm[last][:, None]


def chase_camera_path(t: np.ndarray, pos: np.ndarray, boundary: ArrayLike, fps: int = FPS,
                      speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The chase camera's frames and positions (N, 3): ``CHASE_BACK_M`` behind the drone along
    its smoothed heading and ``CHASE_UP_M`` above it (both grown with maps over 30 m across),
    on the same frames as the drone's animation."""
    frames, sample = flight_frames(t, fps, speed)
    at = pos[sample]
    heading = chase_heading(at, fps, speed)
    scale = max(drawing_scale(boundary), 1.0)
    cam_pos = at - np.c_[heading, np.zeros(len(at))] * CHASE_BACK_M * scale
    cam_pos[:, 2] += CHASE_UP_M * scale
    return frames, cam_pos


def framing_corners(boundary: ArrayLike, content_top: float | None = None) -> np.ndarray:
    """The eight points (8, 3) the still cameras must see: the boundary's corners grown by
    ``FRAMING_PAD`` about its centre, its top lowered to ``content_top`` (the highest drawn
    point, if known), since a tall empty sky above the content would only shrink it."""
    b = np.array(boundary, dtype=float)
    if content_top is not None:
        b[5] = min(b[5], max(content_top, b[2] + 1e-3))
    center = (b[:3] + b[3:]) / 2.0
    corners = np.array([[x, y, z] for x in b[0::3] for y in b[1::3] for z in b[2::3]])
    return center + (corners - center) * FRAMING_PAD
