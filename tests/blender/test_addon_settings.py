"""The add-on's properties agree with the settings: for every mission setting, a property of the
same name with the dataclass default, range, choices and help (checked on the registered RNA)."""

from __future__ import annotations

import math

import pytest

bpy = pytest.importorskip("bpy")

import blender_addon  # noqa: E402
from blender_addon import work  # noqa: E402
from qnav_core.base.settings import default_of, walk  # noqa: E402
from qnav_core.cli.arguments import help_text  # noqa: E402
from qnav_core.mission.run import MissionOptions  # noqa: E402

UI_SETTINGS = [(path, f, spec) for path, f, spec in walk(MissionOptions) if spec.ui]


@pytest.fixture
def settings():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender_addon.register()
    yield bpy.context.scene.qnav
    blender_addon.unregister()
    bpy.ops.wm.read_factory_settings(use_empty=True)


@pytest.mark.parametrize(("path", "field", "spec"), UI_SETTINGS, ids=[s.name for _, _, s in UI_SETTINGS])
def test_property_matches_its_setting(settings, path, field, spec):
    rna = settings.bl_rna.properties[spec.name]
    default = default_of(field)
    assert rna.description == help_text(spec, default)
    value = getattr(settings, spec.name)
    expected = spec.ui_start() if default is None else default
    if spec.allowed() is not None:
        assert rna.type == "ENUM" and value == default
        assert [item.identifier for item in rna.enum_items] == list(spec.allowed())
    elif spec.size > 1:
        assert tuple(value) == pytest.approx(expected)
    else:
        assert value == pytest.approx(expected)
        if spec.minimum is not None:
            assert rna.hard_min == pytest.approx(spec.minimum)
        if spec.maximum is not None:
            assert rna.hard_max == pytest.approx(spec.maximum)
    if default is None:  # a switch says "use the default's meaning" (off) or this value
        assert settings.bl_rna.properties[f"use_{spec.name}"].type == "BOOLEAN"
        assert getattr(settings, f"use_{spec.name}") is False


def test_untouched_properties_give_the_default_options(settings):
    assert work.mission_options(settings) == MissionOptions()


def test_changed_properties_reach_the_options(settings):
    settings.v_max, settings.seed, settings.drone = 1.25, 5, "crazyflie"
    settings.use_margin, settings.margin = True, 0.4
    options = work.mission_options(settings)
    assert options.trajectory.limits.v_max == 1.25 and options.planner.seed == 5
    assert options.flight.drone == "crazyflie" and math.isclose(options.margin, 0.4, rel_tol=1e-6)
    settings.v_max = 0.0  # allowed by the slider's inclusive minimum, refused by the setting
    with pytest.raises(work.AddonError, match="--v-max"):
        work.mission_options(settings)
