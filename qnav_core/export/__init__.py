"""Exports to real drones: a Crazyflie (Crazyswarm's ``uav_trajectory`` CSV of polynomial
pieces) and a DJI Tello (an SDK 2.0 command script of straight moves), each an ``Exporter`` in
``EXPORTERS`` with its options' dataclass; ``export_all`` builds every requested one
(``ExportRequest``), then writes them."""

from .crazyflie import (
    FIRMWARE_MAX_PIECES,
    CrazyflieExporter,
    CrazyflieOptions,
    crazyflie_rows,
    write_crazyflie_csv,
)
from .exporter import Export, Exporter, ExportRequest, Preparing
from .mission_files import ExportError, MissionFiles, load_mission_files
from .registry import EXPORTERS
from .run import export_all, export_paths, prepare_mission
from .tello import TelloExporter, TelloMove, TelloOptions, tello_moves, tello_script

__all__ = ["EXPORTERS", "FIRMWARE_MAX_PIECES", "CrazyflieExporter", "CrazyflieOptions", "Export",
           "ExportError", "ExportRequest", "Exporter", "MissionFiles", "Preparing",
           "TelloExporter", "TelloMove", "TelloOptions", "crazyflie_rows", "export_all",
           "export_paths", "load_mission_files", "prepare_mission", "tello_moves",
           "tello_script", "write_crazyflie_csv"]
