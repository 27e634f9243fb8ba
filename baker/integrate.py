"""Monte Carlo integration of incident radiance into L2 SH per texel (embreex rays).

Light paths, per texel:
  direct  sun (a cone of the sun's angular diameter, shadow rays), KHR punctual lights and
          emissive triangles (next-event estimation: area sampling + shadow rays);
  gather  stratified uniform-hemisphere rays; a miss sees the sky, a front-face hit sees
          albedo/pi x the irradiance that the previous pass stored at the hit's lightmap texel.
Pass 0 gathers only the sky; pass k adds the k-th diffuse bounce, so `bounces` = B needs B + 1
gather passes over the same irradiance map (the classic iterative lightmap gather).

Surfaces seen from behind (docs/gltf.md):
  one-sided (glTF doubleSided false)  the back is no surface: a gather ray that hits it carries
          nothing (black, absorbing) and every ray stops there (opaque to shadow rays too): never
          the front's light. A back face hit within PUSH_RADIUS texels (or of a closed mesh, at
          any distance) counts towards the texel's backface fraction (> BACKFACE_REJECT: the
          texel is inside or behind geometry, rejected and filled from its neighbours), after
          baker/texels.push_out has moved the samples that lie just behind walls in front of them.
          The Mitsuba reference's one-sided `diffuse` does the same (black, opaque).
  double-sided  the back is a real, opaque surface with light of its own. baker/sides.py splits
          every open double-sided mesh into a front and a back copy with texels each, gathered
          over their own hemispheres; the tracer sees only the front copy (Triangles.traced), and
          a gather or probe ray that hits its back reads the back copy's texels at the same point
          (Triangles.twin_uv1): a leaf lit from behind bounces its back's light, and a wall's
          sunlit front never shows through its back. A closed double-sided mesh (exporters mark
          every material double-sided) is not split: its back is its inside, and a ray that hits
          it reads nothing (black), as the back of a solid. Back faces of double-sided triangles
          do not count as inside unless their mesh is closed (no push-out, no rejection).
Alpha: every ray goes through baker.tracer.Tracer, which passes MASK holes and BLEND's stochastic
transmission (its docstring); a texel on a cut-out part of a surface is baked like any other (a
point in the air: what its opaque neighbours see there, which is what a bilinear lookup at the
cut's edge should read) and stays valid, so dilation and filters need no special case.
The sun's shadow rays start spread over each texel's footprint (_footprint_origins).
All functions here are pure given a `Work` context; `baker.bake` runs them on worker processes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from baker import kernels, sh, sunmask
from baker.geometry import Triangles
from baker.sampling import frame, stratified, to_world, uniform_cone
from baker.scene import Light, Material, Sky, Sun
from baker.texels import PUSH_RADIUS, Texels, texel_world_size
from baker.tracer import Tracer

BACKFACE_REJECT = 0.1  # a texel whose gather rays see more back faces than this is inside geometry


@dataclass
class Work:
    """Everything a worker needs; inherited by fork, the tracer is built once per process."""

    tris: Triangles
    texels: Texels
    materials: list[Material]
    sun: Sun | None
    sky: Sky | None
    lights: list[Light]
    samples: int
    light_samples: int
    eps: float  # ray origin offset along the face normal, metres
    seed: int
    sun_samples: int = 128  # sun rays per texel (baker/sunmask.py)
    tracer: Tracer | None = None
    _near: np.ndarray | None = None
    _push: tuple | None = None
    _axes: tuple | None = None

    def get_tracer(self) -> Tracer:
        if self.tracer is None:
            self.tracer = self.tris.tracer()
        return self.tracer

    def push_maps(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pushed texels for shade_gather: push_id (H, W) int32 (a (0, 0) map when none),
        wall (P, 4) f32, donor (P,) int64 flat lightmap index (baker.texels.push_out)."""
        if self._push is None:
            tx = self.texels
            if tx.pushed is None or not tx.pushed.any() or tx.donor is None or tx.wall is None:
                self._push = (np.zeros((0, 0), np.int32), np.zeros((0, 4), np.float32), np.zeros(0, np.int64))
            else:
                w, h = tx.size
                ids = np.nonzero(tx.pushed)[0]
                pid = np.full(h * w, -1, np.int32)
                pid[tx.index[ids]] = np.arange(len(ids), dtype=np.int32)
                self._push = (pid.reshape(h, w), np.ascontiguousarray(tx.wall[ids], np.float32),
                              np.ascontiguousarray(tx.donor[ids], np.int64))
        return self._push

    def texel_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """(T, 3) world step of one lightmap texel along u and along v on each triangle (zero on
        triangles degenerate in the lightmap)."""
        if self._axes is None:
            w, h = self.texels.size
            p = self.tris.positions.astype(np.float64)
            uv = self.tris.uv1.astype(np.float64) * [w, h]
            e = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], 2)  # (T, 3, 2)
            m = np.stack([uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]], 2)  # (T, 2, 2): columns = uv edges
            det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
            ok = np.abs(det) > 1e-12
            inv = np.zeros_like(m)
            inv[ok] = np.linalg.inv(m[ok])
            axes = np.einsum("tcj,tji->tci", e, inv)  # (T, 3, 2): dP/du, dP/dv
            self._axes = (axes[:, :, 0].astype(np.float32), axes[:, :, 1].astype(np.float32))
        return self._axes

    def footprint_reach(self) -> np.ndarray:
        """(T,) metres: how far a texel's square reaches from its centre at most, per triangle."""
        du, dv = self.texel_axes()
        return 0.5 * (np.linalg.norm(du, axis=1) + np.linalg.norm(dv, axis=1))

    def near(self, sl: slice) -> np.ndarray:
        """(n,) metres: a one-sided back face this close to texels[sl] means the texel is inside
        or behind geometry (PUSH_RADIUS lightmap texels of its triangle)."""
        if self._near is None:
            self._near = (PUSH_RADIUS * texel_world_size(self.tris, self.texels.size)).astype(np.float32)
        return self._near[self.texels.triangle[sl]]


