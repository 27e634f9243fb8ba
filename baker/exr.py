"""OpenEXR files: the project's one reader and writer.

Row order: row 0 of every array here is the top row of the image, the order the file stores its
scanlines in and image viewers show. Arrays kept in OpenGL texture order (row 0 at v = 0, the
bottom: the bake folder's maps in baker/bakefolder.py, the reflection probes' packed levels in
baker/reflections.py) are flipped by their caller, once, on the way in and out.

Files are scanline images with ZIP compression; every channel is stored in the dtype `write` is
given (np.float16: HALF, np.float32: FLOAT) and read back as float32.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from baker.errors import DirlightError


def write(path: Path, channels: dict[str, np.ndarray], dtype: type = np.float32,
          attributes: dict[str, Any] | None = None) -> None:
    """channels: name -> (H, W) array, or "RGB" -> (H, W, 3) (stored as the channels R, G, B),
    row 0 = the top; each converted to dtype. attributes: extra header entries. Errors are
    OpenEXR's own (RuntimeError or OSError: a folder that cannot be written, a full disk)."""
    import OpenEXR  # on use: only the commands that read or write EXR pay for its import

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, **(attributes or {})}
    pixels = {name: np.ascontiguousarray(values, dtype) for name, values in channels.items()}
    OpenEXR.File(header, pixels).write(str(path))


def read(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """-> (channel name -> (H, W) float32, row 0 = the top; the header). One DirlightError naming
    the file when it cannot be read."""
    import OpenEXR

    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            return {k: np.array(v.pixels, np.float32) for k, v in f.channels().items()}, dict(f.header())
    except Exception as e:  # OpenEXR raises RuntimeError/ValueError variously
        raise DirlightError(f"cannot read {path} ({e})") from None
