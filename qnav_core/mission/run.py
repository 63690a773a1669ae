"""The whole mission: read the map, plan, smooth, fly, and judge. Plain data in, plain data out.

``run_mission`` is a short sequence of stages, each a function returning its typed result:
``read_mission_map`` -> ``resolve_margins`` -> ``free_spaces`` -> ``solve`` (a
``PlanningProblem``) -> ``fly_and_judge`` (``build_flight_trajectory``, ``simulate``, ``judge``);
every stage after the plan works in the plan's ``FreeSpaces``, and the report
(``results.MissionReport``) records each stage's figures.

The verdict is zero-tolerance: the flown path must stay in the open free space of the inflated
world (touching an inflated block is a collision), checked on every simulation step from the
moment the drone is at the start. Where the start or goal lies inside the margin (see the
planner's escape legs), the stretch before the drone first reaches free space and after it last
leaves it is checked against the raw obstacles grown by the drone's half-size instead.
``min_clearance_m`` is the distance from the flown positions to the raw obstacles and boundary,
minus the drone's half-size (negative: the body touched something).

Statuses, in the order they are decided: see ``results.Status``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .. import __version__
from ..base.errors import MapError, QnavError, TrajectoryError
from ..base.settings import parameters
from ..flight import jit
from ..flight.control.cascade import Gains
from ..flight.simulate import FlightLog, Wind, simulate
from ..planning import PlanningProblem, PlanResult, path_length, solve
from ..trajectory import Trajectory, TrajectoryOptions, YawProfile, build_trajectory, chain
from ..vehicles import Vehicle, load_vehicle
from ..world.free_spaces import FreeSpaces, free_spaces
from ..world.maps import Map, MapFile, read_map
from ..world.margins import Margins, resolve_margins
from .kernels import preload_kernels
from .options import MissionOptions
from .results import MissionReport, Status

HOVER_S = 1.0
"""How long a mission whose start is its goal holds there before the final hold is judged."""

MAX_FLIGHT_S = 3600.0
"""Longest flight simulated (an hour: far beyond any bundled map's few minutes)."""

Progress = Callable[[float, str], None]


@dataclass
class Mission:
    """What a mission produced: the report (the contract) and the pieces behind it."""

    report: MissionReport
    map: Map | None = None
    spaces: FreeSpaces | None = None
    """The free spaces the plan ended with (its margins, what its ends rest on)."""
    plan: PlanResult | None = None
    trajectory: Trajectory | None = None
    flight: FlightLog | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def margins(self) -> Margins | None:
        return self.spaces.margins if self.spaces is not None else None

    @property
    def status(self) -> Status:
        return self.report.status

    @property
    def exit_code(self) -> int:
        return self.report.exit_code

    def arrays(self) -> dict[str, np.ndarray]:
        """The ``mission.npz`` contents (``arrays.MissionArrays``, keys in the README)."""
        from .arrays import MissionArrays

        if self.map is None:
            return {}
        margin = self.report.margin_m if self.report.margin_m is not None else math.nan
        return MissionArrays.from_parts(self.map, margin, self.plan, self.trajectory,
                                        self.flight).to_dict()


@dataclass(frozen=True)
class Verdict:
    """The verdict's numbers from the flown states (see the module docstring)."""

    collision: bool
    min_clearance_m: float
    first_collision_s: float | None


def point_mass_time(length: float, v_max: float, a_max: float) -> float:
    """Fastest rest-to-rest time over ``length`` metres with |v| <= v_max, |a| <= a_max: the
    bound a flight is compared with (corners ignored, so it is a lower bound)."""
    if length <= v_max**2 / a_max:
        return 2.0 * math.sqrt(length / a_max)
    return length / v_max + v_max / a_max


def judge(spaces: FreeSpaces, flight: FlightLog) -> Verdict:
    """Zero-tolerance verdict of a flight: in the ``judged`` world from the first moment the
    drone is in the ``curve`` world's free space (where its trajectory was made to stay) to the
    last; the end legs before and after (take-off, landing, ways out of the margin) in ``legs``
    (the drone's own size, its resting surface allowed)."""
    judged, curve, legs = spaces.judged, spaces.curve, spaces.legs
    half_size = spaces.margins.body
    pos = flight.pos
    free = curve.points_free(pos)
    checked = np.zeros(len(pos), dtype=bool)
    if free.any():
        first, last = np.flatnonzero(free)[[0, -1]]
        checked[first : last + 1] = True
    segment_ok = np.ones(len(pos) - 1, dtype=bool)
    both = checked[:-1] & checked[1:]
    segment_ok[both] = judged.segments_free(pos[:-1][both], pos[1:][both])
    rest = ~both
    segment_ok[rest] = legs.segments_free(pos[:-1][rest], pos[1:][rest])
    clearance = min(judged.min_clearance(pos[checked], boundary=True),
                    legs.min_clearance(pos[~checked])) - half_size
    return Verdict(
        collision=bool(not segment_ok.all() or clearance < 0.0),
        min_clearance_m=float(clearance),
        first_collision_s=(float(flight.t[np.flatnonzero(~segment_ok)[0]])
                           if not segment_ok.all() else None),
    )


def read_mission_map(map_source: str | Map | MapFile, start=None, goal=None, *,
                     strict: bool = False) -> Map:
    """The map with the mission's start and goal (given ones replace the map's lines);
    ``strict``: see ``maps.read_map``."""
    if isinstance(map_source, Map):
        map_ = map_source
    elif isinstance(map_source, MapFile):
        map_ = map_source.parse(strict=strict)
    else:
        map_ = read_map(map_source, strict=strict)
    map_ = map_.with_mission(start=start, goal=goal)
    for name, point in (("start", map_.start), ("goal", map_.goal)):
        if point is None:
            raise MapError(map_.source, None, f"no {name}: give one or add a '{name}' line")
    return map_


def build_flight_trajectory(waypoints: np.ndarray, spaces: FreeSpaces,
                            options: TrajectoryOptions, stops: tuple[int, ...] = (),
                            warm_from: Trajectory | None = None) -> Trajectory:
    """The waypoints as a trajectory whose curve stays in ``spaces.curve``; the end legs (not
    free there) are checked against ``spaces.legs`` instead. The drone comes to rest at the
    waypoints ``stops`` (``PlanResult.rest_stops``: a take-off's top, a landing's): one
    trajectory per stretch between them, chained. A path of one point (start = goal) is a
    hover. TrajectoryError if none fits the limits, free space or the flight-time cap."""
    if len(waypoints) == 1:
        return hover(waypoints[0], HOVER_S)
    _refuse_overlong(waypoints, options.limits.v_max)
    world = spaces.curve
    relaxed = ~world.segments_free(waypoints[:-1], waypoints[1:])
    cuts = [0, *sorted(k for k in set(stops) if 0 < k < len(waypoints) - 1), len(waypoints) - 1]
    pieces = [build_trajectory(waypoints[a:b + 1], world, options, relaxed_legs=relaxed[a:b],
                               relaxed_world=spaces.legs, warm_from=warm_from)
              for a, b in zip(cuts[:-1], cuts[1:])]
    trajectory = chain(pieces)
    if len(pieces) > 1 and options.yaw == "follow":  # one heading rule along the whole path
        trajectory = replace(trajectory, yaw_profile=YawProfile.follow(trajectory.knots,
                                                                       trajectory.waypoints))
    if trajectory.duration > MAX_FLIGHT_S:
        raise TrajectoryError(f"the trajectory would take {trajectory.duration:.0f} s, over the"
                              f" {MAX_FLIGHT_S:.0f} s a flight may last")
    return trajectory


def _refuse_overlong(waypoints: np.ndarray, v_max: float) -> None:
    """TrajectoryError before any fitting when even v_max all the way cannot fly the path
    within ``MAX_FLIGHT_S``: this bounds a flight's path to 3600 s x 30 m/s = 108 km, and so
    the trajectory's segments (a 2,000 km leg would be 31,000 of them, minutes of fitting)."""
    length = float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())
    if length / v_max > MAX_FLIGHT_S:
        raise TrajectoryError(f"the path is {length / 1000:.4g} km long: at v_max {v_max:g} m/s"
                              f" it takes at least {length / v_max:.0f} s, over the"
                              f" {MAX_FLIGHT_S:.0f} s a flight may last")


