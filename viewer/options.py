"""What a frame is drawn with: one typed value per concern, parsed once (the command line or the
scene) and validated against the scene and its bake before any frame is drawn. The renderer
builds its frame graph from a FrameOptions (viewer/renderer.py `build_frame`); nothing else
decides which passes run.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from baker.errors import DirlightError
from baker.occlusion import METHODS
from baker.scene import SHADOW_LIGHTS, SHADOW_SCALES, PropOccluder, Scene
from baker.sunmask import DEFAULT_ENCODING, ENCODINGS
from baker.variant import Variant, default_variant

AA_MODES = ("none", "fxaa")  # post antialiasing (viewer/passes/fxaa.py)


@dataclass(frozen=True)
class ShadowOptions:
    """The dynamic occluders' soft shadows (the deferred path's occluder and prop passes)."""

    enabled: bool = True  # the occluders darken the frame (they are drawn either way)
    method: str = "exact"  # spherical-cap intersection: baker.occlusion METHODS
    light: str = "dominant"  # the light cone's axis: each pixel's dominant direction, or "sun"
    scale: int = 4  # the occluder passes at 1/scale of the frame per axis: 1, 2 or 4
    cone_deg: float | None = None  # every occluder's cone half-angle, degrees (None: each one's own)
    influence: float | None = None  # every occluder's influence, metres (None: each one's own)

    @classmethod
    def for_scene(cls, scene: Scene) -> ShadowOptions:
        """The scene's [shadows] defaults."""
        s = scene.shadows
        return cls(method=s.method, light=s.light, scale=s.scale)


@dataclass(frozen=True)
class FrameOptions:
    """Everything that decides the frame's passes and how they shade (docs/design.md "The frame")."""

    variant: Variant = field(default_factory=Variant)
    sun_mask: str = DEFAULT_ENCODING  # the sun layer's mask encoding (baker/sunmask.py)
    deferred: bool = False  # the deferred path: G-buffer, occluder passes, lighting
    shadows: ShadowOptions = field(default_factory=ShadowOptions)
    characters: bool = True  # draw the characters' meshes (off: their shadows alone)
    seams: bool = False  # paint the lightmap's UV seams over the lit frame
    prop_boxes: bool = False  # draw the prop volumes' boxes
    debug_view: str = "off"  # viewer/passes/debug.py VIEW_NAMES
    aa: str = "none"  # AA_MODES
    overlay: bool = False  # walk's text overlay
    panel: bool = False  # walk's panel (needs imgui-bundle: the [panel] extra)

    @classmethod
    def for_scene(cls, scene: Scene, variant: Variant | None = None, **changes) -> FrameOptions:
        """The scene's defaults (its variant, [sun] mask, the deferred path where it has
        occluders, its [shadows]), with `changes` on top."""
        opts = cls(variant=default_variant(scene) if variant is None else variant,
                   sun_mask=scene.sun.mask if scene.sun is not None else DEFAULT_ENCODING,
                   deferred=bool(scene.occluders), shadows=ShadowOptions.for_scene(scene))
        return replace(opts, **changes)

    def with_shadows(self, **changes) -> FrameOptions:
        return replace(self, shadows=replace(self.shadows, **changes))

    def check(self, scene: Scene, bake=None) -> FrameOptions:
        """These options, when `scene` (and `bake`, if given) can draw them; else one error line."""
        from viewer.passes.debug import DEBUG_VIEWS, VIEW_NAMES

        self.variant.check(scene)
        if bake is not None:
            _check_bake(self.variant, bake)
        s = self.shadows
        for value, allowed, what in ((self.sun_mask, ENCODINGS, "sun mask encoding"), (s.method, METHODS, "shadow method"),
                                     (s.light, SHADOW_LIGHTS, "shadow light"), (s.scale, SHADOW_SCALES, "shadow scale"),
                                     (self.debug_view, VIEW_NAMES, "debug view"), (self.aa, AA_MODES, "antialiasing")):
            if value not in allowed:
                raise DirlightError(f"unknown {what} {value!r} ({', '.join(map(str, allowed))})")
        if s.light == "sun" and scene.sun is None:
            raise DirlightError(f"the light cone can follow the sun only in a scene with a [sun] ({scene.path})")
        for value, what, hi in ((s.cone_deg, "cone half-angle", 90.0), (s.influence, "influence", 1e6)):
            if value is not None and not (0.0 <= value <= hi):
                raise DirlightError(f"the {what} must be in [0, {hi:g}], got {value}")
        view = DEBUG_VIEWS.get(self.debug_view)
        if view is not None and view.deferred and not self.deferred:
            raise DirlightError(f"the {self.debug_view} view needs the deferred path (a scene with occluders)")
        if self.prop_boxes and not (self.deferred and any(isinstance(o, PropOccluder) for o in scene.occluders)):
            raise DirlightError("the prop boxes need props: [[occluder]] kind = \"prop\", in the deferred path")
        return self


def _check_bake(variant: Variant, bake) -> None:
    folder = getattr(bake, "folder", None) or "the bake"
    if variant.sun and not getattr(bake, "has_sun_layer", False):
        raise DirlightError(f"{variant}: {folder} holds no sun layer (rebake)")
    refl = getattr(bake, "reflections", None)
    if variant.probes and (refl is None or len(refl) == 0):
        raise DirlightError(f"{variant}: {folder} holds no reflection probes (rebake)")
