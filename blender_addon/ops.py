"""Operators: thin shells over ``work``. Plan & Fly runs the mission in a worker thread; a timer
hands its progress and result to the main thread (Blender's data may only change there). Without
a window (``blender -b``, the bpy module) timers never fire, so it then runs synchronously."""

from __future__ import annotations

import threading

import bpy

from . import draw as builders
from . import work


class _Cancelled(Exception):
    pass


class QNAV_OT_plan_fly(bpy.types.Operator):
    bl_idname = "qnav.plan_fly"
    bl_label = "Plan & Fly"
    bl_description = "Plan, smooth and fly the mission, then draw it (Esc cancels)"

    _timer = None
    _thread = None

    def execute(self, context) -> set[str]:
        try:
            job = work.prepare(context.scene.qnav)
            if bpy.app.background or context.window is None:  # headless: no timers fire
                built = work.draw(context.scene, context.scene.qnav, work.fly(*job))
                self.report({"INFO"}, built["report"].message)
                return {"FINISHED"}
        except work.AddonError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self._state = state = {"fraction": 0.0, "text": "plan", "mission": None, "error": None,
                               "cancel": False}

        def progress(fraction: float, text: str) -> None:
            if state["cancel"]:
                raise _Cancelled
            state["fraction"], state["text"] = fraction, text

        def run() -> None:
            try:
                state["mission"] = work.fly(*job, progress=progress)
            except _Cancelled:
                state["error"] = "cancelled"
            except Exception as err:  # noqa: BLE001 - reported in the UI, never a traceback
                state["error"] = f"{type(err).__name__}: {err}"

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event) -> set[str]:
        state = self._state
        if event.type == "ESC":
            state["cancel"] = True
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        wm = context.window_manager
        wm.progress_update(int(100 * state["fraction"]))
        context.scene.qnav.status = state["text"]
        if self._thread.is_alive():
            return {"PASS_THROUGH"}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        try:
            if state["error"]:
                raise work.AddonError(state["error"])
            context.scene.qnav.status = "scene"
            built = work.draw(context.scene, context.scene.qnav, state["mission"])
        except work.AddonError as err:
            context.scene.qnav.status = str(err)
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        context.scene.qnav.status = built["report"].message
        self.report({"INFO"}, built["report"].message)
        return {"FINISHED"}


class QNAV_OT_load_map(bpy.types.Operator):
    bl_idname = "qnav.load_map"
    bl_label = "Load Map"
    bl_description = "Draw the map only"

    def execute(self, context) -> set[str]:
        try:
            work.load_map(context.scene, context.scene.qnav)
        except work.AddonError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return {"FINISHED"}


class QNAV_OT_clear(bpy.types.Operator):
    bl_idname = "qnav.clear"
    bl_label = "Clear"
    bl_description = "Remove everything qnav drew (and nothing else)"

    def execute(self, context) -> set[str]:
        builders.clear(context.scene)
        return {"FINISHED"}


CLASSES = (QNAV_OT_plan_fly, QNAV_OT_load_map, QNAV_OT_clear)
