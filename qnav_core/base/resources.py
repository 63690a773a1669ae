"""Where qnav's bundled files live (the maps shipped in the repository's ``maps/`` folder).

In a checkout and an editable install (``pip install -e .``) that is the root's ``maps/``, beside
the ``qnav_core`` package; an installed wheel carries the same files as the package data
``qnav_core/base/bundled_maps/`` (pyproject.toml maps the package ``qnav_core.base.bundled_maps`` to the
root's ``maps/`` folder), so ``qnav fly`` finds its default map outside the checkout too.
"""

from __future__ import annotations

from pathlib import Path

DEFAULT_MAP = "forest.txt"
"""The map that commands use when none is given: open enough to show every stage quickly."""

_PACKAGE = Path(__file__).resolve().parent
_CHECKOUT = _PACKAGE.parents[1]
"""The folder that holds ``qnav_core`` (a checkout's root, in a checkout or an editable install)."""


def maps_dir() -> Path:
    """The bundled maps folder: the wheel's package data, else the checkout's ``maps/``."""
    installed = _PACKAGE / "bundled_maps"
    if (installed / DEFAULT_MAP).is_file():
        return installed
    return _CHECKOUT / "maps"


def default_map_path() -> Path:
    return maps_dir() / DEFAULT_MAP


def bundled_maps() -> list[Path]:
    """Every bundled map, sorted by name."""
    return sorted(maps_dir().glob("*.txt"))


def render_script() -> Path:
    """``scripts/render_mission.py`` of the checkout this qnav runs from (a render worker needs
    a checkout or an editable install: the scripts and the add-on are not in the wheel)."""
    from .errors import QnavError

    script = _CHECKOUT / "scripts" / "render_mission.py"
    if not script.is_file():
        raise QnavError(f"{script} is missing: renders need qnav installed from a checkout"
                        " (pip install -e .), with its scripts/ and blender_addon/")
    return script
