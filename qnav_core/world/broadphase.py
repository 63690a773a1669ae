"""A uniform grid over boxes, so that a query touches only the boxes near it.

Every box is registered in each cell its closed extent overlaps (cells are found with the same
``floor`` for boxes, points and segment pieces, so a point on a face and the box agree on the
cell). Cell lists are stored as one CSR pair of arrays, so that gathering the boxes of many
cells is a handful of numpy calls, not a Python loop.

Memory is bounded by design, whatever the boxes: at most ``MAX_CELLS`` cells, and at most
``max(MAX_ENTRIES, n)`` (cell, box) entries for n boxes. A box that would lie in more than
``max(EVERYWHERE_MIN_CELLS, cells / 8)`` cells (a slab across the map) is kept in one
``everywhere`` list, a candidate of every query, instead of in every cell; if the other boxes
would still make more entries than that, the cell size doubles until they do not (with one
cell, there is one entry per box). Building takes about 100 bytes per entry (a few int64
arrays of that length): at most about 100 max(MAX_ENTRIES, n) + 16 MAX_CELLS bytes, some
110 MB for maps of up to a million blocks.

A segment is cut into pieces no longer than half a cell; each piece's bounding box, padded by a
rounding allowance, spans at most two cells per axis, so the up to eight cells of each piece
cover the segment. That over-covers the
cells a segment really crosses by a small constant factor, which the exact test then settles.
"""

from __future__ import annotations

import numpy as np

MAX_CELLS = 262_144
"""Upper bound on grid cells (2**18), to keep memory small on huge, sparse maps."""

MAX_ENTRIES = 1 << 20
"""Upper bound on (cell, box) entries (for n boxes, ``max(MAX_ENTRIES, n)``): the cell size
grows until the boxes fit (module docstring)."""

EVERYWHERE_MIN_CELLS = 64
"""A box in more cells than this and than an eighth of all cells goes in the everywhere list."""


