"""Render a qnav mission headless: stills of the four figures and an MP4 of the flight.

Runs the same two ways, with the same arguments:

    blender -b --python-exit-code 1 --python scripts/render_mission.py -- MAP [options] --out DIR
    python scripts/render_mission.py MAP [options] --out DIR        (the bpy module, 4.5 LTS)

It flies the mission (the options of ``qnav fly``) or loads one that ``qnav fly`` wrote
(``--from-npz``), builds the scene with the add-on's builders, and writes into DIR:
``<figure>_<camera>.png`` for each of the four figures and the oblique and top cameras,
``flight_<camera>.mp4`` (H.264), and, when it flew the mission, ``report.json`` and
``mission.npz``. Exit codes: 0 done, 2 bad input (one line on stderr), 3/4 the mission's own
(no path, infeasible, collision, timeout: what exists is still rendered), 1 an internal error.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # a Blender binary knows nothing of the checkout
    sys.path.insert(0, str(ROOT))

PROG = "render_mission.py"


class RenderError(Exception):
    """Bad input or an unusable output: one line, exit code 2."""


def _resolution(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT, e.g. 1280x720") from None
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise argparse.ArgumentTypeError(f"{text}: width and height must be even (H.264) and >= 16")
    return width, height


def _frames(text: str) -> tuple[int, int]:
    try:
        first, last = (int(v) for v in text.split("-"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a frame range A-B, e.g. 1-48") from None
    if not 1 <= first <= last:
        raise argparse.ArgumentTypeError(f"{text}: need 1 <= A <= B")
    return first, last


def build_parser() -> argparse.ArgumentParser:
    from blender_addon.render import CAMERAS, ENGINES
    from qnav_core.cli.arguments import add_map_arguments, add_mission_arguments, count, make_parser, positive

    parser = make_parser(
        prog=PROG, description="Fly (or load) a qnav mission and render its figures and a video.")
    add_map_arguments(parser, auto_margin=True)
    add_mission_arguments(parser)
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the renders")
    parser.add_argument("--force", action="store_true", help="write into a non-empty DIR")
    parser.add_argument("--from-npz", metavar="FILE",
                        help="render the mission.npz that qnav fly wrote instead of flying MAP")
    parser.add_argument("--engine", choices=ENGINES, default="workbench",
                        help="render engine (default: workbench; cycles for quality)")
    parser.add_argument("--samples", type=count, default=16, metavar="N",
                        help="Cycles samples per pixel (default 16)")
    parser.add_argument("--resolution", type=_resolution, default=(1280, 720), metavar="WxH",
                        help="image size in pixels (default 1280x720)")
    parser.add_argument("--fps", type=count, default=30, metavar="N",
                        help="video frame rate (default 30)")
    parser.add_argument("--speed", type=positive, default=1.0, metavar="F",
                        help="playback speed, x real time (default 1)")
    parser.add_argument("--frames", type=_frames, metavar="A-B",
                        help="render only video frames A to B (default: the whole flight)")
    parser.add_argument("--camera", choices=CAMERAS, default="oblique",
                        help="video camera (default: oblique)")
    parser.add_argument("--no-stills", action="store_true", help="skip the figure stills")
    parser.add_argument("--no-video", action="store_true", help="skip the video")
    parser.add_argument("--jobs", type=count, default=1, metavar="J",
                        help="render the video in J chunks in J local processes at once and join"
                             " them (needs ffmpeg; default 1: one process, Blender's encoder)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="render the video's chunks on this Dask cluster (tcp://HOST:8786)")
    parser.add_argument("--chunks", type=count, metavar="N",
                        help="video chunks (default: J, or the cluster's worker threads)")
    parser.add_argument("--legacy", action="store_true",
                        help="render the way before (for comparisons): every block its own"
                             " object, every video frame whole, Blender's own encoder")
    parser.add_argument("--frame-images", action="store_true",
                        help="write the video's frames as PNGs (frame_000001.png, ...) instead of"
                             " an MP4: one chunk of a split render")
    return parser


def script_arguments(argv: list[str]) -> list[str]:
    """Blender passes everything after ``--`` to the script; the bpy module passes it all."""
    return argv[argv.index("--") + 1 :] if "--" in argv else argv[1:]


def log(text: str) -> None:
    print(f"{PROG}: {text}", file=sys.stderr, flush=True)


def load_npz(path: str) -> dict:
    """The checked arrays of a mission.npz, as the scene builders take them."""
    from qnav_core.base.errors import QnavError
    from qnav_core.mission.arrays import MissionArrays

    try:
        return MissionArrays.load(path).to_dict()
    except QnavError as err:  # MissionArraysError: one line naming the file and the key
        raise RenderError(str(err)) from None


def fly(args: argparse.Namespace, out) -> tuple[dict, int, str]:
    """The mission's arrays, its exit code and its one-line outcome; its files written to the
    ``OutputFolder`` out."""
    from qnav_core.base.console import ProgressBar
    from qnav_core.base.errors import QnavError
    from qnav_core.base.resources import default_map_path
    from qnav_core.cli.arguments import mission_options_from_args
    from qnav_core.mission.report import write_outputs
    from qnav_core.mission.results import Status
    from qnav_core.mission.run import run_mission

    try:
        options = mission_options_from_args(args)
    except QnavError as err:
        raise RenderError(str(err)) from None
    with ProgressBar("fly") as bar:
        mission = run_mission(args.map or default_map_path(), options,
                              start=args.start, goal=args.goal, progress=bar)
    message = f"{mission.status}: {mission.report.message}"
    if mission.status == Status.INVALID_INPUT:
        raise RenderError(mission.report.message)
    try:
        write_outputs(mission, out, plots=False)
    except QnavError as err:
        raise RenderError(str(err)) from None
    return mission.arrays(), mission.exit_code, message


def render(args: argparse.Namespace) -> int:
    """Render into ``--out`` (checked, locked and cleared first); 0, or the mission's code."""
    from blender_addon import render as renders
    from qnav_core.base.errors import QnavError
    from qnav_core.base.outputs import OutputFolder
    from qnav_core.mission.report import OUTPUTS

    names = {*OUTPUTS, *(f"{figure}_{camera}.png" for figure in renders.FIGURES
                         for camera in renders.STILL_CAMERAS),
             *(f"flight_{camera}.mp4" for camera in renders.CAMERAS)}
    if args.frame_images:
        if args.frames is None:
            raise RenderError("--frame-images needs --frames A-B")
        names |= {renders.FRAME_NAME.format(k) for k in range(args.frames[0], args.frames[1] + 1)}
    folder = OutputFolder(args.out, names, force=args.force, inputs=[args.map, args.from_npz])
    try:
        folder.open()  # checked, locked and cleared before any work
    except QnavError as err:
        raise RenderError(str(err)) from None
    try:
        code = render_into(args, folder)
        folder.finish()
    finally:
        folder.close()  # unfinished (an error, Ctrl-C): what this run wrote is removed
    return code


