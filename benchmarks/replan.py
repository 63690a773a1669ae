"""Re-planning after a map edit against a whole new mission, on the window, forest and city.

    .venv/bin/python benchmarks/replan.py [--maps window forest city] [--repeats 3]

For each map: one full ``run_mission`` (seed 0, a 1 s planning budget, as the add-on plans),
then, from that mission (its caches made once beforehand, as ``replan`` does after the missions
it flies), the median wall time of ``--repeats`` calls of:

- ``kept``: a block far from the path moved by 0.3 m, or a small cube added in a far corner
  where no block is far (the window's walls): the flight is kept, its verdict re-run
  incrementally against the changed block only;
- ``repaired``: a 0.4 m cube added on the middle of the path's longest leg (the cut stretch
  re-planned, the whole path re-fitted, flown and judged again);
- ``preview``: the same edit's preview with its default 50 ms budget;
- ``judge``: one full ``judge`` of the kept flight on the edited map (what ``kept`` avoids).

Printed as a markdown table. Times are wall times on a shared machine: medians, not bounds.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from qnav_core.mission.replan import Kind, preview, replan, verdict_cache
from qnav_core.mission.run import MissionOptions, judge, run_mission
from qnav_core.world.maps import Map, read_map

ROOT = Path(__file__).resolve().parents[1]


def path_samples(path: np.ndarray, step: float = 0.1) -> np.ndarray:
    return np.vstack([a + np.linspace(0.0, 1.0, int(np.linalg.norm(b - a) / step) + 2)[:, None]
                      * (b - a) for a, b in zip(path[:-1], path[1:])])


def far_block(mission) -> tuple[int, float]:
    """The block farthest from the path (moving it touches nothing), and its distance."""
    blocks, points = mission.map.blocks, path_samples(mission.plan.waypoints)
    gap = np.maximum(np.maximum(blocks[:, None, :3] - points, points - blocks[:, None, 3:]), 0)
    distance = np.sqrt((gap**2).sum(axis=2)).min(axis=1)
    return int(np.argmax(distance)), float(distance.max())


FAR_M = 2.0
"""A block this far from every waypoint counts as far from the path."""


def moved_far(mission) -> Map:
    """The farthest block moved by 0.3 m; on a map with none far from the path (the window's
    walls), a 0.4 m cube added in the boundary's corner farthest from it instead."""
    m, path = mission.map, mission.plan.waypoints
    k, distance = far_block(mission)
    if distance > FAR_M:
        blocks = m.blocks.copy()
        blocks[k] += [0.3, 0.0, 0.0, 0.3, 0.0, 0.0]
        return replace(m, blocks=blocks)
    corners = np.array([[m.boundary[i], m.boundary[j + 1], m.boundary[2]]
                        for i in (0, 3) for j in (0, 3)])
    points = path_samples(path)
    corner = corners[np.argmax(np.linalg.norm(corners[:, None] - points, axis=2).min(axis=1))]
    inward = np.sign(0.5 * (m.boundary[:3] + m.boundary[3:]) - corner)
    lo = corner + inward * 0.3
    cube = np.r_[np.minimum(lo, lo + inward * 0.4), np.maximum(lo, lo + inward * 0.4)]
    return replace(m, blocks=np.vstack([m.blocks, cube]),
                   colors=np.vstack([m.colors, [0.0, 0.0, 255.0]]), block_lines=())


def cube_on_path(mission, half: float = 0.2) -> Map:
    path = mission.plan.waypoints
    k = int(np.argmax(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    centre = 0.5 * (path[k] + path[k + 1])
    blocks = np.vstack([mission.map.blocks, np.r_[centre - half, centre + half]])
    colors = np.vstack([mission.map.colors, [255.0, 0.0, 0.0]])
    return replace(mission.map, blocks=blocks, colors=colors, block_lines=())


def median_time(call, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def bench_map(name: str, repeats: int) -> dict:
    options = MissionOptions.of(seed=0, time_budget=1.0)
    t0 = time.perf_counter()
    mission = run_mission(read_map(ROOT / "maps" / f"{name}.txt"), options)
    full_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    verdict_cache(mission)
    cache_s = time.perf_counter() - t0
    far, onto = moved_far(mission), cube_on_path(mission)
    kept_s, kept = median_time(lambda: replan(mission, far, options), repeats)
    repaired_s, repaired = median_time(lambda: replan(mission, onto, options), repeats)
    preview_s, shown = median_time(lambda: preview(mission, onto, options), repeats)
    spaces = kept.mission.spaces
    judge_s, _ = median_time(lambda: judge(spaces, mission.flight), repeats)
    return dict(map=name, states=len(mission.flight.pos), blocks=mission.map.n_blocks,
                full=full_s, cache=cache_s, kept=kept_s, kept_kind=kept.kind,
                repaired=repaired_s, repaired_kind=repaired.kind, reason=repaired.reason,
                stages=_stages(repaired.mission.report),
                preview=preview_s, preview_kind=shown.kind, judge=judge_s)


def _stages(report) -> str:
    """Where a repaired mission's time went: the repair's search, the trajectory, the flight."""
    parts = (("re-plan", report.planning_time_s), ("trajectory", report.trajectory_time_s),
             ("flight", report.simulation_wall_time_s))
    return ", ".join(f"{name} {value:.2f} s" for name, value in parts if value is not None)


def table(rows: list[dict]) -> str:
    head = ("| map | blocks | states | full mission | cache (once) | kept | full judge |"
            " repaired | preview (50 ms) |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    lines = [head]
    for r in rows:
        kind = "" if r["repaired_kind"] == Kind.REPAIRED else f" ({r['repaired_kind']})"
        lines.append(
            f"| {r['map']} | {r['blocks']:,} | {r['states']:,} | {r['full']:.2f} s"
            f" | {r['cache'] * 1e3:.0f} ms | {r['kept'] * 1e3:.1f} ms ({r['kept_kind']})"
            f" | {r['judge'] * 1e3:.0f} ms | {r['repaired']:.2f} s{kind}"
            f" | {r['preview'] * 1e3:.0f} ms ({r['preview_kind']}) |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=["window", "forest", "city"])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = [bench_map(name, args.repeats) for name in args.maps]
    print(table(rows))
    for r in rows:
        print(f"- {r['map']}: repaired: {r['reason']} ({r['stages']})")


if __name__ == "__main__":
    main()
