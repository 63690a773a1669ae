"""Free-space samplers: uniform, bridge (for narrow passages) and informed (Gammell et al. 2014).

Each draws candidates in batches and hands them out one at a time, last first, so that the
per-sample cost is a list pop, not a numpy call. The uniform and bridge batches are tested
lazily (``_Lazy``): a first sample costs the test of a few candidates, not of the whole batch,
and every sample is the one the whole batch's test would have handed out.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..world.space import World

BATCH = 256

SINGLES = 8
"""Candidates of a batch tested one at a time first, in plain Python (``World.point_free``, a
few microseconds: a numpy test of even a handful of points costs tens), before the rest of the
batch is tested at once: a search that needs a sample or two pays for about as many tests."""

PASSAGE_REACH = 2.0
"""How far (metres) a passage run through a gap sample may extend each way."""


RAY_SINGLES = 4
"""Points of a passage's ray tested one at a time before the rest of the ray at once: most
rays through a gap sample leave free space within a few steps."""


def bridge_fraction_in(world: World, fraction: float) -> float:
    """The bridge fraction a sampler uses in ``world``: none without blocks (no gaps)."""
    return fraction if world.n_blocks else 0.0


def default_bridge_sigma(world: World) -> float:
    """The bridge test's Gaussian step, metres: twice the margin, at least 0.2 m."""
    return max(2.0 * world.margin, 0.2)


def passage_step(world: World) -> float:
    """The step of a passage's rays through a gap sample, metres (``FreeSampler.passages``)."""
    return max(0.02, 0.25 * world.margin)


