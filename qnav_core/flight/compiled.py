"""A flight on the compiled kernel: its inputs packed into arrays, the kernel run in slices between
progress reports, its outputs unpacked. ``simulate`` chooses it; ``kernel.py`` computes.

The constants come from the very objects the plain twin flies (``Quadrotor``, ``CascadedPID``,
``Mixer``), so both read the same numbers. A trajectory with ``knots``, ``coeffs`` and a
``yaw_profile`` (``trajectory/polynomial.py``'s ``Trajectory``) is evaluated inside the kernel
(which spares sampling 0.3 s of numpy for the city); after the flight, what the kernel evaluated
is checked against the trajectory's own ``evaluate`` at every segment, and an object whose
``evaluate`` says otherwise is flown again on samples. Any other reference is sampled before the
flight, as the plain loop does.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Callable
from math import factorial
from types import ModuleType
from typing import NamedTuple

import numpy as np

from ..base.jit import cached
from ..vehicles import load_vehicle
from . import warm
from .control import CascadedPID
from .dynamics import Quadrotor, hover_state
from .jit import KernelUnavailable, load_kernel, one_line, plain_note
from .progress import flight_progress

STEPS_PER_CALL = 20_000
"""Steps of one kernel call (about 20 ms): progress is reported between calls."""

ORDERS = 4
"""Position and its first three derivatives: what the controller reads of a polynomial."""


class Course(NamedTuple):
    """What the drone is asked to fly, in what air, and when it is done: the kernel's arguments
    after the body and the law."""

    scalars: np.ndarray
    """``kernel.C_*``: step, steps, duration, hold, goal, wind."""
    poly: np.ndarray
    """(4, M, 3, 8) position, velocity, acceleration, jerk coefficients (unused: ``sampled``)."""
    knots: np.ndarray
    yaw_knots: np.ndarray
    yaw_values: np.ndarray
    sampled: np.ndarray
    """(n, 14) the reference at every step, where it is not a polynomial; else (0, 14)."""
    normals: np.ndarray
    """(n, 3) the gusts' standard normal draws, in the order ``Wind.series`` makes them."""


class Flown(NamedTuple):
    """A compiled flight, for ``simulate`` to make its ``FlightLog`` of."""

    states: np.ndarray
    desired: np.ndarray
    """(n, 14) the reference flown: position, velocity, acceleration, jerk, yaw, yaw rate."""
    wind: np.ndarray
    hold_start_s: float | None
    wall_time_s: float
    saturation: dict
    notes: tuple[str, ...]


def _floats(values) -> np.ndarray:
    """A writable C-contiguous float64 copy: one array type for numba, so one compiled kernel."""
    return np.array(values, dtype=np.float64, order="C")


def body_of(kernel: ModuleType, quad: Quadrotor) -> np.ndarray:
    """``Quadrotor``'s constants at the kernel's ``B_*`` offsets."""
    k, b = kernel, np.zeros(kernel.BODY_SIZE)
    b[k.B_MASS], b[k.B_KF], b[k.B_KM], b[k.B_TAU] = quad.m, quad.kf, quad.km, quad.tau
    b[k.B_INERTIA:k.B_INERTIA + 3] = quad.ixx, quad.iyy, quad.izz
    b[k.B_W_MIN], b[k.B_W_MAX] = quad.w_min, quad.w_max
    b[k.B_RX:k.B_RX + 4], b[k.B_RY:k.B_RY + 4] = quad.rx, quad.ry
    b[k.B_DIRS:k.B_DIRS + 4], b[k.B_DRAG:k.B_DRAG + 3] = quad.dirs, quad.drag
    b[k.B_HAS_DRAG] = 1.0 if quad.has_drag else 0.0
    return b


