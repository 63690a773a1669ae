"""Video encoding without bpy: frames (PNG files, or pixels piped in) encoded once with ffmpeg,
in the encoder settings Blender's own video uses (H.264, CRF 20 = Blender's "high quality", preset
medium = its "good", a keyframe every second), and a frame range cut into chunks.

Encoding once is what makes a video split across workers (``blender_addon/render/chunks.py``)
the same whatever the chunking: H.264 segments encoded apart and concatenated would each start a
new keyframe interval and rate control, so their decoded frames would differ from one process's.
The frames come from the Blender side (``blender_addon/render``), which renders them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..base.errors import QnavError

CRF = 20
"""x264's constant rate factor for Blender's ``constant_rate_factor = "HIGH"``."""
PRESET = "medium"
"""x264's preset for Blender's ``ffmpeg_preset = "GOOD"``."""


class VideoError(QnavError):
    """The frames cannot be joined (no ffmpeg, or ffmpeg failed)."""


def chunk_ranges(first: int, last: int, chunks: int) -> list[tuple[int, int]]:
    """``first..last`` (inclusive) cut into at most ``chunks`` runs of nearly equal length."""
    total = last - first + 1
    chunks = max(1, min(chunks, total))
    size, extra = divmod(total, chunks)
    ranges, start = [], first
    for k in range(chunks):
        end = start + size + (1 if k < extra else 0) - 1
        ranges.append((start, end))
        start = end + 1
    return ranges


def find_ffmpeg() -> str:
    """The ffmpeg program: on the PATH, else the one the ``imageio-ffmpeg`` package carries."""
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        raise VideoError("joining video chunks needs ffmpeg: install it (Debian: apt-get install"
                         " ffmpeg) or pip install imageio-ffmpeg") from None
    return imageio_ffmpeg.get_ffmpeg_exe()


@contextmanager
def _mp4_beside(out: Path) -> Iterator[str]:
    """A temporary file name beside ``out``, renamed into place when the block ends without an
    error (with one, no file is left)."""
    handle, temporary = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".mp4", dir=out.parent)
    os.close(handle)
    try:
        yield temporary
        os.replace(temporary, out)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


def encode_frames(frames_dir: Path, first: int, count: int, fps: int, out: Path,
                  pattern: str = "frame_%06d.png") -> Path:
    """Encode ``count`` PNG frames from number ``first`` into the MP4 ``out`` (written under a
    temporary name beside it and renamed into place)."""
    with _mp4_beside(out) as temporary:
        cmd = [find_ffmpeg(), "-v", "error", "-y", "-framerate", str(fps), "-start_number",
               str(first), "-i", str(frames_dir / pattern), "-frames:v", str(count),
               *_x264(fps), temporary]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no message"])[-1]
            raise VideoError(f"{out}: ffmpeg could not encode the frames: {last}")
    return out


class FrameStream:
    """Frames (h, w, 3) uint8, top row first, piped into one ffmpeg encode."""

    def __init__(self, process: subprocess.Popen, size: tuple[int, int]):
        self.process, self.size = process, size

    def write(self, frame) -> None:
        if frame.shape != (self.size[1], self.size[0], 3):
            raise VideoError(f"a frame of shape {frame.shape}, not {self.size[1]}x{self.size[0]}x3")
        try:
            self.process.stdin.write(frame.tobytes())
        except BrokenPipeError:
            raise VideoError("ffmpeg stopped taking frames: " + self._last_error()) from None

    def _last_error(self) -> str:
        self.process.wait()
        text = self.process.stderr.read().decode(errors="replace").strip()
        return (text.splitlines() or ["no message"])[-1]


@contextmanager
def encode_stream(out: Path, width: int, height: int, fps: int) -> Iterator[FrameStream]:
    """An MP4 encoded from frames written to the stream, in the settings of ``encode_frames``,
    under a temporary name beside ``out`` and renamed into place when the block ends without
    an error (with one, no file is left)."""
    with _mp4_beside(out) as temporary:
        cmd = [find_ffmpeg(), "-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s",
               f"{width}x{height}", "-framerate", str(fps), "-i", "-", *_x264(fps), temporary]
        process = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
        stream = FrameStream(process, (width, height))
        try:
            yield stream
            process.stdin.close()
            if process.wait() != 0:
                raise VideoError(f"{out}: ffmpeg could not encode the frames:"
                                 f" {stream._last_error()}")
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()


def _x264(fps: int) -> list[str]:
    """The encoder settings of every video qnav encodes itself (Blender's, see ``CRF``)."""
    return ["-c:v", "libx264", "-crf", str(CRF), "-preset", PRESET, "-g", str(fps),
            "-pix_fmt", "yuv420p", "-movflags", "+faststart"]
