"""The planners compiled with numba, each search in one kernel call: RRT-Connect whole
(``rrt_connect``: sampler, bridge test, passages, both trees, EXTEND and CONNECT, restarts) and
informed RRT*'s refinement (``rrt_star_refine``: the first solution entered node by node, goal
bias, the informed spheroid, connect with parent choice and rewiring, the stop rules).

The plain twins are ``rrt_connect.py`` and ``rrt_star.py`` with ``sampling``, ``common.connect``,
``tree.Tree``, ``neighbors.NearestNeighbors`` and ``World``'s scalar queries: this module repeats
their arithmetic operation for operation and draws from the same ``numpy.random.Generator`` in
the same order (numba's generator methods advance the caller's own bit generator and give
numpy's numbers), so that a seed grows the same trees (``tests/core/test_planner_kernel.py``).
Free space is the same exact rule: strictly inside the shrunk boundary, outside every closed
inflated block, the candidate blocks handed out by the world's own grid as ``World`` asks it.
Nearest neighbours and radius queries give the twin's answers (the first of the smallest
squared distances, summed x, y, z): a scan of RRT-Connect's trees, a grid of the RRT* tree's.

The kernel returns to Python only at its end: every ``CHECK_EVERY`` iterations it calls ``tick``
(in object mode) so that the caller's ``Budget`` checks the clock and reports progress. All
functions live in this one file because numba's cache is keyed on the source of the file that
defines the cached entry point, not on its callees' files (``flight/kernel.py`` says the same).
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numba import njit, objmode

SEARCH = threading.local()
"""``SEARCH.budget``: the search under way in this thread (its ``Budget``, with ``label``),
set by ``compiled.py`` around a kernel call; the kernel reaches it through ``tick``,
``out_of_time`` and ``clock`` (the add-on plans in threads: a kernel's callbacks run in the
thread that called it)."""

CHECK_EVERY = 8
"""Iterations between two budget checks (a check costs a call into Python, about 2 us)."""

BATCH = 256
"""``sampling.BATCH``: uniform candidates per draw (and 4 x this many bridge candidates)."""

BRIDGE_TRIES = 20
"""``sampling.FreeSampler._next_bridge``'s batches drawn before bridges are given up."""

ITERATIONS_STOP, SOLVED, BUDGET_STOP = 0, 1, 2
"""How a search ended (the kernel's first return value)."""


def tick(iteration: int, nodes: int, best: float) -> bool:
    """The budget check the kernel calls (in object mode): True to stop."""
    search = getattr(SEARCH, "budget", None)
    if search is None:
        return False
    label = SEARCH.label
    cost = f"best {best:.2f} m" if best < math.inf else "no path yet"
    return search.exhausted(iteration, lambda: f"{label}: {nodes:,} nodes, {cost}")


def out_of_time() -> bool:
    """``Budget.out_of_time`` of the search under way (object mode)."""
    search = getattr(SEARCH, "budget", None)
    return bool(search is not None and search.out_of_time())


def clock() -> float:
    """Seconds since the search under way began (object mode), for its cost history."""
    search = getattr(SEARCH, "budget", None)
    return float(search.elapsed()) if search is not None else 0.0


# ------------------------------------------------------------------------------ free space


SCREEN_ALL_BLOCKS = 32
"""``space._SCALAR_ALL_BOXES``: with this few blocks every one is screened by its box."""
GRID_MAX_CELLS = 64
"""``space._SCALAR_MAX_CELLS``: a segment over more grid cells screens every block instead."""
# The world's grid (``broadphase.UniformGrid``) in two arrays: ``bounds`` holds the shrunk
# boundary (6), the grid's origin (3), cell size and rounding allowance; ``index`` its shape (3),
# the everywhere list's and the entries' counts, then cell_start, cell_boxes and everywhere.
ORIGIN, CELL, PAD = 6, 9, 10


@njit(cache=False)
def _floor_cell(value, origin, size, cells):
    """The cell of a coordinate on a row of ``cells`` cells of ``size`` from ``origin``: its
    floor, as ``UniformGrid.cell_index`` computes it, clipped to the row."""
    k = math.floor((value - origin) / size)
    return 0 if k < 0 else (cells - 1 if k > cells - 1 else int(k))


@njit(cache=False)
def _grid_cell(bounds, index, value, axis):
    """The world grid's cell along ``axis`` of a coordinate."""
    return _floor_cell(value, bounds[ORIGIN + axis], bounds[CELL], index[axis])


@njit(cache=False)
def _box_contains(lo, hi, k, x, y, z):
    return lo[k, 0] <= x <= hi[k, 0] and lo[k, 1] <= y <= hi[k, 1] and lo[k, 2] <= z <= hi[k, 2]


@njit(cache=False)
def _point_free(x, y, z, bounds, lo, hi, index):
    """``World.point_free``: strictly inside the shrunk boundary, in no closed box (the blocks
    of the grid cells within the rounding allowance of the point, as ``UniformGrid.boxes_near``
    hands them; every block where there are few or no grid)."""
    if not (bounds[0] < x < bounds[3] and bounds[1] < y < bounds[4] and bounds[2] < z < bounds[5]):
        return False
    if lo.shape[0] <= SCREEN_ALL_BLOCKS or index[0] == 0:
        for k in range(lo.shape[0]):
            if _box_contains(lo, hi, k, x, y, z):
                return False
        return True
    pad = bounds[PAD]
    ny, nz, n_every, entries = index[1], index[2], index[3], index[4]
    cells = index[0] * ny * nz
    starts, boxes = 5, 5 + cells + 1
    every = boxes + entries
    for e in range(n_every):
        if _box_contains(lo, hi, index[every + e], x, y, z):
            return False
    for i in range(_grid_cell(bounds, index, x - pad, 0), _grid_cell(bounds, index, x + pad, 0) + 1):
        for j in range(_grid_cell(bounds, index, y - pad, 1), _grid_cell(bounds, index, y + pad, 1) + 1):
            for m in range(_grid_cell(bounds, index, z - pad, 2),
                           _grid_cell(bounds, index, z + pad, 2) + 1):
                c = (i * ny + j) * nz + m
                for q in range(index[starts + c], index[starts + c + 1]):
                    if _box_contains(lo, hi, index[boxes + q], x, y, z):
                        return False
    return True


