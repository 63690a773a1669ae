"""How big and how bright the drawn mission is, so that it reads at a glance (issue 29 item 4,
issue 27 item 1): every size a fraction of the map's diagonal, so that it covers the same share
of a whole-map view of any map, and every colour saturated.

Where the fractions come from: the oblique and top cameras frame the map's boundary (grown by
``FRAMING_PAD``), so the map's horizontal diagonal spans about the picture's width. At 960 px
wide one pixel is then about 1/1000 of the diagonal (1/330 at 320 px): a tube of radius
``f`` x diagonal is about ``2000 f`` pixels thick at 960x540.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

PATH_RADIUS = 0.002
"""The planned path's tube radius over the map's diagonal: about 4 px thick at 960x540 (it was
1/1000, 2 px)."""
TRAJECTORY_RADIUS = 0.0025
"""The trajectory's: a little thicker than the path, which shows only where it cuts a corner
(about 5 px at 960x540)."""
TRAIL_RADIUS = 0.003
"""The flown trail's: thicker again, so that it covers the trajectory where the drone has been
(about 6 px at 960x540; it was a 1.7 px black line)."""
WAYPOINT_RADIUS = 0.005
"""The waypoint spheres' radius: 10 px across at 960x540, twice the path's thickness."""
TREE_RADIUS = 0.0003
"""The search tree's tubes: thinner than a pixel at 960x540, a haze behind the path, not a
net over it (it was 0.0004)."""
MARKER_RADIUS = 0.015
"""The drone's marker ring, radius over the map's diagonal: 30 px across at 960x540 and 10 px at
320x180 in the whole-map cameras, whatever the map's size."""
MARKER_TUBE = 0.3
"""The marker ring's tube radius over its own radius: a ring 3 px thick at 320x180."""
MARKER_CLEARS_DRONE = 0.8
"""The ring's radius is at least this many drone spans: the rotors' tips are 0.72 spans from
the centre (arms of half a span, rotors of 0.22), so the ring goes round the drone on small
maps too."""

FOLLOW_DRONE_PX = 36
"""The drone's span in the following camera's close view, px at 960x540: its arms and four
rotors read as a quadrotor (in a whole-map view it is drawn grown with the map instead)."""

PATH_RGBA = (1.0, 0.02, 0.02, 1.0)
WAYPOINT_RGBA = (0.05, 0.9, 0.05, 1.0)
"""The mission statement's colours, saturated: the path red, its waypoints green."""
TRAIL_RGBA = (0.0, 0.85, 1.0, 1.0)
"""Cyan: bright on the grey ground and blocks, and apart from the path's red and the
trajectory's blue-to-red speed colours (whose green channel stays at 0.2)."""
MARKER_RGBA = (1.0, 0.85, 0.0, 1.0)
"""A yellow ring: a colour no map, path or speed uses, drawn in front of everything."""
TREE_RGBA = (0.6, 0.65, 0.75, 1.0)
"""The tree dimmed to a pale blue-grey: context, not a subject (it was a saturated blue)."""


def diagonal(boundary: ArrayLike) -> float:
    """The map's diagonal (m): every drawn size is a fraction of it."""
    b = np.asarray(boundary, dtype=float)
    return float(np.linalg.norm(b[3:] - b[:3]))


def marker_radius(boundary: ArrayLike, drone_span: float) -> float:
    """The drone's marker ring's radius (m): ``MARKER_RADIUS`` of the diagonal, and never inside
    the drawn drone of span ``drone_span`` (m)."""
    return max(MARKER_RADIUS * diagonal(boundary), MARKER_CLEARS_DRONE * drone_span)


def marker_reach(boundary: ArrayLike, drone_span: float) -> float:
    """How far (m) from the drone's centre its marker ring is drawn: the ring's radius and its
    tube's (what a video rendered only where it changes must take in)."""
    return marker_radius(boundary, drone_span) * (1.0 + MARKER_TUBE)


def speed_rgba(k: int, bins: int = 8) -> tuple[float, float, float, float]:
    """Speed bin k's colour (linear, as a material): blue (0, slowest) to red (``bins - 1``,
    fastest), the green channel held at 0.2 so that no bin is confused with the trail's cyan or
    the waypoints' green; the video's legend shows the same colours."""
    f = k / max(bins - 1, 1)
    return (f, 0.2, 1.0 - f, 1.0)
