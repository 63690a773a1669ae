"""The ``qnav`` command line: argparse front end, and the only place that prints or exits.

Exit codes: 0 success, 2 bad input (a one-line message on stderr, never a traceback),
3 no path found (or no feasible trajectory), 4 collision or timeout in flight, 130 interrupted.
"""

from __future__ import annotations

import os

# qnav's linear algebra is small; BLAS worker threads only spin against each other (L-BFGS-B
# ran 6x slower with them on a loaded 2-core machine). Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from dataclasses import fields  # noqa: E402
from pathlib import Path  # noqa: E402

from . import __version__  # noqa: E402
from .console import ProgressBar  # noqa: E402
from .executor import make_executor  # noqa: E402
from .export import (  # noqa: E402
    FIRMWARE_MAX_PIECES,
    ExportError,
    MissionFiles,
    TelloOptions,
    crazyflie_rows,
    load_mission_files,
    tello_moves,
    tello_script,
    write_crazyflie_csv,
)
from .export.refit import refit, yaw_at_knots  # noqa: E402
from .export.tello import lift_ground_points, surface_below  # noqa: E402
from .maps import MapError, read_map  # noqa: E402
from .mission import MissionOptions, run_mission  # noqa: E402
from .planning import PLANNERS, PlannerOptions, PlanningError, plan, plan_auto_margin  # noqa: E402
from .report import prepare_directory, write_outputs  # noqa: E402
from .resources import default_map_path  # noqa: E402
from .vehicles import DEFAULT_VEHICLE, vehicle_names  # noqa: E402
from .world import World, WorldError, format_point  # noqa: E402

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


def add_map_arguments(parser: argparse.ArgumentParser, *, auto_margin: bool = False,
                      positional: bool = True) -> None:
    """MAP, --start, --goal, --margin: shared by every command that reads a map (``positional``
    False: the command names its source itself, as ``qnav export`` does)."""
    if positional:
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
    return MissionOptions(seed=args.seed, planner=args.planner, step=args.step,
                          time_budget=args.time_budget, iterations=args.iterations).planner_options()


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


FLY_TIME_BUDGET_S = 1.0
"""``qnav fly``'s planning budget: after shortening, 1 s of informed RRT* is within a percent of
2 s on the course maps, and the whole mission stays near 3 s of wall time."""


def add_mission_arguments(parser: argparse.ArgumentParser, *, yaw: bool = True) -> None:
    add_planner_arguments(parser)
    defaults = MissionOptions()
    parser.add_argument("--v-max", type=_positive, default=defaults.v_max, metavar="V",
                        help=f"speed limit, m/s (default: {defaults.v_max:g})")
    parser.add_argument("--a-max", type=_positive, default=defaults.a_max, metavar="A",
                        help=f"acceleration limit, m/s^2 (default: {defaults.a_max:g})")
    parser.add_argument("--drone", choices=vehicle_names(), default=DEFAULT_VEHICLE,
                        help=f"vehicle parameters (default: {DEFAULT_VEHICLE})")
    if yaw:
        parser.add_argument("--yaw", choices=("constant", "follow"), default="constant",
                            help="yaw: constant, or facing along the path")
    parser.add_argument("--wind", nargs=3, type=_point, metavar=("VX", "VY", "VZ"),
                        help="mean wind, m/s, world frame (default: none)")
    parser.add_argument("--gusts", type=_margin, default=0.0, metavar="STD",
                        help="gust strength (standard deviation, m/s), seeded by --seed")


def mission_options(args: argparse.Namespace) -> MissionOptions:
    budget = args.time_budget
    if budget is None and args.iterations is None:
        budget = FLY_TIME_BUDGET_S
    return MissionOptions(
        seed=args.seed, planner=args.planner, time_budget=budget, iterations=args.iterations,
        margin=args.margin, step=args.step, v_max=args.v_max, a_max=args.a_max,
        drone=args.drone, yaw=args.yaw, wind_mean=tuple(args.wind or (0.0, 0.0, 0.0)),
        wind_gust_std=args.gusts,
    )