@njit(cache=False)
def _hits_box(a0, a1, a2, b0, b1, b2, lo, hi, k):
    """``geometry.segment_hits_box`` for box ``k``: the slab method, in the twin's order."""
    enter, leave = 0.0, 1.0
    for axis in range(3):
        a = a0 if axis == 0 else (a1 if axis == 1 else a2)
        b = b0 if axis == 0 else (b1 if axis == 1 else b2)
        d = b - a
        if d == 0.0:
            if a < lo[k, axis] or a > hi[k, axis]:
                return False
            continue
        t_a = (lo[k, axis] - a) / d
        t_b = (hi[k, axis] - a) / d
        if t_a > t_b:
            t_a, t_b = t_b, t_a
        if t_a > enter:
            enter = t_a
        if t_b < leave:
            leave = t_b
        if enter > leave:
            return False
    return True


@njit(cache=False)
def _screened_hit(a0, a1, a2, b0, b1, b2, x0, y0, z0, x1, y1, z1, lo, hi, k):
    """Block ``k`` meets the segment: its box meets the segment's padded box, and the slab test."""
    if (lo[k, 0] > x1 or hi[k, 0] < x0 or lo[k, 1] > y1 or hi[k, 1] < y0
            or lo[k, 2] > z1 or hi[k, 2] < z0):
        return False
    return _hits_box(a0, a1, a2, b0, b1, b2, lo, hi, k)


@njit(cache=False)
def _segment_free(a0, a1, a2, b0, b1, b2, bounds, lo, hi, index):
    """``World.segment_free``: both ends strictly inside the boundary, then by the slab method
    every block that the grid's cells under the segment's padded box hold (as
    ``UniformGrid.boxes_near`` hands them), or every block where there are few, no grid, or
    more than ``GRID_MAX_CELLS`` cells to visit; each screened by its box first."""
    x0, x1 = (a0, b0) if a0 < b0 else (b0, a0)
    y0, y1 = (a1, b1) if a1 < b1 else (b1, a1)
    z0, z1 = (a2, b2) if a2 < b2 else (b2, a2)
    if not (bounds[0] < x0 and x1 < bounds[3] and bounds[1] < y0 and y1 < bounds[4]
            and bounds[2] < z0 and z1 < bounds[5]):
        return False
    pad = bounds[PAD]
    x0, y0, z0, x1, y1, z1 = x0 - pad, y0 - pad, z0 - pad, x1 + pad, y1 + pad, z1 + pad
    if lo.shape[0] > SCREEN_ALL_BLOCKS and index[0] > 0:
        hit = _grid_hit(a0, a1, a2, b0, b1, b2, x0, y0, z0, x1, y1, z1, bounds, lo, hi, index)
        if hit >= 0:
            return hit == 0
    for k in range(lo.shape[0]):
        if _screened_hit(a0, a1, a2, b0, b1, b2, x0, y0, z0, x1, y1, z1, lo, hi, k):
            return False
    return True


@njit(cache=False)
def _grid_hit(a0, a1, a2, b0, b1, b2, x0, y0, z0, x1, y1, z1, bounds, lo, hi, index):
    """Whether a block of the grid's cells under the padded box [x0, x1] x ... meets the
    segment: 1 or 0, or -1 where that is more than ``GRID_MAX_CELLS`` cells (then every block
    is screened instead, as ``World._long_segment_free`` does)."""
    pad = bounds[PAD]
    first_i, last_i = _grid_cell(bounds, index, x0 - pad, 0), _grid_cell(bounds, index, x1 + pad, 0)
    first_j, last_j = _grid_cell(bounds, index, y0 - pad, 1), _grid_cell(bounds, index, y1 + pad, 1)
    first_m, last_m = _grid_cell(bounds, index, z0 - pad, 2), _grid_cell(bounds, index, z1 + pad, 2)
    if (last_i - first_i + 1) * (last_j - first_j + 1) * (last_m - first_m + 1) > GRID_MAX_CELLS:
        return -1
    ny, nz, n_every, entries = index[1], index[2], index[3], index[4]
    starts, boxes = 5, 5 + index[0] * ny * nz + 1
    every = boxes + entries
    for e in range(n_every):
        if _screened_hit(a0, a1, a2, b0, b1, b2, x0, y0, z0, x1, y1, z1, lo, hi, index[every + e]):
            return 1
    for i in range(first_i, last_i + 1):
        for j in range(first_j, last_j + 1):
            for m in range(first_m, last_m + 1):
                c = (i * ny + j) * nz + m
                for q in range(index[starts + c], index[starts + c + 1]):
                    if _screened_hit(a0, a1, a2, b0, b1, b2, x0, y0, z0, x1, y1, z1, lo, hi,
                                     index[boxes + q]):
                        return 1
    return 0


@njit(cache=False)
def _free_between(p, q, bounds, lo, hi, index):
    return _segment_free(p[0], p[1], p[2], q[0], q[1], q[2], bounds, lo, hi, index)


# ------------------------------------------------------------------------------- the trees


@njit(cache=False)
def _room(pos, parent, n, extra):
    """The trees' arrays with room for ``extra`` more nodes in either tree (doubled as needed)."""
    need = max(n[0], n[1]) + extra
    if need <= pos.shape[1]:
        return pos, parent
    size = pos.shape[1]
    while size < need:
        size *= 2
    grown = np.empty((2, size, 3))
    grown_parent = np.empty((2, size), dtype=np.int64)
    for t in range(2):
        grown[t, : n[t]] = pos[t, : n[t]]
        grown_parent[t, : n[t]] = parent[t, : n[t]]
    return grown, grown_parent


@njit(cache=False)
def _add(pos, parent, n, t, x, y, z, up):
    """Node (x, y, z) under ``up`` in tree ``t`` (room made beforehand); its index."""
    i = n[t]
    pos[t, i, 0], pos[t, i, 1], pos[t, i, 2] = x, y, z
    parent[t, i] = up
    n[t] = i + 1
    return i


