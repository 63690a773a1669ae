"""The path as a DJI Tello SDK 2.0 command script: ``command``, ``takeoff``, straight
``go x y z speed`` moves, ``land``.

Frame: a ``go`` move is relative, in centimetres, in the drone's own frame at that moment (x
forward, y left, z up). The script never turns the drone, so when it starts on the floor below
qnav's start *facing +x*, its frame is qnav's world frame shifted to the take-off point.

Limits (Tello SDK 2.0 User Guide, ``go x y z speed``): each of x, y, z in -500..500, "x, y and z
cannot be set between -20 and 20 simultaneously", speed 10..100 cm/s. Long moves are split into
equal parts; a move under 20 cm on every axis is merged into its neighbour (its point skipped),
and the straight move that replaces two is checked for collisions again.

Take-off and landing, as the course does it: the Tello takes off from the surface below the start
(the floor, or a block's top: a storey's floor) to about ``takeoff_height`` above it, climbs or
descends to the start, flies the path and lands straight down from the goal onto the surface
below it. A mission that takes off from the floor or a block's top (see ``endpoints``) starts
with the SDK's ``takeoff`` instead of its vertical climb, and one that lands there ends with
``land`` from the top of its descent. With ``--cruise-height`` a ground start or goal is flown at
that height above the floor instead (``lift_ground_points``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..base.outputs import write_text_atomic
from ..base.settings import check_all, setting
from ..mission.run import MissionOptions
from ..world.endpoints import SURFACE_TOLERANCE_M, surface_below
from ..world.geometry import polyline_corners
from ..world.maps import Map
from ..world.space import World
from .exporter import Export
from .mission_files import ExportError, MissionFiles

TELLO_MAX_CM = 500
TELLO_MIN_CM = 20
TELLO_SPEED_CM_S = (10, 100)
TAKEOFF_HEIGHT_M = 0.8
"""Where ``takeoff`` leaves a Tello: about 0.8 m above the floor. The SDK guide does not say;
this is the commonly measured height (it varies with the floor's texture and light), so the
first move is planned from here and ``--takeoff-height`` changes it."""
GROUND_TOLERANCE_M = 1e-6


@dataclass(frozen=True)
class TelloOptions:
    """``qnav export --tello``'s options, each default stated once here."""

    takeoff_height: float = setting(
        TAKEOFF_HEIGHT_M, "--takeoff-height", "where Tello's takeoff leaves it", unit="m",
        minimum=0.0, exclusive_minimum=True, metavar="M")
    cruise_height: float | None = setting(
        None, "--cruise-height", "fly a ground start or goal at this height above the floor",
        unit="m", minimum=0.0, exclusive_minimum=True, metavar="M",
        default_text="as qnav fly, a vertical take-off and landing")
    """Height above the floor (m) at which a ground start or goal is planned; None: as qnav fly
    classifies it (a vertical take-off from the floor, a landing on it)."""
    max_speed_cm_s: int = setting(
        TELLO_SPEED_CM_S[1], "--tello-max-speed", "cap on Tello move speeds", unit="cm/s",
        integer=True, minimum=TELLO_SPEED_CM_S[0], maximum=TELLO_SPEED_CM_S[1], metavar="CM_S")
    """The SDK's range: a cap outside it is refused by the settings' check."""

    def __post_init__(self) -> None:
        check_all(self)


@dataclass(frozen=True)
class TelloMove:
    dx: int
    dy: int
    dz: int
    speed: int
    """cm/s"""

    def command(self) -> str:
        return f"go {self.dx} {self.dy} {self.dz} {self.speed}"


def _tiny(d: np.ndarray) -> bool:
    return bool(np.all(np.abs(d) <= TELLO_MIN_CM))


def tello_route(waypoints: np.ndarray, knots: np.ndarray, world: World,
                options: TelloOptions) -> tuple[np.ndarray, np.ndarray]:
    """The points the Tello flies to, in metres (world frame): the take-off point above the
    surface below the start (unless that is within a go's 20 cm of the start: then the start itself),
    then the path's corners; and the trajectory's time at each (NaN at take-off)."""
    corners = _without_surface_legs(waypoints, polyline_corners(waypoints), world.map)
    start = waypoints[0]
    zmin = surface_below(world.map, start)
    times = np.asarray(knots, dtype=float)[corners]
    if abs(start[2] - (zmin + options.takeoff_height)) * 100.0 <= TELLO_MIN_CM:
        return waypoints[corners], times  # take-off leaves it at the start, as near as a go can
    takeoff = np.array([start[0], start[1], zmin + options.takeoff_height])
    return np.vstack([takeoff, waypoints[corners]]), np.r_[np.nan, times]


def _without_surface_legs(waypoints: np.ndarray, corners: np.ndarray, map_) -> np.ndarray:
    """The corners the Tello flies to when the mission takes off from (lands on) the surface
    below its start (goal): ``takeoff`` replaces the vertical climb, and ``land`` the descent
    below the landing leg's top."""
    def vertical_run(ends: np.ndarray) -> int:
        """How many corners from the end of ``ends`` lie straight above its first point."""
        xy = waypoints[ends[0], :2]
        n = 1
        while n < len(ends) and np.allclose(waypoints[ends[n], :2], xy, atol=0.01):
            n += 1
        return n

    corners = np.asarray(corners)
    start, goal = waypoints[corners[0]], waypoints[corners[-1]]
    if len(corners) > 2 and start[2] - surface_below(map_, start) <= SURFACE_TOLERANCE_M:
        n = vertical_run(corners)
        if n < len(corners):
            corners = corners[n:]
    if len(corners) > 2 and goal[2] - surface_below(map_, goal) <= SURFACE_TOLERANCE_M:
        n = vertical_run(corners[::-1])
        if n < len(corners):
            corners = corners[: len(corners) - n + 1]
    return corners


def lift_ground_points(start, goal, boundary, options: TelloOptions) -> tuple:
    """A start or goal on the floor (z at the boundary's bottom) means take-off or landing
    there: the mission is planned at the cruise height above it instead."""
    if options.cruise_height is None:
        return start, goal
    zmin = float(boundary[2])
    cruise = options.cruise_height
    lifted = []
    for point in (start, goal):
        if point is not None and point[2] <= zmin + GROUND_TOLERANCE_M:
            point = np.array([point[0], point[1], zmin + cruise])
        lifted.append(point)
    return tuple(lifted)


def tello_moves(waypoints: np.ndarray, knots: np.ndarray, world: World, body: World,
                options: TelloOptions | None = None) -> tuple[list[TelloMove], np.ndarray]:
    """The ``go`` moves, and the points they reach (metres, world frame, after rounding).

    Every straight move is checked against ``world`` (the judged inflation), except a first move
    from a take-off point inside the margin and the descent to land, which pass through the
    floor's margin and are checked against ``body`` (the drone's own size)."""
    options = options or TelloOptions()
    route, times = tello_route(np.asarray(waypoints, float), knots, world, options)
    origin = route[0]
    cm = np.rint((route - origin) * 100.0).astype(int)
    # Merge moves under 20 cm on every axis: skip the point (the last one: skip the one before).
    kept = [0]
    for k in range(1, len(cm)):
        if _tiny(cm[k] - cm[kept[-1]]):
            if k < len(cm) - 1:
                continue
            while len(kept) > 1 and _tiny(cm[k] - cm[kept[-1]]):
                kept.pop()
            if _tiny(cm[k] - cm[kept[-1]]):
                raise ExportError("the whole flight moves under 20 cm on every axis: a Tello"
                                  " cannot fly it (the SDK refuses such a go)")
        kept.append(k)
    reached = origin + cm[kept] / 100.0
    lengths = np.linalg.norm(np.diff(route, axis=0), axis=1)
    duration = float(np.nanmax(times) - np.nanmin(times)) if np.isfinite(times).sum() >= 2 else 0.0
    mean_speed = float(lengths.sum()) / duration if duration > 0 else 0.5
    moves = []
    for leg, (a, b) in enumerate(zip(kept[:-1], kept[1:])):
        # The first move may start inside the floor's margin (a low take-off): then the drone's
        # own size is what must clear.
        start_free = bool(world.points_free(reached[leg : leg + 1])[0])
        check = world if leg > 0 or start_free else body
        if not check.segments_free(reached[leg : leg + 1], reached[leg + 1 : leg + 2])[0]:
            raise ExportError(f"the straight move from {_fmt(reached[leg])} to"
                              f" {_fmt(reached[leg + 1])} m would touch an obstacle's margin"
                              " (after merging a move under 20 cm): no safe Tello script")
        span = times[b] - times[a]
        speed = (np.linalg.norm(route[b] - route[a]) / span if np.isfinite(span) and span > 0
                 else mean_speed)
        speed_cm = int(np.clip(round(speed * 100.0), TELLO_SPEED_CM_S[0],
                               min(options.max_speed_cm_s, TELLO_SPEED_CM_S[1])))
        delta = cm[b] - cm[a]
        parts = max(1, math.ceil(np.abs(delta).max() / TELLO_MAX_CM))
        marks = np.rint(np.outer(np.arange(parts + 1), delta) / parts).astype(int)
        for d in np.diff(marks, axis=0):
            moves.append(TelloMove(int(d[0]), int(d[1]), int(d[2]), speed_cm))
    # Down to just above the surface below, as far as the body's own free space reaches.
    floor = surface_below(world.map, reached[-1]) + body.margin + 1e-3
    landing = np.array([reached[-1], [*reached[-1][:2], floor]])
    if not body.segments_free(landing[:1], landing[1:])[0]:
        raise ExportError(f"landing straight down from {_fmt(reached[-1])} m would touch an"
                          " obstacle")
    for move in moves:
        validate(move)
    return moves, reached


def validate(move: TelloMove) -> None:
    """Raise ExportError unless the SDK accepts the move."""
    d = (move.dx, move.dy, move.dz)
    if max(abs(v) for v in d) > TELLO_MAX_CM:
        raise ExportError(f"{move.command()}: x, y, z must be within -500..500 cm")
    if _tiny(np.array(d)):
        raise ExportError(f"{move.command()}: x, y, z must not all be within -20..20 cm")
    if not TELLO_SPEED_CM_S[0] <= move.speed <= TELLO_SPEED_CM_S[1]:
        raise ExportError(f"{move.command()}: speed must be within 10..100 cm/s")


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in p) + ")"


