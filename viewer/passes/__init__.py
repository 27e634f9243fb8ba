"""Render passes: one small class each, with a `name`, the targets it `reads` and `writes`, and
`render(frame)`. The renderer runs them in order; bench times each by its name."""

from viewer.passes.base import Pass
from viewer.passes.lightmap import LightmapPass
from viewer.passes.overlay import TextOverlayPass
from viewer.passes.sky import SkyPass
from viewer.passes.tonemap import TonemapPass

__all__ = ["LightmapPass", "Pass", "SkyPass", "TextOverlayPass", "TonemapPass"]
