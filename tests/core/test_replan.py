"""Re-planning after a map edit, against independent references: the full judge for the kept
verdict, brute-force geometry for the repaired flight and the preview's cut flags."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from brute import brute_inside, dense_samples

from qnav_core.mission.incremental import block_edit, incremental_verdict
from qnav_core.mission.replan import Kind, _new_spaces, preview, replan, verdict_cache
from qnav_core.mission.run import MissionOptions, judge, run_mission
from qnav_core.world.maps import Map, read_map

ROOT = Path(__file__).resolve().parents[2]
OPTIONS = MissionOptions.of(seed=0, time_budget=None, iterations=1500)
SPARE = np.array([0.3, 9.3, 0.3, 0.7, 9.7, 0.7])
"""A small block in the window room's far corner, away from its path."""


def with_blocks(map_: Map, blocks: np.ndarray) -> Map:
    colors = np.resize(map_.colors, (len(blocks), 3)) if len(map_.colors) else np.full(
        (len(blocks), 3), 128.0)
    return replace(map_, blocks=blocks, colors=colors, block_lines=())


@pytest.fixture(scope="module")
def window():
    """A flown window mission whose map has a spare block (the last) to move around."""
    base = read_map(ROOT / "maps" / "window.txt")
    map_ = with_blocks(base, np.vstack([base.blocks, SPARE]))
    mission = run_mission(map_, OPTIONS)
    assert mission.status == "success", mission.report.message
    return mission


@pytest.fixture(scope="module")
def forest():
    mission = run_mission(ROOT / "maps" / "forest.txt",
                          MissionOptions.of(seed=0, time_budget=None, iterations=1500))
    assert mission.status == "success", mission.report.message
    return mission


@pytest.fixture(scope="module")
def floor_to_top():
    """Take-off from the floor, landing on a block: end legs judged in the legs' world."""
    map_ = Map(boundary=np.array([0, 0, 0, 8, 8, 4.0]),
               blocks=np.array([[3, 0, 0, 4, 5, 3.0], [6, 5, 0, 7, 6, 1.5],
                                [1, 6, 0, 2, 7, 2.0]]),
               colors=np.full((3, 3), 128.0), start=np.array([1, 1, 0.0]),
               goal=np.array([6.5, 5.5, 1.5]))
    mission = run_mission(map_, OPTIONS)
    assert mission.status == "success", mission.report.message
    return mission


def random_edit(map_: Map, rng: np.random.Generator, pos: np.ndarray) -> Map:
    """One of: move a block, scale one, remove one, add one anywhere, move the block nearest
    the flight (its clearance's owner), drop a block on a flown state (a collision)."""
    blocks = map_.blocks.copy()
    k = int(rng.integers(len(blocks)))
    kind = rng.integers(6)
    if kind == 4:
        gap = np.maximum(np.maximum(blocks[None, :, :3] - pos[::10, None],
                                    pos[::10, None] - blocks[None, :, 3:]), 0.0)
        k = int(np.argmin(np.sqrt((gap**2).sum(axis=2)).min(axis=0)))
        kind = 0
    size = blocks[k, 3:] - blocks[k, :3]
    if kind == 5:
        centre = pos[int(rng.integers(len(pos)))]
        blocks = np.vstack([blocks, np.r_[centre - 0.1, centre + 0.1]])
    elif kind == 0:
        blocks[k] += np.tile(rng.normal(0.0, 0.5, 3), 2)
    elif kind == 1:
        blocks[k, 3:] = blocks[k, :3] + size * rng.uniform(0.5, 1.5, 3)
    elif kind == 2:
        blocks = np.delete(blocks, k, axis=0)
    else:
        lo = map_.boundary[:3] + rng.uniform(0, 1, 3) * (map_.boundary[3:] - map_.boundary[:3])
        blocks = np.vstack([blocks, np.r_[lo, lo + rng.uniform(0.1, 1.0, 3)]])
    return with_blocks(map_, blocks)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name", ["window", "forest", "floor_to_top"])