def tello_script(moves: list[TelloMove], reached: np.ndarray, source: str,
                 options: TelloOptions | None = None,
                 surfaces: tuple[float, float] = (0.0, 0.0), start_delay_s: float = 0.0) -> str:
    """The command script, with comments (lines starting with #) saying the frame and setup.
    ``surfaces``: heights of what the Tello stands on at take-off and lands on (m).
    ``start_delay_s``: a team's start delay, a ``delay S`` line after ``takeoff`` (the SDK has no
    wait: DJI's own sender, Tello-Python's ``tello_test.py``, sleeps on such a line)."""
    options = options or TelloOptions()
    takeoff = reached[0]
    length = sum(math.hypot(m.dx, m.dy, m.dz) for m in moves) / 100.0
    seconds = sum(math.hypot(m.dx, m.dy, m.dz) / m.speed for m in moves)
    lines = [
        f"# qnav: DJI Tello SDK 2.0 command script for {source}",
        "# Send each line that does not start with # to the Tello (UDP 192.168.10.1:8889), one at a",
        "# time, waiting for its 'ok'.",
        "# Setup: put the Tello below the start, at world (x, y, z) ="
        f" ({takeoff[0]:.2f}, {takeoff[1]:.2f}, {surfaces[0]:.2f}) m, FACING +x."
        " The script never turns it.",
        "# Frame: 'go x y z speed' moves are relative, in cm, in the drone's frame (x forward, y"
        " left, z up),",
        "# which is qnav's world frame (z up) shifted to the take-off point, while it faces +x.",
        f"# Take-off leaves it about {options.takeoff_height:.2f} m above that (the SDK does not fix"
        " the height); the moves are planned from world"
        f" ({takeoff[0]:.2f}, {takeoff[1]:.2f}, {takeoff[2]:.2f}) m.",
        f"# {len(moves)} moves, {length:.2f} m, about {seconds:.0f} s, then land straight down"
        f" onto z = {surfaces[1]:.2f} m.",
        *([f"# 'delay {start_delay_s:g}' is this drone's start delay in its team's plan: not a"
           " Tello command, the sender waits that long (as DJI's Tello-Python tello_test.py"
           " does)."] if start_delay_s > 0 else []),
        "command",
        "takeoff",
        *([f"delay {start_delay_s:g}"] if start_delay_s > 0 else []),
        *(m.command() for m in moves),
        "land",
    ]
    return "\n".join(lines) + "\n"


