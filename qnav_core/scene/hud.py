"""The video's overlay, burnt into each frame's pixels after Blender renders it and before ffmpeg
encodes it (issue 27 items 1 and 2): the drone's marker (a ring of a minimum on-screen size,
drawn over everything, so that it is seen through buildings and at any map size), a heads-up
display (time, speed, height, distance to the goal; the mission's status at the end), a
top-view inset of the whole map with the drone's position and trail, the trajectory's speed
legend, and a title card naming the map and the mission's result.

Pure numpy on (h, w, 3) uint8 frames, top row first, with pre-rasterised glyphs
(``glyphs.py``): the same in the bpy module, a Blender binary's own Python and any engine, with
no GPU context (``blf`` needs one) and no imaging library. Where the marker is drawn comes from
the Blender side (the camera's projection of the drone); everything else from the mission's
arrays and report.

Every size is given at 960x540 and scaled with the frame's height (``unit``).
"""

from __future__ import annotations

import base64
import zlib
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .drawing import SPEED_BINS, flight_frames
from .follow import flying_span
from .glyphs import ATLASES, CHARS
from .legibility import MARKER_RGBA, TRAIL_RGBA, speed_rgba

REFERENCE_HEIGHT_PX = 540
"""Sizes below are pixels of a 960x540 frame (issue 27's reference), scaled with the height."""
MARGIN_PX = 10
"""Space between the frame's edge and the HUD's panels, and inside a panel round its text."""
PANEL_RGB = (12, 14, 20)
PANEL_ALPHA = 0.6
"""The panels behind text: dark and translucent, so white text reads on the pale ground and the
bright sky alike while the map still shows through."""
TEXT_RGB = (255, 255, 255)
DIM_TEXT_RGB = (190, 196, 210)
"""Values in white, their labels a little dimmer."""
SUCCESS_RGB = (70, 230, 90)
FAILURE_RGB = (255, 80, 60)
"""The final status: green for a success, red for anything else (no path, collision, ...)."""
STATUS_SECONDS = 1.5
"""The mission's status is shown once the drone has stopped flying (the hold at the goal), and
over at least the video's last this many seconds."""

MARKER_MIN_RADIUS_PX = 13.0
"""The drone's marker ring never shrinks below this radius: 26 px across, found at a glance in a
960x540 frame, whatever the map's size."""
MARKER_DRONE_SPANS = 0.8
"""Where the drone is drawn larger, the ring goes round it: its radius is at least this many of
the drone's projected spans (the rotor tips are 0.72 spans from its centre)."""
MARKER_THICKNESS_PX = 3.0
MARKER_OUTLINE_PX = 1.5
"""The ring's yellow band and the dark outline on each side of it: yellow reads on dark
buildings, the outline on the pale ground and sky."""
MARKER_OUTLINE_RGB = (20, 20, 20)
HIDDEN_DOT_ALPHA = 0.55
"""Where a building stands between the camera and the drone, the ring is filled with a
translucent yellow disc (an X-ray ghost): the viewer sees that it is behind, and where."""

INSET_HEIGHT_FRACTION = 0.3
"""The top-view inset's size: at most this share of the frame's height (and 30 % of its width),
the whole map in it at its own aspect."""
INSET_GROUND_RGB = (214, 218, 224)
INSET_BORDER_RGB = (40, 44, 52)
INSET_SHADE = 0.45
"""Blocks in their own colours, the lowest darkened by this fraction and the tallest not at all:
height reads as lightness, as the eye expects from a view from above."""
INSET_TRAIL_PX = 1.5
INSET_DRONE_PX = 4.0
"""The trail's line and the drone's dot in the inset (radius, px at 960x540)."""
START_RGB = (60, 200, 60)
GOAL_RGB = (235, 40, 40)

LEGEND_WIDTH_PX = 150
LEGEND_HEIGHT_PX = 10
"""The speed legend's colour bar: the trajectory's speed bins side by side."""
TITLE_SECONDS = 2.0
"""The title card's length: long enough to read two lines."""
TITLE_DIM = 0.35
"""The title card is the first frame dimmed to this brightness, the text over it."""


