"""Lighting from the baked lightmaps into the linear radiance target (shaders/lightmap.glsl).

One program per shading variant (baker/variant.py), compiled on first use; `variant` picks the
one `render` draws with, so switching variants costs nothing after the first frame in each.

With `depth_prepass` (the default) the meshes are first drawn depth-only (shaders/depth.glsl) and
then shaded with an EQUAL depth test: every pixel runs the lighting shader once, as a deferred
G-buffer would, instead of once per overlapping surface. The vertex shaders compute gl_Position
with the same expression, so the two passes produce the same depths (GLSL `invariant`).

Materials (glTF 2.0 §3.9.4, §3.9.5), per draw:
  doubleSided false  back faces culled (counter-clockwise is the front: the loader flips the
                     winding of mirroring nodes); true: drawn, the normal frame flipped toward the
                     viewer in the shader (gl_FrontFacing).
  alphaMode OPAQUE   alpha ignored; the programs without discard (no cost on scenes without masks).
  alphaMode MASK     coverage = alpha x texture alpha x COLOR_0.a; a hole where coverage < alphaCutoff.
  alphaMode BLEND    screen-door transparency: a hole where coverage <= the 4x4 ordered-dither
                     threshold of the pixel (include/alpha.glsl, twin `bayer_threshold`), so each
                     aligned 4x4 block keeps round(16 coverage) pixels and its mean is the blend
                     coverage x surface + (1 - coverage) x background, to 1/32 in coverage; no
                     sorting, and it works in the deferred path, whose G-buffer holds one surface
                     per pixel. The price: a visible 4-pixel pattern at ssaa 1, averaged out by a
                     shot's box filter exactly at ssaa 4 (a pixel's worst error 1-2% of
                     |front - behind| from the 1/16 steps), to 6-26% at ssaa 3; the image mean is
                     off by the rounding of coverage to k/16 (0.5 exact, 0.3 -> 5/16: 3.5% of the
                     radiance in the measured case, 0.1 -> 2/16: 16%); and what shows through is
                     not tinted by the surface (coloured glass stays uncoloured). Measured at 96 px
                     in tests/test_viewer_alpha.py::test_blend_shot_is_the_blend_of_its_16th.
MASK and BLEND draws use the ALPHA_TEST program variants: in the depth pre-pass, whose holes the
EQUAL test then keeps out of the lighting (and the G-buffer, the direction target the occluder
passes read included); without the pre-pass in the lighting programs themselves. Holes follow the
mipmapped alpha, so thin cut-outs thin out with distance.

The sun layer (a variant's +sun; `sun_encoding`): the programs built with SUN_LAYER read
the base's maps without the sun (viewer.shading.layer_maps) and shade the sun per pixel times its
mask (include/sun.glsl); programs are kept per (variant, encoding), so switching costs nothing
after the first frame in each.

With `deferred` it is the deferred path's G-buffer pass ("gbuffer"): the same programs built with
DEFERRED write emission to the radiance target and the lighting's ambient and directional parts,
the normal and the direction to the G-buffer (viewer/frame.py GBuffer); the occluder passes dim
the parts and the lighting pass (viewer/passes/lighting.py) adds them to the radiance.

`debug` (walk's debug views, viewer/passes/debug.py DebugView) switches to the programs built with
DEBUG_VIEW: the parts weighed, or a display colour instead of the lighting. They are programs of
their own, so the lighting programs stay as they are when no debug view is on.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import moderngl
import numpy as np

from baker.variant import Base, Variant
from viewer.frame import GBUFFER, Frame
from viewer.resources import SceneResources
from viewer.shaders import load_program, set_uniforms
from viewer.shading import layer_maps

# texture units
BASE_COLOR_UNIT = 0
NORMAL_UNIT = 1
METALLIC_ROUGHNESS_UNIT = 2
SPEC_LUT_UNIT = 3
LIGHTMAP_UNIT = 4  # the variant's lightmaps take this unit and the ones after it

# base -> (program define, sampler uniform of each of MODE_MAPS[base] in order); +probes adds
# PROBES (viewer/passes/reflections.py)
PROGRAMS = {
    Base.FLAT: ("MODE_FLAT", ("u_irradiance",)),
    Base.SH: ("MODE_SH", ("u_lightmap",)),
    Base.DOMINANT: ("MODE_DOMINANT", ("u_irradiance", "u_direction")),
    Base.AD: ("MODE_AD", ("u_ambient", "u_directional", "u_direction")),
    Base.AD_UNFILTERED: ("MODE_AD", ("u_ambient", "u_directional", "u_direction")),
}
USES_NORMAL_MAP = {b: b is not Base.FLAT for b in PROGRAMS}
USES_SPEC_LUT = {b: b is not Base.DOMINANT for b in PROGRAMS}


BAYER4 = np.array([[0, 8, 2, 10], [12, 4, 14, 6], [3, 11, 1, 9], [15, 7, 13, 5]])  # include/alpha.glsl


def bayer_threshold(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """BLEND's dither threshold at GL window pixel (x, y) (origin bottom left): (b + 0.5) / 16."""
    return (BAYER4[np.asarray(y) & 3, np.asarray(x) & 3] + 0.5) / 16.0


