"""Many missions and renders at once: the executor seam (local processes, or Dask on an existing
cluster), qnav bench, render tasks. Above mission."""
