"""Renders of a built qnav scene, one module a job: ``options`` (the render's settings, the
video's strategy chosen from them; no bpy), ``scene`` (the render's own scene: built, boxes
merged, engine and lights, the parts each picture shows), ``stills`` (the four figures),
``windows`` (a fixed camera's video rendered only where it changes), ``video`` (the flight's
video, the way the options choose, and Blender's own encoder), ``chunks`` (a video split across
workers and joined; no bpy) and ``tasks`` (the executor's tasks, the one place that starts
Blender for a render; no bpy).

This package imports none of them: ``options``, ``chunks`` and ``tasks`` load without bpy (a
split render's client and the workers may have only a Blender binary).
"""