def bridge_boxes(world: World) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Where a bridge's first point is drawn: the inflated blocks clipped to the boundary, and
    their volumes' cumulative shares (``Generator.choice``'s own cdf for p=weights); None when
    they hold no volume."""
    lo = np.maximum(world.lo, world.map.boundary[:3])
    hi = np.minimum(world.hi, world.map.boundary[3:])
    volume = np.prod(np.maximum(hi - lo, 0.0), axis=1)
    if volume.sum() <= 0:
        return None
    cdf = (volume / volume.sum()).cumsum()
    return lo, hi, cdf / cdf[-1]


class FreeSampler:
    """Samples of the world's free space from ``rng``.

    ``bridge_fraction`` of the samples come from the bridge test (Hsu et al. 2003): two points a
    short Gaussian step apart, both in collision, whose midpoint is free. Such midpoints sit in
    gaps between obstacles: the narrow passages that uniform samples almost never hit.
    """

    def __init__(self, world: World, rng: np.random.Generator, bridge_fraction: float = 0.1,
                 bridge_sigma: float | None = None):
        self.world = world
        self.rng = rng
        self.bridge_fraction = bridge_fraction_in(world, bridge_fraction)
        self.bridge_sigma = bridge_sigma or default_bridge_sigma(world)
        width = world.bound_hi - world.bound_lo
        self._box = (world.bound_lo, width, world.bound_lo.tolist(), width.tolist())
        """The free box as (lo, hi - lo), in arrays and in plain floats."""
        self._uniform: tuple[np.ndarray, _Lazy] | None = None
        self._bridge: tuple[np.ndarray, np.ndarray, _Lazy] | None = None
        self._blocks: tuple[np.ndarray, np.ndarray, np.ndarray] | None | bool = False
        """``bridge_boxes``' answer, once asked (False: not yet)."""
        self.last_gap = None

    def _next_uniform(self) -> list[float]:
        """The batch's next free candidate, drawing a new batch when none is left. A batch is
        ``rng.uniform(lo, hi)``'s draws, as that computes them (lo + (hi - lo) u, u from
        ``rng.random``), made into points only as they are tested."""
        w = self.world
        while True:  # a batch may hold no free point: then draw another
            if self._uniform is not None:
                u, batch = self._uniform
                k = batch.pop()
                if k is not None:
                    return _affine(self._box, u[k])
            u = self.rng.random((BATCH, 3))
            self._uniform = (u, _uniform_batch(w, self._box, u))

    def _boxes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``bridge_boxes`` of the world, made once."""
        if self._blocks is False:
            self._blocks = bridge_boxes(self.world)
        return self._blocks

    def _next_bridge(self) -> tuple[list[float], list[float]] | None:
        """The next bridge sample (midpoint, bridge vector), drawing up to 20 batches when none
        is left; None (and no more bridge samples) when they hold none."""
        if self._bridge is not None:
            mid, gap, batch = self._bridge
            k = batch.pop()
            if k is not None:
                return mid[k].tolist(), gap[k].tolist()
        # The first point of a bridge must be in collision: draw it inside the inflated blocks
        # (clipped to the boundary) directly, a block chosen by volume, instead of rejecting
        # uniform draws. Same distribution over the obstacles, far higher yield.
        boxes = self._boxes()
        if boxes is None:
            self.bridge_fraction = 0.0
            return None
        lo, hi, cdf = boxes
        for _ in range(20):  # a map may have no narrow gaps at all: then give up quietly
            # rng.choice(len(cdf), size=n, p=weights) without its checks: the same draws.
            box = cdf.searchsorted(self.rng.random(4 * BATCH), side="right")
            a = lo[box] + self.rng.random((4 * BATCH, 3)) * (hi[box] - lo[box])
            b = a + self.rng.normal(scale=self.bridge_sigma, size=a.shape)
            mid = 0.5 * (a + b)
            batch = _bridge_batch(self.world, a, b, mid)
            self._bridge = (mid, b - a, batch)
            k = batch.pop()
            if k is not None:
                return mid[k].tolist(), (b[k] - a[k]).tolist()
        self.bridge_fraction = 0.0
        self._bridge = None
        return None

    def sample(self) -> list[float]:
        """The next sample; ``last_gap`` is the bridge's direction across the gap when it came
        from the bridge test, else None."""
        self.last_gap = None
        if self.bridge_fraction and self.rng.random() < self.bridge_fraction:
            bridge = self._next_bridge()
            if bridge is not None:
                point, self.last_gap = bridge
                return point
        return self._next_uniform()

    def passages(self, point, gap) -> list[list[list[float]]]:
        """Free straight runs through a gap sample: along each principal axis across which the
        gap is not (the obstacles are axis-aligned boxes), the longest free segment through
        ``point`` (at most ``PASSAGE_REACH`` each way), as [end, point, end]. A run that leaves
        the gap on both sides is a ready-made way through it."""
        w = self.world
        p = [float(v) for v in point]
        step = passage_step(w)
        count = int(PASSAGE_REACH / step)
        out = []
        for axis in np.argsort(np.abs(gap))[:2].tolist():
            ends = [self._ray_end(p, axis, sign, step, count) for sign in (1.0, -1.0)]
            if ends[0] is None or ends[1] is None or not w.segment_free(ends[0], ends[1]):
                continue
            out.append([ends[0], p, ends[1]])
        return out

    def _ray_end(self, p: list[float], axis: int, sign: float, step: float, count: int
                 ) -> list[float] | None:
        """The last free point p + sign k step e_axis (k = 1..count) before the ray's first one in
        collision (None: that is its first): the first ``RAY_SINGLES`` tested one at a time,
        the rest at once. Each point is computed as p + (sign k step) e_axis in arrays would
        be (the other coordinates plus (sign k step) 0.0), so the ends are those of one
        vectorised test of the whole ray."""
        w = self.world

        def at(k: int) -> list[float]:
            d = sign * (k * step)
            return [p[j] + d * (1.0 if j == axis else 0.0) for j in range(3)]

        run = 0
        for k in range(1, min(count, RAY_SINGLES) + 1):
            if not w.point_free(at(k)):
                return at(run) if run else None
            run = k
        if count > RAY_SINGLES:
            u = np.zeros(3)
            u[axis] = 1.0
            offsets = np.arange(RAY_SINGLES + 1, count + 1) * step
            free = w.points_free(np.asarray(p) + sign * offsets[:, None] * u)
            run = RAY_SINGLES + (int(np.argmin(free)) if not free.all() else len(free))
        return at(run)


class _Lazy:
    """Which of a batch's ``n`` candidates pass a test, handed out from the last: the last
    ``SINGLES`` candidates are tested one at a time (``one(k)``), the rest at once
    (``many(start, stop)``) when they are reached, so the answers are those of one test of the
    whole batch, at the cost of the few tests needed."""

    def __init__(self, n: int, one: Callable[[int], bool], many: Callable[[int, int], np.ndarray]):
        self.untested = n
        self.one, self.many = one, many
        self.singles = SINGLES
        self.ready: list[int] = []
        """Passed candidates of the rest, ascending (popped from the end)."""

    def pop(self) -> int | None:
        """The next passing candidate's index (None: the batch holds no more)."""
        while self.singles and self.untested:
            self.singles -= 1
            self.untested -= 1
            if self.one(self.untested):
                return self.untested
        if not self.ready and self.untested:
            self.ready = np.flatnonzero(self.many(0, self.untested)).tolist()
            self.untested = 0
        return self.ready.pop() if self.ready else None


