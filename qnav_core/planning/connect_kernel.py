"""RRT-Connect compiled with numba: the whole search (sampler, bridge test, passages, both trees,
EXTEND and CONNECT, restarts) in one kernel call.

The plain twin is ``rrt_connect.py`` with ``sampling.FreeSampler``, ``common.connect``,
``neighbors.NearestNeighbors`` and ``World``'s scalar queries: this module repeats their
arithmetic operation for operation and draws from the same ``numpy.random.Generator`` in the
same order (numba's generator methods advance the caller's own bit generator and give numpy's
numbers), so that a seed grows the same two trees (``tests/core/test_connect_kernel.py``).
Free space is the same exact rule: strictly inside the shrunk boundary, outside every closed
inflated block; every block is screened by its bounding box (a few comparisons: 1.3 us for a
segment against the city's 1,213 blocks) instead of through the grid.

Nearest neighbours are a scan of the whole tree, as the twin's are up to
``neighbors.BRUTE_NEAREST`` points; past that the twin asks a KD-tree, whose answer is the same
point but where two distances differ by a rounding (then the trees may part).

The kernel returns to Python only at its end: every ``CHECK_EVERY`` iterations it calls ``tick``
(in object mode) so that the caller's ``Budget`` checks the clock and reports progress. All
functions live in this one file because numba's cache is keyed on the source of the file that
defines the cached entry point, not on its callees' files (``flight/kernel.py`` says the same).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, objmode

HOOK: list = [None]
"""The search under way's ``hook(iteration, nodes) -> bool`` (True: stop), set by
``compiled.py`` around a kernel call; the kernel reaches it through ``tick``."""

CHECK_EVERY = 8
"""Iterations between two budget checks (a check costs a call into Python, about 2 us)."""

BATCH = 256
"""``sampling.BATCH``: uniform candidates per draw (and 4 x this many bridge candidates)."""

BRIDGE_TRIES = 20
"""``sampling.FreeSampler._next_bridge``'s batches drawn before bridges are given up."""

ITERATIONS_STOP, SOLVED, BUDGET_STOP = 0, 1, 2
"""How a search ended (the kernel's first return value)."""


def tick(iteration: int, nodes: int) -> bool:
    """The budget check the kernel calls (in object mode): True to stop."""
    hook = HOOK[0]
    return bool(hook(iteration, nodes)) if hook is not None else False


# ------------------------------------------------------------------------------ free space


@njit(cache=False)
def _point_free(x, y, z, bounds, lo, hi):
    """``World.point_free``: strictly inside the shrunk boundary, in no closed box."""
    if not (bounds[0] < x < bounds[3] and bounds[1] < y < bounds[4] and bounds[2] < z < bounds[5]):
        return False
    for k in range(lo.shape[0]):
        if lo[k, 0] <= x <= hi[k, 0] and lo[k, 1] <= y <= hi[k, 1] and lo[k, 2] <= z <= hi[k, 2]:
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
def _segment_free(a0, a1, a2, b0, b1, b2, bounds, lo, hi, pad):
    """``World.segment_free``: both ends strictly inside the boundary, then every block whose
    box meets the segment's box (padded by the grid's rounding allowance) by the slab method."""
    x0, x1 = (a0, b0) if a0 < b0 else (b0, a0)
    y0, y1 = (a1, b1) if a1 < b1 else (b1, a1)
    z0, z1 = (a2, b2) if a2 < b2 else (b2, a2)
    if not (bounds[0] < x0 and x1 < bounds[3] and bounds[1] < y0 and y1 < bounds[4]
            and bounds[2] < z0 and z1 < bounds[5]):
        return False
    x0, y0, z0, x1, y1, z1 = x0 - pad, y0 - pad, z0 - pad, x1 + pad, y1 + pad, z1 + pad
    for k in range(lo.shape[0]):
        if (lo[k, 0] > x1 or hi[k, 0] < x0 or lo[k, 1] > y1 or hi[k, 1] < y0
                or lo[k, 2] > z1 or hi[k, 2] < z0):
            continue
        if _hits_box(a0, a1, a2, b0, b1, b2, lo, hi, k):
            return False
    return True


