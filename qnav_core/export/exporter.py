"""What one export format is to ``qnav export``: a flag naming its output file, its options (a
settings dataclass, so that its flags, help and range checks are derived as the mission's are),
a ``build`` that checks everything and returns what to write, an atomic ``write``, and, if the
format needs one, a ``prepare`` hook that adjusts a mission before it is flown for export.

``build`` never writes, so that ``export_all`` (``run.py``) can check every requested format
before it writes any. A new format is one module with an ``Exporter`` and one line in
``registry.py``; no argparse here: the command line (``cli/export.py``) turns its flags into
``ExportRequest``s.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from .mission_files import MissionFiles

if TYPE_CHECKING:
    from ..mission.run import MissionOptions
    from ..world.maps import Map


@dataclass(frozen=True)
class Export:
    """One built output, not yet written."""

    path: Path
    content: object
    """What ``Exporter.write`` takes (the CSV rows, the script's text, ...)."""
    notes: tuple[str, ...] = ()
    """Lines said before any file is written (what was done on the user's behalf)."""
    messages: tuple[str, ...] = ()
    """Lines said once this file is written (what it holds, warnings about it)."""


@runtime_checkable
class Exporter(Protocol):
    """An export format. ``flag`` (e.g. ``--crazyflie``) takes the output path; ``options`` is
    its settings dataclass (``base.settings.setting`` fields, checked in ``__post_init__``)."""

    name: str
    flag: str
    metavar: str
    help: str
    options: type

    def build(self, files: MissionFiles, path: Path, options: Any) -> Export:
        """Check everything and make the content for ``path``; ExportError (one line) if it
        cannot be. ``options`` is an instance of ``self.options``."""
        ...

    def write(self, path: Path, content: object) -> None:
        """Write ``content`` to ``path`` atomically (``outputs.write_atomic``)."""
        ...


@runtime_checkable
class Preparing(Protocol):
    """An exporter with the optional hook: how a map flown for export must be flown for this
    format (Tello: a ground start lifted to the cruise height). Every registered format's hook
    runs, requested or not (a map is flown once for all), so at its defaults a hook changes
    nothing."""

    def prepare(self, map_: Map, mission: MissionOptions,
                options: Any) -> tuple[Map, MissionOptions]:
        """The map and mission options to fly, given this format's ``options``."""
        ...


@dataclass(frozen=True)
class ExportRequest:
    """One output asked for: the format, the file, and the format's options."""

    exporter: Exporter
    path: Path
    options: Any
