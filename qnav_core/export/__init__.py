"""Exports to real drones: a Crazyflie (Crazyswarm's ``uav_trajectory`` CSV of polynomial
pieces) and a DJI Tello (an SDK 2.0 command script of straight moves)."""

from .crazyflie import FIRMWARE_MAX_PIECES, crazyflie_rows, write_crazyflie_csv
from .mission_files import ExportError, MissionFiles, load_mission_files
from .tello import TelloMove, TelloOptions, tello_moves, tello_script

__all__ = ["FIRMWARE_MAX_PIECES", "ExportError", "MissionFiles", "TelloMove", "TelloOptions",
           "crazyflie_rows", "load_mission_files", "tello_moves", "tello_script",
           "write_crazyflie_csv"]
