"""The mission's options as the add-on shows them: which of ``MissionOptions``' settings have a
scene property, and the options read back from those properties.

No bpy here: this is what the scene's properties (``props``) are made from and what the work
(``work``) reads, kept apart from both so that neither has to import the other.
"""

from __future__ import annotations

from typing import Any

from qnav_core.base.settings import Setting, build, default_of, walk
from qnav_core.mission.run import MissionOptions

NOT_REPORTED = float("nan")
"""A report's number the mission did not reach (the report's None)."""


def mission_settings() -> list[tuple[Setting, Any]]:
    """The settings the add-on shows, with their dataclass defaults."""
    return [(spec, default_of(f)) for _, f, spec in walk(MissionOptions) if spec.ui]


def options_from_settings(settings: Any) -> MissionOptions:
    """The mission's options from the scene's properties (``use_<name>`` off: None)."""
    values = {}
    for spec, default in mission_settings():
        if default is None and not getattr(settings, f"use_{spec.name}"):
            values[spec.name] = None
            continue
        value = getattr(settings, spec.name)
        values[spec.name] = (tuple(map(float32, value)) if spec.size > 1
                             else float32(value) if isinstance(value, float) else value)
    return build(MissionOptions, values)


def float32(value: float) -> float:
    """Blender keeps float properties in 32 bits: 0.6 reads back as 0.6000000238. Seven
    significant digits (float32's precision) give back the number the user typed."""
    return float(f"{value:.7g}")
