"""``qnav export``'s orchestration over the registered formats: their arguments, which were
asked for, and building every output before writing any (so one failing format leaves no file
of another behind)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..base.errors import QnavError
from ..base.outputs import OutputError
from .exporter import Export, Exporter, destination
from .mission_files import ExportError, MissionFiles
from .registry import EXPORTERS


def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    """Every format's output flag, then every format's own options (the help's order)."""
    for exporter in EXPORTERS.values():
        parser.add_argument(exporter.flag, metavar=exporter.metavar, help=exporter.help)
    for exporter in EXPORTERS.values():
        exporter.add_arguments(parser)


def requested(args: argparse.Namespace) -> list[Exporter]:
    """The formats whose flag was given, in the registry's order."""
    return [exporter for exporter in EXPORTERS.values() if destination(exporter, args) is not None]


def export_paths(args: argparse.Namespace) -> list[Path]:
    """The files to write (for the overwrite check before a map is flown); ExportError if none
    was asked for or one file was given to two formats."""
    wanted = requested(args)
    if not wanted:
        choices = " and/or ".join(f"{e.flag} {e.metavar}" for e in EXPORTERS.values())
        raise ExportError(f"nothing to export: give {choices}")
    owners: dict[Path, str] = {}
    for exporter in wanted:
        path = destination(exporter, args)
        key = path.resolve()
        if key in owners:
            raise ExportError(f"{path}: given to both {owners[key]} and {exporter.flag}")
        owners[key] = exporter.flag
    return [destination(exporter, args) for exporter in wanted]


def build_all(files: MissionFiles, args: argparse.Namespace) -> list[tuple[Exporter, Export]]:
    """Every requested output, built and checked; nothing written. Any qnav error becomes an
    ExportError (a re-fit's world or flight, for one)."""
    export_paths(args)
    built = []
    for exporter in requested(args):
        try:
            built.append((exporter, exporter.build(files, args)))
        except ExportError:
            raise
        except QnavError as err:
            raise ExportError(str(err)) from None
    return built


def export_all(files: MissionFiles, args: argparse.Namespace) -> list[str]:
    """Build every requested output, then write them; the lines to say, in order: the notes of
    every build, then each file's messages as it is written."""
    built = build_all(files, args)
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
