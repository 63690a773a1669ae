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

from dataclasses import dataclass, replace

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
    """The mission's worlds for ``margins`` on ``map_`` (its obstacles built once, here)."""
    obstacles = map_ if isinstance(map_, Obstacles) else Obstacles(map_)
    return FreeSpaces(obstacles, margins)
