"""Run by ``benchmarks/addon.py --plan-fly`` in the bpy module: with the add-on of ROOT, Load
Map, then Plan & Fly four times (the first warms the imports and the flight kernel, as a user's
first click does: after this change it also loads the compiled kernels, as the add-on's Load
Map does in a window), writing the last three wall times and the first as JSON.

    python plan_fly_session.py ROOT MAP OUT
"""

import json
import os
import sys
import time
from pathlib import Path

ROOT, MAP, OUT = Path(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402

import blender_addon  # noqa: E402
from blender_addon import work  # noqa: E402

blender_addon.register()
scene = bpy.context.scene
scene.qnav.map_path = MAP
work.load_map(scene, scene.qnav)
seconds = []
for _ in range(4):
    t = time.perf_counter()
    work.plan_and_fly(scene, scene.qnav)
    seconds.append(time.perf_counter() - t)
    time.sleep(2.0 if not seconds[1:] else 0.0)  # the kernel's background compile, if cold
OUT.write_text(json.dumps({"seconds": seconds[1:], "first": seconds[0]}))
sys.stdout.flush()
os._exit(0)  # bpy's own exit can hang in a process that imported it as a module
