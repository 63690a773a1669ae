"""What the scene shows, as numbers (``qnav_core.scene.drawing``), without Blender: each against a
brute-force loop or an analytic result."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qnav_core.scene import drawing


def random_forest(seed: int, n: int = 300) -> np.ndarray:
    """Parent indices of a random forest: node i's parent is an earlier node, or -1 (a root)."""
    rng = np.random.default_rng(seed)
    parents = np.array([-1] + [int(rng.integers(0, i)) for i in range(1, n)])
    parents[rng.choice(np.arange(1, n), 3, replace=False)] = -1
    return parents


@pytest.mark.parametrize("seed", range(5))
def test_tree_chains_cover_every_edge_once(seed):
    parents = random_forest(seed)
    edges = []
    for chain in drawing.tree_chains(parents):
        assert all(parents[b] == a for a, b in zip(chain[:-1], chain[1:]))  # parent to child
        edges += list(zip(chain[:-1].tolist(), chain[1:].tolist()))
    expected = [(int(parents[i]), i) for i in range(len(parents)) if parents[i] >= 0]
    assert sorted(edges) == sorted(expected)  # every edge, none twice


def test_tree_chains_of_a_lone_root_and_a_path():
    assert drawing.tree_chains(np.array([-1])) == []
    (chain,) = drawing.tree_chains(np.array([-1, 0, 1, 2]))
    assert chain.tolist() == [0, 1, 2, 3]


@pytest.mark.parametrize("sides, scale", [((18.0, 24.0, 0.0), 1.0), ((3.0, 4.0, 12.0), 13 / 30),
                                          ((60.0, 0.0, 0.0), 2.0)])
def test_drawing_scale_is_the_diagonal_over_30_m(sides, scale):
    for corner in ((0.0, 0.0, 0.0), (-7.0, 3.5, 2.0)):  # wherever the map sits
        boundary = np.r_[corner, np.add(corner, sides)]
        assert drawing.drawing_scale(boundary) == pytest.approx(scale, rel=1e-12)


def test_drone_size_grows_with_maps_over_15_m():
    assert drawing.drone_size([0, 0, 0, 10, 0, 0]) == pytest.approx(0.25)
    assert drawing.drone_size([0, 0, 0, 15, 0, 0]) == pytest.approx(0.25)
    assert drawing.drone_size([0, 0, 0, 30, 0, 0]) == pytest.approx(0.5)
    assert drawing.drone_size([0, 0, 0, 60, 0, 0]) == pytest.approx(1.0)


