"""The planners on their compiled kernel (``kernel.py``), where it can run and pays: RRT-Connect
(``search_compiled``) and informed RRT*'s refinement (``refine_compiled``).

``QNAV_JIT`` chooses, as for the flight (``base/jit.py``): ``0`` the plain twin always; ``1``
the kernel, compiled in this process if numba's cache does not hold it; unset (``auto``), the
kernel where numba is imported already (the add-on after its preload, ``qnav bench``'s workers,
a process that flew a long flight) and numba's cache holds it: importing numba only for a search
would cost 0.5-1.5 s, longer than most first solutions take on the twin. The flight's background
compiler (``flight/warm.py``'s) compiles this kernel too (``warm_up``), and its ready marker
covers both kernels' sources; ``mission/kernels.py`` loads both. Anything that keeps the kernel
from running here means the twin searches, never an error.
"""

from __future__ import annotations

import functools
import sys
import warnings
import weakref
from types import ModuleType, SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np

from ..base.jit import cached, mode
from ..world.space import World
from .common import MAX_CONNECT_POINTS, Budget, SearchRecord, Stop, path_length
from .sampling import (
    PASSAGE_REACH,
    bridge_boxes,
    bridge_fraction_in,
    default_bridge_sigma,
    passage_step,
)

if TYPE_CHECKING:
    from .options import PlannerOptions

MAX_KERNEL_BLOCKS = 20_000
"""Most blocks the kernel searches among: a segment across more than 64 grid cells screens
every block by its box (as ``World._long_segment_free`` does with numpy), which on larger maps
would cost more than the twin's vectorised screen."""

CAPACITY = 1024
"""Nodes per tree the kernel allocates at first (it doubles them as needed)."""

NO_ITERATION_BUDGET = 2**62
"""The kernel's iteration cap where the options give none (its loop ends by the clock)."""

@functools.cache
def _import_kernel() -> ModuleType | None:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from . import kernel as module
    except Exception:  # noqa: BLE001 - whatever stops numba here, the twin searches
        return None
    return module


def kernel(chosen: str | None = None) -> ModuleType | None:
    """The kernel module where ``QNAV_JIT`` (or ``chosen``: ``jit.mode()``'s answer) allows it
    and numba loads (``auto``: only where numba is imported already), else None."""
    chosen = chosen or mode()
    if chosen == "off" or (chosen == "auto" and "numba" not in sys.modules):
        return None
    return _import_kernel()


def prepare() -> None:
    """Where ``QNAV_JIT=1`` asks for the compiled planners, import numba and make them ready
    (compiling them once if numba's cache lacks them) before a search's clock starts: an import
    is no part of a search's budget (as ``neighbors.kdtree_class``). Nothing otherwise: ``auto``
    uses them only where numba is loaded already."""
    if mode() == "on":
        warm_up(compile_here=True)


def search_compiled(world: World, start, goal, options: PlannerOptions, rng: np.random.Generator,
                    budget: Budget, restart_after: int, max_passages: int) -> SearchRecord | None:
    """``rrt_connect``'s search on the kernel (the same trees as the twin for the same
    generator state), or None where the twin must search (nothing drawn then)."""
    chosen, module = _runnable(world, rng)
    if module is None or world.segment_free(start, goal):
        return None  # the twin's answer costs less than the kernel's call: no draw, no tree
    args = _arguments(world, start, goal, options, rng, restart_after, max_passages)
    if chosen == "auto" and not _ready(module.rrt_connect, args):
        return None
    done = _call(module, module.rrt_connect, args, budget, "rrtconnect", chosen)
    if done is None:
        return None
    ended, iterations, path, pos, parent, n = done
    elapsed = budget.elapsed()
    n0, n1 = int(n[0]), int(n[1])
    second = parent[1, :n1]
    found = path if ended == module.SOLVED else None
    return SearchRecord(
        path=found,
        tree_nodes=np.vstack([pos[0, :n0], pos[1, :n1]]),
        tree_parents=np.concatenate([parent[0, :n0], np.where(second >= 0, second + n0, -1)]),
        iterations=int(iterations),
        time_s=elapsed,
        time_to_first_s=elapsed if found is not None else None,
        cost_history=[(elapsed, int(iterations), path_length(found))] if found is not None else [],
        stop=Stop.SOLVED if found is not None else budget.stop(int(iterations)),
    )


