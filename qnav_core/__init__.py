"""qnav core: maps, world geometry, planning, trajectories and flight, in pure Python.

Depends on numpy and scipy (and threadpoolctl, where it is, to hold BLAS to one thread); nothing
here may import Blender's modules. The packages are the
layers (docs/DESIGN.md draws them): ``base`` <- ``vehicles`` <- ``world`` <- ``planning``,
``trajectory``, ``flight`` <- ``mission`` <- ``export``, ``batch``, ``scene`` <- ``cli``.

The README documents two modules by their short paths from before the layers:
``qnav_core.maps`` (now ``qnav_core.world.maps``) and ``qnav_core.simulate`` (now
``qnav_core.flight.simulate``). They stay importable under those names, as the same module
objects (so ``qnav_core.maps.Map is qnav_core.world.maps.Map``), and are imported only when
asked for.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
from types import ModuleType

__version__ = "0.1.0"

DOCUMENTED_PATHS = {"qnav_core.maps": "qnav_core.world.maps",
                    "qnav_core.simulate": "qnav_core.flight.simulate"}
"""The README's short module path -> where the module lives."""


class _DocumentedPath(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds a documented short path and hands out the real module under it."""

    def find_spec(self, name: str, path: object = None, target: object = None
                  ) -> importlib.machinery.ModuleSpec | None:
        if name not in DOCUMENTED_PATHS:
            return None
        return importlib.machinery.ModuleSpec(name, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        module = importlib.import_module(DOCUMENTED_PATHS[spec.name])
        spec.loader_state = module.__spec__  # the import machinery replaces it next
        return module

    def exec_module(self, module: ModuleType) -> None:
        """The real module ran when it was imported under its own name; its own spec is put
        back."""
        module.__spec__ = module.__spec__.loader_state


if not any(isinstance(finder, _DocumentedPath) for finder in sys.meta_path):
    sys.meta_path.append(_DocumentedPath())
