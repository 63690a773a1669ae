"""What one export format is to ``qnav export``: a flag naming its output file, its own options,
a ``build`` that checks everything and returns what to write, and an atomic ``write``.

``build`` never writes, so that ``export_all`` (``run.py``) can check every requested format
before it writes any. A new format is one module with an ``Exporter`` and one line in
``registry.py``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

from ..world.number_types import number
from .mission_files import MissionFiles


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
    """An export format. ``flag`` (e.g. ``--crazyflie``) takes the output path; its argparse
    destination is the flag without dashes (``args.crazyflie``)."""

    name: str
    flag: str
    metavar: str
    help: str

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Add this format's own options (not its flag)."""
        ...

    def build(self, files: MissionFiles, args: argparse.Namespace) -> Export:
        """Check everything and make the content; ExportError (one line) if it cannot be."""
        ...

    def write(self, path: Path, content: object) -> None:
        """Write ``content`` to ``path`` atomically (``outputs.write_atomic``)."""
        ...


def destination(exporter: Exporter, args: argparse.Namespace) -> Path | None:
    """The output path the user gave for ``exporter``, or None if it was not requested."""
    value = getattr(args, exporter.flag.lstrip("-").replace("-", "_"), None)
    return Path(value) if value else None


def yaw_choice(text: str) -> str:
    """``--yaw``: ``mission``, ``follow`` or an angle in degrees (kept as given)."""
    if text in ("mission", "follow"):
        return text
    number(text)
    return text
