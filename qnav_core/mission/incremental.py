"""The verdict of a flight that is kept after a map edit, recomputed from the changed blocks only.

``judge`` asks every flown state's distance to every block (0.35 s on the city's 1,213 blocks
and 74,000 states). After an edit that moves, adds or removes a few blocks, almost all of that is
unchanged, so ``VerdictCache`` keeps, per flight, what the judge found and a lower bound of the
states' distance to the blocks over each run of ``CHUNK`` consecutive states:

- removing a block only raises a distance, so a lower bound stays a lower bound;
- an added block's distance is asked for every state (one block: 74,000 cheap evaluations);
- the minimum is then found by branch and bound: only the chunks whose lower bound is below the
  best value found so far are evaluated exactly (against every block of the new map), and their
  exact minimum becomes their bound for the next edit.

The result equals ``judge`` on the new map exactly (same distance functions on the same
numbers, the same minimum), as the tests hold on random edits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..flight.simulate import FlightLog
from ..world.endpoints import resting_blocks
from ..world.free_spaces import FreeSpaces
from ..world.geometry import points_in_boxes, segments_hit_boxes, signed_distance_to_boxes
from ..world.maps import Map

CHUNK = 32
"""Consecutive flown states that share one lower bound of their distance to the blocks."""

BOUND_SLACK_M = 1e-9
"""Taken off each Lipschitz lower bound so that rounding can never make it exceed the truth."""

SCREEN_PAD_M = 1e-6
"""Padding of the bounding-box screen before an exact segment test (far above float error)."""


@dataclass(frozen=True)
class BlockEdit:
    """How the blocks of ``new`` differ from ``old`` by geometry (a recolour is no change):
    ``removed`` indexes ``old``'s blocks, ``added`` ``new``'s; ``old_to_new`` maps each kept old
    block to its index in ``new`` (-1 for a removed one)."""

    removed: np.ndarray
    added: np.ndarray
    old_to_new: np.ndarray

    @property
    def changed(self) -> bool:
        return bool(self.removed.size or self.added.size)


def block_edit(old: Map, new: Map) -> BlockEdit:
    """Match blocks by their six coordinates (a multiset match: duplicates pair in order)."""
    free_rows: dict[tuple, list[int]] = {}
    for k, row in enumerate(map(tuple, new.blocks.tolist())):
        free_rows.setdefault(row, []).append(k)
    old_to_new = np.full(old.n_blocks, -1, dtype=np.int64)
    for k, row in enumerate(map(tuple, old.blocks.tolist())):
        matches = free_rows.get(row)
        if matches:
            old_to_new[k] = matches.pop(0)
    used = np.zeros(new.n_blocks, dtype=bool)
    used[old_to_new[old_to_new >= 0]] = True
    return BlockEdit(np.flatnonzero(old_to_new < 0), np.flatnonzero(~used), old_to_new)


def _distance_to_boxes(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Signed distance from each point to the nearest of a few boxes (+inf for none), by the
    same formula the clearance index uses (so that equal inputs give equal numbers)."""
    best = np.full(len(points), np.inf)
    for box_lo, box_hi in zip(lo, hi):
        np.minimum(best, signed_distance_to_boxes(points, box_lo, box_hi), out=best)
    return best


def _in_boxes(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) True where a point lies in any of a few closed boxes."""
    inside = np.zeros(len(points), dtype=bool)
    for box_lo, box_hi in zip(lo, hi):
        inside |= points_in_boxes(points, box_lo, box_hi)
    return inside


def segments_hit_any(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray
                     ) -> np.ndarray:
    """(N,) True where segment a-b meets any of a few closed boxes: the slab test only on the
    segments whose bounding box, padded by ``SCREEN_PAD_M``, overlaps the box (the slab test's
    rounding can call a segment that ends a hair short of a face a hit)."""
    hit = np.zeros(len(a), dtype=bool)
    if len(lo) == 0 or len(a) == 0:
        return hit
    seg_lo, seg_hi = np.minimum(a, b) - SCREEN_PAD_M, np.maximum(a, b) + SCREEN_PAD_M
    for box_lo, box_hi in zip(lo, hi):
        near = np.flatnonzero((seg_lo <= box_hi).all(axis=1) & (seg_hi >= box_lo).all(axis=1))
        if near.size:
            hit[near[segments_hit_boxes(a[near], b[near], box_lo, box_hi)]] = True
    return hit


def checked_states(curve_free: np.ndarray) -> np.ndarray:
    """The judge's checked stretch: from the first state free in the curve world to the last."""
    checked = np.zeros(len(curve_free), dtype=bool)
    if curve_free.any():
        first, last = np.flatnonzero(curve_free)[[0, -1]]
        checked[first:last + 1] = True
    return checked


