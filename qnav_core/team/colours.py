"""Each drone of a team in its own colour: one fixed palette, taken in the team file's order
(drone k has colour ``k % len(PALETTE)``), shared by everything that draws a team (the Blender
scene, its renders, the team's plots), so that a drone has the same colour in every picture.

The colours are matplotlib's ``tab10`` (Tableau 10) without its grey, which would vanish on the
maps' default grey blocks and the grey ground: nine hues that stay apart on white, on grey and
side by side. Past nine drones the colours repeat (the names tell them apart).

Colours are sRGB, 0-1 (what a plot or an image shows). Blender's materials take linear values
(its "Standard" view shows them as sRGB again): ``linear_rgba`` gives those, so that a drone's
material renders in the palette's own colour.
"""

from __future__ import annotations

PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#bcbd22", "#17becf")
"""Blue, orange, green, red, purple, brown, pink, olive, cyan (sRGB hex, matplotlib's tab10
order without its grey)."""


def drone_hex(k: int) -> str:
    """Drone ``k``'s colour (0-based, in the team file's order) as ``#rrggbb``."""
    return PALETTE[k % len(PALETTE)]


def drone_rgb(k: int) -> tuple[float, float, float]:
    """Drone ``k``'s colour as sRGB, 0-1 (matplotlib's form)."""
    code = drone_hex(k)
    return tuple(int(code[i:i + 2], 16) / 255.0 for i in (1, 3, 5))  # type: ignore[return-value]


def to_linear(value: float) -> float:
    """One sRGB channel (0-1) as linear light: the sRGB transfer function's inverse."""
    return value / 12.92 if value <= 0.04045 else ((value + 0.055) / 1.055) ** 2.4


def tint(rgb: tuple[float, float, float], towards_white: float) -> tuple[float, float, float]:
    """``rgb`` (sRGB) mixed with white by ``towards_white`` (0: itself, 1: white): a lighter
    shade of the same hue, for a drone's second curve (its trajectory beside its path)."""
    return tuple(c + (1.0 - c) * towards_white for c in rgb)  # type: ignore[return-value]


def linear_rgba(rgb: tuple[float, float, float],
                alpha: float = 1.0) -> tuple[float, float, float, float]:
    """An sRGB colour as a Blender material's linear RGBA."""
    return (*(to_linear(c) for c in rgb), alpha)  # type: ignore[return-value]
