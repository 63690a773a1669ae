"""The map editor as a user drives it: a windowed Blender (Debian's binary on a virtual X
screen) loads a map, a block is moved with Blender's translate operator while Re-plan on change
is on, and Blender's own event loop re-plans and draws; Ctrl+Z then steps back through the
re-plan and the move."""

from __future__ import annotations

from pathlib import Path

import pytest
from tools import window_session

ROOT = Path(__file__).resolve().parents[2]
SESSION = Path(__file__).with_name("editor_session.py")


def test_moving_a_block_replans_and_undo_steps_back(tmp_path):
    r = window_session(SESSION, ROOT / "maps" / "window.txt", tmp_path / "editor.json", tmp_path)
    assert r["outcome"] == "ended", r
    assert r["load"] == ["FINISHED"] and r["translate"] == ["FINISHED"]
    assert r["last_status"] == "success" and r["drone"]
    assert r["block_x_after"] == pytest.approx(r["block_x_before"] + 0.4, abs=1e-5)
    assert r["edits"] == "1 block changed"
    assert any("re-planning" in s for s in r["statuses"])
    assert not r["after_undo_drone"]  # the re-plan's drawing undone, the move kept
    assert r["after_undo_block_x"] == pytest.approx(r["block_x_after"], abs=1e-5)
    assert r["after_second_undo_block_x"] == pytest.approx(r["block_x_before"], abs=1e-5)