def law_of(kernel: ModuleType, controller: CascadedPID) -> np.ndarray:
    """``CascadedPID``'s and its ``Mixer``'s constants at the kernel's ``L_*`` offsets."""
    g, caps, mixer = controller.gains, controller.vehicle.limits, controller.mixer
    k, law = kernel, np.zeros(kernel.LAW_SIZE)
    law[k.L_POS_P:k.L_POS_P + 3] = g.pos_p_xy, g.pos_p_xy, g.pos_p_z
    law[k.L_VEL_P:k.L_VEL_P + 3] = g.vel_p_xy, g.vel_p_xy, g.vel_p_z
    law[k.L_RATE_P:k.L_RATE_P + 3] = g.rate_p_xy, g.rate_p_xy, g.rate_p_z
    law[k.L_POS_I], law[k.L_POS_I_LIMIT] = g.pos_i, g.pos_i_limit
    law[k.L_VEL_I], law[k.L_VEL_I_LIMIT], law[k.L_VEL_D] = g.vel_i, g.vel_i_limit, g.vel_d
    law[k.L_RATE_I], law[k.L_RATE_I_LIMIT], law[k.L_RATE_D] = g.rate_i, g.rate_i_limit, g.rate_d
    law[k.L_ATT_P_XY], law[k.L_YAW_WEIGHT] = g.att_p_xy, g.att_p_z / g.att_p_xy
    law[k.L_OUTER_EVERY] = controller.outer_every
    law[k.L_OUTER_DT], law[k.L_INNER_DT] = controller.outer_dt, controller.inner_dt
    law[k.L_VEL_ALPHA] = controller.vel_filters[0].alpha
    law[k.L_RATE_ALPHA] = controller.rate_filters[0].alpha
    law[k.L_MASS] = controller.vehicle.mass
    law[k.L_INERTIA:k.L_INERTIA + 3] = controller.ixx, controller.iyy, controller.izz
    law[k.L_TILT_TAN] = math.tan(math.radians(caps.command_tilt_max_deg))
    law[k.L_ACCEL_MAX], law[k.L_RATE_MAX] = caps.command_accel_max, caps.command_rate_max
    law[k.L_INVERSE:k.L_INVERSE + 16] = np.array(mixer.columns).T.ravel()  # row i: rotor i
    law[k.L_F_MIN], law[k.L_F_MAX], law[k.L_KF] = mixer.f_min, mixer.f_max, mixer.kf
    return law


def polynomial_form(trajectory) -> tuple[np.ndarray, ...] | None:
    """(4, M, 3, 8) derivative coefficients, knots, yaw knots and yaw values of a trajectory in
    ``trajectory/polynomial.py``'s layout, or None if it is not one."""
    try:
        coeffs = np.asarray(trajectory.coeffs, dtype=float)
        knots = _floats(trajectory.knots)
        yaw_knots = _floats(trajectory.yaw_profile.knots)
        yaw_values = _floats(trajectory.yaw_profile.values)
    except (AttributeError, TypeError, ValueError):
        return None
    m = len(knots) - 1
    if coeffs.shape != (m, 3, 8) or m < 1 or len(yaw_knots) < 2 or yaw_values.shape != yaw_knots.shape:
        return None
    poly = np.zeros((ORDERS, m, 3, 8))
    for order in range(ORDERS):  # polynomial.derivative_coeffs, the same products
        falling = np.array([factorial(i) // factorial(i - order) if i >= order else 0
                            for i in range(8)])
        poly[order, ..., : 8 - order] = (coeffs * falling)[..., order:]
    return poly, knots, yaw_knots, yaw_values


def _reference_rows(ref) -> np.ndarray:
    """(n, 14) rows of a sampled reference (``FlatOutputs``): the kernel's reference layout."""
    return _floats(np.column_stack([ref.pos, ref.vel, ref.acc, ref.jerk, ref.yaw, ref.yaw_rate]))