@dataclass
class Result:
    """Per texel of a chunk: sh (n, 9, 3) radiance coefficients, irradiance (n, 3) at the shading
    normal, backface (n,) fraction of gather rays that hit a back face. The direct pass also
    returns the sun's share of sh and irradiance (sun_sh, sun_e: the sun layer leaves them out of
    the maps), its visibility per sub-cell of the texel, sun_sub (n, SUBDIV^2), and sun_t (n,)
    the mean distance of the blocked sun rays (NaN: none blocked) (baker/sunmask.py)."""

    sh: np.ndarray
    irradiance: np.ndarray
    backface: np.ndarray | None = None
    sun_sh: np.ndarray | None = None
    sun_e: np.ndarray | None = None
    sun_sub: np.ndarray | None = None
    sun_t: np.ndarray | None = None


def _origins(w: Work, sl: slice) -> np.ndarray:
    return w.texels.position[sl] + w.texels.face_normal[sl] * w.eps


def _emitters(w: Work) -> tuple[np.ndarray, np.ndarray]:
    """Emissive triangle ids and their area CDF (normalised)."""
    emis = np.array([m.emission.max() > 0 for m in w.materials] or [False])
    emis = emis[w.tris.material] & (w.tris.area > 0)
    if w.tris.back is not None:  # emitters emit from their front only, as before the split (baker/sides.py)
        emis &= ~w.tris.back
    ids = np.nonzero(emis)[0]
    cdf = np.cumsum(w.tris.area[ids].astype(np.float64))
    return ids, cdf / cdf[-1] if len(ids) else cdf