class TelloExporter:
    """``--tello FILE.txt``: the path's corners as SDK 2.0 ``go`` moves."""

    name = "tello"
    flag = "--tello"
    metavar = "FILE.txt"
    help = "write the Tello command script here"
    options = TelloOptions

    def prepare(self, map_: Map, mission: MissionOptions,
                options: TelloOptions) -> tuple[Map, MissionOptions]:
        """A map flown for export plans a ground start or goal at ``--cruise-height``."""
        start, goal = lift_ground_points(map_.start, map_.goal, map_.boundary, options)
        return map_.with_mission(start=start, goal=goal), mission

    def build(self, files: MissionFiles, path: Path, options: TelloOptions) -> Export:
        """The script of ``go`` moves, each checked against the mission's free space. A
        trajectory that holds still at its start first (a team's start delay) waits that long
        after take-off (``delay``), and its moves are timed from the end of the hold."""
        trajectory = files.trajectory
        held, delay = trajectory.leading_hold()
        if held == trajectory.n_segments:  # nothing but holding: no move to time from its end
            held, delay = 0, 0.0
        moves, reached = tello_moves(trajectory.waypoints[held:], trajectory.knots[held:],
                                     files.spaces.judged, files.spaces.body, options)
        surfaces = (surface_below(files.map, reached[0]), surface_below(files.map, reached[-1]))
        script = tello_script(moves, reached, files.source, options, surfaces, delay)
        return Export(path, script, (), (f"qnav export: {path}: Tello script, {len(moves)} moves",))

    def write(self, path: Path, content: object) -> None:
        """The script's text, atomically."""
        write_text_atomic(path, content)