def _ragged_arange(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Concatenate ``arange(s, s + c)`` for each start and count, without a Python loop."""
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offsets = np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + (np.arange(total) - offsets)


class UniformGrid:
    """Boxes ``[lo_i, hi_i]`` bucketed into cubic cells over the domain ``[domain_lo, domain_hi]``."""

    def __init__(
        self,
        lo: np.ndarray,
        hi: np.ndarray,
        domain_lo: np.ndarray,
        domain_hi: np.ndarray,
        cell_size: float | None = None,
    ):
        self.lo = np.asarray(lo, dtype=float).reshape(-1, 3)
        self.hi = np.asarray(hi, dtype=float).reshape(-1, 3)
        self.origin = np.asarray(domain_lo, dtype=float)
        span = np.maximum(np.asarray(domain_hi, dtype=float) - self.origin, 1e-9)
        if cell_size is None:
            cell_size = self._default_cell_size(span)
        # Never more than MAX_CELLS cells, whatever the boxes.
        cell_size = max(cell_size, float(np.prod(span) / MAX_CELLS) ** (1.0 / 3.0))
        self._span = span
        self._set_cell_size(cell_size)
        counts = self._cell_counts()
        huge = counts > max(EVERYWHERE_MIN_CELLS, int(np.prod(self.shape)) // 8)
        self.everywhere = np.flatnonzero(huge)
        """Boxes that are candidates of every query (kept in no cell)."""
        self._gridded = np.flatnonzero(~huge)
        cap = max(MAX_ENTRIES, len(self.lo))
        while int(counts[self._gridded].sum()) > cap and self.shape.max() > 1:
            self._set_cell_size(2.0 * self.cell_size)
            counts = self._cell_counts()
        # Rounding allowance for segment pieces: far above float error, far below a cell.
        self._pad = 1e-9 * (1.0 + float(np.abs(self.origin).max() + span.max()))
        self._build()

    def _set_cell_size(self, cell_size: float) -> None:
        self.cell_size = float(cell_size)
        self.shape = np.maximum(np.ceil(self._span / self.cell_size).astype(np.int64), 1)
        self._strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1], dtype=np.int64)

    def _cell_counts(self) -> np.ndarray:
        """How many cells each box would be registered in at the current cell size."""
        if len(self.lo) == 0:
            return np.zeros(0, dtype=np.int64)
        return (self.cell_index(self.hi) - self.cell_index(self.lo) + 1).prod(axis=1)

    @property
    def n_entries(self) -> int:
        """(cell, box) entries stored: what the memory bound counts."""
        return len(self.cell_boxes)

    def _default_cell_size(self, span: np.ndarray) -> float:
        """About the size of a typical box (geometric mean of its sides): then a box lies in a few
        cells and a cell holds a few boxes."""
        if len(self.lo) == 0:
            return float(span.max())
        sides = np.maximum(self.hi - self.lo, 1e-6)
        return float(np.median(np.exp(np.log(sides).mean(axis=1))))

    def cell_index(self, points: np.ndarray) -> np.ndarray:
        """Integer cell coordinates (..., 3) of points, clipped to the grid."""
        idx = np.floor((points - self.origin) / self.cell_size).astype(np.int64)
        return np.clip(idx, 0, self.shape - 1)

    def _build(self) -> None:
        n_cells = int(np.prod(self.shape))
        self._origin_list = self.origin.tolist()
        self._shape_list = self.shape.tolist()
        self._top_list = (self.shape - 1).tolist()
        self._everywhere_set = frozenset(self.everywhere.tolist())
        if len(self._gridded) == 0:
            self.cell_start = np.zeros(n_cells + 1, dtype=np.int64)
            self.cell_boxes = np.zeros(0, dtype=np.int64)
            self._cell_lists = {}
            return
        first = self.cell_index(self.lo[self._gridded])
        last = self.cell_index(self.hi[self._gridded])
        extent = last - first + 1
        counts = extent.prod(axis=1)
        slot_of = np.repeat(np.arange(len(counts)), counts)
        box_of = self._gridded[slot_of]
        local = _ragged_arange(np.zeros(len(counts), dtype=np.int64), counts)
        ext = extent[slot_of]
        iz = local % ext[:, 2]
        iy = (local // ext[:, 2]) % ext[:, 1]
        ix = local // (ext[:, 2] * ext[:, 1])
        cells = (np.stack([ix, iy, iz], axis=1) + first[slot_of]) @ self._strides
        order = np.argsort(cells, kind="stable")
        self.cell_boxes = box_of[order]
        self.cell_start = np.searchsorted(cells[order], np.arange(n_cells + 1))
        # The same lists as a dict of tuples (non-empty cells only), for scalar queries.
        occupied = np.flatnonzero(np.diff(self.cell_start))
        boxes = self.cell_boxes.tolist()
        starts = self.cell_start.tolist()
        self._cell_lists = {c: tuple(boxes[starts[c] : starts[c + 1]]) for c in occupied.tolist()}

    @property
    def pad(self) -> float:
        """The rounding allowance by which queries pad what they cover (far above float error
        at the map's scale, far below a cell)."""
        return self._pad

    def boxes_near(self, lo, hi, max_cells: int) -> set[int] | None:
        """Scalar query: ids of boxes registered in the cells that the box ``[lo, hi]`` overlaps
        (padded by the rounding allowance), or None if that is more than ``max_cells`` cells
        (then a batch query is cheaper). Plain Python, for one small query at a time."""
        pad, h, origin, top = self._pad, self.cell_size, self._origin_list, self._top_list
        first, last = [0, 0, 0], [0, 0, 0]
        count = 1
        for axis in range(3):
            a = int((lo[axis] - pad - origin[axis]) // h)
            b = int((hi[axis] + pad - origin[axis]) // h)
            t = top[axis]
            a = 0 if a < 0 else (t if a > t else a)
            b = 0 if b < 0 else (t if b > t else b)
            first[axis], last[axis] = a, b
            count *= b - a + 1
        if count > max_cells:
            return None
        sy, sz = self._shape_list[1] * self._shape_list[2], self._shape_list[2]
        lists = self._cell_lists
        found: set[int] = set(self._everywhere_set)
        for i in range(first[0], last[0] + 1):
            for j in range(first[1], last[1] + 1):
                base = i * sy + j * sz
                for k in range(first[2], last[2] + 1):
                    ids = lists.get(base + k)
                    if ids:
                        found.update(ids)
        return found

    def boxes_in_cells(self, cells: np.ndarray, everywhere: bool = True
                       ) -> tuple[np.ndarray, np.ndarray]:
        """For flat cell ids, the (position in ``cells``, box id) pairs of every box they hold
        (with the everywhere list's, unless ``everywhere`` is False)."""
        starts = self.cell_start[cells]
        counts = self.cell_start[cells + 1] - starts
        owner = np.repeat(np.arange(len(cells)), counts)
        boxes = self.cell_boxes[_ragged_arange(starts, counts)]
        if everywhere and len(self.everywhere):
            owner = np.concatenate([owner, np.repeat(np.arange(len(cells)), len(self.everywhere))])
            boxes = np.concatenate([boxes, np.tile(self.everywhere, len(cells))])
        return owner, boxes

    def point_candidates(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(point index, box id) pairs: every box that could contain each point."""
        cells = self.cell_index(points) @ self._strides
        return self.boxes_in_cells(cells)

    def segment_candidates(self, p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(segment index, box id) pairs, without repeats: every box that could meet each segment."""
        length = np.linalg.norm(p1 - p0, axis=1)
        pieces = np.maximum(np.ceil(2.0 * length / self.cell_size).astype(np.int64), 1)
        seg_of = np.repeat(np.arange(len(p0)), pieces)
        k = _ragged_arange(np.zeros(len(pieces), dtype=np.int64), pieces)
        n = pieces[seg_of][:, None].astype(float)
        a = p0[seg_of] + (p1 - p0)[seg_of] * (k[:, None] / n)
        b = p0[seg_of] + (p1 - p0)[seg_of] * ((k[:, None] + 1) / n)
        first = self.cell_index(np.minimum(a, b) - self._pad)
        last = self.cell_index(np.maximum(a, b) + self._pad)
        corners = np.array([[i, j, m] for i in (0, 1) for j in (0, 1) for m in (0, 1)])
        cell_xyz = np.minimum(first[:, None, :] + corners[None], last[:, None, :])
        cells = cell_xyz @ self._strides  # (pieces, 8)
        keys = np.unique(seg_of[:, None] * int(np.prod(self.shape)) + cells)
        seg, cell = np.divmod(keys, int(np.prod(self.shape)))
        owner, boxes = self.boxes_in_cells(cell, everywhere=False)
        owner = seg[owner]
        if len(self.everywhere):  # once per segment, not once per cell
            owner = np.concatenate([owner, np.repeat(np.arange(len(p0)), len(self.everywhere))])
            boxes = np.concatenate([boxes, np.tile(self.everywhere, len(p0))])
        pairs = np.unique(owner * len(self.lo) + boxes) if len(self.lo) else boxes
        return np.divmod(pairs, max(len(self.lo), 1))
