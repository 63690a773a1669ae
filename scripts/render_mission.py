"""Render a qnav mission headless: stills of the four figures and an MP4 of the flight.

Runs the same two ways, with the same arguments:

    blender -b --python-exit-code 1 --python scripts/render_mission.py -- MAP [options] --out DIR
    python scripts/render_mission.py MAP [options] --out DIR        (the bpy module, 4.5 LTS)

It flies the mission (the options of ``qnav fly``) or loads one that ``qnav fly`` wrote
(``--from-npz``, or a team's folder that ``qnav fly --team`` wrote: ``--from-team DIR``, every
drone in its own colour), builds the scene with the add-on's builders, and writes into DIR:
``<figure>_<camera>.png`` for each of the four figures and the oblique and top cameras,
``flight_<camera>.mp4`` (H.264), and, when it flew the mission, ``report.json`` and
``mission.npz``. Exit codes: 0 done, 2 bad input (one line on stderr), 3/4 the mission's own
(no path, infeasible, collision, timeout: what exists is still rendered), 1 an internal error.

The script is the command line and the output folder; the rendering is ``blender_addon.render``
(whose ``options`` fields make the render flags, and whose ``video`` chooses how the video is
made from them).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback
from pathlib import Path
from typing import TYPE_CHECKING

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # a Blender binary knows nothing of the checkout
    sys.path.insert(0, str(ROOT))

PROG = "render_mission.py"

if TYPE_CHECKING:
    from blender_addon.render.options import RenderOptions
    from qnav_core.base.outputs import OutputFolder


class RenderError(Exception):
    """Bad input or an unusable output: one line, exit code 2."""


BPY_MISSING = (
    "this Python ({version}) has no bpy, Blender's Python module: pip install \"qnav[blender]\""
    " (bpy==4.5 for Python 3.11, bpy==5.3 for 3.13), or run the script with a Blender binary:"
    " blender -b --python scripts/render_mission.py -- ARGS")


def require_bpy() -> None:
    """Fail at startup, in one line saying how to get it, where bpy cannot be imported: every
    render needs it, and without it the first import deep in the add-on would be a traceback
    and an "internal error" whatever the arguments."""
    try:
        import bpy  # noqa: F401
    except ImportError:
        version = ".".join(str(part) for part in sys.version_info[:2])
        raise RenderError(BPY_MISSING.format(version=version)) from None


def build_parser() -> argparse.ArgumentParser:
    """The mission's flags (those of ``qnav fly``), the script's own, and the render's, whose
    flags and help come from the fields of ``blender_addon.render.options``."""
    from blender_addon.render.options import add_render_arguments
    from qnav_core.cli.arguments import add_map_arguments, add_mission_arguments, make_parser

    parser = make_parser(
        prog=PROG, description="Fly (or load) a qnav mission and render its figures and a video.")
    add_map_arguments(parser, auto_margin=True)
    add_mission_arguments(parser)
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the renders")
    parser.add_argument("--force", action="store_true", help="write into a non-empty DIR")
    parser.add_argument("--from-npz", metavar="FILE",
                        help="render the mission.npz that qnav fly wrote instead of flying MAP")
    parser.add_argument("--from-team", metavar="DIR",
                        help="render the team folder that qnav fly --team --out DIR wrote (every"
                             " drone in its own colour) instead of flying MAP")
    add_render_arguments(parser)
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
    from qnav_core.mission.folder import write_outputs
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
    from blender_addon.render import options as render_options
    from qnav_core.base.errors import QnavError
    from qnav_core.base.outputs import OutputFolder

    try:
        options = render_options.options_from_args(args)
    except QnavError as err:  # OptionsError: --frame-images without --frames
        raise RenderError(str(err)) from None
    if args.from_npz and args.from_team:
        raise RenderError("--from-npz and --from-team: render one of them")
    folder = OutputFolder(args.out, output_names(options), force=args.force,
                          inputs=[args.map, args.from_npz, args.from_team])
    try:
        folder.open()  # checked, locked and cleared before any work
    except QnavError as err:
        raise RenderError(str(err)) from None
    try:
        code = render_into(args, options, folder)
        folder.finish()
    finally:
        folder.close()  # unfinished (an error, Ctrl-C): what this run wrote is removed
    return code


def output_names(options: RenderOptions) -> set[str]:
    """Every file a render may write into its folder (``OutputFolder`` replaces only those)."""
    from blender_addon.render.options import CAMERAS
    from blender_addon.render.stills import still_names
    from blender_addon.render.video import FRAME_NAME, video_name
    from qnav_core.mission.folder import OUTPUTS

    names = {*OUTPUTS, *still_names(), *(video_name(camera) for camera in CAMERAS)}
    if options.frame_images:
        names |= {FRAME_NAME.format(k) for k in range(options.frames[0], options.frames[1] + 1)}
    return names


def render_into(args: argparse.Namespace, options: RenderOptions, folder: OutputFolder) -> int:
    """Fly (or load) the mission and render its stills and video into the open ``folder``."""
    from blender_addon.render import scene as render_scene
    from qnav_core.base.errors import QnavError

    out = folder.path
    if args.from_team:
        return render_team_into(args, options, folder)
    if args.from_npz:
        data, code, outcome = load_npz(args.from_npz), 0, f"loaded {args.from_npz}"
    else:
        data, code, outcome = fly(args, folder)
    log(outcome)
    try:
        scene = render_scene.prepare(data, options)
    except QnavError as err:  # --frames past the flight's end
        raise RenderError(str(err)) from None
    written = render_the_stills(options, scene, out)
    if not options.no_video and "pos" not in data:
        log("no flight to film: video skipped")
    elif not options.no_video:
        written += render_the_video(args, options, scene, out, data)
    return wrote(folder, written, code, outcome)


def render_the_stills(options: RenderOptions, scene, out: Path) -> list[Path]:
    """The figures' stills the scene has data for (none with --no-stills)."""
    from blender_addon.render import scene as render_scene
    from blender_addon.render import stills

    if options.no_stills:
        return []
    clock = render_scene.FrameClock()
    figures = render_scene.available_figures()
    skipped = sorted(set(render_scene.FIGURES) - set(figures))
    if skipped:
        log(f"no data for figure(s) {', '.join(skipped)}: skipped")
    return stills.render_stills(
        scene, out, figures,
        progress=lambda i, n, what: log(f"still {clock.line(i, n)}: {what}"),
        transparent=options.transparent)


