"""A long flight video rendered in chunks (local processes or a Dask cluster) and joined.

Each chunk renders its frames as lossless PNGs (``tasks.render_chunk``: the render script with
``--frame-images`` where the work runs); this process gathers them and encodes them all once
with ffmpeg (``qnav_core.scene.video.encode_frames``, Blender's own video settings), which is
what makes the joined video the same whatever the chunking. No bpy: the client only fans out,
gathers and encodes.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from contextlib import closing
from pathlib import Path

from qnav_core.batch.executor import Crashed, make_executor
from qnav_core.scene.video import VideoError, chunk_ranges, encode_frames, find_ffmpeg

from . import tasks
from .options import RenderOptions


def render_video_in_chunks(npz: bytes, options: RenderOptions, frames: tuple[int, int],
                           out: Path, *, blender: str | None = None,
                           log: Callable[[str], None] = lambda text: None) -> Path:
    """Render ``frames`` of the mission ``npz`` with ``options`` (``--jobs`` local processes or
    the ``--scheduler``'s workers, in ``--chunks`` chunks), gather the PNG frames beside ``out``
    and encode them once into ``out``. VideoError (or ClusterError) if a chunk fails or the
    frames cannot be joined."""
    find_ffmpeg()  # before any work: no ffmpeg, no join
    executor = make_executor(options.jobs, options.scheduler)
    chunks = options.chunks
    if chunks is None:
        chunks = executor.slots  # a cluster's worker threads, or the local processes
    first, last = frames
    ranges = chunk_ranges(first, last, chunks)
    jobs = [{"npz": npz, "args": options.to_argv(), "frames": r, "blender": blender}
            for r in ranges]
    log(f"video: frames {first}-{last} in {len(ranges)} chunks"
        + (f" on {options.scheduler}" if options.scheduler else f", {options.jobs} at once"))
    with tempfile.TemporaryDirectory(prefix=".qnav-frames-", dir=out.parent) as temp:
        done = 0
        with closing(executor.submit_all(tasks.shipped(tasks.render_chunk), jobs)) as results:
            for job, result in results:
                done += _keep_chunk(job, result, Path(temp))
                log(f"video chunk {job['frames'][0]}-{job['frames'][1]} done:"
                    f" {done} of {last - first + 1} frames")
        log(f"video: joining {last - first + 1} frames with ffmpeg")
        return encode_frames(Path(temp), first, last - first + 1, options.picture.fps, out)


def _keep_chunk(job: dict, result: dict | Crashed, folder: Path) -> int:
    """Write a finished chunk's frames into ``folder``; their number. VideoError if it failed."""
    a, b = job["frames"]
    if isinstance(result, Crashed):
        raise VideoError(f"video chunk {a}-{b}: {result.describe()}")
    if result["code"] != 0 or len(result["frames"]) != b - a + 1:
        raise VideoError(f"video chunk {a}-{b} failed (exit {result['code']}):"
                         f" {result['message']}")
    for name, data in result["frames"].items():
        (folder / name).write_bytes(data)
    return b - a + 1
