"""World geometry against brute force: dense sampling and all-pairs distances (tests/brute.py)."""

from __future__ import annotations

import numpy as np
import pytest
from brute import brute_distance, brute_inside, dense_samples

from qnav_core.world.geometry import distinct, subdivide
from qnav_core.world.maps import Map, parse_text
from qnav_core.world.margins import default_margin
from qnav_core.world.space import World, WorldError

SAMPLE_STEP = 1e-3  # dense_samples' default spacing


def random_map(rng: np.random.Generator, n_blocks: int, size: float = 10.0) -> Map:
    lo = rng.uniform(-1.0, size, size=(n_blocks, 3))
    sides = rng.uniform(0.05, 2.0, size=(n_blocks, 3))
    blocks = np.c_[lo, lo + sides]
    return Map(np.array([0, 0, 0, size, size, size]), blocks, np.full((n_blocks, 3), 100.0))


@pytest.mark.parametrize("batch", [400, 8], ids=["through the grid", "few pairs, all tested"])
@pytest.mark.parametrize("broad_phase", [True, False])
def test_segments_against_dense_sampling(broad_phase, batch):
    rng = np.random.default_rng(1)
    world = World(random_map(rng, 40), margin=0.1, broad_phase=broad_phase)
    a = rng.uniform(0.2, 9.8, size=(400, 3))
    b = a + rng.normal(size=(400, 3)) * rng.uniform(0.05, 2.5, size=(400, 1))
    b = np.clip(b, 0.15, 9.85)
    free = np.concatenate([world.segments_free(a[k:k + batch], b[k:k + batch])
                           for k in range(0, len(a), batch)])
    assert 0.2 < free.mean() < 0.95  # both answers are exercised
    for i in range(len(a)):
        samples = dense_samples(a[i], b[i])
        if free[i]:
            # Free: no sample of the segment lies in a box, all inside the shrunk boundary.
            assert not brute_inside(samples, world.lo, world.hi).any()
            assert np.all((samples > world.bound_lo) & (samples < world.bound_hi))
        else:
            # Blocked: some sample comes within half a step of a box (or the boundary).
            near_box = brute_distance(samples, world.lo, world.hi).min() <= SAMPLE_STEP
            outside = not (np.all(a[i] > world.bound_lo) and np.all(b[i] < world.bound_hi)
                           and np.all(b[i] > world.bound_lo) and np.all(a[i] < world.bound_hi))
            assert near_box or outside


def test_broad_phase_agrees_with_all_pairs():
    rng = np.random.default_rng(2)
    m = random_map(rng, 300, size=30.0)
    fast, slow = World(m, 0.2), World(m, 0.2, broad_phase=False)
    a = rng.uniform(0, 30, size=(3000, 3))
    b = a + rng.normal(size=(3000, 3)) * rng.choice([0.3, 3.0, 20.0], size=(3000, 1))
    assert np.array_equal(fast.segments_free(a, b), slow.segments_free(a, b))
    assert np.array_equal(fast.points_free(a), slow.points_free(a))


def test_points_against_brute_force():
    rng = np.random.default_rng(3)
    world = World(random_map(rng, 60), margin=0.15)
    p = rng.uniform(-0.5, 10.5, size=(20000, 3))
    expected = ~brute_inside(p, world.lo, world.hi)
    expected &= np.all((p > world.bound_lo) & (p < world.bound_hi), axis=1)
    assert np.array_equal(world.points_free(p), expected)


def test_touching_counts_as_collision():
    world = World(parse_text("boundary 0 0 0 10 10 10\nblock 4 4 4 6 6 6\n"), margin=0.5)
    # Inflated block is [3.5, 6.5]^3; the shrunk boundary is [0.5, 9.5]^3.
    assert not world.point_free([3.5, 5, 5])  # on a face
    assert not world.point_free([3.5, 3.5, 3.5])  # on a corner
    assert world.point_free([3.4999, 5, 5])
    assert not world.point_free([0.5, 5, 5])  # on the shrunk boundary
    assert not world.segment_free([1, 5, 5], [3.5, 5, 5])  # ends on a face
    assert world.segment_free([1, 5, 5], [3.49, 5, 5])
    assert not world.segment_free([3.5, 1, 5], [3.5, 9, 5])  # slides along a face
    assert not world.segment_free([1, 3.5, 3.5], [9, 3.5, 3.5])  # along an edge
    assert world.segment_free([1, 3.49, 3.5], [9, 3.49, 3.5])
    assert not world.segment_free([1, 2, 5], [8, 9, 5])  # diagonal through the corner region
    assert not world.segment_free([5, 5, 1], [5, 5, 9])  # axis-parallel, straight through
    assert not world.segment_free([1, 1, 1], [1, 1, 9.5])  # ends on the boundary