@njit(cache=False)
def _free_between(p, q, bounds, lo, hi, pad):
    return _segment_free(p[0], p[1], p[2], q[0], q[1], q[2], bounds, lo, hi, pad)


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
def _grow(pos, parent, n, t, tx, ty, tz, step, max_points, bounds, lo, hi, pad):
    """``rrt_connect._extend`` with ``common.connect``: from tree ``t``'s nearest node toward
    the target, a node every ``step`` until blocked (at most ``max_points``). Returns (arrays,
    last node added or -1, reached)."""
    node = _nearest(pos, n, t, tx, ty, tz)
    a0, a1, a2 = pos[t, node, 0], pos[t, node, 1], pos[t, node, 2]
    d0, d1, d2 = tx - a0, ty - a1, tz - a2
    length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if length == 0.0 or not math.isfinite(length) or not step > 0.0:
        return pos, parent, -1, False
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
    keep = count
    if not _segment_free(a0, a1, a2, points[count - 1, 0], points[count - 1, 1],
                         points[count - 1, 2], bounds, lo, hi, pad):
        keep = 0
        p0, p1, p2 = a0, a1, a2
        for k in range(count):
            if not _segment_free(p0, p1, p2, points[k, 0], points[k, 1], points[k, 2],
                                 bounds, lo, hi, pad):
                break
            keep = k + 1
            p0, p1, p2 = points[k, 0], points[k, 1], points[k, 2]
    if keep == 0:
        return pos, parent, -1, False
    pos, parent = _room(pos, parent, n, keep)
    last = node
    for k in range(keep):
        last = _add(pos, parent, n, t, points[k, 0], points[k, 1], points[k, 2], last)
    reached = pos[t, last, 0] == tx and pos[t, last, 1] == ty and pos[t, last, 2] == tz
    return pos, parent, last, reached


@njit(cache=False)
def _extend_once(pos, parent, n, t, tx, ty, tz, reach, bounds, lo, hi, pad):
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
    if not _segment_free(o0, o1, o2, p0, p1, p2, bounds, lo, hi, pad):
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
def _meet(pos, parent, n, a, node, reach, max_points, bounds, lo, hi, pad):
    """``_TwoTrees.meet``: CONNECT the other tree toward node ``node`` of tree ``a``. Returns
    (arrays, path or an empty array)."""
    b = 1 - a
    pos, parent, joined, reached = _grow(pos, parent, n, b, pos[a, node, 0], pos[a, node, 1],
                                         pos[a, node, 2], reach, max_points, bounds, lo, hi, pad)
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
def _bridged(a, b, mid, k, bounds, lo, hi):
    """``sampling._bridged_one``: the midpoint free, both ends in collision."""
    return (_point_free(mid[k, 0], mid[k, 1], mid[k, 2], bounds, lo, hi)
            and not _point_free(a[k, 0], a[k, 1], a[k, 2], bounds, lo, hi)
            and not _point_free(b[k, 0], b[k, 1], b[k, 2], bounds, lo, hi))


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
def _ray_end(p, axis, sign, step, count, out, bounds, lo, hi):
    """``FreeSampler._ray_end`` into ``out``: the last free point p + sign k step e_axis before
    the ray's first blocked one; False when that is the first."""
    run = 0
    for k in range(1, count + 1):
        d = sign * (k * step)
        x = p[0] + d * (1.0 if axis == 0 else 0.0)
        y = p[1] + d * (1.0 if axis == 1 else 0.0)
        z = p[2] + d * (1.0 if axis == 2 else 0.0)
        if not _point_free(x, y, z, bounds, lo, hi):
            break
        run = k
    if run == 0:
        return False
    d = sign * (run * step)
    for j in range(3):
        out[j] = p[j] + d * (1.0 if axis == j else 0.0)
    return True