def _guarded(call: Callable, *args):
    """``call(*args)`` on the kernel; whatever stops numba (compiling, loading or saving its cache)
    becomes ``KernelUnavailable``."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return call(*args)
    except Exception as err:  # noqa: BLE001 - the plain twin flies instead, with one note
        raise KernelUnavailable(plain_note(f"the flight kernel did not compile ({one_line(err)})")) from err


def _scalars(kernel: ModuleType, n: int, dt: float, duration: float, hold, wind) -> np.ndarray:
    """The course's numbers at the kernel's ``C_*`` offsets (the goal set apart)."""
    k, c = kernel, np.zeros(kernel.COURSE_SIZE)
    c[k.C_DT], c[k.C_N_STEPS], c[k.C_DURATION] = dt, n, duration
    c[k.C_TOLERANCE], c[k.C_HOLD_S] = hold.tolerance, hold.seconds
    if wind is not None:
        c[k.C_WINDY], c[k.C_WIND_MEAN:k.C_WIND_MEAN + 3] = 1.0, wind.mean
        c[k.C_DECAY] = decay = math.exp(-dt / wind.gust_time_constant)  # as Wind.series has them
        c[k.C_KICK] = wind.gust_std * math.sqrt(1.0 - decay**2)
    return c


def course_of(kernel: ModuleType, trajectory, times: np.ndarray, dt: float, wind,
              duration: float, hold, check: Callable, *, polynomial: bool = True
              ) -> tuple[Course, np.ndarray, float]:
    """The course of a flight at ``times`` (steps of ``dt``, s), with the start position and yaw
    (those of the plain loop): a polynomial evaluated in the kernel where the trajectory is one
    (and ``polynomial``), else the reference sampled here (``check(ref, times)`` refuses it if
    it is not finite)."""
    n = len(times)
    scalars = _scalars(kernel, n, dt, duration, hold, wind)
    # One draw of (n, 3) gives the very numbers of Wind.series' n draws of 3.
    normals = (np.zeros((0, 3)) if wind is None
               else np.random.default_rng(wind.seed).normal(size=(n, 3)))
    form = polynomial_form(trajectory) if polynomial else None
    if form is not None:
        ends = trajectory.evaluate(times[[0, n - 1]])
        scalars[kernel.C_GOAL:kernel.C_GOAL + 3] = ends.pos[-1]
        return Course(scalars, *form, np.zeros((0, 14)), normals), ends.pos[0], float(ends.yaw[0])
    ref = trajectory.evaluate(times)
    check(ref, times)
    scalars[kernel.C_GOAL:kernel.C_GOAL + 3] = ref.pos[-1]
    scalars[kernel.C_SAMPLED] = 1.0
    course = Course(scalars, np.zeros((ORDERS, 1, 3, 8)), _floats([0.0, 1.0]),
                    _floats([0.0, 1.0]), np.zeros(2), _reference_rows(ref), normals)
    return course, ref.pos[0], float(ref.yaw[0])


def _agrees(course: Course, trajectory, times: np.ndarray, desired: np.ndarray) -> bool:
    """Whether the reference the kernel evaluated is the trajectory's own ``evaluate`` in the
    middle and at both ends of every segment flown, and at the last step."""
    knots, dt = course.knots, float(times[1] - times[0]) if len(times) > 1 else 1.0
    at = np.r_[0.5 * (knots[:-1] + knots[1:]), knots]
    rows = np.unique(np.r_[np.clip(np.round(at / dt), 0, len(desired) - 1), len(desired) - 1]
                     ).astype(np.int64)
    theirs = _reference_rows(trajectory.evaluate(times[rows]))
    return bool(np.allclose(desired[rows], theirs, rtol=1e-12, atol=1e-12))


def fly(kernel: ModuleType, trajectory, quad: Quadrotor, controller: CascadedPID, wind,
        times: np.ndarray, dt: float, duration: float, hold, progress: Callable | None,
        check: Callable, *, compile_here: bool = True) -> Flown | None:
    """The flight on the kernel, as ``simulate._fly`` flies it; None if the reference is not
    finite somewhere (``simulate`` then says where). KernelUnavailable where numba fails, or
    (unless ``compile_here``) where the kernel is not compiled yet: it then compiles in the
    background (``warm.py``) and this flight is the plain twin's."""
    course, position, yaw = course_of(kernel, trajectory, times, dt, wind, duration, hold, check)
    flown = _run(kernel, course, position, yaw, quad, controller, times, hold, progress,
                 compile_here)
    if flown is not None and not course.scalars[kernel.C_SAMPLED] \
            and not _agrees(course, trajectory, times, flown.desired):
        # An object with a polynomial's fields but its own evaluate: fly what it says.
        course, position, yaw = course_of(kernel, trajectory, times, dt, wind, duration, hold,
                                          check, polynomial=False)
        flown = _run(kernel, course, position, yaw, quad, controller, times, hold, progress,
                     compile_here)
    return flown


