"""A render's options have ranges (a typo is refused in one line, never rendered): the script's
parser and the options themselves, without bpy; and an animation has a most frames."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from blender_addon.render.options import MAX_SIDE_PX, options_from_argv, render_options
from qnav_core.base.errors import OptionsError
from qnav_core.scene.drawing import MAX_VIDEO_FRAMES, flight_frames

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("argv", "message"), [
    (["--fps", "1e12"], "--fps: '1e12' is not a whole number"),
    (["--fps", "241"], "--fps: 241 is outside 1 <= fps <= 240"),
    (["--speed", "1e-300"], "--speed: 1e-300 is outside 0.01 <= speed <= 1000"),
    (["--speed", "1e6"], "--speed: 1e+06 is outside 0.01 <= speed <= 1000"),
    (["--samples", "0"], "--samples: 0 is outside 1 <= samples <= 4096"),
    (["--samples", "100000"], "--samples: 100000 is outside 1 <= samples <= 4096"),
    (["--resolution", "\u0661\u0662\u0660x\u0669\u0666"], "is not WIDTHxHEIGHT"),
    (["--resolution", "100000x96"], f"must be even (H.264) and 16 to {MAX_SIDE_PX}"),
    (["--jobs", "1000000"], "--jobs: 1000000 is outside 1 <= jobs <= 256"),
    (["--chunks", "0"], "--chunks: 0 is outside 1 <= chunks <= 10000"),
    (["--frames", "1-9999999999"], "is not a frame range A-B"),
    (["--frames", f"1-{MAX_VIDEO_FRAMES + 1}"], f"need 1 <= A <= B <= {MAX_VIDEO_FRAMES:,}"),
])
def test_a_render_option_out_of_range_is_one_line_and_exit_2(argv, message):
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "render_mission.py"),
                           "maps/window.txt", "--out", "never", *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("render_mission.py: error: argument ") and message in last, last
    assert "Traceback" not in done.stderr and not (ROOT / "never").exists()


def test_the_ranges_hold_for_options_made_in_code_too():
    assert options_from_argv(["--fps", "240", "--speed", "0.01"]).picture.fps == 240
    with pytest.raises(OptionsError, match="fps"):
        render_options(fps=10**12)


def test_an_animation_has_a_most_frames():
    t = np.linspace(0.0, 100.0, 1001)
    frames, shown = flight_frames(t, 24, 1.0)
    assert len(frames) == 2401 and shown[-1] == 1000  # 100 s at 24 fps, and the last state
    longest = MAX_VIDEO_FRAMES - 1  # frames = ceil(duration fps / speed) + 1
    assert len(flight_frames(np.array([0.0, longest / 10.0]), 10, 1.0)[0]) == MAX_VIDEO_FRAMES
    with pytest.raises(OptionsError, match=r"more than 200,000; raise --speed or lower --fps"):
        flight_frames(np.array([0.0, 60.0]), 240, 0.01)
