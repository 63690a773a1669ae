"""Every inflated world one mission uses, made once from the map's obstacles and its margins.

A mission plans, fits its trajectory, judges its flight and checks its end legs in four
different inflations of the same blocks (``margins.Margins`` says why each differs). They are
named here once, so that every stage (plan, trajectory, judge, export re-fit, the Tello's move
check, the add-on) receives the same ``FreeSpaces`` and takes the world it needs by name:

- ``planning``: the path is planned in it (the judged margin plus the tracking allowance);
- ``curve``: the trajectory's polynomials stay in it (halfway into the allowance);
- ``judged``: the verdict's (the margin the user asked for);
- ``legs``: the end legs' (take-off, landing, ways out of the margin): the drone's own size,
  without the blocks the drone rests on at either end, the boundary widened by its half-size;
- ``body``: the map grown by the drone's half-size only, boundary included (the Tello's
  take-off and landing moves, which leave and enter the floor's margin).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np

from .endpoints import Support, resting_blocks
from .maps import Map
from .margins import Margins
from .space import Obstacles, World


@dataclass(frozen=True, eq=False)
class FreeSpaces:
    """The worlds of one mission (see the module docstring). Each is built on first use and
    kept by ``obstacles``, so a FreeSpaces costs nothing until asked and never builds twice."""

    obstacles: Obstacles
    margins: Margins
    supports: tuple[Support | None, ...] = ()
    """What the start and goal rest on, once known (the legs' world leaves those blocks out)."""

    @property
    def map(self) -> Map:
        return self.obstacles.map

    @property
    def planning(self) -> World:
        return self.obstacles.free_space(self.margins.planning)

    @property
    def curve(self) -> World:
        return self.obstacles.free_space(self.margins.curve)

    @property
    def judged(self) -> World:
        return self.obstacles.free_space(self.margins.judged)

    @property
    def legs(self) -> World:
        return self.obstacles.legs(self.margins.body, resting_blocks(self.supports))

    @property
    def body(self) -> World:
        return self.obstacles.free_space(self.margins.body)

    def at(self, margin: float) -> World:
        """Any other margin's world of the same blocks (``--margin auto``'s probes, the end
        legs' deeper way out)."""
        return self.obstacles.free_space(margin)

    def with_margins(self, margins: Margins) -> FreeSpaces:
        return replace(self, margins=margins)

    def resting_on(self, supports: tuple[Support | None, ...]) -> FreeSpaces:
        return replace(self, supports=tuple(supports))


def free_spaces(map_: Map | Obstacles, margins: Margins) -> FreeSpaces:
    """The mission's worlds for ``margins`` on ``map_`` (its obstacles: ``obstacles_of``)."""
    obstacles = map_ if isinstance(map_, Obstacles) else obstacles_of(map_)
    return FreeSpaces(obstacles, margins)


KEPT_MAPS = 4
"""How many maps' obstacles a process keeps (``obstacles_of``): the last few it flew."""

_kept: OrderedDict[tuple, Obstacles] = OrderedDict()
_kept_lock = threading.Lock()  # the add-on flies in a worker thread


def obstacles_of(map_: Map) -> Obstacles:
    """The obstacles of ``map_``, shared by the missions of one process on the same map (the
    add-on's Plan & Fly after Plan & Fly, a bench worker's seeds), so that each inflated world
    is built once: the city's four took 0.12 s a mission. Keyed on everything the worlds and
    their messages read (not the reader's notes), so an edited map is a new one."""
    key = _content_key(map_)
    with _kept_lock:
        obstacles = _kept.get(key)
        if obstacles is None:
            obstacles = _kept[key] = Obstacles(map_)
            while len(_kept) > KEPT_MAPS:
                _kept.popitem(last=False)
        _kept.move_to_end(key)
        return obstacles


def _content_key(map_: Map) -> tuple:
    def raw(array: np.ndarray | None) -> bytes | None:
        return None if array is None else np.ascontiguousarray(array, dtype=float).tobytes()

    return (raw(map_.boundary), raw(map_.blocks), raw(map_.colors), raw(map_.start),
            raw(map_.goal), map_.margin, map_.source, tuple(map_.block_lines))
