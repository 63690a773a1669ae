"""The ``qnav`` command line: argparse front end, and the only place that prints or exits.

``main`` is the edge: a ``QnavError`` from any command becomes one line on stderr (never a
traceback) and exit code 2; Ctrl-C and SIGTERM end with a line and 130 or 143. The other exit
codes are the statuses' own (``base.status``).
"""

from __future__ import annotations

import os

# qnav's linear algebra is small; BLAS worker threads only spin against each other (L-BFGS-B
# ran 6x slower with them on a loaded 2-core machine). Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import TYPE_CHECKING  # noqa: E402

from .. import __version__  # noqa: E402
from ..base.console import ProgressBar  # noqa: E402
from ..base.errors import QnavError  # noqa: E402
from ..base.interrupts import interrupting_signal, sigterm_interrupts  # noqa: E402
from ..base.outputs import OutputFolder, check_output_file, write_text_atomic  # noqa: E402
from ..base.resources import default_map_path  # noqa: E402
from ..base.status import Status, signal_exit_code  # noqa: E402
from ..batch.limits import MAX_SEEDS, SCHEDULER_HELP  # noqa: E402
from ..mission.options import MissionOptions  # noqa: E402
from ..planning.options import PlannerOptions  # noqa: E402
from ..vehicles import load_vehicle  # noqa: E402
from ..world.endpoints import classify_endpoint, same_point  # noqa: E402
from ..world.free_spaces import free_spaces  # noqa: E402
from ..world.maps import read_map  # noqa: E402
from ..world.margins import resolve_margins  # noqa: E402
from ..world.space import format_point  # noqa: E402
from .arguments import (  # noqa: E402
    add_map_arguments,
    add_mission_arguments,
    add_settings,
    count,
    make_parser,
    map_path,
    mission_options_from_args,
    output_argument,
    positive,
    settings_from_args,
)

if TYPE_CHECKING:
    from ..export import MissionFiles


class CommandError(QnavError):
    """A bad command the core cannot know about (e.g. a source that is neither a folder nor a
    map); printed as one line at the edge like every ``QnavError``."""


def refuse_overwrite(path: Path, force: bool, inputs: Sequence = ()) -> None:
    """An output file checked before any work (``outputs.check_output_file``)."""
    check_output_file(path, force, [p for p in inputs if p])


def cmd_check(args: argparse.Namespace) -> int:
    """Validate a map and its mission; print a summary line, then one line per point saying
    exactly what ``qnav fly`` will do there (the same classification)."""
    map_ = read_map(map_path(args), strict=args.strict)
    if args.team is not None:
        return check_team(args, map_)
    map_ = map_.with_mission(start=args.start, goal=args.goal)
    vehicle = load_vehicle(args.drone or load_vehicle().key)
    margins = resolve_margins(args.margin, map_, vehicle)
    planning = free_spaces(map_, margins).planning
    lines = [
        f"{map_.source}: boundary {format_point(map_.boundary[:3])}-"
        f"{format_point(map_.boundary[3:])} m, {map_.n_blocks}"
        f" block{'s' if map_.n_blocks != 1 else ''}, margin {margins.judged:g} m (planned at"
        f" {margins.planning:g} m for the {vehicle.key}, half-size {vehicle.half_size:g} m)"]
    for name, point in (("start", map_.start), ("goal", map_.goal)):
        lines.append(f"no {name}" if point is None else
                     classify_endpoint(planning, point, name, margins.body,
                                       margins.allowance).note)
    if map_.start is not None and map_.goal is not None and same_point(map_.start, map_.goal):
        lines.append("start and goal are the same point: the drone hovers there")
    print("\n".join(lines))
    for note in (*map_.notes, margins.note()):
        if note:
            print(f"note: {note}")
    return 0


def _refuse_one_mission_with_team(args: argparse.Namespace) -> None:
    """``--team`` gives every drone its start and goal: ``--start``/``--goal`` beside it are a
    mistake, for check and fly alike."""
    if args.start is not None or args.goal is not None:
        raise CommandError("--team gives every drone its start and goal: drop --start/--goal")


