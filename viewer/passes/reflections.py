"""The reflection probes on the GPU (docs/reflections.md; shaders/include/reflections.glsl, docs/reflections.md).

Each baked probe (baker/reflections.py BakedProbe) becomes one RGB16F 2D texture whose mip levels
are its prefiltered octahedral levels (trilinear: LINEAR_MIPMAP_LINEAR, clamp to edge), bound to
PROBE_UNIT + i. The lightmap pass's ad+probes programs are built with PROBES and PROBE_COUNT and
read them there: the probes share the pass's material and lightmap fetches (the specular they
replace needs S(v), the pair and the normal-mapped normal, all of which that shader already has).
A separate full-screen pass would need a G-buffer with roughness and F0 besides, and fetch it all
again: on llvmpipe that is about a second lighting pass against the 1.2x budget (docs/reflections.md).

`uniforms(sun_in_pair)`: the probes' boxes (parallax and influence), lods and irradiance SH, in
blend order (baker/reflections.py blend_order: the smallest influence box first); with the sun inside the pair
(no sun layer) each probe's irradiance includes the sun's direct share seen from its point, as
the lightmap's does, so the normalisation compares like with like.
"""

from __future__ import annotations

import moderngl
import numpy as np

from baker.reflections import ReflectionSet, blend_order, irradiance_luminance, stored_bytes
from viewer.shaders import set_uniforms
from viewer.shading import PROBE_DISTANCE_ROUGHNESS, PROBE_HIGHLIGHT, PROBE_NORM_AT_R, PROBE_NORM_RANGE, PROBE_ROUGHNESS_FADE

PROBE_UNIT = 12  # texture units PROBE_UNIT .. PROBE_UNIT + 3 (the lightmap pass uses 0 .. 8)


class ReflectionProbes:
    """GPU textures and uniforms of a bake's reflection probes; `count` 0 when it has none."""

    def __init__(self, ctx: moderngl.Context, refl: ReflectionSet | None) -> None:
        self.ctx = ctx
        self.refl = refl if refl is not None else ReflectionSet()
        self.highlight = tuple(PROBE_HIGHLIGHT)  # the pair's highlight kept under a probe, roughness 0 and 1
        self.norm = tuple(PROBE_NORM_RANGE)  # the normalisation's clamp; (1, 1) turns it off
        self.norm_at_r = PROBE_NORM_AT_R  # the normalisation along the reflection vector, else at the normal
        self.fade = tuple(PROBE_ROUGHNESS_FADE)  # the roughness over which the probes' share fades out
        self.distance_roughness = PROBE_DISTANCE_ROUGHNESS  # the lookup's roughness x min(1, t / l)
        self.nested = True  # overlapping probes nest, the smallest influence box first (else they average)
        self.order = blend_order(self.refl.probes)  # textures and uniforms in blend order
        self.textures: list[moderngl.Texture] = []
        for probe in (self.refl.probes[i] for i in self.order):
            levels = probe.levels
            n = levels[0].shape[0]
            tex = ctx.texture((n, n), 3, np.ascontiguousarray(levels[0], np.float16).tobytes(), dtype="f2")
            tex.build_mipmaps(0, len(levels) - 1)  # allocates the chain; each level replaced below
            for m, lv in enumerate(levels[1:], start=1):
                tex.write(np.ascontiguousarray(lv, np.float16).tobytes(), level=m)
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            self.textures.append(tex)

    def _ordered(self, subset=None) -> list:
        """The probes in blend order, or those at the positions `subset` of that order."""
        return [self.refl.probes[self.order[k]] for k in (range(self.count) if subset is None else subset)]

    @property
    def count(self) -> int:
        return len(self.textures)

    @property
    def everything(self) -> tuple[int, ...]:
        return tuple(range(self.count))

    def reaching(self, bounds, min_roughness: float) -> tuple[int, ...]:
        """The positions (in blend order) of the probes that can reach a mesh: bounds (2, 3) its box,
        min_roughness the least roughness its material is drawn with. () where that roughness is past
        the fade (the probes' share is 0 there), else those whose influence box, grown by its blend,
        meets the mesh's box (a probe's weight is 0 beyond). Drawing the mesh with just these gives
        the same pixels: a probe of weight 0 adds nothing and takes no share."""
        if float(min_roughness) >= float(self.fade[1]):
            return ()
        if bounds is None:
            return self.everything
        lo, hi = np.asarray(bounds[0]), np.asarray(bounds[1])
        out = []
        for k, probe in enumerate(self._ordered()):
            ilo, ihi = probe.influence()
            if np.all(lo <= ihi + probe.blend) and np.all(hi >= ilo - probe.blend):
                out.append(k)
        return tuple(out)

    def defines(self, subset=None) -> dict:
        return {"PROBES": 1, "PROBE_COUNT": self.count if subset is None else len(subset)}

    def units(self, subset=None) -> dict[str, int]:
        n = self.count if subset is None else len(subset)
        return {f"u_probe_map{j}": PROBE_UNIT + j for j in range(n)}

    def uniforms(self, sun_in_pair: bool, subset=None) -> dict:
        ps = self._ordered(subset)
        if not ps:
            return {}
        irr = np.concatenate([irradiance_luminance(p.sh + (p.sun_sh if sun_in_pair else 0)) for p in ps])
        return {"u_probe_pos": np.array([p.position for p in ps], np.float32),
                "u_probe_min": np.array([p.box_min for p in ps], np.float32),
                "u_probe_max": np.array([p.box_max for p in ps], np.float32),
                "u_probe_imin": np.array([p.influence()[0] for p in ps], np.float32),
                "u_probe_imax": np.array([p.influence()[1] for p in ps], np.float32),
                "u_probe_blend": np.array([p.blend for p in ps], np.float32),
                "u_probe_lods": np.array([len(p.levels) - 1 for p in ps], np.float32),
                "u_probe_irr": irr.astype(np.float32)}

    def use_textures(self, subset=None) -> None:
        """Bind the textures of `subset` (positions in blend order; None: all) to PROBE_UNIT + j."""
        for j, k in enumerate(range(self.count) if subset is None else subset):
            self.textures[k].use(PROBE_UNIT + j)

    def bind(self, prog: moderngl.Program, sun_in_pair: bool, subset=None) -> None:
        """Bind the textures and write the uniforms the program has (the highlight and the clamp
        are optimised out of a program without probes); `subset` as use_textures."""
        self.use_textures(subset)
        knobs = {"u_probe_highlight": tuple(map(float, self.highlight)), "u_probe_norm": tuple(map(float, self.norm)),
                 "u_probe_rough": tuple(map(float, self.fade)), "u_probe_norm_at_r": float(self.norm_at_r),
                 "u_probe_distance_roughness": float(self.distance_roughness), "u_probe_nested": float(self.nested)}
        set_uniforms(prog, {**self.uniforms(sun_in_pair, subset), **{k: v for k, v in knobs.items() if k in prog}})

    def gpu_bytes(self) -> int:
        """Bytes as uploaded (RGB16F, every level)."""
        return sum(stored_bytes(p) for p in self.refl.probes)

    def release(self) -> None:
        for tex in self.textures:
            tex.release()
        self.textures.clear()