def _run(kernel: ModuleType, course: Course, position, yaw: float, quad: Quadrotor,
         controller: CascadedPID, times: np.ndarray, hold, progress: Callable | None,
         compile_here: bool) -> Flown | None:
    """One flight of ``course`` on the kernel, in slices between progress reports."""
    n, dt, duration = len(times), course.scalars[kernel.C_DT], course.scalars[kernel.C_DURATION]
    states, desired, wind_log = np.empty((n, 17)), np.zeros((n, 14)), np.zeros((n, 3))
    states[0] = hover_state(quad.vehicle, position, yaw)
    memory, counts = kernel.memory(float(controller.thrust)), np.zeros(8, dtype=np.int64)
    args = (body_of(kernel, quad), law_of(kernel, controller), *course, memory, counts, states,
            desired, wind_log)
    notes = _load(kernel, args, progress, compile_here)
    start = time.perf_counter()
    step, status = 0, kernel.RUNNING
    while status == kernel.RUNNING and step < n - 1:
        step, status = kernel.fly(*args, step, step + STEPS_PER_CALL)
        if progress is not None:  # after every slice: a flight of one slice reports too
            t = step * dt
            progress(*flight_progress(t, duration, hold.seconds))
    wall = time.perf_counter() - start
    if status == kernel.NOT_FINITE:
        return None
    rows = step + 1
    return Flown(states[:rows].copy(), desired[:rows].copy(), wind_log[:rows].copy(),
                 float(memory[kernel.M_HOLD_START]) if status == kernel.HELD else None, wall,
                 {name: int(c) for name, c in zip(kernel.SATURATIONS, counts)}, notes)


def _load(kernel: ModuleType, args: tuple, progress: Callable | None,
          compile_here: bool) -> tuple[str, ...]:
    """Make the kernel ready for ``args``, outside the flight's timing: in memory already, from
    numba's cache, or compiled here (the notes say so) or in the background (KernelUnavailable)."""
    here = warm.folder(kernel)
    if cached(kernel.fly, (*args, 0, 0)):
        warm.mark_ready(here)
        return ()
    if not compile_here:
        raise KernelUnavailable(*warm.compile_in_background(here))
    if progress is not None:
        progress(0.0, "compiling the flight kernel, once")
    started = time.perf_counter()
    _guarded(kernel.fly, *args, 0, 0)
    warm.mark_ready(here)
    return (f"compiled the flight kernel in {time.perf_counter() - started:.1f} s, once: later"
            " flights load it from numba's cache",)


def example_args(kernel: ModuleType) -> tuple:
    """Arguments of ``kernel.fly`` (but the steps) for a two-step hover: the types of every
    flight's, which are all numba compiles for."""
    vehicle = load_vehicle()
    controller = CascadedPID(vehicle)
    scalars = _scalars(kernel, 2, controller.inner_dt, 1.0, _Hold(1.0, 0.05), None)
    course = Course(scalars, np.zeros((ORDERS, 1, 3, 8)), _floats([0.0, 1.0]),
                    _floats([0.0, 1.0]), np.zeros(2), np.zeros((0, 14)), np.zeros((0, 3)))
    states = np.zeros((2, 17))
    states[0] = hover_state(vehicle, (0.0, 0.0, 0.0))
    return (body_of(kernel, Quadrotor(vehicle)), law_of(kernel, controller), *course,
            kernel.memory(float(controller.thrust)), np.zeros(8, dtype=np.int64), states,
            np.zeros((2, 14)), np.zeros((2, 3)))


def compile_kernel() -> None:
    """Compile the kernel into numba's cache: what ``warm.compile_in_background`` runs (in a
    process of its own, at the lowest priority: on a busy machine it yields to the flight that
    started it); whatever stops it is recorded beside the cache, never raised."""
    if hasattr(os, "nice"):
        os.nice(19)
    kernel, note = load_kernel()
    if kernel is None:
        warm.finish(warm.in_tree_folder(), note)
        return
    failure = None
    try:
        _guarded(kernel.fly, *example_args(kernel), 0, 0)
    except KernelUnavailable as err:
        failure = str(err)
    warm.finish(warm.folder(kernel), failure)


class _Hold(NamedTuple):
    seconds: float
    tolerance: float
