"""A render's options, stated once: ``setting()`` fields whose flags and help make the render
script's command line, and whose ``to_argv`` is what a chunk worker is started with.

No bpy here: the options are read (and a video's strategy chosen) before Blender is needed, and
the client of a split render may have no bpy at all.

``add_settings`` of ``qnav_core.cli.arguments`` gives the flags of numbers and words; the kinds
it has no parser for (a size ``WxH``, a frame range ``A-B``, on/off flags, an address) are added
here from the same fields (``TEXT_KINDS``, booleans), so that every flag's help still states the
field's default.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from qnav_core.base.errors import OptionsError
from qnav_core.base.settings import build, default_of, get_path, nested, setting, walk
from qnav_core.cli.arguments import add_settings, make_parser, settings_from_args
from qnav_core.scene.drawing import FPS, MAX_VIDEO_FRAMES

ENGINES = ("workbench", "cycles", "eevee")
"""Workbench (the default) is fast and needs no GPU; Cycles on the CPU for quality; EEVEE runs
on a software GL here and is slow (tens of seconds a frame)."""
CAMERAS = ("auto", "oblique", "top", "chase", "follow")
"""``auto`` (the default) is the whole-map oblique camera where the drone visibly moves in it
(``AUTO_MIN_PACE_PX``), else the following camera of held shots (``follow``; the city)."""
AUTO_MIN_PACE_PX = 1.0
"""The drone's median on-screen step (px a frame at 960 px wide) below which the whole-map
oblique camera shows it standing still (a quarter of a pixel on the city, 2.3 px on the
forest). Judged at that width whatever the video's, so that the choice is the map's (and the
video's name predictable): a smaller video of the forest is still filmed whole."""
AUTO_REFERENCE_WIDTH_PX = 960


MAX_SIDE_PX = 7680
"""Widest and tallest picture, pixels: 8K UHD (7680 x 4320), past the print resolution stills
need; the frame buffer of one 8K picture is about 130 MB."""


def parse_resolution(text: str) -> tuple[int, int]:
    """``WxH`` in ASCII digits: even (H.264 needs it), 16 to ``MAX_SIDE_PX`` pixels each way."""
    match = re.fullmatch(r"(\d{1,6})[xX](\d{1,6})", text, re.ASCII)
    if match is None:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not WIDTHxHEIGHT, e.g. 1280x720")
    width, height = int(match[1]), int(match[2])
    if not (16 <= width <= MAX_SIDE_PX and 16 <= height <= MAX_SIDE_PX) or width % 2 or height % 2:
        raise argparse.ArgumentTypeError(f"{text}: width and height must be even (H.264) and"
                                         f" 16 to {MAX_SIDE_PX}")
    return width, height


def parse_frames(text: str) -> tuple[int, int]:
    """``A-B`` in ASCII digits: the video frames A to B, inclusive, 1 <= A <= B, within the
    longest video (``drawing.MAX_VIDEO_FRAMES``)."""
    match = re.fullmatch(r"(\d{1,9})-(\d{1,9})", text, re.ASCII)
    if match is None:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a frame range A-B, e.g. 1-48")
    first, last = int(match[1]), int(match[2])
    if not 1 <= first <= last <= MAX_VIDEO_FRAMES:
        raise argparse.ArgumentTypeError(f"{text}: need 1 <= A <= B <= {MAX_VIDEO_FRAMES:,}")
    return first, last


TEXT_KINDS: dict[str, tuple[Callable[[str], Any], Callable[[Any], str]]] = {
    "resolution": (parse_resolution, lambda size: f"{size[0]}x{size[1]}"),
    "frames": (parse_frames, lambda frames: f"{frames[0]}-{frames[1]}"),
    "scheduler": (str, str),
}
"""Settings written as one word that is not a number: name -> (parse, format)."""


@dataclass(frozen=True)
class PictureOptions:
    """What the pictures look like: the same in every process that renders a part of them (a
    chunk worker is given them as ``to_argv``)."""

    engine: str = setting("workbench", "--engine", "render engine (cycles for quality)",
                          choices=ENGINES)
    samples: int = setting(16, "--samples", "Cycles samples per pixel", minimum=1, maximum=4096,
                           integer=True, metavar="N")
    resolution: tuple[int, int] = setting((1280, 720), "--resolution",
                                          "image size in pixels, even numbers", size=2,
                                          minimum=16, maximum=MAX_SIDE_PX, integer=True,
                                          metavar="WxH")
    fps: int = setting(FPS, "--fps", "video frame rate", minimum=1, maximum=240, integer=True,
                       metavar="N")
    speed: float = setting(1.0, "--speed", "playback speed, x real time", minimum=0.01,
                           maximum=1000.0, metavar="F")
    camera: str = setting("auto", "--camera", "video camera (auto: the whole-map oblique one"
                          " where the drone is seen moving in it, else the following one)",
                          choices=CAMERAS)

    def __post_init__(self) -> None:
        check(self)
        if any(v % 2 for v in self.resolution):
            raise OptionsError(f"--resolution {self.resolution[0]}x{self.resolution[1]}: width"
                               " and height must be even (H.264)")

    def to_argv(self) -> list[str]:
        """These options as the render script's flags (every one, defaults too)."""
        return to_argv(self)


@dataclass(frozen=True)
class RenderOptions:
    """A render's options: its pictures' and which of them to make, where and how."""

    picture: PictureOptions = nested(PictureOptions)
    frames: tuple[int, int] | None = setting(
        None, "--frames", "render only video frames A to B", size=2, minimum=1, integer=True,
        metavar="A-B", default_text="the whole flight")
    no_stills: bool = setting(False, "--no-stills", "skip the figure stills")
    no_video: bool = setting(False, "--no-video", "skip the video")
    transparent: bool = setting(False, "--transparent", "stills with a transparent background"
                                " (RGBA PNGs, for papers and slides; the video stays opaque)")
    jobs: int = setting(1, "--jobs", "render the video in J chunks in J local processes at once"
                        " and join them (needs ffmpeg; 1: one process, Blender's encoder)",
                        minimum=1, maximum=256, integer=True, metavar="J")
    scheduler: str | None = setting(None, "--scheduler", "render the video's chunks on this Dask"
                                    " cluster (tcp://HOST:8786)", metavar="ADDRESS",
                                    default_text="none: on this machine")
    chunks: int | None = setting(None, "--chunks", "video chunks", minimum=1, maximum=10_000,
                                 integer=True,
                                 metavar="N", default_text="J, or the cluster's worker threads")
    no_hud: bool = setting(False, "--no-hud", "leave the heads-up display (time, speed, height,"
                           " distance to the goal, the status at the end) and the speed legend"
                           " out of the video")
    no_inset: bool = setting(False, "--no-inset", "leave the top-view inset of the whole map"
                             " out of the video")
    no_title: bool = setting(False, "--no-title", "leave out the title card (the map and the"
                             " mission's result; only a whole flight's video has one)")
    plain: bool = setting(False, "--plain", "burn nothing into the video (no marker, HUD,"
                          " inset or title): the frames as Blender renders them, with the 3D"
                          " marker ring (for comparisons)")
    legacy: bool = setting(False, "--legacy", "render the way before (for comparisons): every"
                           " block its own object, every video frame whole, Blender's own encoder")
    frame_images: bool = setting(False, "--frame-images", "write the video's frames as PNGs"
                                 " (frame_000001.png, ...) instead of an MP4: one chunk of a split"
                                 " render")

    def __post_init__(self) -> None:
        check(self)
        if self.frame_images and self.frames is None:
            raise OptionsError("--frame-images needs --frames A-B")

    def to_argv(self) -> list[str]:
        """What a chunk worker is started with: the pictures' options (its frames, and that it
        writes frame images, are the chunk's own)."""
        return self.picture.to_argv()

    def video_strategy(self) -> str:
        """How the video is made, the fastest way that gives its picture: ``frames`` (PNGs, one
        chunk of a split render), ``chunks`` (split across workers and joined), ``windows``
        (each frame rendered only where it changes, whole where the camera moves (chase, the
        following camera's cuts), the overlay burnt in; needs ffmpeg, else ``whole``) or
        ``whole`` (Blender renders and encodes every frame whole: ``--legacy`` and EEVEE, whose
        screen-space effects reach too far for windows)."""
        if self.frame_images:
            return "frames"
        if self.jobs > 1 or self.scheduler:
            return "chunks"
        if self.legacy or self.picture.engine == "eevee":
            return "whole"
        return "windows"


def check(options: Any) -> None:
    """Check the settings of ``options``'s own group against their ranges (a nested group checks
    itself; free text, such as an address, is its reader's to judge)."""
    for path, _, spec in walk(type(options)):
        value = get_path(options, path)
        free_text = isinstance(value, str) and spec.allowed() is None and not spec.words
        if len(path) == 1 and not free_text:
            spec.check(value)


def to_argv(options: Any) -> list[str]:
    """Every setting of ``options`` as flags: numbers and words as given, text kinds formatted,
    booleans as a bare flag when on; settings that are None are left out."""
    argv: list[str] = []
    for path, _, spec in walk(type(options)):
        value = get_path(options, path)
        if value is None or value is False:
            continue
        if value is True:
            argv.append(spec.flag)
        elif spec.name in TEXT_KINDS:
            argv += [spec.flag, TEXT_KINDS[spec.name][1](value)]
        else:
            argv += [spec.flag, repr(value) if isinstance(value, float) else str(value)]
    return argv


def add_render_arguments(parser: argparse.ArgumentParser) -> None:
    """Every render option's flag, in the fields' order, its help with the field's default."""
    for _, f, spec in walk(RenderOptions):
        default = default_of(f)
        if spec.name not in TEXT_KINDS and not isinstance(default, bool):
            add_settings(parser, RenderOptions, only={spec.name})
            continue
        kwargs: dict[str, Any] = {"default": None, "dest": spec.name}
        if isinstance(default, bool):
            kwargs.update(action="store_true", help=spec.help)  # off unless given
        else:
            parse, show = TEXT_KINDS[spec.name]
            shown = spec.default_text if default is None else show(default)
            kwargs.update(type=parse, metavar=spec.metavar, help=f"{spec.help} (default: {shown})")
        parser.add_argument(spec.flag, **kwargs)


def options_from_args(args: argparse.Namespace) -> RenderOptions:
    """The ``RenderOptions`` of parsed arguments (every flag given, the rest at its default);
    OptionsError if they clash."""
    return settings_from_args(RenderOptions, args)


def options_from_argv(argv: list[str]) -> RenderOptions:
    """The ``RenderOptions`` that these render flags (only those) give: ``to_argv`` read back."""
    parser = make_parser(add_help=False)
    add_render_arguments(parser)
    return options_from_args(parser.parse_args(argv))


def render_options(**named: Any) -> RenderOptions:
    """Options by setting name (``render_options(engine="cycles", frames=(1, 4))``), the rest
    default."""
    return build(RenderOptions, named)