def _runnable(world: World, rng) -> tuple[str, ModuleType | None]:
    """``QNAV_JIT``'s mode and the kernel module, where it may search ``world`` with ``rng``
    (a numpy ``Generator``: numba draws from its bit generator), else None."""
    chosen = mode()
    module = kernel(chosen)
    if world.n_blocks > MAX_KERNEL_BLOCKS or not isinstance(rng, np.random.Generator):
        module = None
    return chosen, module


def _call(module: ModuleType, entry, args: tuple, budget: Budget, label: str,
          chosen: str) -> tuple | None:
    """``entry(*args)`` with ``budget`` as the search under way (its clock and progress, for the
    kernel's callbacks), or None where it cannot run (then nothing was drawn: a typing or
    loading failure comes before the kernel's first line; ``QNAV_JIT=1`` raises it)."""
    module.SEARCH.budget, module.SEARCH.label = budget, label
    try:
        return entry(*args)
    except Exception:  # noqa: BLE001 - the twin searches instead
        if chosen == "on":
            raise
        return None
    finally:
        module.SEARCH.budget = None


_READY: set = set()
"""The entry points found in numba's cache (or memory) in this process: every call passes the
same argument types, so the answer holds, and asking numba again costs 0.1 ms a search."""


def _ready(entry, args: tuple) -> bool:
    """Whether ``entry`` has machine code for ``args``'s types without compiling (once asked,
    remembered)."""
    if entry in _READY:
        return True
    if cached(entry, args):
        _READY.add(entry)
        return True
    return False


def _arguments(world: World, start, goal, options: PlannerOptions, rng: np.random.Generator,
               restart_after: int, max_passages: int) -> tuple:
    """``kernel.rrt_connect``'s arguments: the twin's numbers in the kernel's arrays."""
    bounds, lo, hi, index, clo, chi, cdf = _world_arrays(world)
    step = passage_step(world)
    max_iterations = options.max_iterations or NO_ITERATION_BUDGET
    return (_floats(start), _floats(goal), bounds, lo, hi, index, rng,
            float(options.connect_reach(world)),
            float(bridge_fraction_in(world, options.bridge_fraction)),
            float(default_bridge_sigma(world)), clo, chi, cdf, float(step),
            int(PASSAGE_REACH / step), int(max_passages), int(restart_after),
            int(MAX_CONNECT_POINTS), int(max_iterations), CAPACITY)


_WORLD_ARRAYS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _world_arrays(world: World) -> tuple:
    """A world's free space in the kernel's arrays, made once per world (a search of the
    single-cube map costs less than making them: 80 us)."""
    arrays = _WORLD_ARRAYS.get(world)
    if arrays is None:
        grid = world.grid
        if grid is None:  # every block on every query, none screened out (kernel.ORIGIN)
            where, index = np.array([0.0, 0, 0, 1, np.inf]), np.zeros(5, dtype=np.int64)
        else:
            where = np.r_[grid.origin, grid.cell_size, grid.pad]
            index = np.concatenate([grid.shape, [len(grid.everywhere), len(grid.cell_boxes)],
                                    grid.cell_start, grid.cell_boxes, grid.everywhere])
        bounds = _floats(np.concatenate([world.bound_lo, world.bound_hi, where]))
        arrays = (bounds, _floats(world.lo).reshape(-1, 3), _floats(world.hi).reshape(-1, 3),
                  np.ascontiguousarray(index, dtype=np.int64), *_bridge_boxes(world))
        _WORLD_ARRAYS[world] = arrays
    return arrays


def _bridge_boxes(world: World) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``sampling.bridge_boxes`` in the kernel's arrays (empty ones: no volume)."""
    boxes = bridge_boxes(world)
    if boxes is None:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    return tuple(_floats(a) for a in boxes)


def _floats(values) -> np.ndarray:
    """A C-contiguous float64 copy: one array type for numba, so one compiled kernel."""
    return np.array(values, dtype=np.float64, order="C")


