"""The mission folder's writer under its former name: ``mission.folder`` writes and reads the
folder now. Kept for ``scripts/render_mission.py`` (edited elsewhere at present); new code
imports ``qnav_core.mission.folder``."""

from __future__ import annotations

from .folder import ARRAYS, OUTPUTS, REPORT, write_outputs
from .plots import PLOTS, plot_mission

__all__ = ["ARRAYS", "OUTPUTS", "PLOTS", "REPORT", "plot_mission", "write_outputs"]
