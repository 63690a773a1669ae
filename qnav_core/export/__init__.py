"""Exports to real drones: a Crazyflie (Crazyswarm's ``uav_trajectory`` CSV of polynomial
pieces) and a DJI Tello (an SDK 2.0 command script of straight moves), each an ``Exporter`` in
``EXPORTERS``; ``export_all`` builds every requested one, then writes them."""

from .crazyflie import FIRMWARE_MAX_PIECES, CrazyflieExporter, crazyflie_rows, write_crazyflie_csv
from .exporter import Export, Exporter
from .mission_files import ExportError, MissionFiles, load_mission_files
from .registry import EXPORTERS
from .run import add_export_arguments, export_all, export_paths, requested
from .tello import TelloExporter, TelloMove, TelloOptions, tello_moves, tello_options_from_args, tello_script

__all__ = ["EXPORTERS", "FIRMWARE_MAX_PIECES", "CrazyflieExporter", "Export", "ExportError",
           "Exporter", "MissionFiles", "TelloExporter", "TelloMove", "TelloOptions",
           "add_export_arguments", "crazyflie_rows", "export_all", "export_paths",
           "load_mission_files", "requested", "tello_moves", "tello_options_from_args",
           "tello_script", "write_crazyflie_csv"]