def test_incremental_verdict_equals_the_full_judge(name, seed, request):
    mission = request.getfixturevalue(name)
    rng = np.random.default_rng(seed)
    current, cache = mission, verdict_cache(mission)
    tested = 0
    for _ in range(10):  # a chain of edits: each starts from the last one's cache
        new = random_edit(current.map, rng, mission.flight.pos)
        edit = block_edit(current.map, new)
        if (edit.old_to_new[list(_resting(current))] < 0).any():
            continue  # a block an end rests on changed: replan makes that a full plan
        spaces = _new_spaces(current, new, edit)
        got = incremental_verdict(cache, edit, spaces, mission.flight)
        want = judge(spaces, mission.flight)
        assert got.min_clearance_m == pytest.approx(want.min_clearance_m, abs=1e-9)
        assert got.collision == want.collision
        assert got.first_collision_s == want.first_collision_s
        current, cache = replace(mission, map=new, spaces=spaces), got.cache
        tested += 1
    assert tested >= 5


def _resting(mission) -> set[int]:
    return {s.block for s in mission.spaces.supports if s is not None and s.block is not None}


def test_a_block_moved_far_away_keeps_the_flight(window):
    blocks = window.map.blocks.copy()
    blocks[-1] += [0.5, -1.0, 0.2, 0.5, -1.0, 0.2]
    done = replan(window, with_blocks(window.map, blocks), OPTIONS)
    assert done.kind == Kind.KEPT, done.reason
    kept = done.mission
    assert kept.trajectory is window.trajectory and kept.flight is window.flight
    assert kept.status == "success"
    want = judge(kept.spaces, kept.flight)
    assert kept.report.min_clearance_m == pytest.approx(want.min_clearance_m, abs=1e-9)
    assert kept.arrays()["waypoints"].shape[1] == 3


def middle_of_longest_leg(waypoints: np.ndarray) -> np.ndarray:
    legs = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    k = int(np.argmax(legs))
    return 0.5 * (waypoints[k] + waypoints[k + 1]), k


def block_on_path(mission, half: float = 0.2) -> tuple[Map, int]:
    """The map with the spare block moved to sit on the middle of the path's longest leg."""
    centre, leg = middle_of_longest_leg(mission.plan.waypoints)
    blocks = mission.map.blocks.copy()
    blocks[-1] = np.r_[centre - half, centre + half]
    return with_blocks(mission.map, blocks), leg


def test_a_block_moved_onto_the_path_repairs_it(window):
    new, leg = block_on_path(window)
    done = replan(window, new, OPTIONS)
    assert done.kind == Kind.REPAIRED, done.reason
    repaired = done.mission
    assert repaired.status == "success", repaired.report.message
    old_wp, new_wp = window.plan.waypoints, repaired.plan.waypoints
    # Only the cut leg and one waypoint of slack either side are re-planned.
    np.testing.assert_array_equal(new_wp[:max(leg - 1, 0) + 1], old_wp[:max(leg - 1, 0) + 1])
    keep = len(old_wp) - 1 - min(leg + 2, len(old_wp) - 1)
    if keep:
        np.testing.assert_array_equal(new_wp[-keep:], old_wp[-keep:])
    # Brute force: the flown states stay out of every judged-inflated block of the new map.
    margin = repaired.spaces.margins.judged
    pos = repaired.flight.pos
    assert not brute_inside(pos, new.blocks[:, :3] - margin, new.blocks[:, 3:] + margin).any()
    assert np.all((pos > new.boundary[:3] + margin) & (pos < new.boundary[3:] - margin))
    assert repaired.report.collision is False
    arrays = repaired.arrays()  # a real plan result: the npz's keys are consistent
    assert len(arrays["tree_parents"]) == len(arrays["tree_nodes"])
    assert arrays["tree_parents"].max() < len(arrays["tree_nodes"])


def test_start_moved_or_options_changed_is_a_full_plan(window):
    fast = MissionOptions.of(seed=0, time_budget=None, iterations=300)
    moved = replan(window, window.map, OPTIONS, start=[1.0, 2.5, 1.0])
    assert moved.kind == Kind.FULL and "start" in moved.reason
    changed = replan(window, window.map, fast)
    assert changed.kind == Kind.FULL and "options" in changed.reason
    assert replan(None, window.map, fast).kind == Kind.FULL


