"""`--json FILE` of the studies: one JSON object per run, numbers as plain floats (NaN -> null),
written atomically; the path is checked before the expensive work starts."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from baker import atomic
from baker.errors import DirlightError


def plain(obj):
    """obj with numpy scalars and arrays as Python numbers and lists, tuples as lists, dict keys
    as strings, and non-finite floats as None."""
    if isinstance(obj, dict):
        return {str(plain(k)): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [plain(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


def check_writable(path: Path) -> None:
    """A DirlightError unless a file can be created beside `path` (its folder made if missing):
    viewer.imageio.check_writable, the one check of every output's folder."""
    from viewer.imageio import check_writable as folder_writable

    path = Path(path)
    if path.is_dir():
        raise DirlightError(f"--json {path}: is a folder")
    folder_writable(path.parent, "--json", name=path)


def write_json(path: Path, obj) -> Path:
    """Write plain(obj) to `path` atomically and durably (baker/atomic.py write_file): a reader sees
    the old file or the whole new one, never part of it."""
    path = Path(path)
    text = json.dumps(plain(obj), indent=2, allow_nan=False) + "\n"
    try:
        return atomic.write_text(path, text, durable=True)
    except OSError as e:
        raise DirlightError(f"--json {path}: cannot write ({e.strerror or e})") from None
