"""Live editing as a user's hand does it: a windowed Blender (Debian's binary on a virtual X
screen, events simulated: G, an axis, mouse moves, the distance typed, Enter) drags a block
while Re-plan on change is on, once per re-plan kind, and Blender's own event loop previews
the path during the drag and draws the re-planned mission when it ends; then an Esc in the
middle of a drag. The times are benchmarks/addon.py's (``--drag``); here, what is drawn."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from brute import polyline_enters_box
from tools import window_session

ROOT = Path(__file__).resolve().parents[2]
SESSION = Path(__file__).with_name("drag_session.py")


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("drag")
    result = window_session(SESSION, ROOT / "maps" / "window.txt", tmp / "drag.json", tmp,
                            events=True, timeout=400)
    assert result["outcome"] == "ended", result["outcome"]
    return result


@pytest.mark.parametrize("kind", ["kept", "repaired", "full"])
def test_a_drag_previews_then_draws_the_replanned_mission(session, kind):
    drag = next(d for d in session["drags"] if d["kind"] == kind)
    moved = np.array(drag["from"])
    moved[drag["axis"]] += drag["value"]
    assert np.allclose(drag["to"], moved, atol=1e-4)  # the drag went where it was typed
    assert drag["replan"].startswith(f"{kind}:"), drag["replan"]
    assert drag["status"] == "success"
    # the overlay shows the new mission's path, point for point, as the path object would
    assert np.array_equal(np.array(drag["overlay_path"]), np.array(drag["drawn_waypoints"]))
    assert np.array_equal(np.array(drag["drawn_waypoints"])[[0, -1]],
                          np.array(drag["mission_path"])[[0, -1]])
    # previews were drawn while dragging, and created no data-block at all
    assert drag["previews"] >= 1 and drag["preview_points"]
    assert drag["preview_data"] == dict.fromkeys(drag["preview_data"], 0)
    assert not drag["preview_left"]  # the drawn mission replaced the preview


def test_kept_keeps_the_path_and_repaired_goes_round_the_block(session):
    kept, repaired = (next(d for d in session["drags"] if d["kind"] == k)
                      for k in ("kept", "repaired"))
    assert kept["mission_path"] == kept["path_before"]
    path, box = np.array(repaired["mission_path"]), np.array(repaired["box"])
    before = np.array(repaired["path_before"])
    assert polyline_enters_box(before, box, repaired["margin"])  # the drop cut the old path
    assert not polyline_enters_box(path, box, repaired["margin"])  # the new one goes round it
    assert np.array_equal(path[0], before[0]) and np.array_equal(path[-1], before[-1])


def test_esc_in_a_drag_leaves_no_trace(session):
    assert session["esc_previewed"]  # a preview was on screen when Esc came
    esc = session["esc"]
    assert esc["back"] and not esc["preview_left"] and not esc["pending"]
    assert esc["data"] == dict.fromkeys(esc["data"], 0)