def test_clearance_against_brute_force():
    rng = np.random.default_rng(4)
    m = random_map(rng, 200, size=20.0)
    # One huge block, to exercise the "big boxes" path.
    m = Map(m.boundary, np.r_[m.blocks, [[0, 0, -1, 20, 20, 0.5]]], np.r_[m.colors, [[0, 0, 0]]])
    world = World(m, margin=0.2)
    p = rng.uniform(0, 20, size=(3000, 3))
    for inflated, (lo, hi) in ((False, (m.blocks[:, :3], m.blocks[:, 3:])), (True, (world.lo, world.hi))):
        distance, block = world.nearest_obstacle(p, inflated=inflated)
        reference = brute_distance(p, lo, hi)
        outside = reference > 0
        assert np.allclose(distance[outside], reference[outside], atol=1e-12)
        assert np.all(distance[~outside] <= 0)
        # The named block really is at that distance.
        assert np.allclose(brute_distance_single(p, lo[block], hi[block])[outside], reference[outside])


def brute_distance_single(points, lo, hi):
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.sqrt((gap**2).sum(axis=1))


def test_penetration_depth_inside():
    world = World(parse_text("boundary 0 0 0 10 10 10\nblock 4 4 4 6 6 6\n"), margin=0)
    distance, block = world.nearest_obstacle(np.array([[5, 5, 5], [4.2, 5, 5]]))
    assert np.allclose(distance, [-1.0, -0.2]) and np.array_equal(block, [0, 0])


def test_broad_phase_touches_few_boxes_on_a_5000_block_map():
    rng = np.random.default_rng(5)
    lo = rng.uniform(0, 100, size=(5000, 3)) * [1, 1, 0.2]
    blocks = np.c_[lo, lo + rng.uniform(0.3, 1.5, size=(5000, 3))]
    world = World(Map(np.array([0, 0, 0, 102, 102, 22]), blocks, np.zeros((5000, 3))), 0.2)
    a = rng.uniform(5, 95, size=(200, 3)) * [1, 1, 0.2]
    b = a + rng.normal(size=(200, 3)) * 0.4
    counts = [len(world.segment_candidates(p, q)) for p, q in zip(a, b)]
    assert max(counts) < 60 and np.mean(counts) < 20  # against 5,000 for all pairs
    # ... and the answers equal the all-pairs ones.
    slow = World(world.map, 0.2, broad_phase=False)
    assert np.array_equal(world.segments_free(a, b), slow.segments_free(a, b))


def test_margin_defaults_and_errors():
    m = parse_text("boundary 0 0 0 1 1 1\n")
    assert World(m).margin == default_margin() == pytest.approx(0.25)
    assert World(parse_text("boundary 0 0 0 1 1 1\nmargin 0.1\n")).margin == 0.1
    assert World(parse_text("boundary 0 0 0 1 1 1\nmargin 0.1\n"), 0.2).margin == 0.2
    with pytest.raises(WorldError, match="leaves no free space"):
        World(m, 0.5)
    with pytest.raises(WorldError, match=">= 0"):
        World(m, -1)


def test_empty_world():
    world = World(parse_text("boundary 0 0 0 10 10 10\n"), 0.25)
    assert world.segment_free([1, 1, 1], [9, 9, 9])
    assert not world.segment_free([1, 1, 1], [9.8, 9, 9])
    distance, block = world.nearest_obstacle(np.array([[1.0, 1, 1]]))
    assert distance[0] == np.inf and block[0] == -1


