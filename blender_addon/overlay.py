"""STUB (replaced by the overlay branch): the overlay's data only."""
from __future__ import annotations
import numpy as np
_DATA: dict = {}
def show_mission(arrays, *, tree=True, path=True, trajectory=True, shells=True):
    _DATA["path"] = np.asarray(arrays.get("waypoints", np.zeros((0, 3))), float).reshape(-1, 3)
def show_preview(path, cut, trajectory=None):
    _DATA["preview"] = np.asarray(path, float); _DATA["preview_cut"] = np.asarray(cut, bool)
def clear_preview():
    _DATA.pop("preview", None); _DATA.pop("preview_cut", None)
def clear():
    _DATA.clear()
def drawn():
    return dict(_DATA)
def draws():
    return 0
