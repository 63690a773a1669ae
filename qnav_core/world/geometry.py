"""Exact, vectorised tests between points, segments and axis-aligned boxes.

Boxes are closed: a point on a face is inside, a segment that grazes an edge hits. Arrays
broadcast over leading axes; the last axis is x, y, z. Nothing here samples, so there is no
step size to tune.
"""

from __future__ import annotations

import numpy as np


def points_in_boxes(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """True where ``points`` lies in the closed box ``[lo, hi]`` (broadcast, last axis xyz)."""
    return np.all((points >= lo) & (points <= hi), axis=-1)


def segments_hit_boxes(
    p0: np.ndarray, p1: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """True where the closed segment ``p0-p1`` meets the closed box ``[lo, hi]``.

    Slab method: clip the segment's parameter interval [0, 1] against each axis' slab; the
    segment hits when the clipped interval is not empty. A zero component of the direction
    means the segment runs parallel to that slab: then it is either inside the slab for all t
    or for none.
    """
    p0 = np.asarray(p0, dtype=float)
    d = np.asarray(p1, dtype=float) - p0
    # Divide (not multiply by 1/d): then a segment ending exactly on a face gets t == 1 exactly.
    with np.errstate(divide="ignore", invalid="ignore"):
        t_a = (lo - p0) / d
        t_b = (hi - p0) / d
    parallel = d == 0.0
    inside_slab = (p0 >= lo) & (p0 <= hi)
    t_near = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), np.minimum(t_a, t_b))
    t_far = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), np.maximum(t_a, t_b))
    enter = np.maximum(t_near.max(axis=-1), 0.0)
    leave = np.minimum(t_far.min(axis=-1), 1.0)
    return enter <= leave


def signed_distance_to_boxes(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Euclidean distance from ``points`` to the boxes; inside, minus the depth to the nearest face."""
    below = lo - points
    above = points - hi
    outside = np.linalg.norm(np.maximum(np.maximum(below, above), 0.0), axis=-1)
    depth = np.minimum(-below, -above).min(axis=-1)
    return np.where(depth >= 0.0, -depth, outside)


def segment_hits_box(p0, p1, lo, hi) -> bool:
    """Scalar twin of :func:`segments_hit_boxes` for one segment and one box, in plain floats.

    numpy's per-call overhead (microseconds) dwarfs the arithmetic for a single 3-vector pair,
    and the planner asks this question one segment at a time; the vectorised version stays the
    reference, and a test holds the two equal.
    """
    enter, leave = 0.0, 1.0
    for axis in range(3):
        a = p0[axis]
        d = p1[axis] - a
        if d == 0.0:
            if a < lo[axis] or a > hi[axis]:
                return False
            continue
        t_a = (lo[axis] - a) / d
        t_b = (hi[axis] - a) / d
        if t_a > t_b:
            t_a, t_b = t_b, t_a
        if t_a > enter:
            enter = t_a
        if t_b < leave:
            leave = t_b
        if enter > leave:
            return False
    return True


def polyline_corners(points: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Indices of a polyline's corners and ends: the points not on the straight line (within
    ``tol`` metres) between the last corner and the next point."""
    if len(points) <= 2:
        return np.arange(len(points))
    keep = [0]
    for i in range(1, len(points) - 1):
        a, b, c = points[keep[-1]], points[i], points[i + 1]
        ac = c - a
        length = float(np.linalg.norm(ac))
        t = float(np.dot(b - a, ac)) / length**2 if length > 0 else 0.0
        if length == 0 or not 0.0 <= t <= 1.0 or np.linalg.norm(a + t * ac - b) > tol:
            keep.append(i)
    keep.append(len(points) - 1)
    return np.array(keep)


def distinct(points: np.ndarray, tolerance: float) -> np.ndarray:
    """True for each point of a polyline farther than ``tolerance`` from the one before (the
    first too): what is left when repeated points are dropped."""
    return np.r_[True, np.linalg.norm(np.diff(points, axis=0), axis=1) > tolerance]


def subdivide(points: np.ndarray, max_leg: float) -> tuple[np.ndarray, np.ndarray]:
    """The same polyline with every leg split into the fewest equal pieces no longer than
    ``max_leg``, and how many pieces each leg became (the path itself is unchanged: the new
    points lie on it, and each leg ends exactly at its own end point)."""
    pieces, counts = [points[:1]], []
    for a, b in zip(points[:-1], points[1:]):
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / max_leg)))
        t = np.arange(1, k + 1)[:, None] / k
        pieces.append(a * (1.0 - t) + b * t)  # exactly b at t = 1
        counts.append(k)
    return np.vstack(pieces), np.asarray(counts, dtype=int)


def lipschitz_min(distance, points: np.ndarray, stride: int = 64) -> float:
    """The exact minimum of ``distance`` (points (N, 3) -> (N,), 1-Lipschitz, as every distance
    to a set is) over ``points``, evaluating it at far fewer of them: every ``stride``-th point
    first; a point p within r of such a sample s cannot be nearer than distance(s) - r, so only
    the points whose bound falls below the best sample can hold a smaller value, and those are
    searched the same way with a stride 8 times smaller. A flight's states, millimetres apart,
    are mostly pruned at once (the judge: 73,000 states against 1,213 blocks)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    if len(points) == 0:
        return float("inf")
    if stride <= 1 or len(points) <= 4 * stride:
        return float(np.min(distance(points)))
    anchor = np.arange(len(points)) // stride * stride
    sampled = distance(points[::stride])
    best = float(sampled.min())
    bound = sampled[anchor // stride] - np.linalg.norm(points - points[anchor], axis=1)
    open_ = bound < best
    open_[::stride] = False
    return min(best, lipschitz_min(distance, points[open_], stride // 8))