def test_scalar_fast_paths_equal_vectorised():
    rng = np.random.default_rng(6)
    world = World(random_map(rng, 150, size=12.0), margin=0.1)
    a = rng.uniform(-0.5, 12.5, size=(3000, 3))
    b = a + rng.normal(size=(3000, 3)) * rng.choice([0.05, 0.6, 4.0], size=(3000, 1))
    batch = world.segments_free(a, b)
    assert 0.1 < batch.mean() < 0.9
    assert [world.segment_free(p, q) for p, q in zip(a, b)] == batch.tolist()
    assert [world.point_free(p) for p in a] == world.points_free(a).tolist()
    # Boxes that touch exactly: segments ending on faces and running along them.
    faces = world.lo[:50] + (world.hi[:50] - world.lo[:50]) * rng.integers(0, 2, size=(50, 3))
    starts = faces + rng.normal(size=(50, 3))
    batch = world.segments_free(starts, faces)
    assert [world.segment_free(p, q) for p, q in zip(starts, faces)] == batch.tolist()


def test_subdivide_splits_each_leg_into_the_fewest_equal_pieces():
    rng = np.random.default_rng(4)
    path = rng.uniform(-3, 3, size=(7, 3))
    path[3] = path[2]  # a repeated point: a leg of length 0 stays one piece
    points, pieces = subdivide(path, 0.7)
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert pieces.tolist() == [max(1, int(np.ceil(n / 0.7))) for n in lengths]
    assert np.linalg.norm(np.diff(points, axis=0), axis=1).max() <= 0.7 + 1e-12
    ends = np.r_[0, np.cumsum(pieces)]
    assert np.array_equal(points[ends], path)  # every original vertex, exactly
    assert distinct(path, 1e-9).tolist() == [True, True, True, False, True, True, True]


SLAB_MAP = '''
import numpy as np
from qnav_core.world import broadphase
from qnav_core.world.maps import parse_text
from qnav_core.world.space import World
rng = np.random.default_rng(0)
lines = ["boundary 0 0 0 100 100 100"]
lines += [f"block 0 0 {0.4 * i:g} 100 100 {0.4 * i + 50:g}" for i in range(100)]
lines += ["block " + " ".join(f"{v:.2f}" for v in (*p, *(p + 0.02)))
          for p in rng.uniform(1, 99, size=(450, 3))]
text = "\\n".join(lines) + "\\n"
assert len(text) < 23_000
world = World(parse_text(text), 0.1)
exact = World(parse_text(text), 0.1, broad_phase=False)
grid = world.grid
assert grid.n_entries <= max(broadphase.MAX_ENTRIES, world.n_blocks), grid.n_entries
assert len(grid.everywhere) == 100  # the slabs, kept once each
p = rng.uniform(0, 100, (2000, 3))
q = p + rng.normal(0, 20, (2000, 3))
assert np.array_equal(world.points_free(p), exact.points_free(p))
assert np.array_equal(world.segments_free(p, q), exact.segments_free(p, q))
assert [world.segment_free(a, b) for a, b in zip(p[:200], q[:200])] == [
    exact.segment_free(a, b) for a, b in zip(p[:200], q[:200])]
print("ok")
'''


def test_overlapping_slabs_do_not_fill_every_cell():
    """100 slabs across a 100 m map and 450 two-centimetre blocks (21 KB): every slab used to
    be registered in each of the ~130,000 cells it covers (1.5 GB). In 600 MB now, with the
    same answers as the exact test alone."""
    from tools import run_memory_limited

    done = run_memory_limited(SLAB_MAP, megabytes=600)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-2000:]


def test_the_broad_phase_grows_its_cells_to_bound_its_entries(monkeypatch):
    from qnav_core.world import broadphase

    monkeypatch.setattr(broadphase, "MAX_ENTRIES", 2000)
    rng = np.random.default_rng(3)
    lo = rng.uniform(0, 90, (300, 3))
    blocks = np.hstack([lo, lo + rng.uniform(0.05, 8.0, (300, 3))])
    text = "boundary 0 0 0 100 100 100\n" + "".join(
        "block " + " ".join(f"{v:.3f}" for v in b) + "\n" for b in blocks)
    world = World(parse_text(text), 0.2)
    exact = World(parse_text(text), 0.2, broad_phase=False)
    assert world.grid.n_entries <= 2000
    p = rng.uniform(0, 100, (3000, 3))
    q = p + rng.normal(0, 10, (3000, 3))
    assert np.array_equal(world.points_free(p), exact.points_free(p))
    assert np.array_equal(world.segments_free(p, q), exact.segments_free(p, q))