def _refine_arguments(world: World, root, goal, options: PlannerOptions, rng, gamma: float,
                      spheroid, done, rules: tuple, chain: np.ndarray | None,
                      iteration: int, chain_seconds: float) -> tuple:
    """``kernel.rrt_star_refine``'s arguments: the twin's numbers in the kernel's arrays."""
    bounds, lo, hi, index, clo, chi, cdf = _world_arrays(world)
    informed = spheroid is not None
    ellipse = np.r_[spheroid.center, spheroid.c_min, 1.0] if informed else np.zeros(5)
    rotation = _floats(spheroid.rotation) if informed else np.eye(3)
    stop = (np.array([done.c_min, done.anchor_cost, done.anchor_iteration, *rules], dtype=np.float64)
            if done is not None else np.zeros(6))
    return (_floats(root), _floats(goal), _floats(chain if chain is not None else np.zeros((0, 3))),
            bounds, lo, hi, index, rng, float(options.step), float(options.eta(world)), float(gamma),
            float(options.goal_bias), float(bridge_fraction_in(world, options.bridge_fraction)),
            float(default_bridge_sigma(world)), clo, chi, cdf, _floats(ellipse), rotation,
            stop, int(iteration), int(options.max_iterations or NO_ITERATION_BUDGET),
            int(MAX_CONNECT_POINTS), CAPACITY, float(chain_seconds))


def warm_up(compile_here: bool) -> bool:
    """Run both kernels once on a small example (a one-block room), so that a process's first
    search pays neither numba's cache lookup nor a first call's set-up (about 55 ms); compile
    them first where ``compile_here`` (the background compiler), else only where numba's cache
    holds them. True when both are ready in this process."""
    module = kernel("on")
    if module is None:
        return False
    from ..world.maps import Map

    room = Map(boundary=np.array([0.0, 0, 0, 4, 4, 4]), blocks=np.array([[1.5, 1.5, 0, 2.5, 2.5, 4]]),
               colors=np.zeros((1, 3)), source="example", block_lines=(1,))
    world, a, b = World(room, 0.1), np.array([0.5, 0.5, 2.0]), np.array([3.5, 3.5, 2.0])
    # The options a search reads, without the options module (which imports the searches).
    options = SimpleNamespace(step=0.6, goal_bias=0.05, bridge_fraction=0.1, max_iterations=10,
                              connect_reach=lambda _: 1.0, eta=lambda _: 1.5)
    spheroid = SimpleNamespace(center=0.5 * (a + b), c_min=float(np.linalg.norm(b - a)),
                               rotation=np.eye(3))
    rng = np.random.default_rng(0)
    calls = ((module.rrt_connect, _arguments(world, a, b, options, rng, 2000, 64)),
             (module.rrt_star_refine, _refine_arguments(
                 world, a, b, options, rng, 2.0, spheroid, None, (0.01, 2000, 6000),
                 np.array([[2.0, 0.5, 2.0], [3.5, 0.5, 2.0], b]), 0, 0.0)))
    ready = True
    for entry, args in calls:
        if not compile_here and not _ready(entry, args):
            ready = False
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                entry(*args)
        except Exception:  # noqa: BLE001 - the twins search instead
            ready = False
    return ready


def refine_compiled(world: World, root, goal, options: PlannerOptions, rng: np.random.Generator,
                    gamma: float, spheroid, done, rules: tuple, chain: np.ndarray | None,
                    budget: Budget, iteration: int, label: str) -> tuple | None:
    """``rrt_star``'s refinement on the kernel (the same tree as the twin's for the same
    generator state): (stop, iterations, nodes, parents, goal's node or None, cost history),
    or None where the twin must refine (nothing drawn then). ``spheroid``: the
    informed sampler (None: plain RRT*); ``done``: the informed stop rules (``rrt_star.Done``)
    with ``rules`` (its converged fraction, stall iterations and stall cap)."""
    chosen, module = _runnable(world, rng)
    if module is None:
        return None
    args = _refine_arguments(world, root, goal, options, rng, gamma, spheroid, done, rules, chain,
                             iteration, budget.elapsed())
    if chosen == "auto" and not _ready(module.rrt_star_refine, args):
        return None
    refined = _call(module, module.rrt_star_refine, args, budget, label, chosen)
    if refined is None:
        return None
    ended, iterations, nodes, parents, goal_node, history = refined
    stop = {module.CONVERGED: Stop.CONVERGED, module.STALLED: Stop.STALLED,
            module.ITERATIONS_STOP: Stop.ITERATIONS, module.BUDGET_STOP: Stop.BUDGET}[int(ended)]
    return (stop, int(iterations), nodes[:, :3].copy(), parents,
            int(goal_node) if goal_node >= 0 else None,
            [(float(t), int(i), float(c)) for t, i, c in history])
