"""Monte Carlo integration of incident radiance into L2 SH per texel (embreex rays).

Light paths, per texel:
  direct  sun (a cone of the sun's angular diameter, shadow rays), KHR punctual lights and
          emissive triangles (next-event estimation: area sampling + shadow rays);
  gather  stratified uniform-hemisphere rays; a miss sees the sky, a front-face hit sees
          albedo/pi x the irradiance that the previous pass stored at the hit's lightmap texel.
Pass 0 gathers only the sky; pass k adds the k-th diffuse bounce, so `bounces` = B needs B + 1
gather passes over the same irradiance map (the classic iterative lightmap gather).
All functions here are pure given a `Work` context; `baker.bake` runs them on worker processes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from baker import sh
from baker.geometry import Triangles
from baker.sampling import stratified, to_world, uniform_cone, uniform_hemisphere
from baker.scene import Light, Material, Sky, Sun
from baker.texels import Texels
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
    tracer: Tracer | None = None

    def get_tracer(self) -> Tracer:
        if self.tracer is None:
            self.tracer = Tracer(self.tris.positions, self.tris.face_normal)
        return self.tracer


@dataclass
class Result:
    """Per texel of a chunk: sh (n, 9, 3) radiance coefficients, irradiance (n, 3) at the shading
    normal, backface (n,) fraction of gather rays that hit a back face."""

    sh: np.ndarray
    irradiance: np.ndarray
    backface: np.ndarray | None = None


def _origins(w: Work, sl: slice) -> np.ndarray:
    return w.texels.position[sl] + w.texels.face_normal[sl] * w.eps


def _emitters(w: Work) -> tuple[np.ndarray, np.ndarray]:
    """Emissive triangle ids and their area CDF (normalised)."""
    emis = np.array([m.emission.max() > 0 for m in w.materials] or [False])
    ids = np.nonzero(emis[w.tris.material] & (w.tris.area > 0))[0]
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

    def add(dirs: np.ndarray, weight: np.ndarray, value: np.ndarray) -> None:
        """dirs (n, k, 3) unit, weight (n, k) incl. visibility, value (3,) or (n, k, 3)."""
        above = np.einsum("nkc,nc->nk", dirs, n_g) > 0
        wv = (weight * above)[..., None] * value
        out_sh[:] += np.einsum("nkj,nkc->njc", sh.basis(dirs), wv)
        out_e[:] += np.einsum("nk,nkc->nc", np.maximum(np.einsum("nkc,nc->nk", dirs, n_s), 0), wv)

    if w.sun is not None and w.sun.irradiance.max() > 0:
        half = math.radians(w.sun.angular_diameter_deg) / 2
        cos_max = math.cos(half)
        local = uniform_cone(stratified(rng, n, k), cos_max)
        dirs = to_world(local, np.broadcast_to(w.sun.direction, (n, 3)).copy())
        vis = ~tr.occluded(np.repeat(o, k, 0), dirs.reshape(-1, 3)).reshape(n, k)
        # uniform in the cone: E_sun = L pi sin^2(half) -> weight per sample 2 / (1 + cos_max) / k
        add(dirs, vis * (2 / (1 + cos_max) / k), w.sun.irradiance)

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
    return Result(out_sh.astype(np.float32), out_e.astype(np.float32))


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


def albedo_at(w: Work, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Linear albedo (n, 3) at hits (tri (n,), embree bary (n, 2)); texture lookups nearest-texel."""
    out = np.empty((len(tri), 3), np.float32)
    mats = w.tris.material[tri]
    for mi in np.unique(mats):
        m = w.materials[mi]
        sel = mats == mi
        out[sel] = m.base_color
        if m.base_color_texture is not None:
            b = bary[sel]
            uv = w.tris.uv0[tri[sel]]
            st = (1 - b[:, 0] - b[:, 1])[:, None] * uv[:, 0] + b[:, 0:1] * uv[:, 1] + b[:, 1:2] * uv[:, 2]
            th, tw = m.base_color_texture.shape[:2]
            x = np.floor(st[:, 0] * tw).astype(np.int64) % tw
            y = np.floor(st[:, 1] * th).astype(np.int64) % th
            out[sel] *= m.base_color_texture[y, x]
    return out


def bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """img (H, W, C), uv (n, 2) in [0, 1] -> (n, C); texel centres at (i + 0.5) / W, clamped."""
    h, w_ = img.shape[:2]
    x = uv[:, 0] * w_ - 0.5
    y = uv[:, 1] * h - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0)[:, None]
    fy = (y - y0)[:, None]
    x0 = x0.astype(np.int64)
    y0 = y0.astype(np.int64)
    xa, xb = np.clip(x0, 0, w_ - 1), np.clip(x0 + 1, 0, w_ - 1)
    ya, yb = np.clip(y0, 0, h - 1), np.clip(y0 + 1, 0, h - 1)
    return ((img[ya, xa] * (1 - fx) + img[ya, xb] * fx) * (1 - fy)
            + (img[yb, xa] * (1 - fx) + img[yb, xb] * fx) * fy)


def gather(w: Work, sl: slice, chunk: int, bounce_pass: int, radiosity: np.ndarray | None) -> Result:
    """One gather pass for texels[sl]. radiosity (H, W, 3) is the irradiance map of the previous
    pass (None in pass 0: hits then carry no light)."""
    tr = w.get_tracer()
    rng = np.random.default_rng([w.seed, 2, bounce_pass, chunk])
    o = _origins(w, sl)
    n_s, n_g = w.texels.normal[sl], w.texels.face_normal[sl]
    n, k = len(o), w.samples
    local = uniform_hemisphere(stratified(rng, n, k)).astype(np.float32)
    dirs = to_world(local, n_s)
    hits = tr.intersect(np.repeat(o, k, 0), dirs.reshape(-1, 3))
    radiance = np.zeros((n * k, 3), np.float32)
    miss = ~hits.hit
    if w.sky is not None:
        radiance[miss] = w.sky.radiance(dirs.reshape(-1, 3)[miss])
    front = hits.hit & hits.front
    if radiosity is not None and front.any():
        t, b = hits.triangle[front], hits.bary[front]
        uv1 = w.tris.uv1[t]
        st = (1 - b[:, 0] - b[:, 1])[:, None] * uv1[:, 0] + b[:, 0:1] * uv1[:, 1] + b[:, 1:2] * uv1[:, 2]
        radiance[front] = albedo_at(w, t, b) / np.pi * bilinear(radiosity, st)
    radiance = radiance.reshape(n, k, 3)
    below = np.einsum("nkc,nc->nk", dirs, n_g) <= 0  # rays into the surface carry nothing
    radiance[below] = 0
    scale = np.float32(2 * np.pi / k)  # uniform hemisphere pdf
    out_sh = np.matmul(sh.basis(dirs).transpose(0, 2, 1), radiance) * scale
    out_e = np.einsum("nk,nkc->nc", local[..., 2], radiance) * scale
    backface = (hits.hit & ~hits.front).reshape(n, k).mean(1)
    return Result(out_sh.astype(np.float32), out_e.astype(np.float32), backface.astype(np.float32))
