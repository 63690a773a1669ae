"""Many missions and renders at once: the executor seam (local processes, or Dask on an existing
cluster) and qnav bench. Renders go through the same seam, but their tasks, which start Blender,
are the add-on's (``blender_addon/render/tasks.py``). Above mission."""