def hover(point: np.ndarray, duration: float) -> Trajectory:
    """Holding still at ``point`` for ``duration`` seconds: one constant polynomial."""
    coeffs = np.zeros((1, 3, 8))
    coeffs[0, :, 0] = point
    knots = np.array([0.0, duration])
    return Trajectory(knots, coeffs, np.array([point, point]), YawProfile.constant(knots))


def flight_figures(flight: FlightLog, trajectory: Trajectory, goal: np.ndarray) -> dict:
    """The report's tracking figures of a flight."""
    error = flight.tracking_error[flight.t <= trajectory.duration]
    return dict(
        simulation_wall_time_s=flight.wall_time_s,
        flight_time_s=flight.hold_start_s,
        goal_error_m=float(np.linalg.norm(flight.pos[-1] - goal)),
        tracking_rms_m=float(np.sqrt(np.mean(error**2))),
        tracking_max_m=float(error.max()),
        max_speed_mps=float(np.linalg.norm(flight.vel, axis=1).max()),
        max_tilt_deg=float(flight.tilt_deg.max()),
    )


def load_kernels_for_a_long_flight(start: np.ndarray, goal: np.ndarray,
                                   options: MissionOptions) -> None:
    """Where the flight will surely load numba (even a straight flight at full speed would
    outlast its import on the plain loop: ``jit.pays``), load it before planning, and the
    compiled planners with it (``kernels.preload_kernels``): the search then runs compiled too,
    and its stop rules end it in a fraction of the time. Elsewhere nothing: importing numba
    for a short mission would cost more than it saves."""
    if jit.mode() != "auto" or "numba" in sys.modules:
        return
    limits = options.trajectory.limits
    seconds = point_mass_time(math.dist(start.tolist(), goal.tolist()), limits.v_max,
                              limits.a_max)
    if jit.pays(seconds * Gains().inner_rate_hz):
        preload_kernels()