def alpha_uniforms(mat) -> dict:
    """The ALPHA_TEST variant's uniforms for a GpuMaterial."""
    return {"u_alpha": mat.alpha, "u_alpha_cutoff": mat.alpha_cutoff,
            "u_alpha_dither": 1.0 if mat.alpha_mode == "BLEND" else 0.0}


@dataclass
class _ModeProgram:
    prog: moderngl.Program
    vaos: list[tuple[moderngl.VertexArray, int]]  # (VAO, material index) per mesh
    textures: list[tuple[int, moderngl.Texture]]  # (unit, lightmap)
    alpha_prog: moderngl.Program | None = None  # ALPHA_TEST variant (no pre-pass, MASK/BLEND meshes only)
    # ad+probes: per subset of the probes (positions in blend order) other than all of them, its
    # program and its VAOs by mesh index, made when a mesh first needs it (LightmapPass._probe_vao)
    variants: dict = field(default_factory=dict)


class LightmapPass:
    """Clears radiance + depth, draws every atlas mesh shaded in `variant` (+ emission)."""

    name = "lightmap"
    reads = ()
    writes = ("radiance", "depth")

    def __init__(self, ctx: moderngl.Context, resources: SceneResources, variant: Variant | None = None,
                 depth_prepass: bool = True, deferred: bool = False, sun=None, sun_encoding: str | None = None,
                 probes=None) -> None:
        """sun: the scene's baker.scene.Sun (the sun layer's direction and irradiance; a variant
        with +sun needs it and a bake that holds the layer); probes: the bake's
        viewer.passes.reflections.ReflectionProbes, which the +probes programs read."""
        from baker.sunmask import DEFAULT_ENCODING, check_encoding

        self.ctx = ctx
        self.res = resources
        self.sun = sun
        self.sun_encoding = check_encoding(sun_encoding or DEFAULT_ENCODING)
        self.depth_prepass = depth_prepass
        self.deferred = deferred
        if deferred:
            self.name = "gbuffer"
            self.writes = ("radiance", "depth", *GBUFFER)
        tested = [resources.materials[m.material].alpha_tested for m in resources.meshes]
        self.depth_prog = load_program(ctx, "depth")
        self.depth_alpha_prog = load_program(ctx, "depth", {"ALPHA_TEST": 1}) if any(tested) else None
        if self.depth_alpha_prog is not None:
            set_uniforms(self.depth_alpha_prog, {"u_base_color_texture": BASE_COLOR_UNIT})
        self.depth_vaos = [resources.vertex_array(self.depth_alpha_prog if t else self.depth_prog, m)
                           for m, t in zip(resources.meshes, tested, strict=True)]
        self._programs: dict[tuple, _ModeProgram] = {}
        self.debug = None  # a viewer.passes.debug.DebugView, or None: the lighting programs
        self.lightmap_size = (1, 1)  # atlas (W, H) texels, for the texel checker (Renderer sets it)
        self.probes = probes  # owned by the Renderer
        self._reaching: dict[tuple, tuple[int, ...]] = {}  # (mesh index, probes' fade) -> its probe subset
        self.variant = Variant() if variant is None else variant
        self.program(self.variant)

    def _key(self, variant: Variant) -> tuple:
        return (variant, self.sun_encoding if variant.sun else None, self.debug is not None)

    def _load(self, variant: Variant, alpha_test: bool, subset=None) -> moderngl.Program:
        define, samplers = PROGRAMS[variant.base]
        defines = {define: 1}
        if variant.sun:
            defines["SUN_LAYER"] = 1
            if self.sun_encoding == "distance":
                defines["SUN_DISTANCE"] = 1
            samplers = (*samplers, "u_sun_mask")
        if self.deferred:
            defines["DEFERRED"] = 1
        if alpha_test:
            defines["ALPHA_TEST"] = 1
        if self.debug is not None:
            defines["DEBUG_VIEW"] = 1
        if variant.probes:
            defines.update(self.probes.defines(subset) if self.probes is not None else {"PROBES": 1, "PROBE_COUNT": 0})
        prog = load_program(self.ctx, "lightmap", defines)
        units = {"u_base_color_texture": BASE_COLOR_UNIT, "u_metallic_roughness": METALLIC_ROUGHNESS_UNIT}
        if USES_NORMAL_MAP[variant.base]:
            units["u_normal_texture"] = NORMAL_UNIT
        if USES_SPEC_LUT[variant.base]:
            units["u_spec_lut"] = SPEC_LUT_UNIT
        for k, sampler in enumerate(samplers):
            units[sampler] = LIGHTMAP_UNIT + k
        if variant.probes and self.probes is not None:
            units.update(self.probes.units(subset))
        set_uniforms(prog, units)
        if variant.sun:
            set_uniforms(prog, {"u_sun_direction": np.asarray(self.sun.direction, np.float32),
                                "u_sun_irradiance": np.asarray(self.sun.irradiance, np.float32)})
        return prog

    def program(self, variant: Variant) -> _ModeProgram:
        """variant's program(s), VAOs and lightmaps (made, and the maps uploaded, on first use)."""
        key = self._key(variant)
        mp = self._programs.get(key)
        if mp is not None:
            return mp
        names = layer_maps(variant, self.sun_encoding)
        maps = self.res.mode_textures(variant, self.sun_encoding)
        textures = [(LIGHTMAP_UNIT + k, maps[name]) for k, name in enumerate(names)]
        prog = self._load(variant, False)
        tested = [self.res.materials[m.material].alpha_tested for m in self.res.meshes]
        alpha_prog = self._load(variant, True) if any(tested) and not self.depth_prepass else None
        vaos = [(self.res.vertex_array(alpha_prog if t and alpha_prog is not None else prog, m), m.material)
                for m, t in zip(self.res.meshes, tested, strict=True)]
        mp = _ModeProgram(prog, vaos, textures, alpha_prog)
        self._programs[key] = mp
        return mp

    def configure(self, variant: Variant, encoding: str, debug) -> None:
        """Draw `variant` with the sun mask in `encoding`, or the debug view `debug` (a
        viewer.passes.debug.DebugView, None: the lighting); its programs are made on first use."""
        from baker.sunmask import check_encoding

        old = (self.variant, self.sun_encoding, self.debug)
        self.variant, self.sun_encoding, self.debug = variant, check_encoding(encoding), debug
        try:
            self.program(variant)
        except BaseException:
            self.variant, self.sun_encoding, self.debug = old
            raise

    def _probe_vao(self, mp: _ModeProgram, i: int, vao, mat, frame_values: dict, ready: set):
        """ad+probes: mesh i's VAO in the program of just the probes that can reach it (its box and
        its material's least roughness: ReflectionProbes.reaching), those probes' textures bound. A
        wall past the roughness fade, or a mesh outside every influence box, is drawn with no probe
        lookups at all (llvmpipe runs both sides of a branch, so the fade's early exit saves it nothing)."""
        key = (i, tuple(self.probes.fade))
        if key not in self._reaching:
            self._reaching[key] = self.probes.reaching(self.res.meshes[i].bounds, mat.min_roughness)
        subset = self._reaching[key]
        if subset == self.probes.everything:
            self.probes.use_textures()
            return vao
        if subset not in mp.variants:
            mp.variants[subset] = (self._load(self.variant, False, subset), {})
        prog, vaos = mp.variants[subset]
        if i not in vaos:
            vaos[i] = self.res.vertex_array(prog, self.res.meshes[i])
        if subset not in ready:  # once per frame: this frame's values
            set_uniforms(prog, frame_values)
            self.probes.bind(prog, sun_in_pair=not self.variant.sun, subset=subset)
            ready.add(subset)
        self.probes.use_textures(subset)
        return vaos[i]

    def _cull(self, mat) -> None:
        if mat.double_sided:
            self.ctx.disable(moderngl.CULL_FACE)
        else:
            self.ctx.enable(moderngl.CULL_FACE)

    def render(self, frame: Frame) -> None:
        mp = self.program(self.variant)
        uses_normal = USES_NORMAL_MAP[self.variant.base]
        fbo = frame.targets.gbuffer.fbo if self.deferred else frame.targets.radiance_fbo
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        self.ctx.front_face = "ccw"  # glTF: counter-clockwise is the front
        self.ctx.cull_face = "back"
        materials = self.res.materials
        if self.depth_prepass:
            self.ctx.depth_func = "<"
            _color_mask(fbo, False)
            for prog in (self.depth_prog, self.depth_alpha_prog):
                if prog is not None:
                    set_uniforms(prog, {"u_view_proj": frame.view_proj})
            for vao, gm in zip(self.depth_vaos, self.res.meshes, strict=True):
                mat = materials[gm.material]
                self._cull(mat)
                if mat.alpha_tested:
                    mat.texture.use(BASE_COLOR_UNIT)
                    set_uniforms(self.depth_alpha_prog, alpha_uniforms(mat))
                vao.render(moderngl.TRIANGLES)
            _color_mask(fbo, True)
            self.ctx.depth_func = "=="  # only the depths laid down: a MASK's holes stay out
        else:
            self.ctx.depth_func = "<"
        for unit, tex in mp.textures:
            tex.use(unit)
        if USES_SPEC_LUT[self.variant.base]:
            self.res.spec_lut.use(SPEC_LUT_UNIT)
        frame_values = {"u_view_proj": frame.view_proj, "u_eye": np.asarray(frame.view.position, np.float32)}
        if self.debug is not None:
            frame_values.update({"u_parts": np.asarray(self.debug.parts, np.float32), "u_debug": self.debug.code,
                                 "u_lightmap_size": np.asarray(self.lightmap_size, np.float32)})
        for prog in (mp.prog, mp.alpha_prog):
            if prog is not None:
                set_uniforms(prog, frame_values)
                if self.variant.probes and self.probes is not None:
                    self.probes.bind(prog, sun_in_pair=not self.variant.sun)
        probes = self.variant.probes and self.probes is not None and self.probes.count > 0
        ready: set = set()
        for i, (vao, mat_index) in enumerate(mp.vaos):
            mat = materials[mat_index]
            if probes and vao.program is not mp.alpha_prog:
                vao = self._probe_vao(mp, i, vao, mat, frame_values, ready)
            self._cull(mat)
            mat.texture.use(BASE_COLOR_UNIT)
            mat.metallic_roughness.use(METALLIC_ROUGHNESS_UNIT)
            values = {"u_base_color": mat.base_color, "u_emission": mat.emission,
                      "u_roughness": mat.roughness, "u_metallic": mat.metallic, "u_specular": mat.specular,
                      "u_specular_color": mat.specular_color}
            if uses_normal:
                mat.normal_texture.use(NORMAL_UNIT)
                values["u_normal_scale"] = mat.normal_scale
            prog = vao.program
            if prog is mp.alpha_prog:
                values.update(alpha_uniforms(mat))
            set_uniforms(prog, values)
            vao.render(moderngl.TRIANGLES)
        self.ctx.disable(moderngl.CULL_FACE)

    def release(self) -> None:
        for vao in self.depth_vaos:
            vao.release()
        self.depth_prog.release()
        if self.depth_alpha_prog is not None:
            self.depth_alpha_prog.release()
        for mp in self._programs.values():
            for vao, _ in mp.vaos:
                vao.release()
            mp.prog.release()
            for prog, vaos in mp.variants.values():
                for vao in vaos.values():
                    vao.release()
                prog.release()
            if mp.alpha_prog is not None:
                mp.alpha_prog.release()
        self._programs.clear()


def _color_mask(fbo: moderngl.Framebuffer, on: bool) -> None:
    """Write every channel of every colour attachment (on) or none."""
    mask = (on,) * 4
    n = len(fbo.color_attachments)
    fbo.color_mask = mask if n == 1 else (mask,) * n