def direct(w: Work, sl: slice, chunk: int) -> Result:
    """Sun, punctual lights and emissive surfaces with shadow rays, for texels[sl]."""
    tr = w.get_tracer()
    rng = np.random.default_rng([w.seed, 1, chunk])
    o = _origins(w, sl)
    n_s, n_g = w.texels.normal[sl], w.texels.face_normal[sl]
    n = len(o)
    out_sh = np.zeros((n, 9, 3))
    out_e = np.zeros((n, 3))
    k = w.light_samples

    def add(dirs: np.ndarray, weight: np.ndarray, value: np.ndarray, into=(out_sh, out_e)) -> None:
        """dirs (n, k, 3) unit, weight (n, k) incl. visibility, value (3,) or (n, k, 3)."""
        above = np.einsum("nkc,nc->nk", dirs, n_g) > 0
        wv = (weight * above)[..., None] * value
        into[0][:] += np.einsum("nkj,nkc->njc", sh.basis(dirs), wv)
        into[1][:] += np.einsum("nk,nkc->nc", np.maximum(np.einsum("nkc,nc->nk", dirs, n_s), 0), wv)

    sun = None
    if w.sun is not None and w.sun.irradiance.max() > 0:
        sun_sh, sun_e = np.zeros((n, 9, 3)), np.zeros((n, 3))
        half = math.radians(w.sun.angular_diameter_deg) / 2
        cos_max = math.cos(half)
        # directions stratified over the disk, shuffled per texel against the sub-cells of the
        # footprint the origins are spread over (every sub-cell sees the whole disk)
        ks = w.sun_samples
        local = uniform_cone(stratified(rng, n, ks), cos_max)
        local = np.take_along_axis(local, rng.permuted(np.tile(np.arange(ks), (n, 1)), axis=1)[..., None], 1)
        dirs = to_world(local, np.broadcast_to(w.sun.direction, (n, 3)).copy())
        offsets, cells = sunmask.subcell_offsets(rng, n, ks)
        hits = tr.intersect(_footprint_origins(w, sl, o, offsets), dirs.reshape(-1, 3))
        blocked = (hits["geomID"] >= 0).reshape(n, ks)
        above = np.einsum("nkc,nc->nk", dirs, n_g) > 0
        # uniform in the cone: E_sun = L pi sin^2(half) -> weight per sample 2 / (1 + cos_max) / ks
        add(dirs, ~blocked * (2 / (1 + cos_max) / ks), w.sun.irradiance, (sun_sh, sun_e))
        out_sh += sun_sh
        out_e += sun_e
        t = np.where(blocked, hits["tfar"].reshape(n, ks), 0.0)
        with np.errstate(invalid="ignore"):
            t_mean = t.sum(1) / blocked.sum(1)  # NaN where nothing blocked the sun
        sun = (sun_sh, sun_e, sunmask.subcell_means((~blocked & above).astype(np.float64), cells), t_mean)

    for light in w.lights:
        to_l = light.position[None] - o
        d2 = np.maximum(np.einsum("nc,nc->n", to_l, to_l), 1e-12)
        dist = np.sqrt(d2)
        dirs = to_l / dist[:, None]
        vis = ~tr.occluded(o, to_l, np.full(n, 1 - 1e-4))
        fall = _punctual_falloff(light, dirs, dist)
        add(dirs[:, None], (vis * fall / d2)[:, None], light.intensity)

    ids, cdf = _emitters(w)
    if len(ids):
        u = stratified(rng, n, k)
        pick = ids[np.minimum(np.searchsorted(cdf, u[..., 0].ravel()), len(ids) - 1)]
        r1, r2 = rng.random((2, n * k))
        s = np.sqrt(r1)
        p = w.tris.positions[pick]
        q = (1 - s)[:, None] * p[:, 0] + (s * (1 - r2))[:, None] * p[:, 1] + (s * r2)[:, None] * p[:, 2]
        oo = np.repeat(o, k, 0)
        to_q = q - oo
        d2 = np.maximum(np.einsum("nc,nc->n", to_q, to_q), 1e-12)
        dirs = to_q / np.sqrt(d2)[:, None]
        cos_l = -np.einsum("nc,nc->n", dirs, w.tris.face_normal[pick])
        vis = ~tr.occluded(oo, to_q, np.full(len(oo), 1 - 1e-3))
        area = float(w.tris.area[ids].sum())
        le = np.stack([m.emission for m in w.materials])[w.tris.material[pick]]
        weight = (vis * np.maximum(cos_l, 0) / d2 * area / k).reshape(n, k)
        add(dirs.reshape(n, k, 3), weight, le.reshape(n, k, 3))
    if sun is None:
        return Result(out_sh.astype(np.float32), out_e.astype(np.float32))
    return Result(out_sh.astype(np.float32), out_e.astype(np.float32), None,
                  *(np.asarray(a, np.float32) for a in sun))