def cmd_fly(args: argparse.Namespace) -> int:
    """The whole mission; writes report.json, mission.npz and plots into --out."""
    out = Path(args.out)
    try:
        prepare_directory(out, args.force)
    except (FileExistsError, OSError) as err:
        raise CommandError(str(err)) from None
    options = mission_options(args)
    with ProgressBar("fly") as bar:
        mission = run_mission(args.map or default_map_path(), options, start=args.start,
                              goal=args.goal, progress=bar)
    notes = write_outputs(mission, out, plots=not args.no_plots)
    r = mission.report
    for note in mission.notes + notes:
        print(f"note: {note}", file=sys.stderr)
    if mission.status == "success":
        print(f"qnav fly: success: {r['message']}; path {r['path_length_m']:.2f} m, flight"
              f" {r['flight_time_s']:.2f} s, min clearance {r['min_clearance_m']:.3f} m -> {out}",
              file=sys.stderr)
    else:
        print(f"qnav fly: {mission.status}: {r.get('message', '')} -> {out}", file=sys.stderr)
    return mission.exit_code


BENCH_FIELDS = ("map", "seed", "status", "planning_time_s", "trajectory_time_s",
                "simulation_wall_time_s", "path_length_m", "trajectory_duration_s",
                "flight_time_s", "point_mass_time_s", "flight_vs_point_mass", "tracking_rms_m",
                "tracking_max_m", "min_clearance_m", "collision", "goal_error_m", "max_speed_mps",
                "max_tilt_deg", "margin_m", "message")


def _bench_one(job: tuple) -> dict:
    """One mission of ``qnav bench``, in a worker: never raises (a crash becomes a row)."""
    path, options = job
    try:
        return run_mission(path, options).report
    except Exception as err:  # noqa: BLE001 - one failing mission must not stop the others
        return {"map": str(path), "seed": options.seed, "status": "error",
                "message": f"{type(err).__name__}: {err}"}


def _yaw_choice(text: str) -> str:
    if text in ("mission", "follow"):
        return text
    _point(text)
    return text


def tello_options(args: argparse.Namespace) -> TelloOptions:
    if not 10 <= args.tello_max_speed <= 100:
        raise CommandError(f"--tello-max-speed {args.tello_max_speed}: must be 10..100 cm/s")
    return TelloOptions(takeoff_height=args.takeoff_height, cruise_height=args.cruise_height,
                        max_speed_cm_s=args.tello_max_speed)


def export_source(args: argparse.Namespace) -> MissionFiles:
    """The mission to export: a folder of qnav fly, or a map flown here and now."""
    source = Path(args.source)
    if source.is_dir():
        return load_mission_files(source)
    if not source.exists():
        raise CommandError(f"{source}: no such mission folder or map")
    fly_args = argparse.Namespace(**{**vars(args), "yaw": "follow" if args.yaw == "follow"
                                     else "constant"})
    try:
        map_ = read_map(source).with_mission(start=args.start, goal=args.goal)
    except MapError as err:
        raise CommandError(str(err)) from None
    start, goal = lift_ground_points(map_.start, map_.goal, map_.boundary, tello_options(args))
    with ProgressBar("fly") as bar:
        mission = run_mission(map_, mission_options(fly_args), start=start, goal=goal,
                              progress=bar)
    if mission.status == "invalid_input":
        raise CommandError(mission.report.get("message", "invalid input"))
    return MissionFiles.from_mission(mission, str(source))


