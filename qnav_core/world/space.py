"""The planning world: a map's obstacles inflated by a margin, so that the drone is a point.

Frames and units: world frame, z up, metres. Inflation is a Minkowski sum with a cube of
half-side ``margin`` (every block grows by ``margin`` on every side, the boundary shrinks by it).
Free space is *open*: a point on the surface of an inflated block, or on the shrunk boundary, is
in collision, as the course's rules say touching counts.

A map's raw obstacles are built once (``Obstacles``: the clearance index shared by every margin);
each margin's inflated free space is derived from them and cached, and this module is the only
one that makes a ``World``: the rest of qnav asks ``Obstacles`` or ``free_spaces.FreeSpaces``.
Without a margin, a World takes ``margins.default_margin`` (the one statement of that rule).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ..base.errors import WorldError
from .broadphase import UniformGrid
from .geometry import (
    lipschitz_min,
    points_in_boxes,
    segment_hits_box,
    segments_hit_boxes,
    signed_distance_to_boxes,
)
from .maps import Map
from .margins import default_margin

LEG_WIDENING_TOLERANCE_M = 1e-3
"""How much further than its half-size the body may cross the boundary on an end leg: the
tolerance within which a point rests on a surface (``endpoints.SURFACE_TOLERANCE_M``)."""

_SCALAR_MAX_CELLS = 64
"""Above this many grid cells a single segment's candidates come from one vectorised
bounding-box screen of every block instead of the grid's cells."""

_SCALAR_ALL_BOXES = 32
"""With this few blocks, the scalar paths screen them all by bounding box (a few comparisons
each: cheaper than asking the grid, whose cell walk costs about 10 us per segment)."""

_BRUTE_POINT_PAIRS = 2048
"""Up to this many point/block pairs, ``points_free`` tests every pair at once: seven numpy
calls against the grid's dozen (measured break-even: 128 points on the building's 11 blocks;
the samplers' first chunks of 8 points cost half as much this way)."""

_BRUTE_SEGMENT_PAIRS = 1024
"""Up to this many segment/block pairs (and more than one segment), ``segments_free`` tests
every pair at once instead of asking the grid (the same exact test on a superset of the
grid's candidates, so the same answers). Measured: 32 segments on the window's 4 blocks 70
against 188 us, on the building's 11 107 against 197 us, 8 on the forest's 79 117 against
126 us; past about 1,400 pairs the grid wins (128 segments on the maze: 363 against 271 us).
The shortening's line-of-sight passes ask in such batches."""

_PAIR_CHUNK = 200_000
"""Segment/box pairs tested at once when no broad phase prunes them (bounds memory)."""


def _is_real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def check_map(map_: Map) -> None:
    """WorldError, naming the map and the box, for what ``maps.read_map`` never gives but a
    ``Map`` built directly can hold: boxes of the wrong shape, coordinates that are not finite
    (or whose differences are not), a block whose corners are out of order."""
    if not isinstance(map_, Map):
        raise WorldError(f"a world is made from a Map, not {type(map_).__name__}")
    source, boundary, blocks = map_.source, map_.boundary, map_.blocks
    if boundary.shape != (6,) or blocks.ndim != 2 or blocks.shape[1] != 6:
        raise WorldError(f"{source}: the boundary needs 6 numbers and each block 6 (shapes"
                         f" {boundary.shape} and {blocks.shape})")
    with np.errstate(over="ignore", invalid="ignore"):
        boundary_ok = np.isfinite(boundary).all() and np.isfinite(boundary[3:] - boundary[:3]).all()
        blocks_ok = np.isfinite(blocks).all(axis=1) & np.isfinite(blocks[:, 3:] - blocks[:, :3]).all(axis=1)
    if not boundary_ok:
        raise WorldError(f"{source}: the boundary {format_point(boundary)} is not finite")
    if not blocks_ok.all():
        k = int(np.flatnonzero(~blocks_ok)[0])
        raise WorldError(f"{source}: {map_.block_label(k)} {format_point(blocks[k])} is not finite")
    reversed_ = np.flatnonzero((blocks[:, :3] > blocks[:, 3:]).any(axis=1))
    if reversed_.size:
        k = int(reversed_[0])
        raise WorldError(f"{source}: {map_.block_label(k)} {format_point(blocks[k])} has a minimum"
                         " above its maximum")