def srgb(linear: tuple[float, ...]) -> tuple[int, int, int]:
    """A material's linear colour as the 8-bit sRGB Blender's Standard view shows it."""
    c = np.clip(np.asarray(linear[:3], dtype=float), 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    return tuple(int(round(v * 255)) for v in s)


class Font:
    """A monospace glyph atlas (``glyphs.ATLASES``) scaled by a whole factor."""

    def __init__(self, name: str, scale: int = 1, halved: bool = False):
        height, width, chunks = ATLASES[name]
        raw = zlib.decompress(base64.b64decode("".join(chunks)))
        cells = np.frombuffer(raw, np.uint8).reshape(len(CHARS), height, width)
        cells = cells.repeat(scale, axis=1).repeat(scale, axis=2) if scale > 1 else cells
        cells = cells.astype(np.float32) / 255.0
        if halved:  # each 2x2 block averaged: the small size for frames under 405 px high
            n, h, w = cells.shape
            cells = cells[:, :h // 2 * 2, :w // 2 * 2].reshape(n, h // 2, 2, w // 2, 2).mean(
                axis=(2, 4))
        self.cells = cells
        self.height, self.width = self.cells.shape[1:]

    def coverage(self, text: str) -> np.ndarray:
        """(h, w) coverage 0-1 of one line (characters outside printable ASCII as ``?``)."""
        index = [CHARS.find(c) if c in CHARS else CHARS.index("?") for c in text]
        if not index:
            return np.zeros((self.height, 0), np.float32)
        return np.concatenate([self.cells[i] for i in index], axis=1)


def blend(frame: np.ndarray, x: int, y: int, alpha: np.ndarray, rgb) -> None:
    """Paint ``rgb`` into ``frame`` with ``alpha`` (h, w, 0-1) at top-left (x, y), clipped."""
    h, w = alpha.shape
    fh, fw = frame.shape[:2]
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, fw), min(y + h, fh)
    if x1 <= x0 or y1 <= y0:
        return
    a = alpha[y0 - y:y1 - y, x0 - x:x1 - x, None]
    region = frame[y0:y1, x0:x1].astype(np.float32)
    frame[y0:y1, x0:x1] = np.rint(region * (1 - a) + np.asarray(rgb, np.float32) * a).astype(
        np.uint8)


def panel(frame: np.ndarray, x: int, y: int, w: int, h: int, alpha: float = PANEL_ALPHA) -> None:
    """A dark translucent rectangle behind text."""
    blend(frame, x, y, np.full((h, w), alpha, np.float32), PANEL_RGB)


def text(frame: np.ndarray, font: Font, line: str, x: int, y: int, rgb=TEXT_RGB) -> int:
    """Draw one line at top-left (x, y); returns its width (px)."""
    cover = font.coverage(line)
    blend(frame, x, y, cover, rgb)
    return cover.shape[1]


def disc(frame: np.ndarray, cx: float, cy: float, radius: float, rgb, alpha: float = 1.0) -> None:
    """An anti-aliased filled disc."""
    x0, y0 = int(np.floor(cx - radius - 1)), int(np.floor(cy - radius - 1))
    size = int(np.ceil(2 * radius + 3))
    yy, xx = np.mgrid[y0:y0 + size, x0:x0 + size] + 0.5
    d = np.hypot(xx - cx, yy - cy)
    blend(frame, x0, y0, (np.clip(radius - d + 0.5, 0, 1) * alpha).astype(np.float32), rgb)


def ring(frame: np.ndarray, cx: float, cy: float, radius: float, thickness: float, rgb,
         outline: float = 0.0, outline_rgb=MARKER_OUTLINE_RGB) -> None:
    """An anti-aliased ring (band of ``thickness`` px centred on ``radius``), outlined."""
    reach = radius + thickness / 2 + outline + 1
    x0, y0 = int(np.floor(cx - reach)), int(np.floor(cy - reach))
    size = int(np.ceil(2 * reach + 1))
    yy, xx = np.mgrid[y0:y0 + size, x0:x0 + size] + 0.5
    off = np.abs(np.hypot(xx - cx, yy - cy) - radius)
    if outline > 0:
        blend(frame, x0, y0, np.clip(thickness / 2 + outline - off + 0.5, 0, 1).astype(
            np.float32), outline_rgb)
    blend(frame, x0, y0, np.clip(thickness / 2 - off + 0.5, 0, 1).astype(np.float32), rgb)


