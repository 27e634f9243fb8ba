"""Image files, each written to a temporary sibling and renamed: no half-written output on failure.

Arrays are (h, w, 3), row 0 = the top of the picture (baker/exr.py's order). EXR holds float32 linear RGB.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from baker import exr
from baker.atomic import write_file


def atomic(path: Path, write: Callable[[Path], None]) -> None:
    """write(tmp) into a temporary sibling of path, then rename it over path (baker/atomic.py
    write_file). A failure (a folder that cannot be written, a full disk; OpenEXR raises
    RuntimeError for both) is one DirlightError naming the file, and the old file, if any, is
    left as it was."""
    from baker.errors import DirlightError

    try:
        write_file(path, write)
    except (OSError, RuntimeError) as e:
        raise DirlightError(f"cannot write {path} ({_reason(e)})") from None


def _reason(e: BaseException) -> str:
    return (getattr(e, "strerror", None) or " ".join(str(e).split()) or type(e).__name__)


def check_writable(folder: Path, what: str, name: Path | None = None) -> None:
    """A DirlightError unless files can be created in `folder` (made if missing): checked before
    a command's work, so that an output it cannot write costs no bake and no render. The message
    names `what` and `name` (default: the folder)."""
    import tempfile

    from baker.errors import DirlightError

    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as e:
        raise DirlightError(f"{what} {name or folder}: cannot write there ({_reason(e)})") from None


def write_exr(path: Path, image: np.ndarray, attributes: dict[str, Any] | None = None) -> None:
    """(h, w, 3) float32 linear RGB (extra header attributes optional); creates the folder."""
    path = Path(path)
    check_writable(path.parent, "output folder")
    rgb = np.asarray(image)[..., :3]
    atomic(path, lambda p: exr.write(p, {"RGB": rgb}, np.float32, attributes))


def read_exr(path: Path) -> tuple[np.ndarray, dict[str, Any]]:
    """-> ((h, w, 3) float32, header); a DirlightError when it cannot be read."""
    ch, header = exr.read(path)
    return np.stack([ch[c] for c in "RGB"], axis=-1), header


def write_png(path: Path, rgb8: np.ndarray) -> None:
    """(h, w, 3) uint8 sRGB."""
    from PIL import Image

    atomic(path, lambda p: Image.fromarray(np.ascontiguousarray(rgb8), "RGB").save(p, format="PNG"))