@dataclass
class VerdictCache:
    """What one flight's verdict in one map found, kept so that the next edit's is incremental
    (see the module docstring). Arrays are per state (N), per step (N - 1) or per chunk."""

    curve_free: np.ndarray
    segment_ok: np.ndarray
    boundary: np.ndarray
    """Each state's distance to the raw boundary walls (an edit keeps the boundary)."""
    lower: np.ndarray
    """Per chunk: a lower bound of its states' signed distance to the map's raw blocks."""

    @classmethod
    def of(cls, spaces: FreeSpaces, flight: FlightLog) -> VerdictCache:
        """The full computation, once per flight: the judge's masks and the chunks' bounds
        from one distance query at each chunk's middle state (Lipschitz: minus its reach)."""
        pos = flight.pos
        curve_free = spaces.curve.points_free(pos)
        checked = checked_states(curve_free)
        both = checked[:-1] & checked[1:]
        segment_ok = np.ones(len(pos) - 1, dtype=bool)
        segment_ok[both] = spaces.judged.segments_free(pos[:-1][both], pos[1:][both])
        rest = ~both
        segment_ok[rest] = spaces.legs.segments_free(pos[:-1][rest], pos[1:][rest])
        starts = np.arange(0, len(pos), CHUNK)
        middle = np.minimum(starts + CHUNK // 2, len(pos) - 1)
        reach = np.maximum.reduceat(
            np.linalg.norm(pos - np.repeat(pos[middle], np.diff(np.r_[starts, len(pos)]), axis=0),
                           axis=1), starts)
        centre_distance, _ = spaces.judged.nearest_obstacle(pos[middle])
        return cls(curve_free, segment_ok, spaces.judged.boundary_distance(pos),
                   centre_distance - reach - BOUND_SLACK_M)


@dataclass(frozen=True)
class IncrementalVerdict:
    """The judge's numbers on the new map and the cache for the edit after it."""

    collision: bool
    min_clearance_m: float
    first_collision_s: float | None
    cache: VerdictCache


def _new_curve_free(cache: VerdictCache, spaces: FreeSpaces, pos: np.ndarray,
                    added_lo: np.ndarray, added_hi: np.ndarray) -> np.ndarray:
    """The new curve world's ``points_free``: a state free before stays so unless an added
    block covers it; one not free before is asked again (the few of the end legs)."""
    margin = spaces.margins.curve
    free = cache.curve_free.copy()
    was = np.flatnonzero(free)
    free[was[_in_boxes(pos[was], added_lo - margin, added_hi + margin)]] = False
    again = np.flatnonzero(~cache.curve_free)
    if again.size:
        free[again] = spaces.curve.points_free(pos[again])
    return free


def _new_segment_ok(cache: VerdictCache, spaces: FreeSpaces, pos: np.ndarray,
                    checked: np.ndarray, added_lo: np.ndarray, added_hi: np.ndarray
                    ) -> np.ndarray:
    """The judge's per-step verdict in the new worlds: a step that was fine in the same world
    (judged or legs) is tested against the added blocks only, every other one again in full."""
    old_both = checked_states(cache.curve_free)
    old_both = old_both[:-1] & old_both[1:]
    both = checked[:-1] & checked[1:]
    ok = cache.segment_ok.copy()
    a, b = pos[:-1], pos[1:]
    for in_judged, margin in ((True, spaces.margins.judged), (False, spaces.margins.body)):
        same = np.flatnonzero(ok & (both == old_both) & (both == in_judged))
        ok[same[segments_hit_any(a[same], b[same], added_lo - margin, added_hi + margin)]] = False
    again = np.flatnonzero(~cache.segment_ok | (both != old_both))
    if again.size:
        judged_part, legs_part = again[both[again]], again[~both[again]]
        ok[judged_part] = spaces.judged.segments_free(a[judged_part], b[judged_part])
        ok[legs_part] = spaces.legs.segments_free(a[legs_part], b[legs_part])
    return ok


def _chunk_states(chunks: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The state indices of ``chunks`` (concatenated) and where each chunk's run starts."""
    starts = chunks * CHUNK
    counts = np.minimum(starts + CHUNK, n) - starts
    offsets = np.r_[0, np.cumsum(counts)[:-1]]
    return np.repeat(starts - offsets, counts) + np.arange(counts.sum()), offsets


def _exact_chunks(spaces: FreeSpaces, pos: np.ndarray, checked: np.ndarray,
                  boundary: np.ndarray, chunks: np.ndarray, best: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Per chunk of ``chunks``: min(its judge clearance before the half-size, ``best``) and a
    lower bound of its states' distance to the raw blocks, exact below ``best``. Only the
    blocks whose gap to the chunk's bounding box is below ``best`` (or zero) are asked: the
    others are at least ``best`` away from every state of the chunk, and outside it."""
    index, offsets = _chunk_states(chunks, len(pos))
    points = pos[index]
    owner = np.repeat(np.arange(len(chunks)), np.diff(np.r_[offsets, len(index)]))
    box_lo = np.minimum.reduceat(points, offsets)
    box_hi = np.maximum.reduceat(points, offsets)
    blocks = spaces.map.blocks
    lo, hi = blocks[:, :3], blocks[:, 3:]
    gap = np.maximum(np.maximum(lo[None] - box_hi[:, None], box_lo[:, None] - hi[None]), 0.0)
    gap = np.sqrt((gap**2).sum(axis=2))
    pair_chunk, pair_block = np.nonzero((gap < best) | (gap == 0.0))  # 0: a state may be inside
    raw = np.full(len(index), best)
    legs = np.full(len(index), best)
    resting = np.zeros(len(blocks), dtype=bool)
    resting[list(resting_blocks(spaces.supports))] = True
    for k in np.unique(pair_block).tolist():
        states = np.flatnonzero(np.isin(owner, pair_chunk[pair_block == k]))
        d = signed_distance_to_boxes(points[states], lo[k], hi[k])
        np.minimum.at(raw, states, d)
        if not resting[k]:
            np.minimum.at(legs, states, d)
    value = np.where(checked[index], np.minimum(raw, boundary[index]), legs)
    return (np.minimum(np.minimum.reduceat(value, offsets), best),
            np.minimum(np.minimum.reduceat(raw, offsets), best))


def _branch_and_bound(spaces: FreeSpaces, pos: np.ndarray, checked: np.ndarray,
                      boundary: np.ndarray, lower: np.ndarray, best: float
                      ) -> tuple[float, np.ndarray]:
    """The exact minimum clearance: ``best`` is a value some state attains or exceeds (an upper
    bound); chunks whose bound is below it are evaluated, lowest first, in growing batches."""
    lower = lower.copy()
    order = np.argsort(lower, kind="stable")
    done = 0
    batch = 4
    while done < len(order) and lower[order[done]] < best:
        todo = order[done:done + batch]
        todo = todo[lower[todo] < best]
        value, raw = _exact_chunks(spaces, pos, checked, boundary, todo, best)
        best = min(best, float(value.min()))
        lower[todo] = raw
        done += len(todo) if len(todo) == batch else len(order)
        batch *= 4
    return best, lower


def incremental_verdict(cache: VerdictCache, edit: BlockEdit, spaces: FreeSpaces,
                        flight: FlightLog) -> IncrementalVerdict:
    """``judge(spaces, flight)`` on the edited map, from ``cache`` (the previous map's)."""
    pos = flight.pos
    blocks = spaces.map.blocks[edit.added]
    added_lo, added_hi = blocks[:, :3], blocks[:, 3:]
    curve_free = _new_curve_free(cache, spaces, pos, added_lo, added_hi)
    checked = checked_states(curve_free)
    segment_ok = _new_segment_ok(cache, spaces, pos, checked, added_lo, added_hi)
    to_added = _distance_to_boxes(pos, added_lo, added_hi)
    upper = np.where(checked, np.minimum(cache.boundary, to_added), to_added)
    starts = np.arange(0, len(pos), CHUNK)
    lower = np.minimum(cache.lower, np.minimum.reduceat(to_added, starts))
    best, lower = _branch_and_bound(spaces, pos, checked, cache.boundary, lower,
                                    float(upper.min()))
    clearance = best - spaces.margins.body
    collided = ~segment_ok
    return IncrementalVerdict(
        collision=bool(collided.any() or clearance < 0.0), min_clearance_m=float(clearance),
        first_collision_s=float(flight.t[np.flatnonzero(collided)[0]]) if collided.any() else None,
        cache=VerdictCache(curve_free, segment_ok, cache.boundary, lower))
