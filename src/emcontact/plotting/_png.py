"""Fast PNG writing of an Agg figure: RGB, unfiltered scanlines, a quick zlib level.

``Figure.savefig`` hands the RGBA buffer to Pillow, whose PNG encoder tries every scanline
filter on every row and then compresses at level 6; for the plots here (mostly white, thin
lines and text) that takes two to four times as long as the drawing's last step needs.
Unfiltered rows at zlib level 3 give files of about the same size in a fraction of the time.
The figures are opaque, so the alpha channel is dropped. The image is the same pixel for
pixel as the one ``savefig`` writes at the figure's dpi.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: zlib level of the image data (1 fastest, 9 smallest).
COMPRESSION = 3
_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def write_png(fig: Figure, path: Path) -> None:
    """Draw ``fig`` on its Agg canvas and write it to ``path`` as an 8-bit RGB PNG.

    The file records the figure's dpi (``pHYs``) and matplotlib as its software, as
    ``savefig`` does.
    """
    canvas = fig.canvas
    if not isinstance(canvas, FigureCanvasAgg):
        canvas = FigureCanvasAgg(fig)
    canvas.draw()  # type: ignore[no-untyped-call]
    rgba = np.asarray(canvas.buffer_rgba())  # type: ignore[no-untyped-call]
    height, width = rgba.shape[:2]
    rows = np.empty((height, 1 + 3 * width), dtype=np.uint8)
    rows[:, 0] = 0  # filter type of each scanline: none
    pixels = rows[:, 1:].reshape(height, width, 3)  # a view: each row is contiguous
    pixels[...] = rgba[..., :3]
    per_metre = round(fig.dpi / 0.0254)
    software = f"Matplotlib version{mpl.__version__}, https://matplotlib.org/"
    data = b"".join(
        (
            _SIGNATURE,
            _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)),
            _chunk(b"tEXt", b"Software\x00" + software.encode("latin-1")),
            _chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
            _chunk(b"IDAT", zlib.compress(rows.data, COMPRESSION)),
            _chunk(b"IEND", b""),
        )
    )
    path.write_bytes(data)


__all__ = ["COMPRESSION", "write_png"]
