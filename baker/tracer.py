"""The one wrapper around embreex: float32 casts, the ray count and alpha cut-outs, in one place.

Alpha (glTF 2.0 §3.9.4; docs/gltf.md): coverage at a hit = material alpha x the alpha texture
(bilinear, repeating, at the hit's uv0) x the interpolated COLOR_0 alpha.
  MASK    coverage < alphaCutoff is a hole: the ray goes on through it;
  BLEND   the ray goes on with probability 1 - coverage (stochastic transmission, hashed from the
          ray and the layer, so a bake does not depend on its worker count): shadow rays see a
          transmittance of 1 - coverage on average, gather rays a coverage-weighted mix of the
          surface and what lies behind it;
  OPAQUE  coverage is ignored.
A hole re-traces from HOLE_STEP past the hit, at most MAX_LAYERS times (then the last hit stands).
Every ray of the bake (gather, shadow rays to the sun, lights and emitters, probe rays, the texel
push-out) goes through `Tracer`, so all of them see the same holes. Scenes without MASK or BLEND
materials take the plain embree calls, unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_LAYERS = 16  # cut-out surfaces one ray may pass through
HOLE_STEP = 1e-5  # x the scene's bounding-box diagonal: how far past a hole a ray restarts
MODES = {"OPAQUE": 0, "MASK": 1, "BLEND": 2}
MISS_T = np.float32(1e37)  # the tfar embree reports for a miss
THREAD_RAYS = 1 << 16  # rays per thread, at least, before a closest-hit batch is split over threads


@dataclass
class Cutout:
    """The alpha of the triangles that have any, for rays.

    mode (T,) int8 (MODES), cutoff (T,) f32 alphaCutoff, alpha (T, 3) f32 material alpha x COLOR_0
    alpha per corner, uv0 (T, 3, 2) f32, texture (T,) int32 index into textures (-1: none),
    textures list of (H, W) f32 alpha textures, row 0 at v = 0."""

    mode: np.ndarray
    cutoff: np.ndarray
    alpha: np.ndarray
    uv0: np.ndarray
    texture: np.ndarray
    textures: list[np.ndarray]

    @staticmethod
    def of(materials: list, material: np.ndarray, uv0: np.ndarray, corner_alpha: np.ndarray) -> Cutout | None:
        """From the scene's materials and per-triangle material (T,), uv0 (T, 3, 2) and COLOR_0
        alpha (T, 3); None when no triangle is MASK or BLEND (the tracer's fast path)."""
        modes = np.array([MODES.get(getattr(m, "alpha_mode", "OPAQUE"), 0) for m in materials] or [0], np.int8)
        if not np.any(modes[material] > 0):
            return None
        cutoff = np.array([getattr(m, "alpha_cutoff", 0.5) for m in materials], np.float32)
        factor = np.array([getattr(m, "alpha", 1.0) for m in materials], np.float32)
        textures, tex_of = [], np.full(len(materials), -1, np.int32)
        for i, m in enumerate(materials):
            if modes[i] > 0 and getattr(m, "alpha_texture", None) is not None:
                tex_of[i] = len(textures)
                textures.append(np.asarray(m.alpha_texture, np.float32))
        return Cutout(mode=modes[material], cutoff=cutoff[material],
                      alpha=(factor[material][:, None] * corner_alpha).astype(np.float32),
                      uv0=uv0.astype(np.float32), texture=tex_of[material], textures=textures)

    def coverage(self, prim: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(m,) coverage at hits (prim, embree barycentrics u, v)."""
        bary = np.stack([1 - u - v, u, v], 1).astype(np.float32)
        cov = np.einsum("mk,mk->m", bary, self.alpha[prim])
        tex = self.texture[prim]
        for i in np.unique(tex[tex >= 0]):
            sel = np.nonzero(tex == i)[0]
            uv = np.einsum("mk,mkc->mc", bary[sel], self.uv0[prim[sel]])
            cov[sel] *= bilinear_repeat(self.textures[i], uv)
        return cov

    def holes(self, prim: np.ndarray, u: np.ndarray, v: np.ndarray, ray: np.ndarray, layer: int) -> np.ndarray:
        """(m,) bool: the hits (prim >= 0) that the rays `ray` (m,) int64 pass through."""
        mode = self.mode[prim]
        out = np.zeros(len(prim), bool)
        cut = np.nonzero(mode > 0)[0]
        if len(cut) == 0:
            return out
        cov = self.coverage(prim[cut], u[cut], v[cut])
        mask = mode[cut] == 1
        out[cut[mask]] = cov[mask] < self.cutoff[prim[cut[mask]]]
        blend = ~mask
        if blend.any():
            xi = _hash_uniform(ray[cut[blend]], prim[cut[blend]], layer)
            out[cut[blend]] = xi < 1 - cov[blend]
        return out


def bilinear_repeat(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(H, W) texture at uv (m, 2), texel centres at (i + 0.5) / W, wrapping (glTF's REPEAT)."""
    h, w = img.shape[:2]
    x = uv[:, 0] * w - 0.5
    y = uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    xa, ya = x0.astype(np.int64) % w, y0.astype(np.int64) % h
    xb, yb = (xa + 1) % w, (ya + 1) % h
    return ((img[ya, xa] * (1 - fx) + img[ya, xb] * fx) * (1 - fy) + (img[yb, xa] * (1 - fx) + img[yb, xb] * fx) * fy)


def _hash_uniform(ray: np.ndarray, prim: np.ndarray, layer: int) -> np.ndarray:
    """A uniform number in [0, 1) per (ray, triangle, layer) (splitmix64 finaliser)."""
    x = (ray.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)) ^ (prim.astype(np.uint64) << np.uint64(20))
    x ^= np.uint64(layer * 0x632BE59BD9B4E019 & 0xFFFFFFFFFFFFFFFF)
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return (x >> np.uint64(11)).astype(np.float64) / float(1 << 53)


class Tracer:
    """Closest-hit and occlusion queries against a fixed triangle soup (T, 3, 3), with the
    alpha holes of `cutout` (module docstring)."""

    def __init__(self, positions: np.ndarray, cutout: Cutout | None = None, threads: int = 1):
        """threads: how many threads one closest-hit batch is split over. embreex lets go of the
        GIL while it traces (two threads cast 1.75x the rays of one here), so a tracer in the bake's
        own process, with its workers not yet running, can use the idle core; the workers keep 1.
        Each ray's hit does not depend on the split."""
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        p = np.ascontiguousarray(positions, np.float32)
        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(self._scene, p)
        self.cutout = cutout
        diag = float(np.linalg.norm(p.reshape(-1, 3).max(0) - p.reshape(-1, 3).min(0))) if p.size else 1.0
        self.hole_step = HOLE_STEP * max(diag, 1e-3)
        self.rays_cast = 0
        self.threads = max(1, int(threads))

    def _closest(self, o: np.ndarray, d: np.ndarray) -> dict[str, np.ndarray]:
        """embree's closest hits of the whole batch, in contiguous parts on self.threads threads."""
        parts = min(self.threads, len(o) // THREAD_RAYS)
        if parts <= 1:
            return self._scene.run(o, d, output=1)
        from concurrent.futures import ThreadPoolExecutor

        cuts = np.linspace(0, len(o), parts + 1).astype(np.int64)
        with ThreadPoolExecutor(parts) as ex:
            got = list(ex.map(lambda i: self._scene.run(o[cuts[i]:cuts[i + 1]], d[cuts[i]:cuts[i + 1]], output=1),
                              range(parts)))
        return {k: np.concatenate([g[k] for g in got]) for k in got[0]}

    def intersect(self, origins: np.ndarray, dirs: np.ndarray) -> dict[str, np.ndarray]:
        """Closest hits as embree returns them: geomID (n,) (-1 = miss), primID, u, v, tfar, Ng."""
        o = np.ascontiguousarray(origins, np.float32)
        d = np.ascontiguousarray(dirs, np.float32)
        self.rays_cast += len(o)
        hits = self._closest(o, d)
        if self.cutout is not None:
            self._through_holes(o, d, None, hits)
        return hits

    def occluded(self, origins: np.ndarray, dirs: np.ndarray, dists: np.ndarray | None = None) -> np.ndarray:
        """(n,) bool: something lies along the ray within `dists` (default: infinity)."""
        o = np.ascontiguousarray(origins, np.float32)
        d = np.ascontiguousarray(dirs, np.float32)
        self.rays_cast += len(o)
        if self.cutout is not None:  # holes need the closest hit of each layer
            dist = None if dists is None else np.ascontiguousarray(dists, np.float32)
            hits = self._scene.run(o, d, output=1) if dist is None else self._scene.run(o, d, dists=dist, output=1)
            self._through_holes(o, d, dist, hits)
            return hits["geomID"] >= 0
        if dists is None:
            ids = self._scene.run(o, d)
        else:
            ids = self._scene.run(o, d, dists=np.ascontiguousarray(dists, np.float32))
        return ids >= 0

    def _through_holes(self, o: np.ndarray, d: np.ndarray, dists: np.ndarray | None, hits: dict) -> None:
        """Re-trace the rays whose hit is a hole, in place: hits then hold each ray's first
        surface that is not a hole, tfar measured from the ray's own origin."""
        assert self.cutout is not None
        geom, prim = hits["geomID"], hits["primID"]
        live = np.nonzero(self.cutout.mode[np.maximum(prim, 0)] > 0)[0]  # hits on MASK / BLEND triangles
        live = live[geom[live] >= 0]
        for layer in range(MAX_LAYERS):
            if len(live) == 0:
                return
            hole = self.cutout.holes(prim[live], hits["u"][live], hits["v"][live], live.astype(np.int64), layer)
            live = live[hole]
            if len(live) == 0:
                return
            step = self.hole_step / np.maximum(np.linalg.norm(d[live], axis=1), 1e-30)  # in units of |d|
            t0 = hits["tfar"][live] + step
            oo = o[live] + d[live] * t0[:, None]
            if dists is None:
                sub = self._scene.run(oo, d[live], output=1)
            else:
                left = dists[live] - t0
                ok = left > 0
                sub = self._scene.run(oo, d[live], dists=np.ascontiguousarray(np.maximum(left, 1e-30), np.float32),
                                      output=1)
                sub["geomID"] = np.where(ok, sub["geomID"], -1)
            self.rays_cast += len(live)
            for key in ("geomID", "primID", "u", "v"):
                hits[key][live] = sub[key]
            hits["tfar"][live] = np.where(sub["geomID"] >= 0, sub["tfar"] + t0, MISS_T).astype(np.float32)
            if "Ng" in hits and "Ng" in sub:
                hits["Ng"][live] = sub["Ng"]
            live = live[sub["geomID"] >= 0]
