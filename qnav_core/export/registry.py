"""Every export format ``qnav export`` offers, by name, in the order of its help and its output.
A new format: its module with an ``Exporter``, and one line here."""

from __future__ import annotations

from .crazyflie import CrazyflieExporter
from .exporter import Exporter
from .tello import TelloExporter

EXPORTERS: dict[str, Exporter] = {exporter.name: exporter for exporter in (
    CrazyflieExporter(),
    TelloExporter(),
)}