@njit(cache=False)
def _nearest(pos, n, t, x, y, z):
    """``NearestNeighbors.nearest`` by a scan: the first of the smallest squared distances,
    summed as the twin sums them."""
    best, best_d2 = 0, np.inf
    for i in range(n[t]):
        dx, dy, dz = pos[t, i, 0] - x, pos[t, i, 1] - y, pos[t, i, 2] - z
        d2 = dx * dx + dy * dy + dz * dz
        if d2 < best_d2:
            best, best_d2 = i, d2
    return best


@njit(cache=False)
def _connect_points(a0, a1, a2, tx, ty, tz, step, max_points, bounds, lo, hi, index):
    """``common.connect``: points every ``step`` from (a0, a1, a2) toward the target (the last
    one the target itself when reached), stopping before the first step that collides and
    after ``max_points``. Returns the points (an (m, 3) array, m >= 0)."""
    d0, d1, d2 = tx - a0, ty - a1, tz - a2
    length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if length == 0.0 or not math.isfinite(length) or not step > 0.0:
        return np.empty((0, 3))
    n_full = int(length // step)
    capped = n_full > max_points
    if capped:
        n_full = max_points
    count = n_full
    if not capped and (n_full == 0 or length - n_full * step > 1e-9):
        count += 1
    points = np.empty((count, 3))
    for k in range(1, n_full + 1):
        f = k * step / length
        points[k - 1, 0], points[k - 1, 1], points[k - 1, 2] = a0 + d0 * f, a1 + d1 * f, a2 + d2 * f
    if not capped:  # the last point is the target itself
        points[count - 1, 0], points[count - 1, 1], points[count - 1, 2] = tx, ty, tz
    if _segment_free(a0, a1, a2, points[count - 1, 0], points[count - 1, 1],
                     points[count - 1, 2], bounds, lo, hi, index):
        return points
    keep = 0
    p0, p1, p2 = a0, a1, a2
    for k in range(count):
        if not _segment_free(p0, p1, p2, points[k, 0], points[k, 1], points[k, 2],
                             bounds, lo, hi, index):
            break
        keep = k + 1
        p0, p1, p2 = points[k, 0], points[k, 1], points[k, 2]
    return points[:keep]


@njit(cache=False)
def _grow(pos, parent, n, t, tx, ty, tz, step, max_points, bounds, lo, hi, index):
    """``rrt_connect._extend``: CONNECT tree ``t``'s nearest node toward the target. Returns
    (arrays, last node added or -1, reached)."""
    node = _nearest(pos, n, t, tx, ty, tz)
    points = _connect_points(pos[t, node, 0], pos[t, node, 1], pos[t, node, 2], tx, ty, tz, step,
                             max_points, bounds, lo, hi, index)
    if len(points) == 0:
        return pos, parent, -1, False
    pos, parent = _room(pos, parent, n, len(points))
    last = node
    for k in range(len(points)):
        last = _add(pos, parent, n, t, points[k, 0], points[k, 1], points[k, 2], last)
    reached = pos[t, last, 0] == tx and pos[t, last, 1] == ty and pos[t, last, 2] == tz
    return pos, parent, last, reached


@njit(cache=False)
def _extend_once(pos, parent, n, t, tx, ty, tz, reach, bounds, lo, hi, index):
    """``rrt_connect._extend_once``: one step of at most ``reach`` toward the target. Returns
    (arrays, node added or -1)."""
    node = _nearest(pos, n, t, tx, ty, tz)
    o0, o1, o2 = pos[t, node, 0], pos[t, node, 1], pos[t, node, 2]
    d0, d1, d2 = tx - o0, ty - o1, tz - o2
    distance = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if distance == 0.0:
        return pos, parent, -1
    if distance > reach:
        f = reach / distance
        p0, p1, p2 = o0 + d0 * f, o1 + d1 * f, o2 + d2 * f
    else:
        p0, p1, p2 = tx, ty, tz
    if not _segment_free(o0, o1, o2, p0, p1, p2, bounds, lo, hi, index):
        return pos, parent, -1
    pos, parent = _room(pos, parent, n, 1)
    return pos, parent, _add(pos, parent, n, t, p0, p1, p2, node)


@njit(cache=False)
def _chain(pos, parent, t, node):
    """Tree ``t``'s nodes from its root to ``node``, root first."""
    length, i = 0, node
    while i >= 0:
        length += 1
        i = parent[t, i]
    out = np.empty((length, 3))
    i = node
    for k in range(length - 1, -1, -1):
        out[k] = pos[t, i]
        i = parent[t, i]
    return out


@njit(cache=False)
def _meet(pos, parent, n, a, node, reach, max_points, bounds, lo, hi, index):
    """``_TwoTrees.meet``: CONNECT the other tree toward node ``node`` of tree ``a``. Returns
    (arrays, path or an empty array)."""
    b = 1 - a
    pos, parent, joined, reached = _grow(pos, parent, n, b, pos[a, node, 0], pos[a, node, 1],
                                         pos[a, node, 2], reach, max_points, bounds, lo, hi, index)
    if not reached:
        return pos, parent, np.empty((0, 3))
    end0, end1 = (node, joined) if a == 0 else (joined, node)
    head = _chain(pos, parent, 0, end0)
    tail = _chain(pos, parent, 1, end1)
    path = np.empty((len(head) + len(tail) - 1, 3))
    path[: len(head)] = head
    for k in range(len(tail) - 1):
        path[len(head) + k] = tail[len(tail) - 2 - k]
    return pos, parent, path


# ----------------------------------------------------------------------------- the sampler


@njit(cache=False)
def _bridged(a, b, mid, k, bounds, lo, hi, index):
    """``sampling._bridged_one``: the midpoint free, both ends in collision."""
    return (_point_free(mid[k, 0], mid[k, 1], mid[k, 2], bounds, lo, hi, index)
            and not _point_free(a[k, 0], a[k, 1], a[k, 2], bounds, lo, hi, index)
            and not _point_free(b[k, 0], b[k, 1], b[k, 2], bounds, lo, hi, index))


@njit(cache=False)
def _bridge_batch(rng, clo, chi, cdf, sigma):
    """``FreeSampler._next_bridge``'s draws: a box by volume, a point in it, a Gaussian step."""
    m = 4 * BATCH
    u = rng.random(m)
    box = np.empty(m, dtype=np.int64)
    for i in range(m):  # cdf.searchsorted(u, side="right")
        low, high = 0, len(cdf)
        while low < high:
            middle = (low + high) // 2
            if cdf[middle] <= u[i]:
                low = middle + 1
            else:
                high = middle
        box[i] = low
    r = rng.random((m, 3))
    a = np.empty((m, 3))
    for i in range(m):
        for j in range(3):
            a[i, j] = clo[box[i], j] + r[i, j] * (chi[box[i], j] - clo[box[i], j])
    b = a + rng.normal(0.0, sigma, (m, 3))
    mid = 0.5 * (a + b)
    return a, b, mid


@njit(cache=False)
def _ray_end(p, axis, sign, step, count, out, bounds, lo, hi, index):
    """``FreeSampler._ray_end`` into ``out``: the last free point p + sign k step e_axis before
    the ray's first blocked one; False when that is the first."""
    run = 0
    for k in range(1, count + 1):
        d = sign * (k * step)
        x = p[0] + d * (1.0 if axis == 0 else 0.0)
        y = p[1] + d * (1.0 if axis == 1 else 0.0)
        z = p[2] + d * (1.0 if axis == 2 else 0.0)
        if not _point_free(x, y, z, bounds, lo, hi, index):
            break
        run = k
    if run == 0:
        return False
    d = sign * (run * step)
    for j in range(3):
        out[j] = p[j] + d * (1.0 if axis == j else 0.0)
    return True


@njit(cache=False)
def _add_passages(p, gap, step, count, passages, n_passages, bounds, lo, hi, index):
    """``FreeSampler.passages`` appended to ``passages`` (rows [end, point, end]); the new count.
    The two axes across which the gap is least, in a stable ascending order of |gap|."""
    order = np.array([0, 1, 2])
    g = np.abs(gap)
    for i in range(1, 3):  # insertion sort: numpy's own for three values, stable
        j = i
        while j > 0 and g[order[j - 1]] > g[order[j]]:
            order[j - 1], order[j] = order[j], order[j - 1]
            j -= 1
    plus, minus = np.empty(3), np.empty(3)
    for axis in order[:2]:
        up = _ray_end(p, axis, 1.0, step, count, plus, bounds, lo, hi, index)
        down = _ray_end(p, axis, -1.0, step, count, minus, bounds, lo, hi, index)
        if not up or not down or not _free_between(plus, minus, bounds, lo, hi, index):
            continue
        passages[n_passages, 0] = plus
        passages[n_passages, 1] = p
        passages[n_passages, 2] = minus
        n_passages += 1
    return n_passages


# ------------------------------------------------------------------------------ the search


@njit(cache=False)
def _uniform_point(u, k, box_lo, width, out):
    """``sampling._affine``: lo + (hi - lo) u for draw ``k``."""
    for j in range(3):
        out[j] = box_lo[j] + width[j] * u[k, j]


@njit(cache=False)
def _next_uniform(rng, u, u_next, box_lo, width, target, bounds, lo, hi, index):
    """``FreeSampler._next_uniform`` into ``target``: the batch's next free candidate (from the
    last), a new batch when none is left. Returns the batch and its next candidate."""
    while True:
        while u_next >= 0:
            _uniform_point(u, u_next, box_lo, width, target)
            u_next -= 1
            if _point_free(target[0], target[1], target[2], bounds, lo, hi, index):
                return u, u_next
        u = rng.random((BATCH, 3))
        u_next = BATCH - 1


@njit(cache=False)
def _pop_bridge(a, b, mid, k, bounds, lo, hi, index):
    """The batch's next bridge at or below candidate ``k`` (-1: none), and the next candidate."""
    while k >= 0:
        if _bridged(a, b, mid, k, bounds, lo, hi, index):
            return k, k - 1
        k -= 1
    return -1, -1


@njit(cache=False)
def _next_bridge(rng, a, b, mid, k, clo, chi, cdf, sigma, bounds, lo, hi, index):
    """``FreeSampler._next_bridge``: the batch's next bridge, else up to ``BRIDGE_TRIES`` new
    batches'. Returns (the bridge's index or -1: no more bridges, batch a, b, mid, next)."""
    if len(cdf) == 0:  # FreeSampler._boxes: no volume to draw bridges in
        return -1, a, b, mid, -1
    found, k = _pop_bridge(a, b, mid, k, bounds, lo, hi, index)
    tries = 0
    while found < 0 and tries < BRIDGE_TRIES:
        tries += 1
        a, b, mid = _bridge_batch(rng, clo, chi, cdf, sigma)
        found, k = _pop_bridge(a, b, mid, len(mid) - 1, bounds, lo, hi, index)
    return found, a, b, mid, k


@njit(cache=False)
def _take_passage(pos, parent, n, grow, passages, n_passages, rng, reach, max_points, bounds,
                  lo, hi, index):
    """``_TwoTrees._take_passage``: a random passage, grafted whole onto tree ``grow`` where it
    reaches one of its ends, then the other tree connected to it. Returns (arrays, path or an
    empty array, passages left)."""
    k = rng.integers(0, n_passages)
    for reverse in (False, True):
        first = passages[k, 2] if reverse else passages[k, 0]
        pos, parent, last, reached = _grow(pos, parent, n, grow, first[0], first[1], first[2],
                                           reach, max_points, bounds, lo, hi, index)
        if reached:
            pos, parent = _room(pos, parent, n, 2)
            for m in (1, 2):
                q = passages[k, 2 - m] if reverse else passages[k, m]
                last = _add(pos, parent, n, grow, q[0], q[1], q[2], last)
            passages[k:n_passages - 1] = passages[k + 1:n_passages].copy()
            pos, parent, path = _meet(pos, parent, n, grow, last, reach, max_points, bounds, lo,
                                      hi, index)
            return pos, parent, path, n_passages - 1
    return pos, parent, np.empty((0, 3)), n_passages


@njit(cache=False)
def _budget_ended(iteration, max_iterations, nodes, best):
    """How the budget ends a search before ``iteration`` (-1: it does not): the iterations,
    else, every ``CHECK_EVERY`` iterations, the caller's clock (``tick``, which also reports
    progress with the tree's ``nodes`` and ``best`` cost)."""
    if iteration >= max_iterations:
        return ITERATIONS_STOP
    if iteration % CHECK_EVERY == 0:
        with objmode(stop="boolean"):
            stop = tick(iteration, nodes, best)
        if stop:
            return BUDGET_STOP
    return -1


@njit(cache=True)
def rrt_connect(start, goal, bounds, lo, hi, index, rng, reach, bridge_fraction, sigma, clo, chi, cdf,
           ray_step, ray_count, max_passages, restart_after, max_points, max_iterations,
           capacity) -> tuple:
    """RRT-Connect between ``start`` and ``goal`` (``rrt_connect.rrt_connect``'s loop).

    ``bounds`` and ``index``: the shrunk boundary and the world's grid (``ORIGIN``); ``lo``,
    ``hi``: the inflated blocks. ``clo``, ``chi``, ``cdf``: the blocks clipped to the map's
    boundary and their volumes' cumulative shares (empty: no volume, no bridges). Returns
    (how it ended, iterations, path (empty if none), positions (2, cap, 3), parents (2, cap),
    node counts (2,))."""
    pos = np.empty((2, capacity, 3))
    parent = np.empty((2, capacity), dtype=np.int64)
    n = np.zeros(2, dtype=np.int64)
    _add(pos, parent, n, 0, start[0], start[1], start[2], -1)
    _add(pos, parent, n, 1, goal[0], goal[1], goal[2], -1)
    if _free_between(start, goal, bounds, lo, hi, index):
        path = np.empty((2, 3))
        path[0], path[1] = start, goal
        return SOLVED, 0, path, pos, parent, n
    passages = np.empty((max_passages + 2, 3, 3))
    n_passages = 0
    sampler = (bridge_fraction, np.empty((0, 3)), -1, np.empty((0, 3)), np.empty((0, 3)),
               np.empty((0, 3)), -1)
    target, gap = np.empty(3), np.empty(3)
    grow, iteration = 0, 0
    span = restart_at = restart_after
    while True:
        ended = _budget_ended(iteration, max_iterations, n[0] + n[1], np.inf)
        if ended >= 0:
            return ended, iteration, np.empty((0, 3)), pos, parent, n
        iteration += 1
        sampler, bridged = _free_sample(rng, sampler, target, gap, bounds, lo, hi, index, clo, chi, cdf,
                                        sigma)
        if bridged and n_passages < max_passages:
            n_passages = _add_passages(target, gap, ray_step, ray_count, passages, n_passages,
                                       bounds, lo, hi, index)
        # EXTEND, then CONNECT the other tree (or take a passage)
        pos, parent, node = _extend_once(pos, parent, n, grow, target[0], target[1], target[2],
                                         reach, bounds, lo, hi, index)
        path = np.empty((0, 3))
        if node >= 0:
            pos, parent, path = _meet(pos, parent, n, grow, node, reach, max_points, bounds, lo,
                                      hi, index)
        if len(path) == 0 and n_passages > 0:
            pos, parent, path, n_passages = _take_passage(pos, parent, n, grow, passages,
                                                          n_passages, rng, reach, max_points,
                                                          bounds, lo, hi, index)
        grow = 1 - grow
        if len(path):
            return SOLVED, iteration, path, pos, parent, n
        if iteration >= restart_at:  # _TwoTrees.restart: both trees from their roots again
            n[0], n[1] = 1, 1
            n_passages = 0
            span *= 2
            restart_at = iteration + span


# --------------------------------------------------------------------- RRT* (the refinement)
# One tree as two arrays: floats (x, y, z, cost-to-come) and ints (parent, first child, next
# and previous sibling: the children lists that ``Tree.rewire`` walks, as linked lists).

X, Y, Z, COST = 0, 1, 2, 3
PARENT, CHILD, NEXT, PREV, IN_CELL = 0, 1, 2, 3, 4
"""The ints' columns; ``IN_CELL``: the next node in the same grid cell (``_grid``)."""
MAX_GRID_CELLS = 1 << 18
"""Most cells of the tree's grid (its cell grows until they fit)."""
EPS = 1e-9
"""``rrt_star._EPS``: the least cost change that counts (a test holds the two equal)."""
CONVERGED, STALLED = 3, 4
"""The refinement's own ends, beside ``ITERATIONS_STOP`` and ``BUDGET_STOP``."""


@njit(cache=False)
def _elapsed():
    with objmode(now="float64"):
        now = clock()
    return now


@njit(cache=False)
def _grid(bounds, cell):
    """A uniform grid over the free box for the tree's neighbour queries: (origin x, y, z,
    cell size, cells along x, y, z) and each cell's first node (-1: none). Only the kernel's
    speed depends on it: its answers are the scans' (``_tree_nearest``, ``_within``)."""
    span = bounds[3:6] - bounds[:3]
    cell = max(cell, 1e-6)
    while math.ceil(span[0] / cell) * math.ceil(span[1] / cell) * math.ceil(span[2] / cell) > MAX_GRID_CELLS:
        cell *= 2.0
    shape = np.array([max(1, math.ceil(span[j] / cell)) for j in range(3)], dtype=np.int64)
    grid = np.array([bounds[0], bounds[1], bounds[2], cell, shape[0], shape[1], shape[2]])
    return grid, np.full(shape[0] * shape[1] * shape[2], -1, dtype=np.int64)


@njit(cache=False)
def _cell_of(grid, value, axis):
    """The tree grid's cell along ``axis`` of a coordinate."""
    return _floor_cell(value, grid[axis], grid[3], int(grid[4 + axis]))


@njit(cache=False)
def _cell_id(grid, i, j, k):
    return (i * int(grid[5]) + j) * int(grid[6]) + k


@njit(cache=False)
def _tree_room(fs, ints, n, extra):
    """The tree's arrays with room for ``extra`` more nodes (doubled as needed)."""
    need = n[0] + extra
    if need <= len(fs):
        return fs, ints
    size = len(fs)
    while size < need:
        size *= 2
    grown_f, grown_i = np.empty((size, 4)), np.empty((size, 5), dtype=np.int64)
    grown_f[: n[0]] = fs[: n[0]]
    grown_i[: n[0]] = ints[: n[0]]
    return grown_f, grown_i


@njit(cache=False)
def _link(ints, node, up):
    """Make ``node`` a child of ``up`` (the head of its children list)."""
    ints[node, PARENT], ints[node, PREV] = up, -1
    first = ints[up, CHILD]
    ints[node, NEXT] = first
    if first >= 0:
        ints[first, PREV] = node
    ints[up, CHILD] = node


@njit(cache=False)
def _unlink(ints, node):
    """Take ``node`` out of its parent's children list."""
    up, before, after = ints[node, PARENT], ints[node, PREV], ints[node, NEXT]
    if before >= 0:
        ints[before, NEXT] = after
    else:
        ints[up, CHILD] = after
    if after >= 0:
        ints[after, PREV] = before


@njit(cache=False)
def _tree_add(fs, ints, n, grid, heads, x, y, z, up, cost):
    """``Tree.add`` (room made beforehand), the node also entered in its grid cell: its index."""
    i = n[0]
    fs[i, X], fs[i, Y], fs[i, Z], fs[i, COST] = x, y, z, cost
    ints[i, CHILD], ints[i, NEXT], ints[i, PREV] = -1, -1, -1
    ints[i, PARENT] = up
    if up >= 0:
        _link(ints, i, up)
    c = _cell_id(grid, _cell_of(grid, x, 0), _cell_of(grid, y, 1), _cell_of(grid, z, 2))
    ints[i, IN_CELL] = heads[c]
    heads[c] = i
    n[0] = i + 1
    return i


@njit(cache=False)
def _rewire(fs, ints, node, up, new_cost, stack):
    """``Tree.rewire``: ``node`` under ``up`` at ``new_cost``, its subtree's costs lowered by
    the same amount (``stack``: room for every node)."""
    if ints[node, PARENT] >= 0:
        _unlink(ints, node)
    _link(ints, node, up)
    delta = fs[node, COST] - new_cost
    top = 1
    stack[0] = node
    while top:
        top -= 1
        i = stack[top]
        fs[i, COST] -= delta
        child = ints[i, CHILD]
        while child >= 0:
            stack[top] = child
            top += 1
            child = ints[child, NEXT]


@njit(cache=False)
def _offer(fs, ints, heads, c, x, y, z, best, best_d2):
    """The nearer of (best, best_d2) and cell ``c``'s nodes (a tie: the older node)."""
    i = heads[c]
    while i >= 0:
        dx, dy, dz = fs[i, X] - x, fs[i, Y] - y, fs[i, Z] - z
        d2 = dx * dx + dy * dy + dz * dz
        if d2 < best_d2 or (d2 == best_d2 and i < best):
            best, best_d2 = i, d2
        i = ints[i, IN_CELL]
    return best, best_d2


@njit(cache=False)
def _tree_nearest(fs, ints, grid, heads, x, y, z):
    """``NearestNeighbors.nearest``: the first of the smallest squared distances (summed as the
    twin sums them), found ring by ring of grid cells around the query until no node outside
    the rings examined can be as near."""
    ci, cj, ck = _cell_of(grid, x, 0), _cell_of(grid, y, 1), _cell_of(grid, z, 2)
    nx, ny, nz = int(grid[4]), int(grid[5]), int(grid[6])
    best, best_d2 = -1, np.inf
    for ring in range(max(nx, ny, nz)):
        for i in range(max(ci - ring, 0), min(ci + ring, nx - 1) + 1):
            for j in range(max(cj - ring, 0), min(cj + ring, ny - 1) + 1):
                on_face = abs(i - ci) == ring or abs(j - cj) == ring
                for k in range(max(ck - ring, 0), min(ck + ring, nz - 1) + 1):
                    if on_face or abs(k - ck) == ring:
                        best, best_d2 = _offer(fs, ints, heads, _cell_id(grid, i, j, k), x, y, z,
                                               best, best_d2)
        reach = ring * grid[3] * (1.0 - 1e-9)  # every node outside is at least this far
        if best >= 0 and best_d2 < reach * reach:
            break
    return best


@njit(cache=False)
def _within(fs, ints, grid, heads, x, y, z, radius, near):
    """``NearestNeighbors.within`` into ``near`` (room for every node), ascending: its count.
    The grid's cells that the ball's box (a hair wider) overlaps, each node kept by the
    twin's own test."""
    r2 = radius * radius
    wide = radius * (1.0 + 1e-9) + 1e-9
    count = 0
    for i in range(_cell_of(grid, x - wide, 0), _cell_of(grid, x + wide, 0) + 1):
        for j in range(_cell_of(grid, y - wide, 1), _cell_of(grid, y + wide, 1) + 1):
            for k in range(_cell_of(grid, z - wide, 2), _cell_of(grid, z + wide, 2) + 1):
                node = heads[_cell_id(grid, i, j, k)]
                while node >= 0:
                    dx, dy, dz = fs[node, X] - x, fs[node, Y] - y, fs[node, Z] - z
                    if dx * dx + dy * dy + dz * dz <= r2:
                        near[count] = node
                        count += 1
                    node = ints[node, IN_CELL]
    near[:count] = np.sort(near[:count])
    return count


@njit(cache=False)
def _distance(a0, a1, a2, b0, b1, b2):
    """``rrt_star._distance``."""
    d0, d1, d2 = a0 - b0, a1 - b1, a2 - b2
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@njit(cache=False)
def _parent_for(fs, near, dist, count, via, x, y, z, bounds, lo, hi, index):
    """``rrt_star._insert``'s parent: the cheapest visible neighbour cheaper than ``via`` (known
    free), tried in a stable order of cost through it. Returns (parent, its cost through)."""
    via_cost = fs[via, COST] + _distance(fs[via, X], fs[via, Y], fs[via, Z], x, y, z)
    through = np.empty(count)
    for k in range(count):
        through[k] = fs[near[k], COST] + dist[k]
    for k in np.argsort(through, kind="mergesort"):
        if through[k] >= via_cost - EPS:
            break
        c = near[k]
        if _segment_free(fs[c, X], fs[c, Y], fs[c, Z], x, y, z, bounds, lo, hi, index):
            return c, through[k]
    return via, via_cost


@njit(cache=False)
def _insert(fs, ints, n, grid, heads, x, y, z, via, gamma, eta, scratch, bounds, lo, hi, index):
    """``rrt_star._insert``: (x, y, z) under its cheapest visible neighbour, then the
    neighbours rewired through it. Returns (arrays, scratch, the new node)."""
    fs, ints = _tree_room(fs, ints, n, 1)
    if len(scratch) < len(fs):
        scratch = np.empty(len(fs), dtype=np.int64)
    size = n[0]
    radius = min(gamma * (math.log(size + 1) / (size + 1)) ** (1 / 3), eta)
    count = _within(fs, ints, grid, heads, x, y, z, radius, scratch)
    near = scratch[:count].copy()
    dist = np.empty(count)
    for k in range(count):
        dx, dy, dz = fs[near[k], X] - x, fs[near[k], Y] - y, fs[near[k], Z] - z
        dist[k] = math.sqrt(dx * dx + dy * dy + dz * dz)
    up, up_cost = _parent_for(fs, near, dist, count, via, x, y, z, bounds, lo, hi, index)
    gain = np.empty(count)
    for k in range(count):
        gain[k] = fs[near[k], COST] - (up_cost + dist[k])
    node = _tree_add(fs, ints, n, grid, heads, x, y, z, up, up_cost)
    for k in range(count):
        if not gain[k] > EPS:
            continue
        j = near[k]
        new_cost = up_cost + dist[k]
        if j == up or fs[j, COST] - new_cost <= EPS:
            continue
        if _segment_free(x, y, z, fs[j, X], fs[j, Y], fs[j, Z], bounds, lo, hi, index):
            _rewire(fs, ints, j, node, new_cost, scratch)
    return fs, ints, scratch, node


@njit(cache=False)
def _reach_goal(fs, ints, n, grid, heads, node, goal, step, bounds, lo, hi, index):
    """``rrt_star._reach_goal``: the goal's node if node ``node`` is the goal or sees it within
    a step (then the goal is added under it), else -1."""
    x, y, z = fs[node, X], fs[node, Y], fs[node, Z]
    if x == goal[0] and y == goal[1] and z == goal[2]:
        return fs, ints, node
    d = _distance(x, y, z, goal[0], goal[1], goal[2])
    if d <= step and _segment_free(x, y, z, goal[0], goal[1], goal[2], bounds, lo, hi, index):
        fs, ints = _tree_room(fs, ints, n, 1)
        return fs, ints, _tree_add(fs, ints, n, grid, heads, goal[0], goal[1], goal[2], node,
                                   fs[node, COST] + d)
    return fs, ints, -1


@njit(cache=False)
def _out_of_time():
    with objmode(stop="boolean"):
        stop = out_of_time()
    return stop


@njit(cache=False)
def _refine_grow(fs, ints, n, grid, heads, target, goal, goal_node, step, gamma, eta, max_points, scratch,
                 bounds, lo, hi, index):
    """``rrt_star._grow``: CONNECT from the nearest node toward ``target``, each new node
    RRT*-inserted, stopping early once out of time (asked every ``CHECK_EVERY`` nodes, where
    the twin asks at every node: a time budget's plan is not reproducible anyway). Returns
    (arrays, scratch, goal's node)."""
    previous = _tree_nearest(fs, ints, grid, heads, target[0], target[1], target[2])
    points = _connect_points(fs[previous, X], fs[previous, Y], fs[previous, Z], target[0],
                             target[1], target[2], step, max_points, bounds, lo, hi, index)
    for k in range(len(points)):
        fs, ints, scratch, node = _insert(fs, ints, n, grid, heads, points[k, 0], points[k, 1], points[k, 2],
                                          previous, gamma, eta, scratch, bounds, lo, hi, index)
        previous = node
        if goal_node < 0:
            fs, ints, goal_node = _reach_goal(fs, ints, n, grid, heads, node, goal, step, bounds, lo,
                                              hi, index)
        if k % CHECK_EVERY == CHECK_EVERY - 1 and _out_of_time():  # the clock, now and then
            break
    return fs, ints, scratch, goal_node


@njit(cache=False)
def _spheroid_batch(rng, cost, c_min, center, rotation, bounds, lo, hi, index):
    """``InformedSampler._refill``: free samples of the spheroid of transverse diameter
    ``cost`` (up to 8 batches drawn; empty: none found). Returns (points, the batch's cost)."""
    cost = max(cost, c_min * (1 + 1e-9))
    r = math.sqrt(cost * cost - c_min * c_min)
    radii = np.array([cost, r, r]) * 0.5
    for _ in range(8):
        ball = rng.standard_normal((BATCH, 3))
        u = rng.random(BATCH)
        points = np.empty((BATCH, 3))
        keep = 0
        for i in range(BATCH):
            b0, b1, b2 = ball[i, 0], ball[i, 1], ball[i, 2]
            f = u[i] ** (1 / 3) / math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
            q0, q1, q2 = b0 * f * radii[0], b1 * f * radii[1], b2 * f * radii[2]
            x = center[0] + (q0 * rotation[0, 0] + q1 * rotation[0, 1] + q2 * rotation[0, 2])
            y = center[1] + (q0 * rotation[1, 0] + q1 * rotation[1, 1] + q2 * rotation[1, 2])
            z = center[2] + (q0 * rotation[2, 0] + q1 * rotation[2, 1] + q2 * rotation[2, 2])
            if _point_free(x, y, z, bounds, lo, hi, index):
                points[keep, 0], points[keep, 1], points[keep, 2] = x, y, z
                keep += 1
        if keep:
            return points[:keep].copy(), cost
    return np.empty((0, 3)), cost


@njit(cache=False)
def _informed_target(rng, target, best, batch, left, batch_cost, spheroid, rotation, bounds, lo,
                     hi, index):
    """``InformedSampler.sample`` into ``target``: the batch's next point, a new batch first
    when it is empty or the best cost fell 1 % under the batch's. Returns (a point was found,
    the batch, points left in it, its cost)."""
    if left == 0 or best < 0.99 * batch_cost:
        batch, batch_cost = _spheroid_batch(rng, best, spheroid[3], spheroid[:3], rotation,
                                            bounds, lo, hi, index)
        left = len(batch)
    if left == 0:
        return False, batch, left, batch_cost
    target[:] = batch[left - 1]
    return True, batch, left - 1, batch_cost


@njit(cache=False)
def _done(iteration, best, c_min, anchor, converged_fraction, stall_iterations, stall_cap):
    """``rrt_star.Done.stop`` (``anchor``: its cost and iteration, updated here): the rule that
    ends the search, or -1."""
    if best <= (1.0 + converged_fraction) * c_min:
        return CONVERGED
    if best < (1.0 - converged_fraction) * anchor[0]:
        anchor[0], anchor[1] = best, iteration
    if iteration - anchor[1] >= min(max(stall_iterations, anchor[1]), stall_cap):
        return STALLED
    return -1


@njit(cache=False)
def _free_sample(rng, sampler, target, gap, bounds, lo, hi, index, clo, chi, cdf, sigma):
    """``FreeSampler.sample`` into ``target`` (and a bridge's direction across its gap into
    ``gap``). ``sampler``: (bridge fraction, uniform batch, its next, bridge a, b, mid, next).
    Returns it updated, and whether the sample is a bridge's."""
    bridge_fraction, u, u_next, a, b, mid, k = sampler
    found = -1
    if bridge_fraction and rng.random() < bridge_fraction:
        found, a, b, mid, k = _next_bridge(rng, a, b, mid, k, clo, chi, cdf, sigma, bounds, lo, hi, index)
        bridge_fraction = bridge_fraction if found >= 0 else 0.0
    if found >= 0:
        target[:] = mid[found]
        gap[:] = b[found] - a[found]
    else:
        u, u_next = _next_uniform(rng, u, u_next, bounds[:3].copy(), bounds[3:6] - bounds[:3],
                                  target, bounds, lo, hi, index)
    return (bridge_fraction, u, u_next, a, b, mid, k), found >= 0


@njit(cache=False)
def _history_add(history, count, seconds, iteration, best):
    if count == len(history):
        grown = np.empty((2 * count, 3))
        grown[:count] = history[:count]
        history = grown
    history[count, 0], history[count, 1], history[count, 2] = seconds, iteration, best
    return history, count + 1


@njit(cache=True)
def rrt_star_refine(root, goal, chain, bounds, lo, hi, index, rng, step, eta, gamma, goal_bias,
                    bridge_fraction, sigma, clo, chi, cdf, spheroid, rotation, done, iteration,
                    max_iterations, max_points, capacity, chain_seconds) -> tuple:
    """``rrt_star._Refinement``: ``chain`` (a first solution's points, or none) entered node by
    node, then RRT* iterations from ``iteration`` until the budget or, with ``spheroid`` (its
    centre, c_min and a flag: informed), the stop rules ``done`` (c_min, anchor cost, anchor
    iteration, converged fraction, stall iterations) end them. Returns (how it ended,
    iterations, nodes (n, 4: x, y, z, cost), parents, the goal's node or -1, cost history
    (m, 3: seconds, iteration, best))."""
    fs, ints = np.empty((capacity, 4)), np.empty((capacity, 5), dtype=np.int64)
    n = np.zeros(1, dtype=np.int64)
    grid, heads = _grid(bounds, eta)
    _tree_add(fs, ints, n, grid, heads, root[0], root[1], root[2], -1, 0.0)
    scratch = np.empty(capacity, dtype=np.int64)
    goal_node, best = -1, np.inf
    history, n_history = np.empty((16, 3)), 0
    previous = 0
    for k in range(len(chain)):  # Refinement.enter / _insert_chain
        fs, ints, scratch, previous = _insert(fs, ints, n, grid, heads, chain[k, 0], chain[k, 1],
                                              chain[k, 2],
                                              previous, gamma, eta, scratch, bounds, lo, hi, index)
    if len(chain):
        goal_node, best = previous, fs[previous, COST]
        history, n_history = _history_add(history, n_history, chain_seconds, iteration, best)
    informed = spheroid[4] > 0.0
    anchor = done[1:3].copy()
    sampler = (bridge_fraction, np.empty((0, 3)), -1, np.empty((0, 3)), np.empty((0, 3)),
               np.empty((0, 3)), -1)
    batch, batch_left, batch_cost = np.empty((0, 3)), 0, np.inf
    target, gap = np.empty(3), np.empty(3)
    while True:
        ended = _budget_ended(iteration, max_iterations, n[0], best)
        if ended >= 0:
            break
        iteration += 1
        solved = goal_node >= 0
        chosen = False  # rrt_star._target: the goal (goal bias), the spheroid, or free space
        if not solved and rng.random() < goal_bias:
            target[:] = goal
            chosen = True
        if not chosen and informed and solved:
            chosen, batch, batch_left, batch_cost = _informed_target(
                rng, target, best, batch, batch_left, batch_cost, spheroid, rotation, bounds, lo, hi, index)
        if not chosen:
            sampler, _ = _free_sample(rng, sampler, target, gap, bounds, lo, hi, index, clo, chi, cdf,
                                      sigma)
        fs, ints, scratch, goal_node = _refine_grow(fs, ints, n, grid, heads, target, goal,
                                                    goal_node, step,
                                                    gamma, eta, max_points, scratch, bounds, lo,
                                                    hi, index)
        if goal_node >= 0 and fs[goal_node, COST] < best - EPS:
            best = fs[goal_node, COST]
            history, n_history = _history_add(history, n_history, _elapsed(), iteration, best)
        if informed and goal_node >= 0:
            ended = _done(iteration, best, done[0], anchor, done[3], done[4], done[5])
            if ended >= 0:
                break
    size = n[0]
    return (ended, iteration, fs[:size].copy(), ints[:size, PARENT].copy(), goal_node,
            history[:n_history].copy())
