"""How a team's drone is drawn: its name, its colour from the team's palette
(``qnav_core.team.colours``: drone k of the team file in colour k, as in every team picture) and
the collections its parts go into (``qnav team NAME PART``)."""

from __future__ import annotations

from dataclasses import dataclass

import bpy

from qnav_core.team.colours import drone_rgb, linear_rgba, tint

from .bpyutil import team_part

LIGHT = 0.45
"""How far a drone's trajectory is mixed with white: a lighter twin of its path's colour, so
that the trajectory reads apart from the path where it cuts a corner."""
PALE = 0.7
"""How far a drone's search tree is mixed with white: context, as the single mission's."""


@dataclass(frozen=True)
class DroneLook:
    """Drone ``name``, ``index`` in its team file's order, drawn into ``scene``."""

    scene: bpy.types.Scene
    name: str
    index: int

    @property
    def rgb(self) -> tuple[float, float, float]:
        """Its palette colour (sRGB, 0-1)."""
        return drone_rgb(self.index)

    @property
    def rgba(self) -> tuple[float, float, float, float]:
        """Its colour as a material's (linear): the path, waypoints, trail, body and markers."""
        return linear_rgba(self.rgb)

    @property
    def light(self) -> tuple[float, float, float, float]:
        """A lighter shade of it: the trajectory."""
        return linear_rgba(tint(self.rgb, LIGHT))

    @property
    def pale(self) -> tuple[float, float, float, float]:
        """A pale shade of it: the search tree."""
        return linear_rgba(tint(self.rgb, PALE))

    def part(self, part: str) -> bpy.types.Collection:
        """The drone's own collection of ``part``."""
        return team_part(self.scene, self.name, part)