def test_speed_bins_at_bin_centres_and_extremes():
    bins = drawing.SPEED_BINS
    top = 3.0
    speeds = np.r_[0.0, (np.arange(bins) + 0.5) / bins * top, top]
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(len(speeds), 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    got = drawing.speed_bins(directions * speeds[:, None])
    assert got.tolist() == [0, *range(bins), bins - 1]  # the top speed is in the top bin


def test_speed_bins_of_a_still_trajectory_are_all_slowest():
    assert drawing.speed_bins(np.zeros((5, 3)), bins=4).tolist() == [0] * 5


def test_speed_runs_match_a_loop():
    rng = np.random.default_rng(1)
    n = 200
    pos = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    speed = np.abs(np.sin(np.linspace(0, 9, n))) + 0.05 * rng.random(n)
    speed[50] = 0.0  # a one-sample dip: a run of one point, dropped
    vel = speed[:, None] * np.array([0.6, 0.0, 0.8])
    bins = drawing.speed_bins(vel)
    expected_runs, expected_bins = [], []
    a = 0
    for i in range(1, n + 1):
        if i == n or bins[i] != bins[a]:
            run = pos[a : min(i + 1, n)]  # up to and including the next run's first point
            if len(run) >= 2:
                expected_runs.append(run)
                expected_bins.append(int(bins[a]))
            a = i
    runs, run_bins = drawing.speed_runs(pos, vel)
    assert run_bins == expected_bins
    assert len(runs) == len(expected_runs)
    for got, want in zip(runs, expected_runs):
        assert np.array_equal(got, want)


@pytest.mark.parametrize("fps, speed", [(30, 1.0), (24, 2.5), (30, 0.5), (60, 3.0)])
def test_flight_frames_match_a_loop(fps, speed):
    rng = np.random.default_rng(fps)
    t = np.r_[0.0, np.cumsum(rng.uniform(0.001, 0.02, 400))]
    frames, sample = drawing.flight_frames(t, fps, speed)
    duration = t[-1]
    expected_frames, expected_sample = [], []
    frame = 1
    while True:
        time = min((frame - 1) * speed / fps, duration)
        k = next((i for i, ti in enumerate(t) if ti >= time), len(t) - 1)
        expected_frames.append(frame)
        expected_sample.append(k)
        if time >= duration:
            break
        frame += 1
    assert frames.tolist() == expected_frames
    assert sample.tolist() == expected_sample
    assert sample[0] == 0 and sample[-1] == len(t) - 1  # from the first state to the last


def test_flight_frames_count_for_a_round_duration():
    t = np.linspace(0.0, 2.0, 1001)  # 2 s at 30 fps: frames 1 to 61, one every 1/30 s
    frames, sample = drawing.flight_frames(t, 30)
    assert frames.tolist() == list(range(1, 62))
    assert np.allclose(t[sample], np.minimum(np.arange(61) / 30, 2.0), atol=2.0 / 1000)


def brute_heading(at: np.ndarray, fps: int, speed: float) -> np.ndarray:
    """The chase camera's heading, one frame at a time: central-difference velocity, its x, y
    averaged over a window of round(fps / speed) frames (zero outside the flight), held at the
    last frame with a non-zero average (the first such frame before it)."""
    n = len(at)
    window = max(round(fps / speed), 1)
    velocity = np.zeros((n, 2))
    for i in range(n):
        if n == 1:
            break
        lo, hi = max(i - 1, 0), min(i + 1, n - 1)
        velocity[i] = (at[hi, :2] - at[lo, :2]) / (hi - lo)
    mean = np.zeros((n, 2))
    for i in range(n):
        for j in range(i - window // 2, i - window // 2 + window):
            if 0 <= j < n:
                mean[i] += velocity[j] / window
    moving = [math.hypot(*m) > 1e-6 * speed for m in mean]
    if not any(moving):
        return np.tile([1.0, 0.0], (n, 1))
    out = np.zeros((n, 2))
    held = mean[moving.index(True)]
    for i in range(n):
        if moving[i]:
            held = mean[i]
        out[i] = held / math.hypot(*held)
    return out


@pytest.mark.parametrize("fps, speed", [(30, 1.0), (30, 2.0), (24, 0.7), (25, 1.0)])
def test_chase_heading_matches_a_loop(fps, speed):
    n = 150
    s = np.linspace(0, 1, n)
    at = np.c_[5 * np.cos(4 * s), 5 * np.sin(4 * s), 1 + s]
    at[50:110] = at[50]  # a hover of two seconds: the heading holds
    got = drawing.chase_heading(at, fps, speed)
    assert np.allclose(got, brute_heading(at, fps, speed), atol=1e-9)
    assert np.allclose(np.linalg.norm(got, axis=1), 1.0)


def test_chase_heading_of_a_drone_that_never_moves_looks_along_x():
    at = np.tile([1.0, 2.0, 3.0], (40, 1))
    assert np.array_equal(drawing.chase_heading(at, 30), np.tile([1.0, 0.0], (40, 1)))


def test_chase_camera_behind_and_above_a_straight_flight():
    t = np.linspace(0.0, 4.0, 801)
    pos = np.c_[3.0 * t, -2.0 * t, np.full_like(t, 1.5)]  # 13**0.5 m/s along (3, -2)
    for boundary, scale in (([0, 0, 0, 10, 10, 3], 1.0), ([0, 0, 0, 60, 0, 0], 2.0)):
        frames, cam = drawing.chase_camera_path(t, pos, boundary, fps=30, speed=1.0)
        _, sample = drawing.flight_frames(t, 30)
        behind = -np.array([3.0, -2.0, 0.0]) / math.sqrt(13) * drawing.CHASE_BACK_M * scale
        expected = pos[sample] + behind + [0.0, 0.0, drawing.CHASE_UP_M * scale]
        assert len(frames) == len(cam) == 121
        assert np.allclose(cam, expected, atol=1e-9)


def test_framing_corners_pad_the_boundary_about_its_centre():
    boundary = [0.0, 0.0, 0.0, 10.0, 20.0, 8.0]
    corners = drawing.framing_corners(boundary)
    pad = drawing.FRAMING_PAD
    lo = np.array([5 - 5 * pad, 10 - 10 * pad, 4 - 4 * pad])
    hi = np.array([5 + 5 * pad, 10 + 10 * pad, 4 + 4 * pad])
    assert corners.shape == (8, 3)
    assert {tuple(c) for c in np.round(corners, 9)} == {
        (x, y, z) for x in np.round([lo[0], hi[0]], 9) for y in np.round([lo[1], hi[1]], 9)
        for z in np.round([lo[2], hi[2]], 9)}
    low = drawing.framing_corners(boundary, content_top=2.0)  # the sky above 2 m is empty
    assert low[:, 2].min() == pytest.approx(1 - pad) and low[:, 2].max() == pytest.approx(1 + pad)
    assert drawing.framing_corners(boundary, content_top=9.0)[:, 2].max() == pytest.approx(hi[2])
    flat = drawing.framing_corners(boundary, content_top=-1.0)  # never a box of no height
    assert flat[:, 2].max() - flat[:, 2].min() == pytest.approx(1e-3 * pad)


def test_waypoint_corners_drop_points_on_straight_legs():
    waypoints = np.array([[0, 0, 1], [1, 0, 1], [2, 0, 1], [2, 1, 1], [2, 3, 1.0]])
    assert drawing.waypoint_corners(waypoints).tolist() == [[0, 0, 1], [2, 0, 1], [2, 3, 1]]


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Brute force: each point's distance to the nearest segment of ``line``."""
    a, b = line[:-1][None], line[1:][None]
    d = b - a
    t = np.clip(((points[:, None] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300), 0, 1)
    return np.linalg.norm(points[:, None] - (a + t[..., None] * d), axis=-1).min(axis=1)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("tolerance", [1e-3, 0.05])
def test_simplified_polyline_stays_within_its_tolerance(seed, tolerance):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 4 * np.pi, 700)
    points = np.c_[np.cos(t), np.sin(2 * t), 0.1 * t] + rng.normal(0, 2e-4, (len(t), 3))
    kept = drawing.simplify_polyline(points, tolerance)
    assert kept[0] == 0 and kept[-1] == len(points) - 1 and np.all(np.diff(kept) > 0)
    assert _distance_to_polyline(points, points[kept]).max() <= tolerance + 1e-12
    assert len(kept) < len(points) / 2  # it does drop points


def test_simplified_polyline_of_steps_keeps_only_the_corners():
    """Equal steps along three straight legs (the connect strategy's chains): only the two
    corners and the ends remain."""
    legs = [np.linspace(a, b, 11)[:-1] for a, b in (((0, 0, 0), (1, 0, 0)), ((1, 0, 0), (1, 2, 0)),
                                                     ((1, 2, 0), (1, 2, 3)))]
    points = np.concatenate(legs + [np.array([[1.0, 2, 3]])])
    assert drawing.simplify_polyline(points, 1e-9).tolist() == [0, 10, 20, 30]
    assert drawing.simplify_polyline(points[:2], 0.0).tolist() == [0, 1]


@pytest.mark.parametrize("sides", [(3.0, 4.0, 12.0), (163.0, 163.0, 40.0), (20.0, 20.0, 5.0)])
def test_legible_sizes_follow_the_diagonal_and_clear_the_drone(sides):
    from qnav_core.scene import legibility

    boundary = np.r_[(1.0, -2.0, 0.5), np.add((1.0, -2.0, 0.5), sides)]
    diagonal = math.sqrt(sum(s * s for s in sides))
    assert legibility.diagonal(boundary) == pytest.approx(diagonal, rel=1e-12)
    span = drawing.drone_size(boundary)
    radius = legibility.marker_radius(boundary, span)
    assert radius >= 0.015 * diagonal and radius >= 0.8 * span
    assert radius == pytest.approx(max(0.015 * diagonal, 0.8 * span))
    assert legibility.marker_reach(boundary, span) == pytest.approx(1.3 * radius)


def test_box_edge_ends_are_the_twelve_edges():
    """Against the definition: each edge joins two corners that differ along one axis only, by
    that axis' size; every axis has four; no edge twice."""
    from qnav_core.scene.drawing import box_edge_ends

    box = np.array([1.0, -2.0, 0.5, 4.0, 3.0, 2.5])
    ends = box_edge_ends(np.vstack([box, box + 10.0]))
    assert ends.shape == (48, 3)
    a, b = ends[0:24:2], ends[1:24:2]
    differs = a != b
    assert (differs.sum(axis=1) == 1).all()
    axis = differs.argmax(axis=1)
    assert np.bincount(axis, minlength=3).tolist() == [4, 4, 4]
    size = box[3:] - box[:3]
    assert np.allclose(np.abs(b - a)[np.arange(12), axis], size[axis])
    corners = {tuple(p) for p in ends[:24]}
    assert corners == {(x, y, z) for x in box[[0, 3]] for y in box[[1, 4]] for z in box[[2, 5]]}
    assert len({tuple(sorted((tuple(p), tuple(q)))) for p, q in zip(a, b)}) == 12
    assert np.array_equal(ends[24:], ends[:24] + 10.0)