def _in_any_box(points: np.ndarray, lo_t: np.ndarray, hi_t: np.ndarray) -> np.ndarray:
    """(N,) True where a point lies in any closed box (``lo_t``, ``hi_t``: the corners as
    (3, B) rows): ``points_in_boxes`` over every pair as (N, B) comparisons axis by axis,
    since numpy's reductions over a last axis of 3 cost more than the comparisons."""
    x, y, z = points[:, 0, None], points[:, 1, None], points[:, 2, None]
    return ((x >= lo_t[0]) & (x <= hi_t[0]) & (y >= lo_t[1]) & (y <= hi_t[1])
            & (z >= lo_t[2]) & (z <= hi_t[2])).any(axis=1)


def format_point(p) -> str:
    return "(" + ", ".join(f"{float(v):g}" for v in p) + ")"


class World:
    """Free-space queries on a map inflated by ``margin`` metres; all queries are vectorised.

    ``margin``: the argument, else ``margins.default_margin(map_)``.
    ``broad_phase=False`` tests every block on every query (for benchmarks and references).
    """

    def __init__(self, map_: Map, margin: float | None = None, *, broad_phase: bool = True,
                 obstacles: Obstacles | None = None):
        check_map(map_)
        own = obstacles is None
        self.obstacles = Obstacles(map_) if own else obstacles
        if margin is None:
            margin = default_margin(map_)
        if not _is_real(margin) or not np.isfinite(margin) or margin < 0:
            raise WorldError(f"{map_.source}: margin must be a finite number >= 0, got {str(margin):.40}")
        self.map = map_
        self.margin = float(margin)
        self.bound_lo = map_.boundary[:3] + self.margin
        self.bound_hi = map_.boundary[3:] - self.margin
        if np.any(self.bound_lo >= self.bound_hi):
            size = map_.boundary[3:] - map_.boundary[:3]
            raise WorldError(
                f"{map_.source}: a margin of {self.margin:g} m leaves no free space inside the"
                f" boundary ({' x '.join(f'{s:g}' for s in size)} m)"
            )
        self.lo = map_.blocks[:, :3] - self.margin
        self.hi = map_.blocks[:, 3:] + self.margin
        # Plain lists of the same numbers for the scalar fast paths.
        self._bound_lists = (self.bound_lo.tolist(), self.bound_hi.tolist())
        self._box_lists = (self.lo.tolist(), self.hi.tolist())
        self._lo_t, self._hi_t = self.lo.T.copy(), self.hi.T.copy()
        self.grid = (
            UniformGrid(self.lo, self.hi, map_.boundary[:3], map_.boundary[3:])
            if broad_phase and len(self.lo)
            else None
        )
        if own and broad_phase:  # a world made directly is its own obstacles' at its margin
            self.obstacles.adopt(self)

    @property
    def n_blocks(self) -> int:
        return len(self.lo)

    # ------------------------------------------------------------------ points and segments

    def inside_boundary(self, points: np.ndarray) -> np.ndarray:
        """True where points lie strictly inside the shrunk boundary."""
        points = np.asarray(points, dtype=float)
        return np.all((points > self.bound_lo) & (points < self.bound_hi), axis=-1)

    def points_free(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) points -> (N,) True where free: inside the boundary, outside every inflated block."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        free = self.inside_boundary(points)
        if self.n_blocks == 0:
            return free
        if self.grid is not None and len(points) * self.n_blocks <= _BRUTE_POINT_PAIRS:
            return free & ~_in_any_box(points, self._lo_t, self._hi_t)
        if self.grid is None:
            inside = np.zeros(len(points), dtype=bool)
            for start in range(0, len(points), max(1, _PAIR_CHUNK // self.n_blocks)):
                chunk = points[start : start + max(1, _PAIR_CHUNK // self.n_blocks)]
                inside[start : start + len(chunk)] = points_in_boxes(
                    chunk[:, None, :], self.lo[None], self.hi[None]
                ).any(axis=1)
            return free & ~inside
        owner, box = self.grid.point_candidates(points)
        hit = points_in_boxes(points[owner], self.lo[box], self.hi[box])
        free[owner[hit]] = False
        return free

    def point_free(self, point) -> bool:
        """One point: plain-Python fast path (see ``segment_free``)."""
        x, y, z = (float(v) for v in point)
        (lx, ly, lz), (hx, hy, hz) = self._bound_lists
        if not (lx < x < hx and ly < y < hy and lz < z < hz):
            return False
        if self.n_blocks == 0:
            return True
        if self.grid is None:
            return bool(self.points_free(np.array([[x, y, z]]))[0])
        lo, hi = self._box_lists
        if self.n_blocks <= _SCALAR_ALL_BOXES:
            boxes = zip(lo, hi)
        else:
            boxes = ((lo[k], hi[k]) for k in self.grid.boxes_near([x, y, z], [x, y, z], 8))
        for low, high in boxes:
            if low[0] <= x <= high[0] and low[1] <= y <= high[1] and low[2] <= z <= high[2]:
                return False
        return True

    def segment_candidates(self, p0, p1) -> np.ndarray:
        """Indices of the blocks the broad phase hands to the exact test for one segment."""
        if self.grid is None:
            return np.arange(self.n_blocks)
        _, boxes = self.grid.segment_candidates(
            np.asarray(p0, dtype=float)[None], np.asarray(p1, dtype=float)[None]
        )
        return boxes

    def segments_free(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(N, 3), (N, 3) -> (N,) True where the closed segment p0-p1 lies in free space.

        Exact: the boundary is convex, so a segment stays inside it when both ends do; each
        candidate block is then tested with the slab method.
        """
        p0 = np.atleast_2d(np.asarray(p0, dtype=float))
        p1 = np.atleast_2d(np.asarray(p1, dtype=float))
        p0, p1 = np.broadcast_arrays(p0, p1)
        free = self.inside_boundary(p0) & self.inside_boundary(p1)
        todo = np.flatnonzero(free)
        if todo.size == 0 or self.n_blocks == 0:
            return free
        a, b = p0[todo], p1[todo]
        if self.grid is None or 1 < len(todo) <= _BRUTE_SEGMENT_PAIRS // self.n_blocks:
            blocked = np.zeros(len(todo), dtype=bool)
            step = max(1, _PAIR_CHUNK // self.n_blocks)
            for start in range(0, len(todo), step):
                sl = slice(start, start + step)
                blocked[sl] = segments_hit_boxes(
                    a[sl, None, :], b[sl, None, :], self.lo[None], self.hi[None]
                ).any(axis=1)
        else:
            seg, box = self.grid.segment_candidates(a, b)
            hit = segments_hit_boxes(a[seg], b[seg], self.lo[box], self.hi[box])
            blocked = np.zeros(len(todo), dtype=bool)
            blocked[seg[hit]] = True
        free[todo[blocked]] = False
        return free

    def segment_free(self, p0, p1) -> bool:
        """One segment: plain-Python fast path when it spans few grid cells (the planner's case)."""
        a = p0 if type(p0) is list else [float(v) for v in p0]
        b = p1 if type(p1) is list else [float(v) for v in p1]
        (lx, ly, lz), (hx, hy, hz) = self._bound_lists
        x0, x1 = (a[0], b[0]) if a[0] < b[0] else (b[0], a[0])
        y0, y1 = (a[1], b[1]) if a[1] < b[1] else (b[1], a[1])
        z0, z1 = (a[2], b[2]) if a[2] < b[2] else (b[2], a[2])
        if not (lx < x0 and x1 < hx and ly < y0 and y1 < hy and lz < z0 and z1 < hz):
            return False
        if self.grid is None:
            return not self.n_blocks or bool(self.segments_free(np.array([a]), np.array([b]))[0])
        # The segment's bounding box, padded by the grid's rounding allowance: a block farther
        # than that from it cannot meet it, and the slab test agrees (the padding is far above
        # its rounding), so screening them out changes no answer.
        pad = self.grid.pad
        x0, y0, z0, x1, y1, z1 = x0 - pad, y0 - pad, z0 - pad, x1 + pad, y1 + pad, z1 + pad
        lo, hi = self._box_lists
        if self.n_blocks <= _SCALAR_ALL_BOXES:
            for low, high in zip(lo, hi):
                if (low[0] > x1 or high[0] < x0 or low[1] > y1 or high[1] < y0
                        or low[2] > z1 or high[2] < z0):
                    continue
                if segment_hits_box(a, b, low, high):
                    return False
            return True
        candidates = self.grid.boxes_near([x0, y0, z0], [x1, y1, z1], _SCALAR_MAX_CELLS)
        if candidates is None:
            return self._long_segment_free(a, b, [x0, y0, z0], [x1, y1, z1])
        for box in candidates:
            if segment_hits_box(a, b, lo[box], hi[box]):
                return False
        return True

    def _long_segment_free(self, a: list, b: list, seg_lo: list, seg_hi: list) -> bool:
        """A segment across many grid cells (RRT-Connect's long reach on a large map): one
        vectorised bounding-box screen of every block, then the exact test on the few left
        (about 40 us on the city's 1,213 blocks, against 500 us through the grid's pieces)."""
        near = np.flatnonzero((self.lo <= seg_hi).all(axis=1) & (self.hi >= seg_lo).all(axis=1))
        if near.size == 0:
            return True
        lo, hi = self._box_lists
        if near.size <= 16:
            return not any(segment_hits_box(a, b, lo[k], hi[k]) for k in near.tolist())
        return not segments_hit_boxes(np.array(a), np.array(b), self.lo[near], self.hi[near]).any()

    def path_free(self, waypoints: np.ndarray) -> bool:
        """True when every leg of a polyline is free."""
        waypoints = np.asarray(waypoints, dtype=float)
        if len(waypoints) == 1:
            return self.point_free(waypoints[0])
        return bool(self.segments_free(waypoints[:-1], waypoints[1:]).all())

    # --------------------------------------------------------------------------- clearance

    @property
    def _raw_index(self) -> _BoxIndex:
        return self.obstacles.raw_index

    @cached_property
    def _inflated_index(self):
        return _BoxIndex(self.lo, self.hi)

    def nearest_obstacle(
        self, points: np.ndarray, *, inflated: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (metres, negative inside) from each point to the nearest block, and
        that block's index (-1 and +inf on a map without blocks). Raw blocks unless ``inflated``.
        Exact outside all blocks; inside overlapping blocks it is the deepest single block's depth."""
        index = self._inflated_index if inflated else self._raw_index
        return index.nearest(np.atleast_2d(np.asarray(points, dtype=float)))

    def clearance(
        self, points: np.ndarray, *, inflated: bool = False, boundary: bool = False
    ) -> np.ndarray:
        """Distance from each point to the nearest block (and the boundary walls if asked)."""
        distance, _ = self.nearest_obstacle(points, inflated=inflated)
        if boundary:
            distance = np.minimum(distance, self.boundary_distance(points, inflated=inflated))
        return distance

    def min_clearance(self, points: np.ndarray, *, boundary: bool = False) -> float:
        """``clearance(points, boundary=boundary).min()``, exactly, from a fraction of the
        distance queries (``geometry.lipschitz_min``); +inf for no points."""
        return lipschitz_min(lambda p: self.clearance(p, boundary=boundary), points)

    def boundary_distance(self, points: np.ndarray, *, inflated: bool = False) -> np.ndarray:
        """Distance from each point to the nearest boundary wall, positive inside."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        lo = self.bound_lo if inflated else self.map.boundary[:3]
        hi = self.bound_hi if inflated else self.map.boundary[3:]
        return np.minimum(points - lo, hi - points).min(axis=1)

    # ------------------------------------------------------------------------- validation


class Obstacles:
    """A map's raw obstacles, built once: the clearance index that every margin shares, and each
    margin's inflated free space (a ``World``), made on first use and kept."""

    def __init__(self, map_: Map):
        self.map = map_
        self._worlds: dict[float, World] = {}
        self._legs: dict[tuple[float, tuple[int, ...]], World] = {}

    @cached_property
    def raw_index(self) -> _BoxIndex:
        return _BoxIndex(self.map.blocks[:, :3], self.map.blocks[:, 3:])

    def adopt(self, world: World) -> None:
        """Keep ``world`` (made from this map, with the broad phase) as the free space at its
        margin, so that a problem posed in a world made directly (``PlanningProblem.in_world``)
        does not build that world a second time."""
        self._worlds.setdefault(world.margin, world)

    def free_space(self, margin: float) -> World:
        """The world inflated by ``margin`` metres (the same object for the same margin)."""
        key = float(margin)
        world = self._worlds.get(key)
        if world is None:
            world = self._worlds[key] = World(self.map, key, obstacles=self)
        return world

    def legs(self, body_half_size: float, resting_on: tuple[int, ...] = ()) -> World:
        """The world the end legs are judged in: the raw blocks grown by the drone's half-size,
        without the blocks it rests on (their indices), and the boundary widened so that the
        body may touch or cross it by its own half-size plus ``widening_tolerance``."""
        key = (float(body_half_size), tuple(sorted(set(resting_on))))
        world = self._legs.get(key)
        if world is None:
            keep = np.ones(self.map.n_blocks, dtype=bool)
            keep[list(key[1])] = False
            m = self.map
            widen = 2.0 * key[0] + LEG_WIDENING_TOLERANCE_M
            relaxed = Map(boundary=m.boundary + np.r_[-widen, -widen, -widen, widen, widen, widen],
                          blocks=m.blocks[keep], colors=m.colors[keep], source=m.source,
                          block_lines=tuple(np.asarray(m.block_lines)[keep].tolist()))
            world = self._legs[key] = World(relaxed, key[0])
        return world


class _BoxIndex:
    """Nearest-box queries: a KD-tree over box centres, made exact by a bound on box size.

    The distance to a box is at least the distance to its centre minus its half-diagonal, so
    after a first guess ``d`` from the nearest few centres, only centres within ``d`` plus the
    largest half-diagonal can hold a nearer box. Boxes much larger than the typical one would
    widen that ball for everyone: they are kept apart and always tested directly.
    """

    FIRST_GUESS = 8

    def __init__(self, lo: np.ndarray, hi: np.ndarray):
        self.lo, self.hi = lo, hi
        radius = 0.5 * np.linalg.norm(hi - lo, axis=1)
        big = radius > 4.0 * np.median(radius) if len(radius) else np.zeros(0, dtype=bool)
        self.big = np.flatnonzero(big)
        self.small = np.flatnonzero(~big)
        self.reach = float(radius[self.small].max()) if self.small.size else 0.0
        from scipy.spatial import cKDTree  # on first use: a map check needs no scipy

        self.tree = cKDTree(0.5 * (lo + hi)[self.small]) if self.small.size else None

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(points)
        best = np.full(n, np.inf)
        best_box = np.full(n, -1, dtype=np.int64)

        def offer(owner: np.ndarray, boxes: np.ndarray) -> None:
            d = signed_distance_to_boxes(points[owner], self.lo[boxes], self.hi[boxes])
            order = np.lexsort((d, owner))
            owner, d, boxes = owner[order], d[order], boxes[order]
            first = np.r_[True, owner[1:] != owner[:-1]] if owner.size else owner.astype(bool)
            o, dd, bb = owner[first], d[first], boxes[first]
            better = dd < best[o]
            best[o[better]] = dd[better]
            best_box[o[better]] = bb[better]

        if self.big.size:
            offer(np.repeat(np.arange(n), self.big.size), np.tile(self.big, n))
        if self.tree is not None:
            k = min(self.FIRST_GUESS, self.small.size)
            _, nn = self.tree.query(points, k=k)
            nn = np.asarray(nn).reshape(n, k)
            offer(np.repeat(np.arange(n), k), self.small[nn.ravel()])
            lists = self.tree.query_ball_point(points, np.maximum(best, 0.0) + self.reach)
            counts = np.fromiter((len(item) for item in lists), dtype=np.int64, count=n)
            if counts.sum():
                flat = np.fromiter(
                    (i for item in lists for i in item), dtype=np.int64, count=int(counts.sum())
                )
                offer(np.repeat(np.arange(n), counts), self.small[flat])
        return best, best_box