def _uniform_batch(world: World, box: tuple, u: np.ndarray) -> _Lazy:
    """The free ones among the points lo + (hi - lo) u of ``box`` (``_affine``)."""
    return _Lazy(len(u), lambda k: world.point_free(_affine(box, u[k])),
                 lambda s, e: world.points_free(box[0] + box[1] * u[s:e]))


def _bridge_batch(world: World, a: np.ndarray, b: np.ndarray, mid: np.ndarray) -> _Lazy:
    """The bridges among the candidates a-b (``_bridged``)."""
    return _Lazy(len(a), lambda k: _bridged_one(world, a, b, mid, k),
                 lambda s, e: _bridged(world, a[s:e], b[s:e], mid[s:e]))


def _affine(box: tuple, u: np.ndarray) -> list[float]:
    """lo + (hi - lo) u for one draw, in plain floats: the same operations, the same point."""
    lo, width = box[2], box[3]
    x, y, z = u.tolist()
    return [lo[0] + width[0] * x, lo[1] + width[1] * y, lo[2] + width[2] * z]


def _bridged(world: World, a: np.ndarray, b: np.ndarray, mid: np.ndarray) -> np.ndarray:
    """The bridge test: both ends in collision, the midpoint free (the midpoint's test first:
    it fails most often, so the ends are tested for a few candidates only)."""
    keep = world.points_free(mid)
    k = np.flatnonzero(keep)
    if k.size:
        keep[k] = ~world.points_free(a[k]) & ~world.points_free(b[k])
    return keep


def _bridged_one(world: World, a: np.ndarray, b: np.ndarray, mid: np.ndarray, k: int) -> bool:
    """``_bridged`` for candidate ``k`` alone."""
    return (world.point_free(mid[k].tolist()) and not world.point_free(a[k].tolist())
            and not world.point_free(b[k].tolist()))


class InformedSampler:
    """Uniform samples of free space inside the prolate spheroid with foci ``start`` and ``goal``
    and transverse diameter ``cost``: the only points that can shorten a path of that cost."""

    def __init__(self, world: World, rng: np.random.Generator, start, goal):
        self.world = world
        self.rng = rng
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self.c_min = float(np.linalg.norm(self.goal - self.start))
        self.center = 0.5 * (self.start + self.goal)
        self.rotation = _rotation_to(self.goal - self.start)
        self._batch: list = []
        self._batch_cost = np.inf

    def sample(self, cost: float) -> list[float] | None:
        """A sample for the current best ``cost``, or None when the spheroid holds no free space
        that these draws found (the caller falls back to uniform sampling)."""
        if not self._batch or cost < 0.99 * self._batch_cost:
            self._refill(cost)
        return self._batch.pop() if self._batch else None

    def _refill(self, cost: float) -> None:
        w = self.world
        cost = max(cost, self.c_min * (1 + 1e-9))
        r = np.sqrt(cost * cost - self.c_min * self.c_min)  # products: libm's pow can be an ulp off
        radii = np.array([cost, r, r])
        radii *= 0.5
        self._batch_cost = cost
        rotation = self.rotation
        for _ in range(8):
            ball = self.rng.normal(size=(BATCH, 3))
            # Each sum in a stated order and each cube root by libm's pow (numpy's own loops
            # and BLAS order them as their build chooses), as the compiled refinement does.
            b0, b1, b2 = ball[:, 0], ball[:, 1], ball[:, 2]
            roots = np.array([u ** (1 / 3) for u in self.rng.random(BATCH).tolist()])
            ball *= (roots / np.sqrt(b0 * b0 + b1 * b1 + b2 * b2))[:, None]
            q = ball * radii
            q0, q1, q2 = q[:, 0], q[:, 1], q[:, 2]
            p = np.column_stack([c + (q0 * rotation[i, 0] + q1 * rotation[i, 1] + q2 * rotation[i, 2])
                                 for i, c in enumerate(self.center.tolist())])
            p = p[w.points_free(p)]
            if len(p):
                self._batch = p.tolist()
                return
        self._batch = []


def _rotation_to(direction: np.ndarray) -> np.ndarray:
    """A rotation matrix whose first column is the unit vector along ``direction``."""
    norm = np.linalg.norm(direction)
    if norm == 0:
        return np.eye(3)
    a = direction / norm
    helper = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
    b = np.cross(a, helper)
    b /= np.linalg.norm(b)
    c = np.cross(a, b)
    return np.column_stack([a, b, c])
