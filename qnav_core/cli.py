"""The ``qnav`` command line: argparse front end, and the only place that prints or exits.

Exit codes: 0 success, 2 bad input (a one-line message on stderr, never a traceback),
130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from . import __version__
from .maps import MapError, read_map
from .resources import default_map_path
from .world import World, WorldError, format_point

EXIT_BAD_INPUT = 2


class CommandError(Exception):
    """An error the user can fix; printed as one line, exit code ``code``."""

    def __init__(self, message: str, code: int = EXIT_BAD_INPUT):
        super().__init__(message)
        self.code = code


def _point(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _margin(text: str) -> float:
    value = _point(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"margin must be >= 0, got {text}")
    return value


def add_map_arguments(parser: argparse.ArgumentParser) -> None:
    """MAP, --start, --goal, --margin: shared by every command that reads a map."""
    parser.add_argument(
        "map", nargs="?", default=None, metavar="MAP",
        help=f"map file, course text format or JSON world (default: {default_map_path().name})",
    )
    parser.add_argument("--start", nargs=3, type=_point, metavar=("X", "Y", "Z"),
                        help="start position in metres (default: the map's start line)")
    parser.add_argument("--goal", nargs=3, type=_point, metavar=("X", "Y", "Z"),
                        help="goal position in metres (default: the map's goal line)")
    parser.add_argument("--margin", type=_margin, metavar="M",
                        help="obstacle inflation in metres (default: the map's margin line, else"
                             " the drone's half-size plus a safety distance, 0.25 m)")


def load_world(args: argparse.Namespace) -> World:
    """Read the map named by the arguments and build its world, mission overrides applied."""
    try:
        map_ = read_map(args.map or default_map_path())
        map_ = map_.with_mission(start=args.start, goal=args.goal)
        return World(map_, args.margin)
    except (MapError, WorldError) as err:
        raise CommandError(str(err)) from None


def cmd_check(args: argparse.Namespace) -> int:
    """Validate a map and its mission; print a one-line summary."""
    world = load_world(args)
    m = world.map
    parts = [
        f"{m.source}: boundary {format_point(m.boundary[:3])}-{format_point(m.boundary[3:])} m",
        f"{m.n_blocks} block{'s' if m.n_blocks != 1 else ''}",
        f"margin {world.margin:g} m",
    ]
    for name, point in (("start", m.start), ("goal", m.goal)):
        if point is None:
            parts.append(f"no {name}")
            continue
        check = world.classify(point, name)
        if check.status in ("outside", "in_obstacle"):
            raise CommandError(f"{m.source}: {check.message}")
        if check.status == "in_margin":
            parts.append(f"{name} {format_point(point)} inside the margin by"
                         f" {world.margin - check.clearance:.3g} m")
        else:
            parts.append(f"{name} {format_point(point)} free")
    print(", ".join(parts))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="qnav",
        description="Autonomous quadrotor navigation in a known 3D world: plan, smooth, fly, show.",
    )
    parser.add_argument("--version", action="version", version=f"qnav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    check = sub.add_parser(
        "check", help="validate a map and its start/goal, print a one-line summary",
        description="Read a map, build the inflated world and check the start and goal."
                    " Prints one line; exit code 2 on a bad map or an unusable start/goal.",
    )
    add_map_arguments(check)
    check.set_defaults(run=cmd_check)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except CommandError as err:
        print(f"qnav {args.command}: error: {err}", file=sys.stderr)
        return err.code
    except KeyboardInterrupt:
        print(f"qnav {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