def wrote(folder: OutputFolder, written: list[Path], code: int, outcome: str) -> int:
    """Record and print what the render wrote; the exit code."""
    out = folder.path
    for path in written:
        folder.wrote(Path(path).name)
        print(path, flush=True)
    log(f"wrote {len(written)} file(s) to {out}"
        + (f"; the mission ended in {outcome.split(':')[0]} (exit {code})" if code else ""))
    return code


def render_team_into(args: argparse.Namespace, options: RenderOptions,
                     folder: OutputFolder) -> int:
    """Load a team's folder and render its stills and video (every drone) into ``folder``."""
    from blender_addon.render import scene as render_scene
    from qnav_core.base.errors import QnavError
    from qnav_core.team.folder import read_team_folder

    try:
        team = read_team_folder(args.from_team)
        scene = render_scene.prepare_team(list(team.drones), options)
    except QnavError as err:  # not a team's folder, a broken npz, an option a team lacks
        raise RenderError(str(err)) from None
    outcome = f"loaded the team of {len(team.drones)} drones ({', '.join(team.names)})"
    log(outcome)
    written = render_the_stills(options, scene, folder.path)
    if not options.no_video:
        written += render_team_video(options, scene, folder.path, team)
    return wrote(folder, written, 0, outcome)


def render_team_video(options: RenderOptions, scene, out: Path, team) -> list[Path]:
    """A team's video: every drone ringed in its colour, the HUD following the drone that
    flies longest (so that its clock runs to the end), the team's status at the end."""
    from blender_addon.render.scene import FrameClock
    from blender_addon.render.video import TeamVideo, render_flight_video
    from qnav_core.base.errors import QnavError
    from qnav_core.team.colours import drone_rgb

    clock = FrameClock()
    longest = max(range(len(team.drones)), key=lambda k: float(team.drones[k][1]["t"][-1]))
    subject, data = team.drones[longest]
    colours = [tuple(int(round(255 * c)) for c in drone_rgb(k)) for k in range(len(team.drones))]
    source = team.report.get("map") or ""
    try:
        return render_flight_video(
            scene, out, data, options, team.path / subject / "mission.npz",
            progress=lambda i, n, what: log(f"video frame {clock.line(i, n)} ({what})"),
            log=log, report=team.report, map_name=Path(source).stem if source else team.path.name,
            team=TeamVideo(subject, colours))
    except QnavError as err:  # no ffmpeg to encode
        raise RenderError(str(err)) from None


def render_the_video(args: argparse.Namespace, options: RenderOptions, scene, out: Path,
                     data: dict) -> list[Path]:
    """The video's file (or, with --frame-images, its frames), made the way the options choose
    (``blender_addon.render.video``); a chunk worker is sent the mission's npz."""
    from blender_addon.render.scene import FrameClock
    from blender_addon.render.video import render_flight_video
    from qnav_core.base.errors import QnavError

    clock = FrameClock()

    def progress(i: int, n: int, what: str) -> None:
        log(f"video frame {clock.line(i, n)} ({what})")

    npz = Path(args.from_npz) if args.from_npz else out / "mission.npz"
    report = mission_report(npz)
    try:
        return render_flight_video(scene, out, data, options, npz, progress=progress, log=log,
                                   report=report, map_name=map_name(args, report, npz))
    except QnavError as err:  # a split video's chunk failed, no ffmpeg to join or encode
        raise RenderError(str(err)) from None


def mission_report(npz: Path) -> dict | None:
    """The report.json beside a mission.npz (``qnav fly`` writes both), or None: the video's
    HUD and title then say nothing of the mission's status."""
    import json

    try:
        return json.loads((npz.parent / "report.json").read_text())
    except (OSError, ValueError):
        return None


def map_name(args: argparse.Namespace, report: dict | None, npz: Path) -> str:
    """The map's name for the title card: the map file's stem (the report's when loaded)."""
    from qnav_core.base.resources import default_map_path

    source = (args.map or default_map_path()) if not args.from_npz else (report or {}).get("map")
    return Path(source).stem if source else npz.parent.name


def main(argv: list[str]) -> int:
    from qnav_core.base.interrupts import interrupting_signal, sigterm_interrupts
    from qnav_core.base.status import signal_exit_code

    try:
        with sigterm_interrupts():
            arguments = script_arguments(argv)
            if not {"-h", "--help"} & set(arguments):  # the help needs no bpy
                require_bpy()
            args = build_parser().parse_args(arguments)
            return render(args)
    except RenderError as err:
        log(f"error: {err}")
        return 2
    except KeyboardInterrupt as err:
        signum = interrupting_signal(err)
        log(f"{'terminated (SIGTERM)' if signum == signal.SIGTERM else 'interrupted'};"
            " unfinished outputs removed")
        return signal_exit_code(signum)
    except SystemExit as exit_:  # argparse: its message is already printed
        return int(exit_.code or 0)
    except Exception:  # a bug: say so and fail, even if Blender was not told --python-exit-code
        traceback.print_exc()
        log("internal error (the traceback above); please report it")
        return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