def render_into(args: argparse.Namespace, folder) -> int:
    """Fly (or load) the mission and render its stills and video into the open ``folder``."""
    import bpy

    from blender_addon import draw as builders
    from blender_addon import render as renders

    out = folder.path
    if args.from_npz:
        data, code, outcome = load_npz(args.from_npz), 0, f"loaded {args.from_npz}"
    else:
        data, code, outcome = fly(args, folder)
    log(outcome)
    bpy.ops.wm.read_factory_settings(use_empty=True)  # no startup cube, light or camera
    scene = bpy.context.scene
    builders.build_scene(scene, data, fps=args.fps, speed=args.speed)
    if not args.legacy:
        renders.merge_boxes(scene)  # the same geometry in a few objects: less to sync a render
    has_flight = "pos" in data
    frames = args.frames
    if has_flight and frames is not None and frames[1] > scene.frame_end:
        raise RenderError(f"--frames {frames[0]}-{frames[1]}: the flight has frames"
                          f" 1-{scene.frame_end} at {args.fps} fps and speed {args.speed:g}")
    if args.camera == "chase" and has_flight:
        builders.build_chase_camera(scene, data, fps=args.fps, speed=args.speed)
    settings = renders.RenderSettings(engine=args.engine, samples=args.samples,
                                      resolution=args.resolution, fps=args.fps)
    renders.configure(scene, settings, data["boundary"])
    written: list[Path] = []
    if not args.no_stills:
        clock = renders.FrameClock()
        figures = renders.available_figures()
        skipped = sorted(set(renders.FIGURES) - set(figures))
        if skipped:
            log(f"no data for figure(s) {', '.join(skipped)}: skipped")
        written += renders.render_stills(
            scene, out, figures,
            progress=lambda i, n, what: log(f"still {clock.line(i, n)}: {what}"))
    if not args.no_video and not has_flight:
        log("no flight to film: video skipped")
    elif not args.no_video:
        written += render_the_video(args, scene, out, data, frames)
    for path in written:
        folder.wrote(Path(path).name)
        print(path, flush=True)
    log(f"wrote {len(written)} file(s) to {out}"
        + (f"; the mission ended in {outcome.split(':')[0]} (exit {code})" if code else ""))
    return code