def _footprint_origins(w: Work, sl: slice, o: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(n*k, 3) shadow-ray origins spread over each texel's square (offsets (n, k, 2) in texels
    from its centre, in its triangle's plane along the lightmap axes), so a texel holds the sun's mean over its footprint rather than
    its value at one point: a sharp shadow edge through a texel then bakes the lit fraction, and
    the bilinear lookup of a sunlit patch keeps the patch's energy (a point sample on the edge
    line is lit or not by chance, half a texel row of patch too much or too little). An origin
    that the sample itself cannot see (the square reaches through a wall or floor) falls back to
    the sample: the footprint never looks past geometry. Only texels whose footprint reaches
    past their push_out clearance (Texels.clearance) pay that visibility ray."""
    tr = w.get_tracer()
    n, k = offsets.shape[:2]
    du, dv = w.texel_axes()
    tri = w.texels.triangle[sl]
    ab = offsets.astype(np.float32)
    jitter = (ab[..., 0:1] * du[tri][:, None] + ab[..., 1:2] * dv[tri][:, None]).reshape(-1, 3)
    base = np.repeat(o.astype(np.float32), k, 0)
    # only footprints that may reach a surface need the test (push_out's clearance, when known)
    reach = w.footprint_reach()[tri] + w.eps
    clear = w.texels.clearance
    test = np.ones(n, bool) if clear is None else clear[sl] <= reach
    rows = np.nonzero(np.repeat(test, k))[0]
    blocked = np.zeros(len(base), bool)
    if len(rows):
        blocked[rows] = tr.occluded(base[rows], jitter[rows], np.full(len(rows), 1.0 + 1e-3))
    return base + jitter * ~blocked[:, None]


def _punctual_falloff(light: Light, dirs: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """glTF KHR_lights_punctual range window and spot cone (smoothstep-free linear form of the spec)."""
    f = np.ones(len(dist))
    if math.isfinite(light.range) and light.range > 0:
        f *= np.clip(1 - (dist / light.range) ** 4, 0, 1) ** 2
    if light.kind == "spot":
        cd = -dirs @ light.direction
        lo, hi = math.cos(light.outer_cone), math.cos(light.inner_cone)
        t = np.clip((cd - lo) / max(hi - lo, 1e-4), 0, 1)
        f *= t * t
    return f


ALBEDO_TAP_BUDGET = 4_000_000  # texture lookups for all triangles' mean albedo together


def _triangle_texture_mean(tris: Triangles, sel: np.ndarray, tex: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Mean of `tex` (H, W, C) over the triangles `sel` at the barycentric taps (p, 3) -> (t, C)."""
    st = np.einsum("pk,tkc->tpc", bary, tris.uv0[sel])  # (t, taps, 2)
    th, tw = tex.shape[:2]
    x = np.floor(st[..., 0] * tw).astype(np.int64) % tw
    y = np.floor(st[..., 1] * th).astype(np.int64) % th
    return tex[y, x].mean(1)