def run_mission(
    map_source: str | Map | MapFile,
    options: MissionOptions | None = None,
    *,
    start=None,
    goal=None,
    progress: Progress | None = None,
    strict: bool = False,
    hint: np.ndarray | None = None,
) -> Mission:
    """Plan, smooth, fly and judge. ``map_source`` is a path or a ``Map``; never raises for bad
    input (the report says ``invalid_input`` and why): only qnav's own errors are caught.
    ``hint``: an earlier plan's waypoints for the planner to start from
    (``PlanningProblem.hint``)."""
    options = options or MissionOptions()
    report = MissionReport(qnav_version=__version__,
                           map=str(getattr(map_source, "source", map_source)),
                           seed=options.seed, parameters=parameters(options))
    mission = Mission(report)

    def stage(name: str) -> Progress:
        def report_progress(fraction: float, text: str) -> None:
            if progress is not None:
                progress(fraction, f"{name}: {text}")
        return report_progress

    try:
        mission.map = map_ = read_mission_map(map_source, start, goal, strict=strict)
        mission.notes.extend(map_.notes)
        report.update(start=map_.start.tolist(), goal=map_.goal.tolist())
        vehicle = load_vehicle(options.flight.drone)
        margins = resolve_margins(options.margin, map_, vehicle)
        if margins.note():
            mission.notes.append(margins.note())
        problem = PlanningProblem.of(free_spaces(map_, margins), map_.start, map_.goal, hint=hint)
        load_kernels_for_a_long_flight(map_.start, map_.goal, options)
        result = solve(problem, options.planner, stage("plan"))
    except QnavError as err:
        report.message = str(err)
        return mission
    mission.plan, mission.spaces = result, result.spaces
    margins = result.spaces.margins
    mission.notes.extend(result.notes)
    report.update(margin_m=margins.judged, planning_margin_m=margins.planning,
                  curve_margin_m=margins.curve,
                  planning_time_s=result.planning_time_s, plan_iterations=result.iterations,
                  plan_nodes=result.node_count, plan_stop=result.stop, notes=mission.notes)
    if not result.ok:
        report.update(status=Status.NO_PATH, message=result.message)
        return mission
    report.path_length_m = result.shortcut_cost_m
    if len(result.waypoints) == 1:
        mission.notes.append("start and goal are the same point: the drone hovers there")
    if not _fly(mission, result.waypoints, vehicle, options, stage("flight")):
        return mission
    conclude(mission)
    return mission