def render_the_video(args: argparse.Namespace, scene, out: Path, data: dict,
                     frames: tuple[int, int] | None) -> list[Path]:
    """The video's file (or, with --frame-images, its frames), the fastest way that gives its
    picture: split across workers, rendered where it changes, or every frame whole."""
    from blender_addon import render as renders

    clock = renders.FrameClock()

    def progress(i: int, n: int, what: str) -> None:
        log(f"video frame {clock.line(i, n)} ({what})")

    path = out / f"flight_{args.camera}.mp4"
    if args.frame_images:
        return renders.render_frames(scene, out, args.camera, frames, progress=progress)
    if args.jobs > 1 or args.scheduler:
        return [render_split_video(args, out, frames or (1, scene.frame_end))]
    if incremental(args):
        from qnav_core.scene.drawing import drone_size

        return [renders.render_video_incremental(
            scene, path, args.camera, frames,
            reach=renders.DRONE_REACH * drone_size(data["boundary"]),
            shadow_floor=float(data["boundary"][2]) if args.engine == "cycles" else None,
            progress=progress)]
    return [renders.render_video(scene, path, args.camera, frames, progress=progress)]


def incremental(args: argparse.Namespace) -> bool:
    """Whether the video is rendered frame by frame only where it changes: a fixed camera in
    Workbench or Cycles, with ffmpeg to encode the frames (else, or with --legacy,
    Blender renders and encodes every frame whole; EEVEE's screen-space effects reach too far
    for windows)."""
    from qnav_core.base.errors import QnavError
    from qnav_core.scene.video import find_ffmpeg

    if args.legacy or args.engine == "eevee" or args.camera == "chase":
        return False
    try:
        find_ffmpeg()
    except QnavError:
        log("no ffmpeg: every video frame rendered whole (slower)")
        return False
    return True


def render_split_video(args: argparse.Namespace, out: Path, frames: tuple[int, int]) -> Path:
    """The video rendered in chunks (``--jobs`` local processes or the ``--scheduler``'s
    workers) and joined into ``flight_<camera>.mp4``; the same frames as one process."""
    import bpy

    from qnav_core.base.errors import QnavError
    from qnav_core.scene.video import render_video_in_chunks

    npz = Path(args.from_npz) if args.from_npz else out / "mission.npz"
    options = ["--engine", args.engine, "--samples", str(args.samples), "--resolution",
               f"{args.resolution[0]}x{args.resolution[1]}", "--fps", str(args.fps),
               "--speed", repr(args.speed), "--camera", args.camera]
    try:
        return render_video_in_chunks(
            npz.read_bytes(), options, frames, out / f"flight_{args.camera}.mp4", fps=args.fps,
            jobs=args.jobs, scheduler=args.scheduler, chunks=args.chunks,
            blender=bpy.app.binary_path or None, log=log)
    except QnavError as err:
        raise RenderError(str(err)) from None


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that the output folder is cleaned up."""


def _on_sigterm(signum, frame) -> None:
    raise Terminated


def main(argv: list[str]) -> int:
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        args = build_parser().parse_args(script_arguments(argv))
        return render(args)
    except RenderError as err:
        log(f"error: {err}")
        return 2
    except Terminated:
        log("terminated (SIGTERM); unfinished outputs removed")
        return 143
    except KeyboardInterrupt:
        log("interrupted; unfinished outputs removed")
        return 130
    except SystemExit as exit_:  # argparse: its message is already printed
        return int(exit_.code or 0)
    except Exception:  # a bug: say so and fail, even if Blender was not told --python-exit-code
        traceback.print_exc()
        log("internal error (the traceback above); please report it")
        return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
