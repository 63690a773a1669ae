"""qnav core: maps, world geometry, planning, trajectories and flight, in pure Python.

Depends on numpy and scipy only; nothing here may import Blender's modules.
"""

__version__ = "0.1.0"
