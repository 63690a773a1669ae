"""Run in a fresh process with HOME pointing at a temporary folder: install a built qnav
extension zip into Blender's user repository, enable it, and fly a bundled map with the
installed add-on's own work function; prints a JSON summary (used by test_extension.py)."""

import json
import os
import sys

import bpy

zip_path, map_name = sys.argv[1], sys.argv[2]
bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
mods = [m for m in sys.modules if m.startswith("bl_ext.") and m.endswith(".qnav")]
ext = sys.modules[mods[0]]
work = sys.modules[mods[0] + ".blender_addon.work"]
scene = bpy.context.scene
settings = scene.qnav
settings.map_path = os.path.join(os.path.dirname(ext.__file__), "maps", map_name)
settings.time_budget = 0.5
built = work.plan_and_fly(scene, settings)
import qnav_core  # noqa: E402 - after enabling: the extension puts its wheels on the path

print(json.dumps({"module": mods[0], "qnav_core": qnav_core.__file__,
                  "blocks": built["blocks"], "tree_edges": built["tree_edges"],
                  "objects": len(bpy.data.objects), "map": settings.map_path}))