@njit(cache=False)
def _add_passages(p, gap, step, count, passages, n_passages, bounds, lo, hi, pad):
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
        up = _ray_end(p, axis, 1.0, step, count, plus, bounds, lo, hi)
        down = _ray_end(p, axis, -1.0, step, count, minus, bounds, lo, hi)
        if not up or not down or not _free_between(plus, minus, bounds, lo, hi, pad):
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
def _next_uniform(rng, u, u_next, box_lo, width, target, bounds, lo, hi):
    """``FreeSampler._next_uniform`` into ``target``: the batch's next free candidate (from the
    last), a new batch when none is left. Returns the batch and its next candidate."""
    while True:
        while u_next >= 0:
            _uniform_point(u, u_next, box_lo, width, target)
            u_next -= 1
            if _point_free(target[0], target[1], target[2], bounds, lo, hi):
                return u, u_next
        u = rng.random((BATCH, 3))
        u_next = BATCH - 1


@njit(cache=False)
def _pop_bridge(a, b, mid, k, bounds, lo, hi):
    """The batch's next bridge at or below candidate ``k`` (-1: none), and the next candidate."""
    while k >= 0:
        if _bridged(a, b, mid, k, bounds, lo, hi):
            return k, k - 1
        k -= 1
    return -1, -1


@njit(cache=False)
def _next_bridge(rng, a, b, mid, k, clo, chi, cdf, sigma, bounds, lo, hi):
    """``FreeSampler._next_bridge``: the batch's next bridge, else up to ``BRIDGE_TRIES`` new
    batches'. Returns (the bridge's index or -1: no more bridges, batch a, b, mid, next)."""
    if len(cdf) == 0:  # FreeSampler._boxes: no volume to draw bridges in
        return -1, a, b, mid, -1
    found, k = _pop_bridge(a, b, mid, k, bounds, lo, hi)
    tries = 0
    while found < 0 and tries < BRIDGE_TRIES:
        tries += 1
        a, b, mid = _bridge_batch(rng, clo, chi, cdf, sigma)
        found, k = _pop_bridge(a, b, mid, len(mid) - 1, bounds, lo, hi)
    return found, a, b, mid, k


@njit(cache=False)
def _take_passage(pos, parent, n, grow, passages, n_passages, rng, reach, max_points, bounds,
                  lo, hi, pad):
    """``_TwoTrees._take_passage``: a random passage, grafted whole onto tree ``grow`` where it
    reaches one of its ends, then the other tree connected to it. Returns (arrays, path or an
    empty array, passages left)."""
    k = rng.integers(0, n_passages)
    for reverse in (False, True):
        first = passages[k, 2] if reverse else passages[k, 0]
        pos, parent, last, reached = _grow(pos, parent, n, grow, first[0], first[1], first[2],
                                           reach, max_points, bounds, lo, hi, pad)
        if reached:
            pos, parent = _room(pos, parent, n, 2)
            for m in (1, 2):
                q = passages[k, 2 - m] if reverse else passages[k, m]
                last = _add(pos, parent, n, grow, q[0], q[1], q[2], last)
            passages[k:n_passages - 1] = passages[k + 1:n_passages].copy()
            pos, parent, path = _meet(pos, parent, n, grow, last, reach, max_points, bounds, lo,
                                      hi, pad)
            return pos, parent, path, n_passages - 1
    return pos, parent, np.empty((0, 3)), n_passages


@njit(cache=False)
def _budget_ended(iteration, max_iterations, n):
    """How the budget ended the search before ``iteration`` (-1: it did not)."""
    if iteration >= max_iterations:
        return ITERATIONS_STOP
    if iteration % CHECK_EVERY == 0:
        nodes = n[0] + n[1]
        with objmode(stop="boolean"):
            stop = tick(iteration, nodes)
        if stop:
            return BUDGET_STOP
    return -1