def vehicle_trajectory(waypoints: np.ndarray, spaces: FreeSpaces, options: MissionOptions,
                       vehicle: Vehicle, stops: tuple[int, ...] = (),
                       warm_from: Trajectory | None = None) -> Trajectory:
    """``build_flight_trajectory`` under the options' limits as ``vehicle`` can fly them: the
    mission's trajectory, and a preview's."""
    limits = options.trajectory.limits.for_vehicle(vehicle)
    return build_flight_trajectory(waypoints, spaces, replace(options.trajectory, limits=limits),
                                   stops, warm_from)


def _fly(mission: Mission, waypoints: np.ndarray, vehicle: Vehicle, options: MissionOptions,
         progress: Progress, warm_from: Trajectory | None = None) -> bool:
    """Trajectory, flight and verdict stages (``warm_from``: see ``build_flight_trajectory``);
    False (report filled in) when no trajectory is feasible."""
    report, spaces = mission.report, mission.spaces
    t0 = time.perf_counter()
    try:
        trajectory = vehicle_trajectory(waypoints, spaces, options, vehicle,
                                        mission.plan.rest_stops, warm_from)
    except QnavError as err:
        report.update(status=Status.INFEASIBLE, message=f"no feasible trajectory: {err}",
                      trajectory_time_s=time.perf_counter() - t0)
        return False
    mission.trajectory = trajectory
    limits = options.trajectory.limits
    report.update(trajectory_time_s=time.perf_counter() - t0,
                  trajectory_duration_s=trajectory.duration,
                  trajectory_waypoints=len(trajectory.waypoints),
                  point_mass_time_s=point_mass_time(path_length(waypoints), limits.v_max,
                                                    limits.a_max))
    mission.flight, verdict = fly_and_judge(trajectory, spaces, vehicle,
                                            options.flight.wind_model(options.seed), progress)
    mission.notes.extend(mission.flight.notes)  # how it was simulated (compiled, or why not)
    report.update(drone=vehicle.key, collision=verdict.collision,
                  min_clearance_m=verdict.min_clearance_m,
                  first_collision_s=verdict.first_collision_s,
                  **flight_figures(mission.flight, trajectory, mission.map.goal))
    return True


def fly_and_judge(trajectory: Trajectory, spaces: FreeSpaces, vehicle: Vehicle,
                  wind: Wind | None = None, progress: Progress | None = None
                  ) -> tuple[FlightLog, Verdict]:
    """Fly ``trajectory`` in the simulation and judge the flight in ``spaces``: the mission's
    last stage, and the export's check of its re-fit (a trajectory not flown is not exported)."""
    flight = simulate(trajectory, vehicle, wind=wind, progress=progress)
    return flight, judge(spaces, flight)


def conclude(mission: Mission) -> None:
    """The status of a flown mission (the team run gives each of its drones the same, with its
    start delay already taken out of ``flight_time_s``)."""
    report, flight = mission.report, mission.flight
    if report.flight_time_s is not None and report.point_mass_time_s:
        report.flight_vs_point_mass = report.flight_time_s / report.point_mass_time_s
    if report.collision:
        report.update(status=Status.COLLISION,
                      message=f"collision at t = {report.first_collision_s:.3f} s,"
                              f" min clearance {report.min_clearance_m:.3f} m")
    elif not flight.held:
        report.update(status=Status.TIMEOUT, message="the drone did not settle at the goal in time")
    else:
        report.update(status=Status.SUCCESS, message=f"reached the goal in {report.flight_time_s:.2f}"
                      f" s, tracking RMS {report.tracking_rms_m * 100:.1f} cm")