def _brute_signed(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Signed distance to the nearest box, one box at a time (negative inside: the depth)."""
    best = np.full(len(points), np.inf)
    for box_lo, box_hi in zip(lo, hi):
        gap = np.maximum(box_lo - points, points - box_hi)
        outside = np.sqrt((np.maximum(gap, 0.0) ** 2).sum(axis=1))
        best = np.minimum(best, np.where(gap.max(axis=1) > 0, outside, gap.max(axis=1)))
    return best


@pytest.mark.parametrize("seed", range(6))
def test_min_clearance_equals_the_brute_minimum_over_every_state(seed):
    """The judge's minimum clearance from a fraction of the queries equals the minimum over
    every state of a brute-force signed distance (blocks one at a time, then the walls), for
    flights of millimetre steps that pass near, touch and enter blocks."""
    rng = np.random.default_rng(seed)
    lo = rng.uniform(0, 9, size=(25, 3))
    blocks = np.hstack([lo, lo + rng.uniform(0.2, 2.0, size=(25, 3))])
    world = World(Map(boundary=np.array([0.0, 0, 0, 10, 10, 10]), blocks=blocks,
                      colors=np.zeros((25, 3))), 0.1)
    steps = rng.normal(size=(30_000, 3))
    steps *= rng.uniform(0.0, 5e-3, size=(30_000, 1)) / np.linalg.norm(steps, axis=1, keepdims=True)
    walk = np.clip(rng.uniform(1, 9, 3) + np.cumsum(steps, axis=0), 0.05, 9.95)
    raw = _brute_signed(walk, blocks[:, :3], blocks[:, 3:])  # clearance is to the raw blocks
    walls = np.minimum(walk, 10.0 - walk).min(axis=1)
    assert world.min_clearance(walk) == pytest.approx(raw.min(), abs=1e-12)
    assert world.min_clearance(walk, boundary=True) == pytest.approx(
        np.minimum(raw, walls).min(), abs=1e-12)


def test_lipschitz_min_is_exact_for_any_distance_and_any_length():
    """Against the dense minimum for a distance to scattered points, at lengths around every
    stride boundary and for points in any order (not a walk)."""
    from scipy.spatial import cKDTree

    from qnav_core.world.geometry import lipschitz_min

    rng = np.random.default_rng(7)
    tree = cKDTree(rng.uniform(0, 10, size=(200, 3)))

    def distance(p):
        return tree.query(p)[0]

    for n in (0, 1, 2, 255, 256, 257, 4097, 20_000):
        points = rng.uniform(0, 10, size=(n, 3))
        dense = distance(points).min() if n else np.inf
        assert lipschitz_min(distance, points) == dense
    walk = np.cumsum(rng.normal(scale=1e-3, size=(50_000, 3)), axis=0) + 5.0
    assert lipschitz_min(distance, walk) == distance(walk).min()


def test_missions_on_the_same_map_share_its_worlds_and_an_edit_does_not():
    """``obstacles_of``: one process's missions on equal maps get the same obstacles (each world
    built once); a moved block, another file name or another start is another map; the cache
    keeps only the last ``KEPT_MAPS``."""
    from dataclasses import replace

    from qnav_core.world import free_spaces as fs

    room = Map(boundary=np.array([0.0, 0, 0, 10, 10, 5]),
               blocks=np.array([[4.0, 4, 0, 6, 6, 5]]), colors=np.zeros((1, 3)),
               start=np.array([1.0, 1, 1]), goal=np.array([9.0, 9, 1]), source="room.txt",
               block_lines=(2,))
    same = replace(room, blocks=room.blocks.copy())
    first = fs.obstacles_of(room)
    assert fs.obstacles_of(same) is first
    assert first.free_space(0.3) is fs.obstacles_of(same).free_space(0.3)
    for other in (replace(room, blocks=np.array([[4.0, 4, 0, 6, 6.5, 5]])),
                  replace(room, source="other.txt"), replace(room, start=np.array([1.0, 2, 1]))):
        assert fs.obstacles_of(other) is not first
    for k in range(fs.KEPT_MAPS):
        fs.obstacles_of(replace(room, source=f"filler{k}.txt"))
    assert fs.obstacles_of(room) is not first  # pushed out by KEPT_MAPS newer maps
