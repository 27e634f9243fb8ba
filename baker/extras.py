"""The optional parts of an install (pyproject.toml's extras) and the one check a command makes,
before any work, that the extra it needs is there.

A plain `pip install dirlight` bakes, shoots, benches and walks; `dirlight[reference]` adds the
path-traced truth and its metrics (compare, accuracy, chart, tune, the studies), `[cluster]` the
Dask bake, `[panel]` walk's panel, `[charts]` bench's chart, `[denoise]` the Open Image Denoise
filter of the gathered light (`[bake] denoise = "oidn"`); `[all]` all of them.
"""

from __future__ import annotations

import importlib.util
import sys

from baker.errors import DirlightError

EXTRAS = {  # extra -> the modules it brings (pyproject.toml [project.optional-dependencies])
    "reference": ("mitsuba", "flip_evaluator", "matplotlib"),
    "cluster": ("distributed",),
    "panel": ("imgui_bundle",),
    "charts": ("matplotlib",),
    "denoise": ("pyoidn",),
}


def importable(module: str) -> bool:
    """Whether `module` can be imported here, found without importing it (a None in sys.modules
    is a module blocked from import)."""
    if module in sys.modules:
        return sys.modules[module] is not None
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def missing(extra: str) -> list[str]:
    """The modules of `extra` that cannot be imported here."""
    return [m for m in EXTRAS[extra] if not importable(m)]


def installed(extra: str) -> bool:
    return not missing(extra)


def require(extra: str, what: str) -> None:
    """One error line naming the install to run, when `what` needs `extra` and it is not there."""
    gone = missing(extra)
    if gone:
        raise DirlightError(f"{what} needs {', '.join(gone)}: pip install 'dirlight[{extra}]'")
