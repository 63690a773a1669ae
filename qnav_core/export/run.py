"""``qnav export``'s orchestration over typed requests (``ExportRequest``: a format, its file,
its options): which files will be written, how a map is flown for export, and building every
output before writing any (so one failing format leaves no file of another behind). The
command line's side (flags to requests) is ``cli/export.py``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..base.errors import QnavError
from ..base.outputs import OutputError
from ..mission.run import MissionOptions
from ..world.maps import Map
from .exporter import Export, Exporter, ExportRequest, Preparing
from .mission_files import ExportError, MissionFiles
from .registry import EXPORTERS


def export_paths(requests: Sequence[ExportRequest]) -> list[Path]:
    """The files to write (for the overwrite check before a map is flown); ExportError if none
    was asked for or one file was given to two formats."""
    if not requests:
        choices = " and/or ".join(f"{e.flag} {e.metavar}" for e in EXPORTERS.values())
        raise ExportError(f"nothing to export: give {choices}")
    owners: dict[Path, str] = {}
    for request in requests:
        key = request.path.resolve()
        if key in owners:
            raise ExportError(f"{request.path}: given to both {owners[key]} and"
                              f" {request.exporter.flag}")
        owners[key] = request.exporter.flag
    return [request.path for request in requests]


def prepare_mission(map_: Map, mission: MissionOptions,
                    options: Mapping[str, Any]) -> tuple[Map, MissionOptions]:
    """The map and mission options a map is flown with for export: every registered format's
    ``prepare`` hook in turn, with its options from ``options`` (by name; its defaults where
    none are given), since one flight serves every format."""
    for name, exporter in EXPORTERS.items():
        if isinstance(exporter, Preparing):
            given = options.get(name)
            map_, mission = exporter.prepare(map_, mission,
                                             exporter.options() if given is None else given)
    return map_, mission


def build_all(files: MissionFiles,
              requests: Sequence[ExportRequest]) -> list[tuple[Exporter, Export]]:
    """Every requested output, built and checked; nothing written. Any qnav error becomes an
    ExportError (a re-fit's world or flight, for one)."""
    export_paths(requests)
    built = []
    for request in requests:
        try:
            built.append((request.exporter,
                          request.exporter.build(files, request.path, request.options)))
        except ExportError:
            raise
        except QnavError as err:
            raise ExportError(str(err)) from None
    return built


def export_all(files: MissionFiles, requests: Sequence[ExportRequest]) -> list[str]:
    """Build every requested output, then write them; the lines to say, in order: the notes of
    every build, then each file's messages as it is written."""
    built = build_all(files, requests)
    lines = [note for _, export in built for note in export.notes]
    for exporter, export in built:
        try:
            exporter.write(export.path, export.content)
        except OSError as err:
            raise ExportError(f"{export.path}: cannot write ({err.strerror or err})") from None
        except OutputError as err:  # the atomic writer's own one line
            raise ExportError(str(err)) from None
        lines.extend(export.messages)
    return lines