@dataclass(frozen=True)
class Marker:
    """Where the camera sees the drone in a frame: its centre (px, y from the top), its drawn
    span (px) and whether something stands between it and the camera."""

    x: float
    y: float
    span_px: float
    hidden: bool = False


def draw_marker(frame: np.ndarray, marker: Marker, unit: float,
                rgb: tuple[int, int, int] | None = None) -> None:
    """The drone's ring, drawn over everything: at least ``MARKER_MIN_RADIUS_PX`` and round the
    drone; filled with a translucent ghost where it is hidden; held at the frame's edge if the
    drone is out of the picture. ``rgb`` (0-255): a team drone's own colour, else yellow."""
    h, w = frame.shape[:2]
    radius = max(MARKER_MIN_RADIUS_PX * unit, MARKER_DRONE_SPANS * marker.span_px)
    edge = radius + MARKER_THICKNESS_PX * unit
    x, y = float(np.clip(marker.x, edge, w - edge)), float(np.clip(marker.y, edge, h - edge))
    rgb = srgb(MARKER_RGBA) if rgb is None else rgb
    if marker.hidden:
        disc(frame, x, y, radius, rgb, HIDDEN_DOT_ALPHA)
    ring(frame, x, y, radius, MARKER_THICKNESS_PX * unit, rgb, MARKER_OUTLINE_PX * unit)


class Inset:
    """The whole map from above, small: blocks in their colours shaded by height, the start and
    goal, the trail drawn so far and the drone's dot."""

    def __init__(self, data: Mapping, frame_size: tuple[int, int], unit: float):
        width, height = frame_size
        b = np.asarray(data["boundary"], dtype=float)
        extent = np.maximum(b[3:5] - b[0:2], 1e-9)
        scale = min(INSET_HEIGHT_FRACTION * height / extent[1], 0.3 * width / extent[0])
        self.size = np.maximum(np.rint(extent * scale).astype(int), 8)  # (w, h)
        self.scale, self.origin, self.unit = scale, b[0:2], unit
        base = np.empty((self.size[1], self.size[0], 3), np.uint8)
        base[:] = INSET_GROUND_RGB
        blocks = np.asarray(data.get("blocks", np.zeros((0, 6))), dtype=float).reshape(-1, 6)
        colours = np.asarray(data.get("colors", np.full((len(blocks), 3), 128.0)), dtype=float)
        top = max(float(b[5] - b[2]), 1e-9)
        for k in np.argsort(blocks[:, 5], kind="stable"):  # the tallest drawn last, on top
            x0, y0 = self.pixel(blocks[k, 0:2])
            x1, y1 = self.pixel(blocks[k, 3:5])
            shade = 1.0 - INSET_SHADE * (1.0 - (blocks[k, 5] - b[2]) / top)
            xa, xb = int(np.floor(min(x0, x1))), int(np.ceil(max(x0, x1)))
            ya, yb = int(np.floor(min(y0, y1))), int(np.ceil(max(y0, y1)))
            base[max(ya, 0):yb, max(xa, 0):xb] = np.clip(colours[k] * shade, 0, 255).astype(
                np.uint8)
        for key, rgb in (("start", START_RGB), ("goal", GOAL_RGB)):
            if data.get(key) is not None:
                disc(base, *self.pixel(np.asarray(data[key])[:2]), 3.0 * unit, rgb)
        self.base = base
        self.trail = base.copy()
        self.last: tuple[float, float] | None = None

    def pixel(self, xy) -> tuple[float, float]:
        """A world (x, y) as the inset's pixel (y from the top: north up)."""
        px = (np.asarray(xy, dtype=float) - self.origin) * self.scale
        return float(px[0]), float(self.size[1] - px[1])

    def draw(self, xy) -> np.ndarray:
        """The inset with the trail extended to world ``xy`` and the drone's dot there."""
        x, y = self.pixel(xy)
        trail_rgb = srgb(TRAIL_RGBA)
        if self.last is not None:
            steps = max(int(np.hypot(x - self.last[0], y - self.last[1]) * 2), 1)
            for f in np.linspace(0, 1, steps + 1)[1:]:
                disc(self.trail, self.last[0] + (x - self.last[0]) * f,
                     self.last[1] + (y - self.last[1]) * f, INSET_TRAIL_PX * self.unit, trail_rgb)
        self.last = (x, y)
        image = self.trail.copy()
        disc(image, x, y, (INSET_DRONE_PX + 1.5) * self.unit, MARKER_OUTLINE_RGB)
        disc(image, x, y, INSET_DRONE_PX * self.unit, srgb(MARKER_RGBA))
        return image


