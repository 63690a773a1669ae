"""Blender 6 readiness: on Blender 5 (bpy 5.3 in CI's second environment) nothing qnav's own
modules do while building a scene, rendering and clearing it raises a DeprecationWarning (such as
``Material.use_nodes`` and ``World.use_nodes``, which go away in Blender 6.0): those warnings
are turned into errors. Warnings that Blender or other packages raise from their own modules are
left alone."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import blender_addon  # noqa: E402
from blender_addon import work  # noqa: E402
from blender_addon.render import scene as render_scene  # noqa: E402
from blender_addon.render.options import PictureOptions  # noqa: E402
from blender_addon.render.stills import render_stills  # noqa: E402
from blender_addon.render.video import render_video  # noqa: E402
from qnav_core.base.resources import maps_dir  # noqa: E402

pytestmark = pytest.mark.skipif(
    bpy.app.version < (5, 0, 0),
    reason=f"Blender {bpy.app.version_string} deprecates nothing qnav uses (5.0 and later do)")

OURS = r"(qnav_core|blender_addon)(\..*)?$"
"""The modules a warning is attributed to (the caller of the deprecated property) that count."""


def test_the_guard_catches_use_nodes_in_our_modules():
    """The filter works: the old ``mat.use_nodes = True``, run as a qnav module, is an error."""
    mat = bpy.data.materials.new("qnav probe")
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("error", category=DeprecationWarning, module=OURS)
            code = compile("mat.use_nodes = True", "blender_addon/probe.py", "exec")
            # bpy's property setter leaves the warning-turned-error pending, so Python reports
            # it as a SystemError caused by the DeprecationWarning.
            with pytest.raises((DeprecationWarning, SystemError)) as raised:
                exec(code, {"__name__": "blender_addon.probe", "mat": mat})
            error = raised.value
            while not isinstance(error, DeprecationWarning) and error is not None:
                error = error.__cause__ or error.__context__
            assert error is not None and "use_nodes" in str(error)
            with pytest.warns(DeprecationWarning, match="use_nodes"):  # not ours: a warning
                exec(code, {"__name__": "someone_else", "mat": mat})
    finally:
        bpy.data.materials.remove(mat)


def test_scene_still_video_and_clear_raise_no_deprecation(tmp_path):
    bpy.ops.wm.read_factory_settings(use_empty=False)
    blender_addon.register()
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("error", category=DeprecationWarning, module=OURS)
            scene = bpy.context.scene
            scene.qnav.map_path = str(maps_dir() / "window.txt")
            built = work.plan_and_fly(scene, scene.qnav)
            settings = PictureOptions(engine="cycles", samples=1, resolution=(64, 48))
            render_scene.configure(scene, settings, built["mission"].arrays()["boundary"])
            background = [n for n in scene.world.node_tree.nodes if n.type == "BACKGROUND"]
            world = tuple(background[0].inputs["Color"].default_value)[:3]
            render_scene.configure(scene, PictureOptions(resolution=(64, 48)),
                             built["mission"].arrays()["boundary"])
            stills = render_stills(scene, tmp_path, ["3_path"], ["top"])
            video = render_video(scene, tmp_path / "flight.mp4", "top", (1, 2))
            assert bpy.ops.qnav.clear() == {"FINISHED"}
    finally:
        blender_addon.unregister()
        bpy.ops.wm.read_factory_settings(use_empty=False)
    # Worlds always use nodes on Blender 5: the background node has the world's colour, so
    # Cycles and EEVEE show the same pale background as on Blender 4 (nodes off, world.color).
    assert np.allclose(world, render_scene.WORLD_RGB, atol=1e-6)
    assert [p.name for p in stills] == ["3_path_top.png"] and stills[0].stat().st_size > 0
    assert video.stat().st_size > 0
