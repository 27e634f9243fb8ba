"""The reflection probes on the GPU (issue #19; shaders/include/reflections.glsl, docs/reflections.md).

Each baked probe (baker/reflections.py BakedProbe) becomes one RGB16F 2D texture whose mip levels
are its prefiltered octahedral levels (trilinear: LINEAR_MIPMAP_LINEAR, clamp to edge), bound to
PROBE_UNIT + i. The lightmap pass's ad+probes programs are built with PROBES and PROBE_COUNT and
read them there: the probes share the pass's material and lightmap fetches (the specular they
replace needs S(v), the pair and the normal-mapped normal, all of which that shader already has).
A separate full-screen pass would need a G-buffer with roughness and F0 besides, and fetch it all
again: on llvmpipe that is about a second lighting pass against the 1.2x budget (docs/reflections.md).

`uniforms(sun_in_pair)`: the probes' boxes, lods and irradiance SH; with the sun inside the pair
(no sun layer) each probe's irradiance includes the sun's direct share seen from its point, as
the lightmap's does, so the normalisation compares like with like.
"""

from __future__ import annotations

import moderngl
import numpy as np

from baker.reflections import ReflectionSet, irradiance_luminance, stored_bytes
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
        self.textures: list[moderngl.Texture] = []
        for probe in self.refl.probes:
            levels = probe.levels
            n = levels[0].shape[0]
            tex = ctx.texture((n, n), 3, np.ascontiguousarray(levels[0], np.float16).tobytes(), dtype="f2")
            tex.build_mipmaps(0, len(levels) - 1)  # allocates the chain; each level replaced below
            for m, lv in enumerate(levels[1:], start=1):
                tex.write(np.ascontiguousarray(lv, np.float16).tobytes(), level=m)
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            self.textures.append(tex)

    @property
    def count(self) -> int:
        return len(self.textures)

    def defines(self) -> dict:
        return {"PROBES": 1, "PROBE_COUNT": self.count}

    def units(self) -> dict[str, int]:
        return {f"u_probe_map{i}": PROBE_UNIT + i for i in range(self.count)}

    def uniforms(self, sun_in_pair: bool) -> dict:
        if not self.count:
            return {}
        ps = self.refl.probes
        irr = np.concatenate([irradiance_luminance(p.sh + (p.sun_sh if sun_in_pair else 0)) for p in ps])
        return {"u_probe_pos": np.array([p.position for p in ps], np.float32),
                "u_probe_min": np.array([p.box_min for p in ps], np.float32),
                "u_probe_max": np.array([p.box_max for p in ps], np.float32),
                "u_probe_blend": np.array([p.blend for p in ps], np.float32),
                "u_probe_lods": np.array([len(p.levels) - 1 for p in ps], np.float32),
                "u_probe_irr": irr.astype(np.float32)}

    def bind(self, prog: moderngl.Program, sun_in_pair: bool) -> None:
        """Bind the textures and write the uniforms the program has (the highlight and the clamp
        are optimised out of a program without probes)."""
        for i, tex in enumerate(self.textures):
            tex.use(PROBE_UNIT + i)
        knobs = {"u_probe_highlight": tuple(map(float, self.highlight)), "u_probe_norm": tuple(map(float, self.norm)),
                 "u_probe_rough": tuple(map(float, self.fade)), "u_probe_norm_at_r": float(self.norm_at_r),
                 "u_probe_distance_roughness": float(self.distance_roughness)}
        set_uniforms(prog, {**self.uniforms(sun_in_pair), **{k: v for k, v in knobs.items() if k in prog}})

    def gpu_bytes(self) -> int:
        """Bytes as uploaded (RGB16F, every level)."""
        return sum(stored_bytes(p) for p in self.refl.probes)

    def release(self) -> None:
        for tex in self.textures:
            tex.release()
        self.textures.clear()
