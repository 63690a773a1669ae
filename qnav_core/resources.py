"""Where qnav's bundled files live (the maps shipped in the repository's ``maps/`` folder)."""

from __future__ import annotations

from pathlib import Path

DEFAULT_MAP = "forest.txt"
"""The map that commands use when none is given: open enough to show every stage quickly."""


def maps_dir() -> Path:
    """The bundled maps folder, beside the ``qnav_core`` package in a checkout."""
    return Path(__file__).resolve().parent.parent / "maps"


def default_map_path() -> Path:
    return maps_dir() / DEFAULT_MAP


def bundled_maps() -> list[Path]:
    """Every bundled map, sorted by name."""
    return sorted(maps_dir().glob("*.txt"))