def triangle_materials(tris: Triangles, materials: list[Material], taps: int | None = None,
                       seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean linear albedo (T, 3), roughness (T,) and metallic (T,) of every triangle: factors x
    their textures averaged over `taps` points of the triangle. Bounced light needs only these
    means (tiled detail averages out); a big floor is 2 triangles over many tiles, and 16 taps read
    its wood 5% too dark, so the default spends ALBEDO_TAP_BUDGET lookups (16 to 4096 a triangle)."""
    if taps is None:
        taps = int(np.clip(ALBEDO_TAP_BUDGET // max(len(tris), 1), 16, 4096))
    rng = np.random.default_rng(seed)
    r1, r2 = rng.random((2, taps))
    s = np.sqrt(r1)
    bary = np.stack([1 - s, s * (1 - r2), s * r2], 1)  # uniform points in a triangle
    albedo = np.zeros((len(tris), 3), np.float32)
    rough = np.ones(len(tris), np.float32)
    metal = np.zeros(len(tris), np.float32)
    for mi, m in enumerate(materials):
        sel = tris.material == mi
        if not sel.any():
            continue
        albedo[sel] = m.base_color
        rough[sel] = m.roughness
        metal[sel] = m.metallic
        if m.base_color_texture is not None:
            albedo[sel] *= _triangle_texture_mean(tris, sel, m.base_color_texture, bary)
        mr = getattr(m, "metallic_roughness_texture", None)
        if mr is not None:
            mean = _triangle_texture_mean(tris, sel, mr, bary)
            rough[sel] *= mean[:, 0]
            metal[sel] *= mean[:, 1]
    return albedo, rough, metal


def bounce_albedo(tris: Triangles, materials: list[Material], seed: int = 0) -> np.ndarray:
    """(T, 3) fraction of irradiance a triangle sends on as (diffusely redistributed) radiance x pi,
    under cosine-weighted (diffuse-ish) incidence, with the surface model of baker/brdf.py (glTF 2.0
    Appendix B + KHR_materials_specular): the diffuse base, the albedo weighted by the hemispherical
    mean of (1 - metallic)(1 - max3 F_d) (brdf.hemispherical_diffuse), plus the specular layer's
    hemispherical albedo (brdf.hemispherical_albedo). specularFactor 0 on a dielectric leaves the
    albedo alone; the metal part has no diffuse base.

    The bake's bounces are diffuse: the glossy part is bounced as if it were diffuse. That keeps
    its energy (the path-traced reference sees it) but not its direction."""
    from baker import brdf

    albedo, rough, metal = triangle_materials(tris, materials, seed=seed)
    mats = materials or [None]
    factor = np.array([getattr(m, "specular", 1.0) for m in mats], np.float64)[tris.material]
    colour = np.array([np.broadcast_to(getattr(m, "specular_color", 1.0), 3) for m in mats], np.float64)[tris.material]
    spec = np.asarray(brdf.hemispherical_albedo(rough, metal, albedo, factor, colour), np.float64)
    if spec.ndim == 1:
        spec = spec[:, None]
    base = brdf.hemispherical_diffuse(metal.astype(np.float64), albedo.astype(np.float64), factor, colour)
    return (base + spec).astype(np.float32)


def bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """img (H, W, C), uv (n, 2) in [0, 1] -> (n, C); texel centres at (i + 0.5) / W, clamped."""
    h, w_ = img.shape[:2]
    flat = img.reshape(h * w_, -1)
    x = uv[:, 0] * w_ - 0.5
    y = uv[:, 1] * h - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0)[:, None]
    fy = (y - y0)[:, None]
    x0 = x0.astype(np.int32)
    y0 = y0.astype(np.int32)
    xa, xb = np.clip(x0, 0, w_ - 1), np.clip(x0 + 1, 0, w_ - 1)
    ya, yb = np.clip(y0, 0, h - 1) * w_, np.clip(y0 + 1, 0, h - 1) * w_
    top = flat[ya + xa] * (1 - fx) + flat[ya + xb] * fx
    bottom = flat[yb + xa] * (1 - fx) + flat[yb + xb] * fx
    return (top * (1 - fy) + bottom * fy).reshape(len(uv), *img.shape[2:])


def _texel_frames(w: Work, sl: slice, rng: np.random.Generator) -> np.ndarray:
    """(n, 3, 3) rows (t, b, n): the shading-normal frame of each texel, turned by a random angle
    about the normal (the strata of its pattern do not line up with the tangent frame)."""
    n_s = w.texels.normal[sl].astype(np.float32)
    t, b = frame(n_s)
    phi = rng.random(len(n_s), dtype=np.float32) * np.float32(2 * np.pi)
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    return np.stack([c * t + s * b, c * b - s * t, n_s], 1)


def gather_rays(w: Work, sl: slice, chunk: int, bounce_pass: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The gather rays of texels[sl].

    Every texel has its own stratified uniform-hemisphere pattern: returns origins (n*k, 3),
    world dirs (n, k, 3) and frames (n, 3, 3) (the local pattern is dirs @ frames.T). The pattern's
    azimuths (one jittered row per stratum) are shared by the chunk and turned by each texel's
    random frame; its cos(theta) are jittered per texel (kernels.gather_rays). Turning alone
    is not enough: a chunk that shared the whole pattern gave every sample the same cos(theta) on
    all of its texels, so the light that is symmetric about the normal (a uniform sky, the
    zenith-horizon gradient on a floor) baked one pattern's error on all 1024 texels of a chunk,
    which the gather filter cannot average out (a plane under a uniform sky, 8 samples, seed 0:
    0.825 pi L on every texel, the next chunks 0.976 and 1.082: blocks; tests/test_gather_estimator.py).
    With the cos(theta) jittered per texel, each texel's error given the shared azimuths has mean
    zero and is independent of the others'.
    """
    rng = np.random.default_rng([w.seed, 2, bounce_pass, chunk])
    n, k = len(w.texels.position[sl]), w.samples
    phi = 2 * np.pi * stratified(rng, 1, k)[0, :, 1]  # u1 of the stratified layout: the azimuths
    azimuth = np.ascontiguousarray(np.stack([np.cos(phi), np.sin(phi)], 1), np.float32)
    jitter = rng.random((n, k), dtype=np.float32)  # cos(theta) within each sample's stratum
    frames = _texel_frames(w, sl, rng)
    o, d = kernels.gather_rays(w.texels.position[sl], w.texels.face_normal[sl], frames, azimuth, jitter,
                               np.float32(w.eps))
    return o, d.reshape(n, k, 3), frames


def gather(w: Work, sl: slice, chunk: int, bounce_pass: int, exitant: np.ndarray | None) -> Result:
    """One gather pass for texels[sl]. exitant (H, W, 3) is the diffuse exitant radiance of every
    texel from the previous pass, albedo / pi x irradiance (None in pass 0: hits carry no light).

    The per-ray work (radiance lookup, SH accumulation) is one compiled loop (baker.kernels).
    """
    tr = w.get_tracer()
    o, dirs, frames = gather_rays(w, sl, chunk, bounce_pass)
    n, k = dirs.shape[:2]
    flat = dirs.reshape(-1, 3)
    hits = tr.intersect(o, flat)
    weight = np.float32(2 * np.pi / k)  # uniform hemisphere pdf
    sky = w.sky
    zen = np.zeros(3, np.float32) if sky is None else sky.zenith.astype(np.float32)
    hor = np.zeros(3, np.float32) if sky is None else sky.horizon.astype(np.float32)
    ex = np.zeros((0, 0, 3), np.float32) if exitant is None else np.ascontiguousarray(exitant, np.float32)
    push_id, push_wall, push_donor = w.push_maps()
    acc, backface = kernels.shade_gather(hits["geomID"], hits["primID"], hits["u"], hits["v"], hits["tfar"], o, flat,
                                         w.tris.face_normal, w.tris.closed, w.tris.one_sided, w.near(sl), w.tris.uv1,
                                         *w.tris.back_uv1(),
                                         ex, push_id, push_wall, push_donor, zen, hor, sky is not None,
                                         np.ascontiguousarray(w.texels.face_normal[sl], np.float32),
                                         np.ascontiguousarray(frames[:, 2], np.float32), weight, k)
    return Result(np.ascontiguousarray(acc[:, :, :9].transpose(0, 2, 1)), acc[:, :, 9].copy(), backface)
