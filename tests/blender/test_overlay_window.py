"""The overlay drawn for real: a windowed Blender (Debian's 3.4 binary on a virtual X screen)
shows a re-planned mission through the draw handler with the ``gpu`` module, and the 3D View
draws it without an error, while no tree, path, trajectory or shell objects exist. The bpy
module cannot draw (test_overlay.py checks the data there)."""

from __future__ import annotations

from pathlib import Path

from tools import window_session

ROOT = Path(__file__).resolve().parents[2]
SESSION = Path(__file__).with_name("overlay_session.py")


def test_the_overlay_draws_in_a_window(tmp_path):
    r = window_session(SESSION, ROOT / "maps" / "window.txt", tmp_path / "overlay.json",
                       tmp_path, screen="1280x800")
    assert r["outcome"] == "drawn", r
    assert r["draws"] > 0 and r["error"] == "" and r["failures"] == 0
    assert r["status"].startswith("reached the goal")
    assert not any(r["parts"][part] for part in ("tree", "path", "trajectory", "inflated"))
    assert names_of_drone(r["parts"]["drone"]) and r["drone_reused"]
    assert set(r["visible"]) == {"tree", "path", "waypoints", "trajectory", "trajectory_rgba",
                                 "shells", "preview", "preview_cut"}


def names_of_drone(objects: list[str]) -> bool:
    return "qnav drone" in objects and "qnav flown path" in objects