@dataclass(frozen=True)
class OverlayOptions:
    """Which parts of the overlay a video carries (the render options' ``--no-*`` flags)."""

    marker: bool = True
    hud: bool = True
    inset: bool = True
    title: bool = True
    legend: bool = True


class Overlay:
    """Everything burnt into a flight video's frames, for frame numbers ``first..last``."""

    def __init__(self, data: Mapping, report: Mapping | None, map_name: str,
                 frame_size: tuple[int, int], fps: int, speed: float, frames: tuple[int, int],
                 options: OverlayOptions = OverlayOptions(), subject: str = ""):
        """``subject``: the drone the HUD's numbers are of, named on its first line (a team's
        video; one drone's names none)."""
        self.options, self.size, self.fps = options, frame_size, fps
        self.subject = subject
        self.unit = frame_size[1] / REFERENCE_HEIGHT_PX
        big, tiny = self.unit >= 1.5, self.unit < 0.75  # 810 px high and up; under 405
        self.font = Font("large" if big else "small", halved=tiny)
        self.title_font = Font("large", 2 if big else 1, halved=tiny)
        t = np.asarray(data["t"], dtype=float)
        numbers, sample = flight_frames(t, fps, speed)
        self.first_frame = int(numbers[0])
        self.last_frame = int(numbers[-1])
        self.times = np.minimum((numbers - 1) * speed / fps, t[-1])
        self.pos = np.asarray(data["pos"], dtype=float)[sample]
        self.speed = np.linalg.norm(np.asarray(data["vel"], dtype=float)[sample], axis=1)
        landed = self.first_frame + flying_span(self.speed)[1] + 1
        self.status_from = min(landed, self.last_frame - STATUS_SECONDS * fps)
        goal = data.get("goal")
        self.to_goal = None if goal is None else np.linalg.norm(self.pos - np.asarray(goal), axis=1)
        self.top_speed = float(np.linalg.norm(np.asarray(data.get("vel_des", data["vel"])),
                                              axis=1).max())
        self.report = dict(report or {})
        self.map_name = map_name
        self.inset = Inset(data, frame_size, self.unit) if options.inset else None
        if self.inset is not None and frames[0] > self.first_frame:
            for k in range(self.first_frame, frames[0]):  # the trail flown before this part
                self.inset.draw(self.pos[k - self.first_frame, :2])

    def _index(self, frame: int) -> int:
        return int(np.clip(frame - self.first_frame, 0, len(self.pos) - 1))

    def hud_lines(self, frame: int) -> list[tuple[str, str]]:
        """(label, value) lines of the heads-up display at ``frame``."""
        i = self._index(frame)
        lines = [("drone", self.subject)] if self.subject else []
        lines += [("time", f"{self.times[i]:6.1f} s"), ("speed", f"{self.speed[i]:6.2f} m/s"),
                  ("height", f"{self.pos[i, 2]:6.2f} m")]
        if self.to_goal is not None:
            lines.append(("to goal", f"{self.to_goal[i]:6.1f} m"))
        return lines

    def status(self) -> tuple[str, tuple[int, int, int]] | None:
        """The mission's status line and its colour, if the report is known."""
        status = self.report.get("status")
        if not status:
            return None
        message = self.report.get("message", "")
        line = status.upper().replace("_", " ") + (f": {message}" if message else "")
        return line, (SUCCESS_RGB if status == "success" else FAILURE_RGB)

    def apply(self, clean: np.ndarray, frame: int, marker: Marker | None) -> np.ndarray:
        """A copy of the rendered ``clean`` pixels with the overlay of ``frame`` burnt in."""
        out = clean.copy()
        u, o = self.unit, self.options
        m = max(int(round(MARGIN_PX * u)), 1)
        if o.marker and marker is not None:
            draw_marker(out, marker, u)
        if o.hud:
            lines = self.hud_lines(frame)
            label_w = max(len(label) for label, _ in lines) + 1
            width = (label_w + max(len(v) for _, v in lines)) * self.font.width + 2 * m
            panel(out, m, m, width, len(lines) * self.font.height + 2 * m)
            for k, (label, value) in enumerate(lines):
                y = 2 * m + k * self.font.height
                text(out, self.font, label, 2 * m, y, DIM_TEXT_RGB)
                text(out, self.font, value, 2 * m + label_w * self.font.width, y)
            status = self.status()
            if status is not None and frame >= self.status_from:
                self._banner(out, *status)
        if o.legend:
            self._legend(out, m)
        if self.inset is not None:
            image = self.inset.draw(self.pos[self._index(frame), :2])
            h, w = image.shape[:2]
            x, y = out.shape[1] - w - m, m
            out[y - 1:y + h + 1, x - 1:x + w + 1] = INSET_BORDER_RGB
            out[y:y + h, x:x + w] = image
        return out

    def _banner(self, out: np.ndarray, line: str, rgb) -> None:
        """The status, large, centred below the middle, above the legend (clipped to the
        frame's width)."""
        font = self.font if len(line) * self.title_font.width > 0.9 * out.shape[1] else self.title_font
        chars = max(int(0.9 * out.shape[1] / font.width), 1)
        line = line if len(line) <= chars else line[:chars - 3] + "..."
        w, m = len(line) * font.width, int(round(MARGIN_PX * self.unit))
        x, y = (out.shape[1] - w) // 2, int(out.shape[0] * 0.62)
        panel(out, x - m, y - m, w + 2 * m, font.height + 2 * m, 0.75)
        text(out, font, line, x, y, rgb)

    def _legend(self, out: np.ndarray, m: int) -> None:
        """The trajectory's speed colours, slow to fast, with their range (m/s)."""
        u = self.unit
        bar_w, bar_h = int(LEGEND_WIDTH_PX * u), max(int(LEGEND_HEIGHT_PX * u), 2)
        label = f"speed 0-{self.top_speed:.1f} m/s"
        width = max(bar_w, len(label) * self.font.width) + 2 * m
        height = self.font.height + bar_h + 3 * m
        x, y = m, out.shape[0] - height - m
        panel(out, x, y, width, height)
        text(out, self.font, label, x + m, y + m, DIM_TEXT_RGB)
        edges = np.linspace(0, bar_w, SPEED_BINS + 1).astype(int)
        top = y + 2 * m + self.font.height
        for k in range(SPEED_BINS):
            out[top:top + bar_h, x + m + edges[k]:x + m + edges[k + 1]] = srgb(speed_rgba(k))

    def title(self, first: np.ndarray) -> np.ndarray:
        """The title card: the first frame dimmed, the map's name and the mission's result."""
        out = np.rint(first.astype(np.float32) * TITLE_DIM).astype(np.uint8)
        status = self.status()
        lines = [(f"qnav: {self.map_name}", self.title_font, TEXT_RGB)]
        if status is not None:
            lines.append((status[0], self.font, status[1]))
        facts = []
        if self.report.get("path_length_m") is not None:
            facts.append(f"path {self.report['path_length_m']:.1f} m")
        if self.report.get("flight_time_s") is not None:
            facts.append(f"flight {self.report['flight_time_s']:.1f} s")
        if self.report.get("min_clearance_m") is not None:
            facts.append(f"min clearance {self.report['min_clearance_m']:.2f} m")
        if facts:
            lines.append((", ".join(facts), self.font, DIM_TEXT_RGB))
        total = sum(font.height for _, font, _ in lines) + (len(lines) - 1) * self.font.height // 2
        y = (out.shape[0] - total) // 2
        for line, font, rgb in lines:
            chars = max(int(0.95 * out.shape[1] / font.width), 1)
            line = line if len(line) <= chars else line[:chars - 3] + "..."
            text(out, font, line, (out.shape[1] - len(line) * font.width) // 2, y, rgb)
            y += font.height + self.font.height // 2
        return out

    def title_frames(self) -> int:
        """How many frames the title card lasts (0 without one)."""
        return int(round(TITLE_SECONDS * self.fps)) if self.options.title else 0
