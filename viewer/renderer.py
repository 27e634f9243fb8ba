"""The frame as an ordered list of passes over one scene + bake.

    forward        lightmap -> sky                               (write the linear "radiance" target)
    deferred       gbuffer -> occluders -> props -> lighting -> characters -> prop_meshes -> sky
                                                                 (with dynamic occluders)
    display passes tonemap [-> overlay]                          (write frame.output)

The deferred path is the default when the scene has [[occluder]] entries (or with shadows=True);
without occluders it draws the same image as the forward path. `render` runs whatever is in the
lists, and its `hook` lets bench time each pass by name with no per-pass code.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from contextlib import AbstractContextManager

import moderngl
import numpy as np

from baker.bakefolder import Bake
from baker.props import prop_meshes as scene_prop_meshes
from baker.scene import Scene
from viewer.camera import View, clip_range
from viewer.context import release_framebuffer
from viewer.frame import Frame, Targets
from viewer.passes import LightmapPass, Pass, SkyPass, TonemapPass
from viewer.passes.base import check_order
from viewer.passes.characters import CharacterPass
from viewer.passes.lighting import LightingPass
from viewer.passes.occluders import OccluderPass, scene_rows
from viewer.passes.props import PropMeshPass, PropOcclusionPass, scene_placements
from viewer.passes.reflections import ReflectionProbes
from viewer.passes.seams import SeamPass
from viewer.resources import SceneResources
from viewer.shading import DEFAULT_MODE, SUN_VARIANT, default_variant, split_variant, sun_layer_available

PassHook = Callable[[str], AbstractContextManager]  # pass name -> context wrapped around its render()


class Renderer:
    """Owns the GPU copies of one scene + bake, the targets and the passes; works on any context."""

    def __init__(self, ctx: moderngl.Context, scene: Scene, bake: Bake, precision: str = "auto",
                 mode: str = DEFAULT_MODE, shadows: bool | None = None, occluder_source=None,
                 shadow_scale: int | None = None, prop_meshes: dict | None = None, sun_layer: bool | None = None,
                 sun_encoding: str | None = None) -> None:
        """shadows: the deferred path with occluder passes (default: when the scene has occluders);
        occluder_source(time) -> rows (viewer/passes/occluders.py) places them each frame;
        shadow_scale: the occluder passes run at 1/shadow_scale resolution (1, 2 or 4), upsampled;
        default the scene's [shadows] scale, 4 unless set (docs/shadows.md: 1/13 of the
        full-resolution cost on llvmpipe, 0.002 more error in the courtyard's shadow region, none
        measurable in the room; `dirlight tune --occluders` picks it per scene);
        prop_meshes: [[occluder]] index -> baker.props.PropMesh (default: the scene's prop files);
        sun_layer: the sun as a layer of its own (issue #13; default: the scene's [sun] layer, when
        the bake holds it; a mode given as "ad+sun" turns it on), its mask in sun_encoding
        (default: [sun] mask). Callers that take a user's mode (viewer.shading.VARIANTS, where a
        plain "ad" is the talk's pair) pass split_variant's layer explicitly."""
        self.ctx = ctx
        self.scene = scene
        self.bake = bake
        self._seams: SeamPass | None = None
        self.bounds = scene.bounds()
        self.resources = SceneResources(ctx, scene, bake, precision)
        self.probes = ReflectionProbes(ctx, getattr(bake, "reflections", None))  # read by mode ad+probes
        self.targets = Targets(ctx)
        if shadow_scale is None:
            shadow_scale = getattr(getattr(scene, "shadows", None), "scale", 4)
        if shadow_scale not in (1, 2, 4):
            self.resources.release()
            self.probes.release()
            raise ValueError(f"shadow_scale must be 1, 2 or 4, got {shadow_scale}")
        self.targets.shadow_scale = shadow_scale
        self.deferred = bool(scene.occluders) if shadows is None else bool(shadows)
        try:
            if mode.endswith(SUN_VARIANT):  # "ad+sun": the mode with the sun layer
                mode, on = split_variant(mode)
                sun_layer = on if sun_layer is None else sun_layer
            layer = self._check_sun_layer(sun_layer)
            encoding = sun_encoding or (scene.sun.mask if scene.sun is not None else None)
            self.lighting = LightmapPass(ctx, self.resources, mode, deferred=self.deferred, sun=scene.sun,
                                         sun_layer=layer, sun_encoding=encoding, probes=self.probes)
        except BaseException:  # a bad mode or a missing map: free what was uploaded
            self.resources.release()
            self.probes.release()
            raise
        self.scene_passes: list[Pass] = [self.lighting]
        self.occluders: OccluderPass | None = None
        self.characters: CharacterPass | None = None
        self.props: PropOcclusionPass | None = None
        self.prop_meshes: PropMeshPass | None = None
        self.prop_source = self._scene_props  # time -> [PropPlacement] (set_props)
        self.cone_deg: float | None = None  # overrides every occluder's cone half-angle (walk's [ and ])
        self.influence: float | None = None  # overrides every occluder's influence, metres (walk's panel)
        self._debug_view = "off"  # viewer/passes/debug.py VIEW_NAMES
        self._debug_passes: dict[str, Pass] = {}  # made on first use
        self._fxaa: Pass | None = None
        if occluder_source is None and scene.occluders:
            occluder_source = self._scene_source
        self.occluder_source = occluder_source
        if self.deferred:
            self.occluders = OccluderPass(ctx)
            self.occluders.method = scene.shadows.method
            self.characters = CharacterPass(ctx, getattr(bake, "probes", None), scene.sky, sun=scene.sun,
                                            sun_layer=layer)
            self.scene_passes += [self.occluders]
            meshes = scene_prop_meshes(scene) if prop_meshes is None else prop_meshes
            if meshes:
                self.props = PropOcclusionPass(ctx, getattr(bake, "props", []))
                self.props.method = scene.shadows.method
                self.prop_meshes = PropMeshPass(ctx, meshes, getattr(bake, "probes", None), scene.sky, sun=scene.sun,
                                                sun_layer=layer)
                self.scene_passes.append(self.props)
            self.lighting_pass = LightingPass(ctx)
            self.scene_passes += [self.lighting_pass, self.characters]
            if self.prop_meshes is not None:
                self.scene_passes.append(self.prop_meshes)
            self.set_light(scene.shadows.light)
            self._set_occluder_sun(layer)
        self.scene_passes.append(SkyPass(ctx, scene.sky))
        self.lighting.lightmap_size = bake.size
        self.tonemap = TonemapPass(ctx)
        self.display_passes: list[Pass] = [self.tonemap]
        self._output: moderngl.Framebuffer | None = None  # off-screen RGBA8 when no output is given
        check_order(self.passes)

    @property
    def mode(self) -> str:
        """The shading mode (viewer/shading.py MODES) the lighting pass draws with."""
        return self.lighting.mode

    def set_mode(self, mode: str) -> None:
        """Switch the shading mode; the first switch to a mode compiles it and uploads its maps."""
        self.lighting.set_mode(mode)

    @property
    def sun_available(self) -> bool:
        """Whether the sun layer can be drawn: a sun, and a bake that holds its layer (format 5)."""
        return sun_layer_available(self.scene, self.bake)

    def _check_sun_layer(self, on: bool | None) -> bool:
        if on is None:
            return split_variant(default_variant(self.scene, self.bake))[1]
        if on and not self.sun_available:
            why = "the scene has no [sun]" if self.scene.sun is None else \
                f"the bake {getattr(self.bake, 'folder', None) or ''} holds no sun layer (rebake)"
            raise ValueError(f"no sun layer: {why}")
        return bool(on)

    @property
    def variant(self) -> str:
        """The mode with "+sun" while the sun layer is on (viewer.shading.VARIANTS)."""
        return self.mode + (SUN_VARIANT if self.sun_layer else "")

    def set_variant(self, variant: str) -> None:
        """set_mode and set_sun_layer from one viewer.shading.VARIANTS name."""
        mode, on = split_variant(variant)
        if on != self.sun_layer:
            self.set_sun_layer(on)
        self.set_mode(mode)

    @property
    def sun_layer(self) -> bool:
        """Whether the sun is drawn as its own layer (else inside the talk's pair)."""
        return self.lighting.sun_layer

    @property
    def sun_encoding(self) -> str:
        return self.lighting.sun_encoding

    def set_sun_layer(self, on: bool, encoding: str | None = None) -> None:
        """The sun as its own layer (on: per-pixel sun times the mask in `encoding`) or in the pair."""
        on = self._check_sun_layer(bool(on))
        self.lighting.set_sun_layer(on, encoding)
        if self.deferred:
            self.characters.set_sun_layer(on)
            if self.prop_meshes is not None:
                self.prop_meshes.set_sun_layer(on)
            self._set_occluder_sun(on)
        check_order(self.passes)

    def _set_occluder_sun(self, on: bool) -> None:
        sun = None
        if on:
            sun = np.array([*self.scene.sun.direction, self.scene.shadows.sun_cone_rad(self.scene.sun)])
        self.occluders.sun = sun
        if self.props is not None:
            self.props.sun = sun
        self.lighting_pass.sun_layer = on

    @property
    def seam_view(self) -> bool:
        return any(p.name == "seams" for p in self.scene_passes)

    def set_seam_view(self, on: bool) -> None:
        """Paint the lightmap's UV seams over the scene (viewer/passes/seams.py), or stop."""
        if on == self.seam_view:
            return
        if on:
            if self._seams is None:
                self._seams = SeamPass(self.ctx, self.scene, self.bake)
            after = self.scene_passes[2] if self.deferred else self.lighting  # onto the lit radiance
            self.scene_passes.insert(self.scene_passes.index(after) + 1, self._seams)
        else:
            self.scene_passes.remove(self._seams)
        check_order(self.passes)

    @property
    def debug_view(self) -> str:
        """The debug view shown (viewer/passes/debug.py VIEW_NAMES; "off": the lit frame)."""
        return self._debug_view

    def set_debug_view(self, name: str) -> None:
        """Show a debug view instead of the lit frame; "visibility" needs the deferred path."""
        from viewer.passes.debug import VisibilityViewPass, check_view

        view = check_view(name)
        if view is not None and view.deferred and not self.deferred:
            raise ValueError(f"the {name} view needs the deferred path (a scene with occluders)")
        old = self._debug_passes.get("visibility")
        if old is not None and old in self.scene_passes:
            self.scene_passes.remove(old)
        self.lighting.debug = None if view is None or view.deferred else view
        self.tonemap.raw = view is not None and view.raw
        if view is not None and view.deferred:
            vis = self._debug_passes.get("visibility") or VisibilityViewPass(self.ctx)
            self._debug_passes["visibility"] = vis
            self.scene_passes.insert(self.scene_passes.index(self.lighting_pass) + 1, vis)
        self.lighting.program(self.lighting.mode)
        self._debug_view = name
        check_order(self.passes)

    @property
    def prop_boxes(self) -> bool:
        return any(p.name == "prop_boxes" for p in self.scene_passes)

    def set_prop_boxes(self, on: bool) -> None:
        """Draw the prop volumes' boxes (viewer/passes/debug.py PropBoxPass) over the frame, or stop."""
        from viewer.passes.debug import PropBoxPass

        if bool(on) == self.prop_boxes:
            return
        if on:
            if self.props is None:
                raise ValueError("the scene has no props (no [[occluder]] kind = \"prop\" in the deferred path)")
            boxes = self._debug_passes.get("prop_boxes") or PropBoxPass(self.ctx, getattr(self.bake, "props", []))
            self._debug_passes["prop_boxes"] = boxes
            self.scene_passes.insert(len(self.scene_passes) - 1, boxes)  # before the sky
        else:
            self.scene_passes.remove(self._debug_passes["prop_boxes"])
        check_order(self.passes)

    @property
    def shadow_scale(self) -> int:
        """The occluder passes run at 1/shadow_scale resolution (1, 2 or 4)."""
        return self.targets.shadow_scale

    def set_shadow_scale(self, scale: int) -> None:
        if scale not in (1, 2, 4):
            raise ValueError(f"shadow_scale must be 1, 2 or 4, got {scale}")
        self.targets.shadow_scale = int(scale)  # the G-buffer is remade at the next frame

    @property
    def aa(self) -> str:
        """The post antialiasing: "none" or "fxaa" (viewer/passes/fxaa.py)."""
        return "fxaa" if self._fxaa is not None and self._fxaa in self.display_passes else "none"

    def set_aa(self, aa: str) -> None:
        from viewer.passes.fxaa import AA_MODES, FxaaPass

        if aa not in AA_MODES:
            raise ValueError(f"unknown antialiasing {aa!r} ({', '.join(AA_MODES)})")
        if aa == self.aa:
            return
        on = aa == "fxaa"
        if on:
            self._fxaa = self._fxaa or FxaaPass(self.ctx)
            self.display_passes.insert(self.display_passes.index(self.tonemap) + 1, self._fxaa)
        else:
            self.display_passes.remove(self._fxaa)
        self.tonemap.to_ldr = on
        self.tonemap.writes = ("ldr",) if on else ("output",)
        check_order(self.passes)

    @property
    def passes(self) -> list[Pass]:
        return self.scene_passes + self.display_passes

    def frame(self, view: View, size: tuple[int, int], output: moderngl.Framebuffer | None = None,
              exposure: float | None = None, time: float = 0.0) -> Frame:
        """Frame state for `view` at `size`; output defaults to an off-screen RGBA8 framebuffer."""
        self.targets.ensure(size)
        if output is None:
            output = self._offscreen_output(size)
        near, far = clip_range(np.asarray(view.position), self.bounds)
        return Frame(view=view, size=size, near=near, far=far,
                     exposure=self.scene.exposure if exposure is None else exposure,
                     targets=self.targets, output=output, time=time)

    def set_occluders(self, rows) -> None:
        """Fixed occluder rows (viewer/passes/occluders.py occluder_rows) for every frame from now on,
        shadowed and drawn; None returns to the scene's occluders placed at each frame's time."""
        if not self.deferred:
            raise ValueError("occluders need the deferred path (Renderer(..., shadows=True))")
        if rows is None:
            self.occluder_source = self._scene_source if self.scene.occluders else None
        else:
            self.occluder_source = lambda t, rows=rows: rows

    def _scene_source(self, t: float):
        return scene_rows(self.scene, t, self.cone_deg, self.influence)

    def _scene_props(self, t: float):
        return scene_placements(self.scene, t, self.cone_deg, self.influence)

    def set_props(self, placements) -> None:
        """Fixed prop placements (viewer/passes/props.py PropPlacement; [] = no props, neither drawn
        nor shadowing) for every frame from now on; None returns to the scene's props at each time."""
        self.prop_source = self._scene_props if placements is None else (lambda t, p=list(placements): p)

    def set_prop_volumes(self, volumes) -> None:
        """Replace the bake's prop occlusion volumes (baker/props.py PropVolume, matched by owner)."""
        if self.props is not None:
            self.props.set_volumes(volumes)

    @property
    def shadows(self) -> bool:
        """Whether the occluders darken the scene (they are drawn either way)."""
        return self.deferred and self.occluders.enabled

    @property
    def method(self) -> str:
        """The occluder passes' cap intersection, "exact" or "approx" (scene [shadows] method)."""
        return self.occluders.method if self.deferred else self.scene.shadows.method

    def set_method(self, method: str) -> None:
        from baker.occlusion import METHODS

        if method not in METHODS:
            raise ValueError(f"unknown cap-intersection method {method!r} ({', '.join(METHODS)})")
        if self.deferred:
            self.occluders.method = method
            if self.props is not None:
                self.props.method = method

    @property
    def light(self) -> str:
        """The light cone's axis of the occluder passes: "dominant" or "sun" ([shadows] light)."""
        return self._light if self.deferred else self.scene.shadows.light

    def set_light(self, light: str) -> None:
        """"dominant": each pixel's dominant direction from the lightmap; "sun": the sun's."""
        from baker.scene import SHADOW_LIGHTS

        if light not in SHADOW_LIGHTS:
            raise ValueError(f"unknown shadow light {light!r} ({', '.join(SHADOW_LIGHTS)})")
        if light == "sun" and self.scene.sun is None:
            raise ValueError("the light cone can follow the sun only in a scene with a [sun]")
        self._light = light
        axis = None if light == "dominant" else np.asarray(self.scene.sun.direction, np.float64)
        if self.deferred:
            self.occluders.light = axis
            if self.props is not None:
                self.props.light = axis

    def set_shadows(self, on: bool) -> None:
        if self.deferred:
            self.occluders.enabled = bool(on)
            if self.props is not None:
                self.props.enabled = bool(on)

    def render(self, frame: Frame, display: bool = True, hook: PassHook | None = None) -> None:
        """Run the scene passes (and the display passes unless display=False) in order."""
        if self.deferred and self.occluder_source is not None:
            rows = self.occluder_source(frame.time)
            self.occluders.set_rows(rows)
            self.characters.set_rows(rows)
        if self.props is not None:
            placements = self.prop_source(frame.time)
            self.props.set_placements(placements)
            self.prop_meshes.set_placements(placements)
            if "prop_boxes" in self._debug_passes:
                self._debug_passes["prop_boxes"].placements = placements
        for p in self.passes if display else self.scene_passes:
            with hook(p.name) if hook else contextlib.nullcontext():
                p.render(frame)

    def read_radiance(self) -> np.ndarray:
        """The linear radiance target -> (h, w, 3) float32, row 0 = top of the picture."""
        w, h = self.targets.size
        data = np.frombuffer(self.targets.radiance.read(), np.float32).reshape(h, w, 4)
        return np.ascontiguousarray(data[::-1, :, :3])  # GL row 0 is the bottom

    def read_output(self, frame: Frame) -> np.ndarray:
        """frame.output -> (h, w, 3) uint8, row 0 = top."""
        w, h = frame.size
        data = np.frombuffer(frame.output.read(viewport=(0, 0, w, h), components=3), np.uint8)
        return np.ascontiguousarray(data.reshape(h, w, 3)[::-1])

    def _offscreen_output(self, size: tuple[int, int]) -> moderngl.Framebuffer:
        if self._output is None or self._output.size != size:
            self._release_output()
            self._output = self.ctx.framebuffer([self.ctx.renderbuffer(size, 4)])
        return self._output

    def _release_output(self) -> None:
        if self._output is not None:
            attachments = self._output.color_attachments
            release_framebuffer(self._output)
            for att in attachments:
                att.release()
            self._output = None

    def release(self) -> None:
        for p in self.passes:
            p.release()
        if self._seams is not None and not self.seam_view:
            self._seams.release()
        for p in self._debug_passes.values():
            if p not in self.passes:
                p.release()
        if self._fxaa is not None and self._fxaa not in self.passes:
            self._fxaa.release()
        self._release_output()
        self.targets.release()
        self.resources.release()
        self.probes.release()
