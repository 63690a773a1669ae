"""The following camera's shots and the video overlay's drawing, without Blender: the shots keep
the drone in the frame's middle and show it moving at the pace they are framed for; the overlay
draws text, the marker and the inset where it says."""

from __future__ import annotations

import numpy as np

from qnav_core.scene import follow, hud
from qnav_core.scene.drawing import flight_frames

SIZE = (960, 540)


def straight_flight(length: float = 150.0, speed: float = 2.0):
    """A level flight along x then y at ``speed`` m/s, sampled at 100 Hz."""
    t = np.arange(0.0, length / speed, 0.01)
    s = t * speed
    half = length / 2
    pos = np.c_[np.minimum(s, half), np.maximum(s - half, 0.0), np.full_like(s, 2.0)]
    vel = np.gradient(pos, t, axis=0)
    return t, pos, vel


def test_the_shots_keep_the_drone_in_the_middle_and_moving():
    t, pos, vel = straight_flight()
    shots = follow.follow_shots(t, pos, vel, SIZE, 30)
    frames, sample = flight_frames(t, 30)
    at = pos[sample]
    starts = [shot.first for shot in shots] + [int(frames[-1]) + 1]
    assert 3 <= len(shots) < 30 and starts[0] == 1
    steps = []
    for shot, end in zip(shots, starts[1:]):
        px = follow.project(at[shot.first - 1:end - 1], shot.location, shot.target, SIZE)
        assert (np.abs(px - np.array(SIZE) / 2) <= np.array(SIZE) / 2 * follow.FOLLOW_KEEP
                + 1e-6).all()
        steps += list(np.linalg.norm(np.diff(px, axis=0), axis=1))
        view = shot.location - shot.target  # seen from above at the stated elevation
        elevation = np.degrees(np.arcsin(view[2] / np.linalg.norm(view)))
        assert abs(elevation - follow.FOLLOW_ELEVATION_DEG) < 1e-6
    assert abs(np.median(steps) - follow.FOLLOW_PX_PER_FRAME) < 0.5


def test_project_puts_the_target_in_the_middle():
    location, target = np.array([0.0, -10.0, 10.0]), np.array([0.0, 0.0, 0.0])
    assert np.allclose(follow.project(target, location, target, SIZE), [[480, 270]])
    right = follow.project([1.0, 0.0, 0.0], location, target, SIZE)[0]
    assert right[0] > 480 and abs(right[1] - 270) < 1e-9


def test_text_marker_and_inset_are_drawn():
    frame = np.zeros((540, 960, 3), np.uint8)
    font = hud.Font("small")
    width = hud.text(frame, font, "speed 1.23", 10, 10)
    assert width == 10 * font.width and frame[10:10 + font.height, 10:10 + width].max() == 255
    assert frame[40:].max() == 0  # nothing below the line
    hud.draw_marker(frame, hud.Marker(500.0, 300.0, 0.0), 1.0)
    yy, xx = np.nonzero((frame[..., 0] > 200) & (frame[..., 1] > 150) & (frame[..., 2] < 80))
    radius = np.hypot(xx + 0.5 - 500, yy + 0.5 - 300)
    assert len(radius) and abs(np.median(radius) - hud.MARKER_MIN_RADIUS_PX) < 1.0
    data = {"boundary": np.array([0, 0, 0, 20, 10, 5.0]), "blocks": np.array([[5, 2, 0, 8, 4, 5.0]]),
            "colors": np.array([[200, 0, 0.0]]), "start": np.array([1, 1, 1.0]),
            "goal": np.array([19, 9, 1.0])}
    inset = hud.Inset(data, (960, 540), 1.0)
    assert tuple(inset.size) == (288, 144)  # 30 % of the width, the map's 2:1 aspect
    block = inset.base[int(144 - 3 * inset.scale), int(6.5 * inset.scale)]
    assert tuple(block) == (200, 0, 0)  # the tallest block in its own colour
    image = inset.draw([10.0, 5.0])
    assert (image[72, 144] > 200).sum() >= 2  # the drone's yellow dot in the middle