def cmd_export(args: argparse.Namespace) -> int:
    """Write a Crazyswarm CSV and/or a Tello SDK script of a successful mission."""
    if not (args.crazyflie or args.tello):
        raise CommandError("nothing to export: give --crazyflie FILE.csv and/or --tello FILE.txt")
    for path in (args.crazyflie, args.tello):
        if path:
            refuse_overwrite(Path(path), args.force)
    try:
        files = export_source(args)
        outputs = []
        if args.crazyflie:
            trajectory = files.trajectory
            if args.refit and trajectory.n_segments > args.max_pieces:
                trajectory = refit(files, args.max_pieces)
                print(f"note: re-fitted to {trajectory.n_segments} pieces (from"
                      f" {files.trajectory.n_segments}), {trajectory.duration:.2f} s; flown in"
                      " simulation without collision", file=sys.stderr)
            rows = crazyflie_rows(trajectory.knots, trajectory.coeffs,
                                  yaw_at_knots(trajectory, args.yaw), args.frame_origin)
            outputs.append((Path(args.crazyflie), rows))
        if args.tello:
            options = tello_options(args)
            moves, reached = tello_moves(files.trajectory.waypoints, files.trajectory.knots,
                                         files.world, files.body, options)
            surfaces = (surface_below(files.map, reached[0]), surface_below(files.map, reached[-1]))
            outputs.append((Path(args.tello), tello_script(moves, reached, files.source, options,
                                                            surfaces)))
    except ExportError as err:
        raise CommandError(str(err)) from None
    for path, content in outputs:  # everything validated: now write
        if isinstance(content, str):
            path.write_text(content)
            print(f"qnav export: {path}: Tello script, {content.count(chr(10) + 'go ')} moves",
                  file=sys.stderr)
        else:
            write_crazyflie_csv(path, content)
            first = content[0, [1, 9, 17]]
            print(f"qnav export: {path}: {len(content)} pieces, {content[:, 0].sum():.2f} s,"
                  f" origin {format_point(args.frame_origin)}; it starts at"
                  f" {format_point(first)} m in the room (go there before startTrajectory)",
                  file=sys.stderr)
            if len(content) > args.max_pieces:
                print(f"qnav export: warning: {len(content)} pieces, but the Crazyflie's trajectory"
                      f" memory holds {FIRMWARE_MAX_PIECES} (4096 bytes, 132 a piece): upload"
                      f" will fail; rerun with --refit to fit it in {args.max_pieces}",
                      file=sys.stderr)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """Many missions in parallel; one CSV row each and a summary table."""
    out = Path(args.out)
    refuse_overwrite(out, args.force)
    base = mission_options(args)
    maps = args.maps or [str(default_map_path())]
    jobs = [(m, MissionOptions(**{**{f.name: getattr(base, f.name) for f in fields(base)},
                                  "seed": seed}))
            for m in maps for seed in range(args.seeds)]
    rows = []
    with ProgressBar("bench") as bar:
        bar(0.0, f"0 of {len(jobs)} missions")
        for _, report in make_executor(args.jobs).submit_all(_bench_one, jobs):
            rows.append(report)
            bar(len(rows) / len(jobs), f"{len(rows)} of {len(jobs)} missions")
    rows.sort(key=lambda r: (r.get("map", ""), r.get("seed", 0)))
    with open(out, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=BENCH_FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    print(bench_summary(rows))
    print(f"wrote {len(rows)} rows to {out}")
    return 0 if all(r.get("status") == "success" for r in rows) else 1


def bench_summary(rows: list[dict]) -> str:
    """Per map: success rate and medians of the main figures."""
    def median(values) -> float:
        values = [v for v in values if isinstance(v, (int, float)) and v == v]
        return statistics.median(values) if values else float("nan")

    header = (f"{'map':<16} {'success':>8} {'plan s':>7} {'traj s':>7} {'sim s':>7} "
              f"{'flight s':>9} {'vs pm':>6} {'rms cm':>7} {'clear m':>8}")
    lines = [header, "-" * len(header)]
    for name in sorted({r.get("map", "") for r in rows}):
        group = [r for r in rows if r.get("map") == name]
        ok = sum(r.get("status") == "success" for r in group)
        lines.append(
            f"{Path(name).stem:<16} {ok:>4}/{len(group):<3} "
            f"{median(r.get('planning_time_s') for r in group):>7.2f} "
            f"{median(r.get('trajectory_time_s') for r in group):>7.2f} "
            f"{median(r.get('simulation_wall_time_s') for r in group):>7.2f} "
            f"{median(r.get('flight_time_s') for r in group):>9.2f} "
            f"{median(r.get('flight_vs_point_mass') for r in group):>6.2f} "
            f"{median(r.get('tracking_rms_m') for r in group) * 100:>7.2f} "
            f"{median(r.get('min_clearance_m') for r in group):>8.3f}")
    return "\n".join(lines)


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

    fly = sub.add_parser(
        "fly", help="plan, smooth and fly a mission; write report.json, mission.npz and plots",
        description="The whole mission: plan, shorten, build the trajectory, fly it in the"
                    " simulation and judge it. Exit codes: 0 success, 2 invalid input, 3 no path"
                    " or infeasible, 4 collision or timeout.",
    )
    add_map_arguments(fly, auto_margin=True)
    add_mission_arguments(fly)
    fly.add_argument("--out", required=True, metavar="DIR", help="folder for the mission's files")
    fly.add_argument("--force", action="store_true", help="write into a non-empty DIR")
    fly.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    fly.set_defaults(run=cmd_fly)

    export = sub.add_parser(
        "export", help="write a mission for a real drone: Crazyflie CSV, Tello SDK script",
        description="Export a successful mission (a folder of qnav fly, or a map flown now with"
                    " the usual options) as Crazyswarm's uav_trajectory CSV (one row per"
                    " polynomial piece: duration, then x, y, z and yaw coefficients in ascending"
                    " powers of local time) and/or a DJI Tello SDK 2.0 command script.",
    )
    export.add_argument("source", metavar="MISSION",
                        help="folder written by qnav fly, or a map (then flown with the options below)")
    add_map_arguments(export, auto_margin=True, positional=False)
    add_mission_arguments(export, yaw=False)
    export.add_argument("--crazyflie", metavar="FILE.csv", help="write the Crazyswarm CSV here")
    export.add_argument("--tello", metavar="FILE.txt", help="write the Tello command script here")
    export.add_argument("--frame-origin", nargs=3, type=_point, default=(0.0, 0.0, 0.0),
                        metavar=("X", "Y", "Z"),
                        help="the room's origin in qnav's world frame, m (CSV positions are"
                             " relative to it; default 0 0 0)")
    export.add_argument("--yaw", type=_yaw_choice, default="mission", metavar="mission|follow|DEG",
                        help="CSV yaw: the mission's (default), facing along the path, or a"
                             " constant angle in degrees (a map is flown with yaw following the"
                             " path for 'follow', else constant)")
    export.add_argument("--max-pieces", type=_count, default=FIRMWARE_MAX_PIECES, metavar="N",
                        help=f"pieces the Crazyflie holds (default {FIRMWARE_MAX_PIECES}, the"
                             " firmware's 4 KB trajectory memory)")
    export.add_argument("--refit", action="store_true",
                        help="if over --max-pieces, re-fit with fewer, longer pieces (flown in"
                             " simulation before it is written)")
    export.add_argument("--takeoff-height", type=_positive, default=TelloOptions().takeoff_height,
                        metavar="M", help="where Tello's takeoff leaves it (default 0.8 m)")
    export.add_argument("--cruise-height", type=_positive, metavar="M",
                        help="height flown over a ground start or goal (default: take-off height)")
    export.add_argument("--tello-max-speed", type=_count, default=100, metavar="CM_S",
                        help="cap on Tello move speeds, 10..100 cm/s (default 100)")
    export.add_argument("--force", action="store_true", help="replace existing files")
    export.set_defaults(run=cmd_export)

    bench = sub.add_parser(
        "bench", help="fly many maps and seeds in parallel; CSV rows and a summary",
        description="Fly every MAP with seeds 0..N-1 in parallel worker processes. One failing"
                    " mission never stops the others. Exit code 1 if any mission failed.",
    )
    bench.add_argument("maps", nargs="*", metavar="MAP", help="map files (default: the default map)")
    bench.add_argument("--seeds", type=_count, default=3, metavar="N", help="seeds per map (default 3)")
    bench.add_argument("--jobs", type=_count, default=os.cpu_count() or 1, metavar="J",
                       help="worker processes (default: one per core)")
    bench.add_argument("--margin", type=_margin_or_auto, metavar="M", help="as for qnav fly")
    add_mission_arguments(bench)
    bench.add_argument("--out", required=True, metavar="FILE", help="CSV file to write")
    bench.add_argument("--force", action="store_true", help="replace FILE if it exists")
    bench.set_defaults(run=cmd_bench)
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
