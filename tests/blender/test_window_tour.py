"""A first-time user's tour in a real Blender window (Debian's 3.4 binary on a virtual X screen,
the factory startup scene): Load Map, Plan & Fly, mid-flight, the top camera, with a screenshot
at each step. The screenshots are kept in ``QNAV_ARTIFACTS`` (CI sets it; else the test's temporary
folder) for a person to look at; the test asserts what can be measured: the map framed whole
after Load Map, the sidebar following the run, qnav's cameras kept through a mission, and the
timeline showing the flight's frames."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from tools import window_session

ROOT = Path(__file__).resolve().parents[2]
SESSION = Path(__file__).with_name("tour_session.py")
STEPS = ("start", "loaded", "running", "flown", "mid-flight", "top camera")


def test_the_tour_frames_the_map_shows_progress_keeps_cameras_and_fits_the_timeline(tmp_path):
    shots = Path(os.environ.get("QNAV_ARTIFACTS", tmp_path)) / "window_tour"
    tour = window_session(SESSION, ROOT / "maps" / "forest.txt", tmp_path / "tour.json",
                          tmp_path, str(shots), screen="1600x900", events=True, timeout=400)
    assert tour["outcome"] == "ended", tour
    assert tour["load"] == ["FINISHED"] and tour["plan"] == ["RUNNING_MODAL"]

    # Every step has a screenshot, and no two consecutive ones are the same picture.
    from PIL import Image

    images = [np.asarray(Image.open(tour["shots"][step]).convert("RGB")) for step in STEPS]
    for before, after in zip(images, images[1:]):
        assert before.shape == after.shape and (before != after).any()

    # After Load Map the whole map is in the 3D view, left of the sidebar.
    corners = tour["corners"]
    points = np.array(corners["points"], dtype=float)
    assert not np.isnan(points).any()
    assert (points[:, 0] >= 0).all() and (points[:, 0] <= corners["width"] - corners["sidebar"]).all()
    assert (points[:, 1] >= 0).all() and (points[:, 1] <= corners["height"]).all()

    # The sidebar followed the run (a stage with its own total), then said the verdict.
    stages = [s for s in tour["statuses"] if s.startswith(("plan", "trajectory", "flight"))]
    assert stages and tour["statuses"][-1].startswith("reached the goal")
    for text in stages:
        if " of " in text and text.startswith("flight"):
            elapsed, total = (float(v.split()[0]) for v in text.split(": ", 1)[1].split(" of "))
            assert elapsed <= total

    # qnav's cameras are the same objects after the mission as after Load Map.
    assert tour["cameras_before"] == tour["cameras_after"] and None not in tour["cameras_after"].values()

    # The scene's frames are the flight's, and the timeline's view shows all of them.
    first, last = tour["frames"]
    assert last > first
    left, right = tour["timeline"]
    assert left <= first and right >= last
