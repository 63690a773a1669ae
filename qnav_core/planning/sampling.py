"""Free-space samplers: uniform, bridge (for narrow passages) and informed (Gammell et al. 2014).

Each draws candidates in batches with one vectorised free-space test and hands them out one at
a time, so that the per-sample cost is a list pop, not a numpy call.
"""

from __future__ import annotations

import numpy as np

from ..world.space import World

BATCH = 256

PASSAGE_REACH = 2.0
"""How far (metres) a passage run through a gap sample may extend each way."""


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
        self.bridge_fraction = bridge_fraction if world.n_blocks else 0.0
        self.bridge_sigma = bridge_sigma or max(2.0 * world.margin, 0.2)
        self._uniform: list = []
        self._bridge: list = []
        self.last_gap = None

    def _refill_uniform(self) -> None:
        w = self.world
        while not self._uniform:
            p = self.rng.uniform(w.bound_lo, w.bound_hi, size=(BATCH, 3))
            self._uniform = p[w.points_free(p)].tolist()

    def _refill_bridge(self) -> None:
        w = self.world
        # The first point of a bridge must be in collision: draw it inside the inflated blocks
        # (clipped to the boundary) directly, a block chosen by volume, instead of rejecting
        # uniform draws. Same distribution over the obstacles, far higher yield.
        lo = np.maximum(w.lo, w.map.boundary[:3])
        hi = np.minimum(w.hi, w.map.boundary[3:])
        volume = np.prod(np.maximum(hi - lo, 0.0), axis=1)
        if volume.sum() <= 0:
            self.bridge_fraction = 0.0
            return
        weights = volume / volume.sum()
        for _ in range(20):  # a map may have no narrow gaps at all: then give up quietly
            box = self.rng.choice(len(weights), size=4 * BATCH, p=weights)
            a = lo[box] + self.rng.random((4 * BATCH, 3)) * (hi[box] - lo[box])
            b = a + self.rng.normal(scale=self.bridge_sigma, size=a.shape)
            mid = 0.5 * (a + b)
            keep = ~w.points_free(a) & ~w.points_free(b) & w.points_free(mid)
            self._bridge = list(zip(mid[keep].tolist(), (b - a)[keep].tolist()))
            if self._bridge:
                return
        self.bridge_fraction = 0.0

    def sample(self) -> list[float]:
        """The next sample; ``last_gap`` is the bridge's direction across the gap when it came
        from the bridge test, else None."""
        self.last_gap = None
        if self.bridge_fraction and self.rng.random() < self.bridge_fraction:
            if not self._bridge:
                self._refill_bridge()
            if self._bridge:
                point, self.last_gap = self._bridge.pop()
                return point
        if not self._uniform:
            self._refill_uniform()
        return self._uniform.pop()

    def passages(self, point, gap) -> list[list[list[float]]]:
        """Free straight runs through a gap sample: along each principal axis across which the
        gap is not (the obstacles are axis-aligned boxes), the longest free segment through
        ``point`` (at most ``PASSAGE_REACH`` each way), as [end, point, end]. A run that leaves
        the gap on both sides is a ready-made way through it."""
        w = self.world
        p = np.asarray(point, dtype=float)
        step = max(0.02, 0.25 * w.margin)
        offsets = np.arange(1, int(PASSAGE_REACH / step) + 1) * step
        out = []
        for axis in np.argsort(np.abs(gap))[:2]:
            u = np.zeros(3)
            u[axis] = 1.0
            ends = []
            for sign in (1.0, -1.0):
                free = w.points_free(p + sign * offsets[:, None] * u)
                run = int(np.argmin(free)) if not free.all() else len(free)
                ends.append(p + sign * offsets[run - 1] * u if run > 0 else None)
            if ends[0] is None or ends[1] is None or not w.segment_free(ends[0], ends[1]):
                continue
            out.append([ends[0].tolist(), p.tolist(), ends[1].tolist()])
        return out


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
        radii = np.array([cost, np.sqrt(cost**2 - self.c_min**2), np.sqrt(cost**2 - self.c_min**2)])
        radii *= 0.5
        self._batch_cost = cost
        for _ in range(8):
            ball = self.rng.normal(size=(BATCH, 3))
            ball *= (self.rng.random(BATCH) ** (1 / 3) / np.linalg.norm(ball, axis=1))[:, None]
            p = self.center + (ball * radii) @ self.rotation.T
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
