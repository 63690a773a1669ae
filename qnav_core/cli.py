"""The ``qnav`` command line: argparse front end, and the only place that prints or exits.

Exit codes: 0 success, 2 bad input (a one-line message on stderr, never a traceback),
3 no path found, 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from . import __version__
from .console import ProgressBar
from .maps import MapError, read_map
from .planning import PLANNERS, PlannerOptions, PlanningError, plan, plan_auto_margin
from .resources import default_map_path
from .world import World, WorldError, format_point

EXIT_BAD_INPUT = 2
EXIT_NO_PATH = 3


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


def _margin_or_auto(text: str) -> float | str:
    return "auto" if text == "auto" else _margin(text)


def _positive(text: str) -> float:
    value = _point(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def add_map_arguments(parser: argparse.ArgumentParser, *, auto_margin: bool = False) -> None:
    """MAP, --start, --goal, --margin: shared by every command that reads a map."""
    parser.add_argument(
        "map", nargs="?", default=None, metavar="MAP",
        help=f"map file, course text format or JSON world (default: {default_map_path().name})",
    )
    parser.add_argument("--start", nargs=3, type=_point, metavar=("X", "Y", "Z"),
                        help="start position in metres (default: the map's start line)")
    parser.add_argument("--goal", nargs=3, type=_point, metavar=("X", "Y", "Z"),
                        help="goal position in metres (default: the map's goal line)")
    parser.add_argument("--margin", type=_margin_or_auto if auto_margin else _margin, metavar="M",
                        help="obstacle inflation in metres (default: the map's margin line, else"
                             " the drone's half-size plus a safety distance, 0.25 m)"
                             + ("; 'auto': the largest margin, down to the drone's half-size,"
                                " that admits a path" if auto_margin else ""))


def add_planner_arguments(parser: argparse.ArgumentParser) -> None:
    """--planner, --seed, --time-budget, --iterations, --step."""
    defaults = PlannerOptions()
    parser.add_argument("--planner", choices=PLANNERS, default=defaults.planner,
                        help=f"search algorithm (default: {defaults.planner})")
    parser.add_argument("--seed", type=int, default=defaults.seed, help="random seed (default: 0)")
    parser.add_argument("--time-budget", type=_positive, metavar="S",
                        help=f"planning wall time in seconds (default: {defaults.time_budget:g},"
                             " or none when --iterations is given)")
    parser.add_argument("--iterations", type=_count, metavar="N",
                        help="iteration budget; with it, the same seed gives the same plan on any machine")
    parser.add_argument("--step", type=_positive, default=defaults.step, metavar="M",
                        help=f"connect step in metres (default: {defaults.step:g})")


def planner_options(args: argparse.Namespace) -> PlannerOptions:
    time_budget = args.time_budget
    if time_budget is None and args.iterations is None:
        time_budget = PlannerOptions().time_budget
    return PlannerOptions(planner=args.planner, seed=args.seed, step=args.step,
                          time_budget=time_budget, max_iterations=args.iterations)


def refuse_overwrite(path: Path, force: bool) -> None:
    if path.exists() and not force:
        raise CommandError(f"{path} exists; pass --force to replace it")
    if not path.parent.exists():
        raise CommandError(f"{path.parent} does not exist")


def load_world(args: argparse.Namespace) -> World:
    """Read the map named by the arguments and build its world, mission overrides applied."""
    try:
        map_ = read_map(args.map or default_map_path())
        map_ = map_.with_mission(start=args.start, goal=args.goal)
        return World(map_, None if args.margin == "auto" else args.margin)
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


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan a path and write it, with the tree and statistics, as JSON."""
    out = Path(args.out)
    refuse_overwrite(out, args.force)
    world = load_world(args)
    m = world.map
    for name, point in (("start", m.start), ("goal", m.goal)):
        if point is None:
            raise CommandError(f"{m.source}: no {name}: give --{name} X Y Z or a '{name}' line")
    try:
        options = planner_options(args)
        with ProgressBar("plan") as bar:
            planner = plan_auto_margin if args.margin == "auto" else plan
            result = planner(world, m.start, m.goal, options, bar)
    except (PlanningError, ValueError) as err:
        raise CommandError(f"{m.source}: {err}") from None
    record = {"qnav_version": __version__, "map": m.source, **result.to_dict()}
    out.write_text(json.dumps(record, indent=1) + "\n")
    for note in result.notes:
        print(f"note: {note}")
    if not result.ok:
        print(f"qnav plan: {result.message} ({result.planner}, seed {result.seed}); wrote {out}",
              file=sys.stderr)
        return EXIT_NO_PATH
    first = f"{result.time_to_first_s:.3f} s" if result.time_to_first_s is not None else "-"
    print(f"{m.source}: {result.message} (raw {result.cost_m:.2f} m), margin {result.margin:g} m,"
          f" first solution {first}, {result.iterations:,} iterations, {result.node_count:,} nodes"
          f" in {result.planning_time_s:.2f} s -> {out}")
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

    plan_cmd = sub.add_parser(
        "plan", help="plan a collision-free path and write it as JSON",
        description="Plan with RRT* (connect strategy, anytime, informed) or RRT-Connect, shorten"
                    " the path, and write waypoints, shortcut waypoints, statistics and the tree."
                    " Exit code 3 when no path is found within the budget.",
    )
    add_map_arguments(plan_cmd, auto_margin=True)
    add_planner_arguments(plan_cmd)
    plan_cmd.add_argument("--out", required=True, metavar="FILE", help="plan file to write (JSON)")
    plan_cmd.add_argument("--force", action="store_true", help="replace FILE if it exists")
    plan_cmd.set_defaults(run=cmd_plan)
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
