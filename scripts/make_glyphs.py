"""Write ``qnav_core/scene/glyphs.py``: the printable ASCII characters of DejaVu Sans Mono Bold,
rasterised once (anti-aliased coverage, 0-255) at the video overlay's two text sizes.

Run once by a developer (it needs Pillow and the font; a render needs neither): a render burns
its heads-up display into the frames' pixels with numpy alone, which works the same in the bpy
module, a Blender binary's own Python and without a GPU context (``blf`` needs one).

    python scripts/make_glyphs.py [/usr/share/fonts/truetype/dejavu/DejaVuSansMono-Bold.ttf]
"""

from __future__ import annotations

import base64
import sys
import zlib
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "qnav_core" / "scene" / "glyphs.py"
FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSansMono-Bold.ttf"
SIZES = {"small": 15, "large": 30}
"""Font sizes (px): small for the HUD's lines at 960x540 (a line about 18 px, 1/30 of the
height), large for the title card and the final status."""
CHARS = "".join(chr(c) for c in range(32, 127))


def atlas(font_path: str, size: int) -> np.ndarray:
    """(len(CHARS), h, w) uint8 coverage of every character in one monospace cell."""
    font = ImageFont.truetype(font_path, size)
    ascent, descent = font.getmetrics()
    width = int(round(font.getlength("M")))
    height = ascent + descent
    cells = []
    for char in CHARS:
        image = Image.new("L", (width, height), 0)
        ImageDraw.Draw(image).text((0, 0), char, font=font, fill=255)
        cells.append(np.asarray(image, dtype=np.uint8))
    return np.stack(cells)


def main() -> int:
    font_path = sys.argv[1] if len(sys.argv) > 1 else FONT
    lines = ['"""Pre-rasterised glyphs for the video overlay (written by scripts/make_glyphs.py: do'
             ' not edit).', "",
             "DejaVu Sans Mono Bold (Bitstream Vera license with DejaVu's public-domain changes,"
             " which allow", "redistributing the font and works made from it), printable ASCII"
             " from 32 to 126, each", 'size an (n, h, w) uint8 coverage atlas, zlib-compressed and'
             ' base64-encoded."""', "", "CHARS = " + repr(CHARS), "ATLASES = {"]
    for name, size in SIZES.items():
        cells = atlas(font_path, size)
        packed = base64.b64encode(zlib.compress(cells.tobytes(), 9)).decode()
        chunks = [packed[i:i + 96] for i in range(0, len(packed), 96)]
        lines.append(f"    {name!r}: ({cells.shape[1]}, {cells.shape[2]}, (")
        lines += [f'        "{chunk}"' for chunk in chunks]
        lines.append("    )),")
    lines.append("}")
    lines.append('"""name -> (cell height, cell width, the atlas\'s base64 text)."""')
    OUT.write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT} ({OUT.stat().st_size:,} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