def test_a_moved_start_is_planned_again_from_the_previous_path(window):
    """The full plan's search starts from the old route: its path is free by the dense check
    and no longer than the old one plus the start's move (the triangle inequality's bound on
    the spliced hint, which the search's tree holds)."""
    start = window.map.start + [0.0, 0.3, 0.0]
    moved = replan(window, window.map, OPTIONS, start=start)
    plan = moved.mission.plan
    assert moved.kind == Kind.FULL and moved.mission.status == "success"
    assert any("previous path" in note for note in plan.notes)
    assert plan.cost_m <= window.plan.cost_m + 0.3 + 1e-9
    assert not brute_cut(plan.waypoints, window.map, moved.mission.report.margin_m).any()


def brute_cut(path: np.ndarray, map_: Map, margin: float) -> np.ndarray:
    """Each segment against every inflated block, by dense samples (1 mm)."""
    lo, hi = map_.blocks[:, :3] - margin, map_.blocks[:, 3:] + margin
    return np.array([brute_inside(dense_samples(a, b), lo, hi).any()
                     for a, b in zip(path[:-1], path[1:])])


def test_preview_flags_the_cut_segments(window):
    new, leg = block_on_path(window)
    shown = preview(window, new, OPTIONS, budget_s=0.0)  # no time to repair: flags only
    margin = window.spaces.margins.planning
    np.testing.assert_array_equal(shown.cut, brute_cut(window.plan.waypoints, new, margin))
    assert shown.cut[leg] and shown.kind == Kind.KEPT
    np.testing.assert_array_equal(shown.path, window.plan.waypoints)
    free = preview(window, window.map, OPTIONS)
    assert not free.cut.any() and free.kind == Kind.KEPT


def test_preview_repairs_within_a_budget(window):
    new, _ = block_on_path(window)
    shown = preview(window, new, OPTIONS, budget_s=0.5)
    if shown.kind == Kind.REPAIRED:  # found in time: a free path around the block
        margin = window.spaces.margins.planning
        assert not brute_cut(shown.path, new, margin).any()
        assert not shown.cut.any()
    else:
        assert shown.cut.any()


def test_a_repaired_preview_draws_its_trajectory_where_the_fit_is_quick(window):
    """The window's fit is quick: the repaired preview's trajectory runs from the start to the
    goal past every waypoint, its points outside every block grown by the judged margin (brute
    force); after a long trajectory (the city's: slow to fit) the preview has none."""
    from copy import copy

    from qnav_core.mission.replan import PREVIEW_TRAJECTORY_MAX_SEGMENTS

    new, _ = block_on_path(window)
    assert window.trajectory.n_segments <= PREVIEW_TRAJECTORY_MAX_SEGMENTS
    shown = preview(window, new, OPTIONS, budget_s=0.5)
    assert shown.kind == Kind.REPAIRED
    points = shown.trajectory
    assert points is not None and len(points) > 10
    np.testing.assert_allclose(points[[0, -1]], shown.path[[0, -1]], atol=1e-9)
    nearest = np.linalg.norm(shown.path[:, None] - points[None], axis=2).min(axis=1)
    assert nearest.max() < 0.06  # 0.05 s apart at up to 2 m/s
    margin = window.spaces.margins.judged
    assert not brute_inside(points, new.blocks[:, :3] - margin, new.blocks[:, 3:] + margin).any()
    long = copy(window)
    segments = PREVIEW_TRAJECTORY_MAX_SEGMENTS + 1
    long.trajectory = replace(window.trajectory, knots=np.linspace(0.0, 1.0, segments + 1),
                              coeffs=np.zeros((segments, 3, 8)))
    assert preview(long, new, OPTIONS, budget_s=0.5).trajectory is None


def test_preview_of_a_moved_start_asks_for_a_full_plan(window):
    shown = preview(window, window.map, OPTIONS, start=[1.0, 2.5, 1.0])
    assert shown.kind == Kind.FULL
    np.testing.assert_array_equal(shown.path, window.plan.waypoints)