@njit(cache=True)
def search(start, goal, bounds, lo, hi, pad, rng, reach, bridge_fraction, sigma, clo, chi, cdf,
           ray_step, ray_count, max_passages, restart_after, max_points, max_iterations,
           capacity):
    """RRT-Connect between ``start`` and ``goal`` (``rrt_connect.rrt_connect``'s loop).

    ``bounds``: the shrunk boundary (lo, hi); ``lo``, ``hi``: the inflated blocks; ``pad``: the
    screen's rounding allowance. ``clo``, ``chi``, ``cdf``: the blocks clipped to the map's
    boundary and their volumes' cumulative shares (empty: no volume, no bridges). Returns
    (how it ended, iterations, path (empty if none), positions (2, cap, 3), parents (2, cap),
    node counts (2,))."""
    pos = np.empty((2, capacity, 3))
    parent = np.empty((2, capacity), dtype=np.int64)
    n = np.zeros(2, dtype=np.int64)
    _add(pos, parent, n, 0, start[0], start[1], start[2], -1)
    _add(pos, parent, n, 1, goal[0], goal[1], goal[2], -1)
    if _free_between(start, goal, bounds, lo, hi, pad):
        path = np.empty((2, 3))
        path[0], path[1] = start, goal
        return SOLVED, 0, path, pos, parent, n
    box_lo, width = bounds[:3].copy(), bounds[3:] - bounds[:3]
    passages = np.empty((max_passages + 2, 3, 3))
    n_passages = 0
    u, u_next = np.empty((0, 3)), -1  # the uniform batch and its next candidate (counting down)
    bridge_a, bridge_b, bridge_mid, bridge_next = np.empty((0, 3)), np.empty((0, 3)), np.empty((0, 3)), -1
    target, gap = np.empty(3), np.empty(3)
    grow, iteration = 0, 0
    span = restart_at = restart_after
    while True:
        ended = _budget_ended(iteration, max_iterations, n)
        if ended >= 0:
            return ended, iteration, np.empty((0, 3)), pos, parent, n
        iteration += 1
        found = -1  # FreeSampler.sample: a bridge with the bridge fraction, else uniform
        if bridge_fraction and rng.random() < bridge_fraction:
            found, bridge_a, bridge_b, bridge_mid, bridge_next = _next_bridge(
                rng, bridge_a, bridge_b, bridge_mid, bridge_next, clo, chi, cdf, sigma, bounds,
                lo, hi)
            bridge_fraction = bridge_fraction if found >= 0 else 0.0
        if found < 0:
            u, u_next = _next_uniform(rng, u, u_next, box_lo, width, target, bounds, lo, hi)
        else:
            target[:] = bridge_mid[found]
            gap[:] = bridge_b[found] - bridge_a[found]
        if found >= 0 and n_passages < max_passages:
            n_passages = _add_passages(target, gap, ray_step, ray_count, passages, n_passages,
                                       bounds, lo, hi, pad)
        # EXTEND, then CONNECT the other tree (or take a passage)
        pos, parent, node = _extend_once(pos, parent, n, grow, target[0], target[1], target[2],
                                         reach, bounds, lo, hi, pad)
        path = np.empty((0, 3))
        if node >= 0:
            pos, parent, path = _meet(pos, parent, n, grow, node, reach, max_points, bounds, lo,
                                      hi, pad)
        if len(path) == 0 and n_passages > 0:
            pos, parent, path, n_passages = _take_passage(pos, parent, n, grow, passages,
                                                          n_passages, rng, reach, max_points,
                                                          bounds, lo, hi, pad)
        grow = 1 - grow
        if len(path):
            return SOLVED, iteration, path, pos, parent, n
        if iteration >= restart_at:  # _TwoTrees.restart: both trees from their roots again
            n[0], n[1] = 1, 1
            n_passages = 0
            span *= 2
            restart_at = iteration + span