def check_team(args: argparse.Namespace, map_) -> int:
    """``check --team``: the team file read and each drone's ends classified as ``fly --team``
    does (the same ``check_roster``), the separation checked between starts and between goals;
    a line per drone and end."""
    from ..team.roster import check_roster, read_roster
    from ..team.separation import Separation

    _refuse_one_mission_with_team(args)
    roster = read_roster(args.team, args.drone or load_vehicle().key)
    vehicles = roster.vehicles()
    separation = Separation.chosen(args.separation, vehicles)
    team = check_roster(roster, map_, separation, args.margin)
    lines = [f"{map_.source}: {len(team)} drone{'s' if len(team) != 1 else ''} from"
             f" {roster.source}, separation rx = ry = {separation.rx:g} m, rz = {separation.rz:g} m"]
    for member in team:
        start, goal = member.ends
        lines.append(f"{member.name} ({member.vehicle.key}, margin"
                     f" {member.spaces.margins.judged:g} m): {start.note}; {goal.note}")
    print("\n".join(lines))
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan a path and write it, with the tree and statistics, as JSON."""
    from ..mission.run import read_mission_map
    from ..planning import PlanningProblem, solve

    if args.team is not None:
        return cmd_plan_team(args)
    out = Path(args.out)
    refuse_overwrite(out, args.force, [args.map])
    options = settings_from_args(PlannerOptions, args)
    map_ = read_mission_map(map_path(args), args.start, args.goal, strict=args.strict)
    vehicle = load_vehicle(args.drone) if args.drone else load_vehicle()
    margins = resolve_margins(args.margin, map_, vehicle)
    problem = PlanningProblem.of(free_spaces(map_, margins), map_.start, map_.goal)
    with ProgressBar("plan") as bar:
        result = solve(problem, options, bar)
    margins = result.spaces.margins
    record = {"qnav_version": __version__, "map": map_.source, "judged_margin": margins.judged,
              **result.to_dict()}
    write_text_atomic(out, json.dumps(record, indent=1) + "\n")
    for note in (*map_.notes, margins.note(), *result.notes):
        if note:
            print(f"note: {note}")
    if not result.ok:
        print(f"qnav plan: {result.message} ({result.planner}, seed {result.seed}); wrote {out}",
              file=sys.stderr)
        return Status.NO_PATH.exit_code
    first = f"{result.time_to_first_s:.3f} s" if result.time_to_first_s is not None else "-"
    print(f"{map_.source}: {result.message} (raw {result.cost_m:.2f} m), margin {result.margin:g} m,"
          f" first solution {first}, {result.iterations:,} iterations, {result.node_count:,} nodes"
          f" in {result.planning_time_s:.2f} s -> {out}")
    return 0


def cmd_plan_team(args: argparse.Namespace) -> int:
    """``plan --team``: the joint plan (order, start delays, each drone's plan) as JSON; exit 3
    naming the drones when there is none."""
    from ..team.run import plan_record, plan_team_mission

    _refuse_one_mission_with_team(args)
    out = Path(args.out)
    refuse_overwrite(out, args.force, [args.map, args.team])
    options = mission_options_from_args(args)
    with ProgressBar("plan") as bar:
        outcome = plan_team_mission(map_path(args), args.team, options,
                                    separation=args.separation,
                                    team_options=_team_options(args), progress=bar)
    r = outcome.report
    if r.status == Status.INVALID_INPUT:
        raise CommandError(r.message)
    write_text_atomic(out, json.dumps(plan_record(outcome), indent=1) + "\n")
    for note in r.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"qnav plan: {r.status}: {r.message} -> {out}", file=sys.stderr)
    return r.exit_code


def _team_options(args: argparse.Namespace):
    """The joint plan's search options of ``--team-budget``."""
    from ..team.plan import TeamPlanOptions

    return TeamPlanOptions(time_budget_s=args.team_budget)


def cmd_fly(args: argparse.Namespace) -> int:
    """The whole mission; writes report.json, mission.npz, plots and mission.html into --out."""
    from ..mission.folder import OUTPUTS, write_outputs  # here: the other commands need neither
    from ..mission.run import run_mission
    from ..scene.viewer import mission_title, write_view  # plotly itself only if it is there

    if args.team is not None:
        return cmd_fly_team(args)
    out = Path(args.out)
    options = mission_options_from_args(args)
    folder = OutputFolder(out, OUTPUTS, force=args.force, inputs=[args.map])
    try:
        folder.open()  # checked, locked and cleared before any work
        with ProgressBar("fly") as bar:
            mission = run_mission(map_path(args), options, start=args.start,
                                  goal=args.goal, progress=bar, strict=args.strict)
        notes = write_outputs(mission, folder, plots=not args.no_plots)
        if not args.no_plots and mission.map is not None:
            notes.append(write_view(mission.arrays(), folder, mission_title(mission.report)))
        folder.finish()
    finally:
        folder.close()
    r = mission.report
    for note in mission.notes + notes:
        print(f"note: {note}", file=sys.stderr)
    if mission.status == Status.SUCCESS:
        print(f"qnav fly: success: {r.message}; path {r.path_length_m:.2f} m, flight"
              f" {r.flight_time_s:.2f} s, min clearance {r.min_clearance_m:.3f} m -> {out}",
              file=sys.stderr)
    else:
        print(f"qnav fly: {mission.status}: {r.message} -> {out}", file=sys.stderr)
    return mission.exit_code


def cmd_fly_team(args: argparse.Namespace) -> int:
    """A team mission (``--team TEAM.csv``): DIR/report.json and DIR/NAME/ per drone."""
    from ..team.folder import team_outputs, write_team_outputs
    from ..team.roster import read_roster
    from ..team.run import run_team

    _refuse_one_mission_with_team(args)
    out = Path(args.out)
    options = mission_options_from_args(args)
    roster = read_roster(args.team, options.flight.drone)  # the names make the folder's files
    folder = OutputFolder(out, team_outputs(roster.names), force=args.force,
                          inputs=[args.map, args.team])
    try:
        folder.open()
        with ProgressBar("team") as bar:
            outcome = run_team(map_path(args), args.team, options, separation=args.separation,
                               team_options=_team_options(args), progress=bar)
        written = write_team_outputs(outcome, folder, plots=not args.no_plots)
        folder.finish()
    finally:
        folder.close()
    r = outcome.report
    for note in (*r.notes, *written):
        print(f"note: {note}", file=sys.stderr)
    print(f"qnav fly: {r.status}: {r.message} -> {out}", file=sys.stderr)
    return r.exit_code


def export_source(args: argparse.Namespace) -> MissionFiles:
    """The mission to export: a folder of qnav fly, or a map flown here and now, as every
    format's ``prepare`` hook has it flown (``--yaw`` is the CSV's here, not the mission's)."""
    from ..export import MissionFiles, load_mission_files, prepare_mission
    from ..mission.run import run_mission
    from .export import export_options

    source = Path(args.source)
    if source.is_dir():
        return load_mission_files(source)
    if not source.exists():
        raise CommandError(f"{source}: no such mission folder or map")
    map_ = read_map(source, strict=args.strict).with_mission(start=args.start, goal=args.goal)
    options = mission_options_from_args(args, skip={"yaw"})
    map_, options = prepare_mission(map_, options, export_options(args))
    with ProgressBar("fly") as bar:
        mission = run_mission(map_, options, progress=bar)
    if mission.status == Status.INVALID_INPUT:
        raise CommandError(mission.report.message)
    return MissionFiles.from_mission(mission, str(source))


def read_inputs(source: str | None) -> list[Path]:
    """Everything a command reads from ``source``, none of which may be an output: the file, or
    the folder and every file in it (a mission folder's report, arrays, manifest, ...)."""
    if not source:
        return []
    path = Path(source)
    return [path, *path.iterdir()] if path.is_dir() else [path]


def cmd_export(args: argparse.Namespace) -> int:
    """Write every requested export (Crazyswarm CSV, Tello SDK script, ...) of a successful mission,
    or of a successful team (``cmd_export_team``)."""
    from ..export import EXPORTERS, export_all, export_paths
    from ..team.folder import TeamFolder
    from .export import export_requests, team_only_flags

    if TeamFolder.holds_team(args.source):
        return cmd_export_team(args)
    for fmt in team_only_flags(args):
        raise CommandError(f"{fmt.flag} OUTDIR takes a team folder (qnav fly --team); for one"
                           f" mission give {EXPORTERS[fmt.exporter].flag}"
                           f" {EXPORTERS[fmt.exporter].metavar}")
    requests = export_requests(args)
    inputs = [*read_inputs(args.source), *read_inputs(args.map if "map" in args else None)]
    for path in export_paths(requests):
        refuse_overwrite(path, args.force, inputs)
    files = export_source(args)
    lines = export_all(files, requests)
    for line in lines:
        print(line, file=sys.stderr)
    return 0


def cmd_export_team(args: argparse.Namespace) -> int:
    """``qnav export DIR`` of a team folder: a folder per format, a file per drone
    (``export.team``); the single formats' flags are refused, naming the team's."""
    from ..export.team import TEAM_FORMATS, export_team
    from .export import single_only_flags, team_requests

    for flag in single_only_flags(args):
        choices = " or ".join(f"{fmt.flag} OUTDIR" for fmt in TEAM_FORMATS.values())
        raise CommandError(f"{args.source} is a team folder: {flag} writes one mission's file;"
                           f" give {choices} (a file per drone), or export one drone's folder"
                           f" {Path(args.source) / 'NAME'} with {flag}")
    for line in export_team(args.source, team_requests(args), force=args.force):
        print(line, file=sys.stderr)
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """Write a mission folder's page (``scene.viewer``): into the folder as mission.html (beside
    the files of qnav fly, on its manifest), or as ``--out FILE``."""
    from ..mission.folder import VIEW, MissionFolder
    from ..scene.viewer import ViewerUnavailable, mission_html, mission_title

    mission = MissionFolder.open(args.source)
    if args.out is not None:
        refuse_overwrite(Path(args.out), args.force, read_inputs(args.source))
    report, arrays = mission.read_report(), mission.read_arrays()
    folder = None if args.out is not None else OutputFolder(
        mission.path, [VIEW], force=args.force, adding=True)
    try:
        if folder is not None:
            folder.open()  # checked and locked before the page is built
        try:
            page = mission_html(arrays.to_dict(), mission_title(report))
        except ViewerUnavailable as err:
            raise CommandError(str(err)) from None
        if folder is None:
            target = Path(args.out)
            write_text_atomic(target, page)
        else:
            target = folder.write_text(VIEW, page)
            folder.finish()
    finally:
        if folder is not None:
            folder.close()
    print(f"qnav view: wrote {target} ({len(page.encode()) / 1e6:.1f} MB): open it in a browser",
          file=sys.stderr)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """Many missions in parallel (``qnav_core.batch.bench``): a CSV row each as it ends, a summary;
    with ``--team``, team missions (``batch.team_bench``)."""
    from ..batch.bench import MISSIONS, bench_jobs, bench_summary, run_bench
    from ..batch.executor import local_workers

    out = Path(args.out)
    maps = args.maps or [str(default_map_path())]
    options = mission_options_from_args(args)
    kind, summary = MISSIONS, bench_summary
    if args.team is not None:
        from ..batch.team_bench import TEAMS, team_bench_jobs, team_bench_summary
        from ..team.roster import read_roster

        read_roster(args.team, options.flight.drone)  # a broken team file: one line, nothing run
        jobs = team_bench_jobs(maps, args.seeds, options, args.team, args.separation,
                               args.team_budget)
        kind, summary = TEAMS, team_bench_summary
    else:
        if args.separation is not None:
            raise CommandError("--separation is a team's: give --team TEAM.csv too")
        jobs = bench_jobs(maps, args.seeds, options)
    workers, note = (args.jobs, None) if args.scheduler else local_workers(args.jobs,
                                                                          args.oversubscribe)
    if note:
        print(f"note: {note}", file=sys.stderr)
    with ProgressBar("bench") as bar:
        outcome = run_bench(jobs, out, workers=workers, resume=args.resume,
                            force=args.force, progress=bar, scheduler=args.scheduler, kind=kind)
    if outcome.interrupted_by is not None:
        print(f"qnav bench: interrupted after {outcome.finished} of {outcome.total} missions;"
              " rerun with --resume to finish", file=sys.stderr)
        return outcome.exit_code
    print(summary(outcome.rows))
    if args.scheduler is not None:
        print(f"{outcome.retried} of {outcome.ran} missions ran again on another Dask worker"
              " (theirs was lost mid-task)")
    if outcome.skipped and not outcome.ran:
        print(f"nothing to run: all {outcome.total} missions are already in {out}")
    else:
        print(f"wrote {outcome.ran} rows to {out}"
              + (f" ({outcome.skipped} missions were already there)" if outcome.skipped else ""))
    return outcome.exit_code


def seed_count(text: str) -> int:
    """``--seeds``: a count of at most ``MAX_SEEDS`` (every job is built before any runs)."""
    value = count(text)
    if value > MAX_SEEDS:
        shown = str(value) if len(str(value)) <= 12 else f"{value:.6g}"
        raise argparse.ArgumentTypeError(f"{shown} is outside 1 <= seeds <= {MAX_SEEDS}")
    return value


COMMANDS = ("check", "plan", "fly", "export", "view", "bench")
"""The commands, in the order ``--help`` lists them."""


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """``qnav`` and its commands; ``only``: just that command's subparser (the one being run:
    ``qnav check`` then loads no planner, trajectory or exporter code for the others' options)."""
    parser = make_parser(
        prog="qnav",
        description="Autonomous quadrotor navigation in a known 3D world: plan, smooth, fly, show.",
    )
    parser.add_argument("--version", action="version", version=f"qnav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    adders = {"check": _add_check, "plan": _add_plan, "fly": _add_fly, "export": _add_export,
              "view": _add_view, "bench": _add_bench}
    for name in COMMANDS if only is None else (only,):
        adders[name](sub)
    return parser


def _chosen_command(argv: Sequence[str]) -> str | None:
    """The command ``argv`` runs, when its first word names one (else None: ``--help``, a typo,
    no command, all of which need the whole parser for their message)."""
    return argv[0] if argv and argv[0] in COMMANDS else None


def _add_check(sub: argparse._SubParsersAction) -> None:
    check = sub.add_parser(
        "check", help="validate a map and say what fly will do at its start and goal",
        description="Read a map, build the inflated world and classify the start and goal as"
                    " qnav fly does: free, in the margin (left along the shortest way out), or on"
                    " a surface (take-off, landing). Prints a summary line and one line per point;"
                    " exit code 2 on a bad map or an unusable start/goal.",
    )
    add_map_arguments(check)
    add_settings(check, MissionOptions, only={"drone"})
    _add_team_arguments(check, "check classifies every drone's ends", planned=False)
    check.set_defaults(run=cmd_check)


def _add_team_arguments(parser: argparse.ArgumentParser,
                        does: str = "fly writes DIR/report.json and DIR/NAME/ per drone",
                        planned: bool = True) -> None:
    """``--team`` and ``--separation``, as check, plan, fly and bench take them (``does``: what
    the command does with a team, for the help; ``planned``: a joint plan is searched, so
    ``--team-budget`` too)."""
    parser.add_argument("--team", metavar="TEAM.csv",
                        help="a team: a header name,sx,sy,sz,gx,gy,gz[,drone] and a line per"
                             f" drone ({does})")
    parser.add_argument("--separation", nargs=2, type=positive, metavar=("RX", "RZ"),
                        help="the team's downwash ellipsoid, m (default: rx = 2 x the larger"
                             " half-size + 0.03, rz = 2.5 rx)")
    if planned:
        from ..team.limits import TEAM_BUDGET_S_PER_DRONE

        parser.add_argument("--team-budget", type=positive, metavar="S",
                            help="wall time for the team's joint plan, s (default:"
                                 f" {TEAM_BUDGET_S_PER_DRONE:g} s per drone); exit 3 naming the"
                                 " drones not planned when it runs out")


def _add_plan(sub: argparse._SubParsersAction) -> None:
    plan_cmd = sub.add_parser(
        "plan", help="plan a collision-free path and write it as JSON",
        description="Plan with RRT* (connect strategy, anytime, informed) or RRT-Connect, shorten"
                    " the path, and write waypoints, shortcut waypoints, statistics and the tree."
                    " Exit code 3 when no path is found within the budget.",
    )
    add_map_arguments(plan_cmd, auto_margin=True)
    add_settings(plan_cmd, PlannerOptions)
    plan_cmd.add_argument("--out", required=True, metavar="FILE", type=output_argument,
                          help="plan file to write (JSON)")
    plan_cmd.add_argument("--force", action="store_true", help="replace FILE if it exists")
    add_settings(plan_cmd, MissionOptions, only={"drone"})
    _add_team_arguments(plan_cmd, "plan writes the joint plan: order, delays, trajectories")
    plan_cmd.set_defaults(run=cmd_plan)


def _add_fly(sub: argparse._SubParsersAction) -> None:
    fly = sub.add_parser(
        "fly", help="plan, smooth and fly a mission; write report.json, mission.npz, plots and"
                    " mission.html",
        description="The whole mission: plan, shorten, build the trajectory, fly it in the"
                    " simulation and judge it. Exit codes: 0 success, 2 invalid input, 3 no path"
                    " or infeasible, 4 collision or timeout.",
    )
    add_map_arguments(fly, auto_margin=True)
    add_mission_arguments(fly)
    fly.add_argument("--out", required=True, metavar="DIR", type=output_argument,
                     help="folder for the mission's files")
    fly.add_argument("--force", action="store_true", help="write into a non-empty DIR")
    fly.add_argument("--no-plots", action="store_true",
                     help="skip the PNG plots and the browser page (mission.html)")
    _add_team_arguments(fly)
    fly.set_defaults(run=cmd_fly)


def _add_export(sub: argparse._SubParsersAction) -> None:
    export = sub.add_parser(
        "export", help="write a mission for a real drone: Crazyflie CSV, Tello SDK script",
        description="Export a successful mission (a folder of qnav fly, or a map flown now with"
                    " the usual options) as Crazyswarm's uav_trajectory CSV (one row per"
                    " polynomial piece: duration, then x, y, z and yaw coefficients in ascending"
                    " powers of local time) and/or a DJI Tello SDK 2.0 command script; or a"
                    " successful team (a folder of qnav fly --team) as a folder of them, one per"
                    " drone, with the swarm's crazyflies.yaml for Crazyswarm2.",
    )
    export.add_argument("source", metavar="MISSION",
                        help="folder written by qnav fly (or qnav fly --team), or a map (then"
                             " flown with the options below)")
    add_map_arguments(export, auto_margin=True, positional=False)
    add_mission_arguments(export, yaw=False)
    from .export import add_export_arguments  # the exporters' options: only this command's

    add_export_arguments(export)
    export.add_argument("--force", action="store_true", help="replace existing files")
    export.set_defaults(run=cmd_export)


def _add_view(sub: argparse._SubParsersAction) -> None:
    view = sub.add_parser(
        "view", help="write a mission's page for the browser (mission.html)",
        description="Write one self-contained HTML page (plotly.js inlined: it opens offline in any"
                    " browser) of a folder of qnav fly: the blocks, the inflated shells (click"
                    " their legend entry), the tree, the path, the trajectory coloured by speed,"
                    " and the drone flying along its flown states, with a time slider, a play"
                    " button and hover labels with time and speed. Needs plotly (the 'view'"
                    " extra). Written into DIR as mission.html unless --out is given.",
    )
    view.add_argument("source", metavar="DIR", help="folder written by qnav fly")
    view.add_argument("--out", metavar="FILE", type=output_argument,
                      help="write the page here instead of DIR/mission.html")
    view.add_argument("--force", action="store_true", help="replace the page if it exists")
    view.set_defaults(run=cmd_view)


def _add_bench(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser(
        "bench", help="fly many maps and seeds in parallel; CSV rows and a summary",
        description="Fly every MAP with seeds 0..N-1 in parallel worker processes (or on a Dask"
                    " cluster with --scheduler), appending each"
                    " mission's CSV row as it ends. One failing mission never stops the others; a"
                    " worker that dies becomes a 'crashed' row. Ctrl-C keeps the finished rows"
                    " (exit code 130; 143 on SIGTERM) and --resume finishes the bench. Exit code 1"
                    " if any mission failed. With --team, each row is a team mission: its status,"
                    " drones, successes, closest pair, planning and total wall time, and each"
                    " drone's wall time.",
    )
    bench.add_argument("maps", nargs="*", metavar="MAP", help="map files (default: the default map)")
    bench.add_argument("--seeds", type=seed_count, default=3, metavar="N",
                       help=f"seeds per map, at most {MAX_SEEDS:,} (default 3)")
    bench.add_argument("--jobs", type=count, default=os.cpu_count() or 1, metavar="J",
                       help="worker processes (default: one per core; at most one per core"
                            " unless --oversubscribe)")
    bench.add_argument("--oversubscribe", action="store_true",
                       help="start all J workers even when J is more than the cores")
    bench.add_argument("--scheduler", metavar="ADDRESS",
                       help="run the missions on this Dask cluster instead of local processes"
                            f" (needs the 'cluster' extra): {SCHEDULER_HELP}")
    add_settings(bench, MissionOptions, only={"margin"})
    add_mission_arguments(bench)
    _add_team_arguments(bench, "every MAP and seed is this team's mission, a row each")
    bench.add_argument("--out", required=True, metavar="FILE", type=output_argument,
                       help="CSV file to append the rows to")
    existing = bench.add_mutually_exclusive_group()
    existing.add_argument("--force", action="store_true", help="replace FILE if it exists")
    existing.add_argument("--resume", action="store_true",
                          help="keep FILE's rows and run only the missions it lacks (or that crashed)")
    bench.set_defaults(run=cmd_bench)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; the one place where its errors and interrupts become a line and an
    exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser(_chosen_command(argv))  # its help reads the drones' file
    except QnavError as err:
        print(f"qnav: error: {err}", file=sys.stderr)
        return Status.INVALID_INPUT.exit_code
    args = parser.parse_args(argv)
    with sigterm_interrupts():
        try:
            return args.run(args)
        except QnavError as err:
            print(f"qnav {args.command}: error: {err}", file=sys.stderr)
            return Status.INVALID_INPUT.exit_code
        except KeyboardInterrupt as err:
            signum = interrupting_signal(err)
            what = "terminated (SIGTERM)" if signum == signal.SIGTERM else "interrupted"
            print(f"qnav {args.command}: {what}; unfinished outputs removed", file=sys.stderr)
            return signal_exit_code(signum)
        except BrokenPipeError:  # `qnav check ... | head`: the reader left; no traceback
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # Python's own flush at exit would fail too
            return 128 + getattr(signal, "SIGPIPE", 13)  # what a shell reports when its pipe ended
