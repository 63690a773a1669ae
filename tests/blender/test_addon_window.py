"""Plan & Fly as a user runs it: in a windowed Blender (Debian's 3.4 binary, on a virtual X
screen), invoked from the 3D View, driven by Blender's own event loop (its timer and modal
handler, the mission in a worker thread), and cancelled with Esc. The bpy module cannot do
this: it has no event loop, so there the operator runs synchronously (test_addon.py)."""

from __future__ import annotations

from pathlib import Path

from tools import window_session

ROOT = Path(__file__).resolve().parents[2]
SESSION = Path(__file__).with_name("window_session.py")


def session(tmp_path: Path, mode: str) -> dict:
    return window_session(SESSION, ROOT / "maps" / "window.txt", tmp_path / f"{mode}.json",
                          tmp_path, mode, events=True)


def test_plan_and_fly_runs_modal_to_the_end(tmp_path):
    result = session(tmp_path, "fly")
    assert result["invoke"] == ["RUNNING_MODAL"]  # returned at once: the work is in a thread
    assert result["outcome"] == "ended" and result["drone"]
    assert result["final_status"].startswith("reached the goal")
    # The panel's status line followed the planner while Blender kept running its loop.
    assert any(s.startswith("plan: ") for s in result["statuses"][:-1])


def test_escape_cancels_and_draws_nothing(tmp_path):
    result = session(tmp_path, "cancel")
    assert result["pressed_esc"] and result["final_status"] == "cancelled"
    assert not result["drone"]
