"""The mission end to end: every bundled map, the report against the npz (recomputed here),
exit codes for each failure kind, and qnav bench surviving a failing mission."""

from __future__ import annotations

import csv
import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest
from brute import brute_inside

from qnav_core.base.resources import bundled_maps, maps_dir
from qnav_core.mission.run import MissionOptions, point_mass_time, run_mission
from qnav_core.vehicles import load_vehicle
from qnav_core.world.maps import read_map
from qnav_core.world.space import World

NPZ_KEYS = ("tree_nodes", "tree_parents", "waypoints_raw", "waypoints", "t_des", "pos_des",
            "vel_des", "acc_des", "yaw_des", "t", "pos", "vel", "quat", "omega", "rotor_speeds",
            "boundary", "blocks", "margin")
REPORT_KEYS = ("status", "map", "start", "goal", "seed", "parameters", "planning_time_s",
               "trajectory_time_s", "simulation_wall_time_s", "path_length_m",
               "trajectory_duration_s", "flight_time_s", "goal_error_m", "tracking_rms_m",
               "tracking_max_m", "min_clearance_m", "collision", "max_speed_mps", "max_tilt_deg",
               "qnav_version")


def fly(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qnav_core.cli", "fly", *args],
                          capture_output=True, text=True, timeout=timeout)


def test_fly_default_map_writes_a_consistent_record(tmp_path):
    out = tmp_path / "mission"
    done = fly("--iterations", "2500", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "qnav fly: success" in done.stderr
    report = json.loads((out / "report.json").read_text())
    for key in REPORT_KEYS:
        assert key in report, key
    data = np.load(out / "mission.npz")
    for key in NPZ_KEYS:
        assert key in data, key
    for name in ("position", "velocity", "tracking_error", "map_top", "map_oblique"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    if importlib.util.find_spec("plotly") is not None:  # the browser page, beside the plots
        assert (out / "mission.html").stat().st_size > 3_000_000
        assert "note: wrote mission.html" in done.stderr
    # Recompute the report's figures from the arrays, independently of the mission code.
    pos, t = data["pos"], data["t"]
    assert report["goal_error_m"] == pytest.approx(np.linalg.norm(pos[-1] - report["goal"]))
    assert report["max_speed_mps"] == pytest.approx(np.linalg.norm(data["vel"], axis=1).max())
    qw, qx, qy, qz = data["quat"].T
    tilt = np.degrees(np.arccos(np.clip(1 - 2 * (qx**2 + qy**2), -1, 1)))
    assert report["max_tilt_deg"] == pytest.approx(tilt.max())
    path = data["waypoints"]
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert report["path_length_m"] == pytest.approx(length, rel=1e-9)
    assert np.diff(data["t_des"]).max() <= 0.01 + 1e-12  # at least 100 Hz
    assert np.diff(t).max() <= 0.01
    # No collision, by a brute-force check of the flown positions against the inflated blocks.
    m = read_map(report["map"])
    margin = float(data["margin"])
    lo, hi = m.blocks[:, :3] - margin, m.blocks[:, 3:] + margin
    assert not brute_inside(pos, lo, hi).any()
    assert report["collision"] is False
    # Clearance: raw blocks and walls, minus the drone's half-size.
    below = m.blocks[None, :, :3] - pos[:, None]
    gaps = np.maximum(np.maximum(below, pos[:, None] - m.blocks[None, :, 3:]), 0)
    to_blocks = np.sqrt((gaps**2).sum(axis=2)).min(axis=1)
    to_walls = np.minimum(pos - m.boundary[:3], m.boundary[3:] - pos).min(axis=1)
    half = load_vehicle(report["parameters"]["drone"]).half_size
    assert report["min_clearance_m"] == pytest.approx(np.minimum(to_blocks, to_walls).min() - half)
    again = fly("--iterations", "100", "--out", str(out))
    assert again.returncode == 2 and "not empty" in again.stderr  # nothing overwritten


@pytest.mark.parametrize("path", bundled_maps(), ids=lambda p: p.stem)
def test_every_bundled_map_succeeds(path):
    # The slalom's 0.6 m slots leave 4 cm of room at 0.28 m: its narrow gaps need more samples.
    iterations = {"city": 1500, "slalom": 15000}.get(path.stem, 4000)
    mission = run_mission(path, MissionOptions.of(seed=1, time_budget=None, iterations=iterations))
    r = mission.report
    assert r.status == "success", r.message
    assert r.collision is False and r.min_clearance_m > 0
    assert r.tracking_rms_m < 0.05
    world = World(read_map(path), r.margin_m)
    assert world.points_free(mission.flight.pos[mission.flight.t > 0.5]).all() or \
        r.notes  # starts in the margin are exempt until the drone leaves it


@pytest.mark.parametrize(
    ("content", "code", "status"),
    [
        ("boundary 0 0 0 10 10 10\nblock 5 0 0 5.5 10 10\nstart 1 1 1\ngoal 9 9 9\n", 3, "no_path"),
        ("boundary 0 0 0 10 10 10\nblock 4 4 4 6 6 6\nstart 5 5 5\ngoal 9 9 9\n", 2,
         "invalid_input"),
        ("boundary 0 0 0 10 10 10\nblok 1 1 1 2 2 2\n", 2, "invalid_input"),
    ],
    ids=["sealed", "start-in-block", "malformed"],
)
def test_exit_codes(tmp_path, content, code, status):
    path = tmp_path / "m.txt"
    path.write_text(content)
    done = fly(str(path), "--time-budget", "0.3", "--out", str(tmp_path / "out"))
    assert done.returncode == code, done.stderr
    assert json.loads((tmp_path / "out" / "report.json").read_text())["status"] == status
    assert "Traceback" not in done.stderr


def test_point_mass_time():
    assert point_mass_time(10.0, 2.0, 4.0) == pytest.approx(10 / 2 + 2 / 4)
    # Too short to reach v_max: accelerate half way, brake the rest.
    assert point_mass_time(0.5, 2.0, 4.0) == pytest.approx(2 * np.sqrt(0.25 * 2 / 4))


def test_bench_survives_a_failing_mission(tmp_path):
    broken = tmp_path / "broken.txt"
    broken.write_text("boundary 0 0 0 1 1\n")
    out = tmp_path / "results.csv"
    maps = [str(maps_dir() / "window.txt"), str(broken)]
    done = subprocess.run(
        [sys.executable, "-m", "qnav_core.cli", "bench", *maps, "--seeds", "2", "--jobs", "2",
         "--iterations", "2000", "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 1  # one map failed ...
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 4  # ... and every mission has its row
    statuses = sorted(r["status"] for r in rows)
    assert statuses == ["invalid_input", "invalid_input", "success", "success"]
    assert "window" in done.stdout and "2/2" in done.stdout
