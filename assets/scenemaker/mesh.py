"""Triangle meshes: MeshBuilder collects one object's primitives (planar polygons, holed
polygons, smooth grids, boxes, prisms, skyline walls, arch rings) in a local frame with box-mapped
uvs in tile units and moves them to world space; Mesh holds the result (positions, normals, glTF
uvs, faces) and fixes mirrored uv patches and computes the tangents (w = +1) on creation."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .transforms import affine

# box-map axes: dominant local normal axis -> (tangent = +u direction, image-up direction)
# chosen so that cross(T, B) = N (no mirroring).
_BOXMAP = {
    (0, +1): ((0, 0, -1), (0, 1, 0)),
    (0, -1): ((0, 0, 1), (0, 1, 0)),
    (1, +1): ((1, 0, 0), (0, 0, -1)),
    (1, -1): ((1, 0, 0), (0, 0, 1)),
    (2, +1): ((1, 0, 0), (0, 1, 0)),
    (2, -1): ((-1, 0, 0), (0, 1, 0)),
}


class MeshBuilder:
    """Collects one object's triangles in a local frame; finish() moves them to world.

    world = R @ local * S + T (S only for the Cornell boxes).  UVs are computed
    from 'map' coordinates = local + R^T T (i.e. world position rotated back into
    the object's axes), divided by the material's texture tile size."""

    def __init__(self, name, material, tile_m=1.0, R=None, T=(0, 0, 0), S=(1, 1, 1), M=None):
        self.name, self.material = name, material
        self.tile = float(tile_m)
        if M is None:
            M = affine(R, T, S)
        self.M = np.asarray(M, dtype=np.float64)
        A = self.M[:3, :3]
        # rigid part for the uv offset (exact for rigid transforms)
        self.uv_offset = np.linalg.solve(A, self.M[:3, 3]) if abs(np.linalg.det(A)) > 0 else np.zeros(3)
        self.P, self.N, self.UV, self.F = [], [], [], []
        self.nv = 0

    # -- low level -------------------------------------------------------
    def _emit(self, P, N, UV, tris):
        P, N, UV = np.asarray(P, float), np.asarray(N, float), np.asarray(UV, float)
        self.P.append(P)
        self.N.append(N)
        self.UV.append(UV)
        self.F.append(np.asarray(tris, dtype=np.int64) + self.nv)
        self.nv += len(P)

    def _planar_uv(self, P, n):
        ax = int(np.argmax(np.abs(n)))
        t, b = _BOXMAP[(ax, 1 if n[ax] > 0 else -1)]
        q = P + self.uv_offset
        return np.stack([q @ np.array(t, float), -(q @ np.array(b, float))], -1) / self.tile

    # -- primitives ------------------------------------------------------
    def flat_poly(self, pts, normal=None, centre_fan=None):
        """Convex planar polygon (any cyclic order); oriented to face `normal`."""
        P = np.asarray(pts, dtype=np.float64)
        newell = np.zeros(3)
        for i in range(len(P)):
            a, b = P[i], P[(i + 1) % len(P)]
            newell += np.cross(a, b)
        if normal is None:
            normal = newell
        normal = np.asarray(normal, float)
        normal = normal / np.linalg.norm(normal)
        if np.dot(newell, normal) < 0:
            P = P[::-1]
        k = len(P)
        if centre_fan is None:
            centre_fan = k > 4
        if centre_fan:
            P = np.vstack([P, P.mean(axis=0)])
            tris = [(k, i, (i + 1) % k) for i in range(k)]
        else:
            tris = [(0, i, i + 1) for i in range(1, k - 1)]
        N = np.repeat(normal[None], len(P), 0)
        self._emit(P, N, self._planar_uv(P, normal), tris)

    def holed_poly(self, outer, inner, normal):
        """Planar convex polygon `outer` with one convex hole `inner` (same number of
        corners), oriented to face `normal`: the ring between them as quads
        outer[i] -> outer[i+1] -> inner[i+1] -> inner[i].  Conforming: its only
        vertices are the given corners (no T-junctions with neighbouring faces
        that share those corners)."""
        n = np.asarray(normal, float)
        n = n / np.linalg.norm(n)
        po, pi = np.asarray(outer, float), np.asarray(inner, float)
        assert len(po) == len(pi)
        t = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        t /= np.linalg.norm(t)
        b = np.cross(n, t)
        c = po.mean(axis=0)

        def ccw(Q):
            ang = np.arctan2((Q - c) @ b, (Q - c) @ t)
            return Q[np.argsort(ang)]

        po, pi = ccw(po), ccw(pi)
        k = len(po)
        shift = int(np.argmin(np.linalg.norm(pi - po[0], axis=1)))
        pi = np.roll(pi, -shift, axis=0)
        P = np.vstack([po, pi])
        tris = []
        for i in range(k):
            j = (i + 1) % k
            tris += [(i, j, k + j), (i, k + j, k + i)]
        N = np.repeat(n[None], len(P), 0)
        self._emit(P, N, self._planar_uv(P, n), tris)

    def grid(self, P, N, UV):
        """Smooth quad grid, P/N (nu+1, nv+1, 3), UV (nu+1, nv+1, 2) in tile units.

        Quads (i,j)->(i+1,j)->(i+1,j+1)->(i,j+1) must be counter-clockwise from
        the side N points to."""
        nu, nv = P.shape[0] - 1, P.shape[1] - 1
        idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
        tris = []
        for i in range(nu):
            for j in range(nv):
                a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
                tris += [(a, b, c), (a, c, d)]
        self._emit(P.reshape(-1, 3), N.reshape(-1, 3), UV.reshape(-1, 2), tris)

    def box(self, lo, hi):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        for ax in range(3):
            for sgn in (-1, 1):
                u, v = [a for a in range(3) if a != ax]
                val = hi[ax] if sgn > 0 else lo[ax]
                pts = []
                for cu, cv in ((lo[u], lo[v]), (hi[u], lo[v]), (hi[u], hi[v]), (lo[u], hi[v])):
                    p = np.zeros(3)
                    p[ax], p[u], p[v] = val, cu, cv
                    pts.append(p)
                n = np.zeros(3)
                n[ax] = sgn
                self.flat_poly(pts, n)

    def prism(self, cx, cz, radius, y0, y1, sides=16):
        """Vertical regular prism, smooth sides, flat caps."""
        phi = np.linspace(0.0, 2 * math.pi, sides + 1)
        phi[-1] = 2 * math.pi
        # position p(phi) = (sin phi, ., cos phi): d/dphi x up = outward normal
        ring = np.stack([np.sin(phi), np.zeros_like(phi), np.cos(phi)], -1)
        ys = np.array([y0, y1])
        P = np.array([[[cx + radius * r[0], y, cz + radius * r[2]] for y in ys] for r in ring])
        N = np.repeat(ring[:, None, :], 2, axis=1)
        k = max(1, round(2 * math.pi * radius / self.tile))  # integer repeats -> no seam
        U = (phi / (2 * math.pi) * k)[:, None].repeat(2, 1)
        V = -(ys[None, :].repeat(sides + 1, 0) + self.uv_offset[1]) / self.tile
        self.grid(P, N, np.stack([U, V], -1))
        cap = [np.array([cx + radius * r[0], 0.0, cz + radius * r[2]]) for r in ring[:-1]]
        for y, n in ((y1, (0, 1, 0)), (y0, (0, -1, 0))):
            self.flat_poly([c + [0, y, 0] for c in cap], n, centre_fan=True)

    def skyline_wall(self, xs, heights, thickness, y0=0.0):
        """Broken wall as ONE closed solid: local x along the wall, z across it,
        columns [xs[i], xs[i+1]] of height heights[i] (stepped ruin top)."""
        xs = [float(x) for x in xs]
        hs = [float(h) for h in heights]
        assert len(xs) == len(hs) + 1
        t = thickness / 2
        m = len(hs)
        for zs, n in ((t, (0, 0, 1)), (-t, (0, 0, -1))):
            for i in range(m):
                x0, x1, h = xs[i], xs[i + 1], hs[i]
                ring = [(x0, y0), (x1, y0)]
                if i + 1 < m and hs[i + 1] < h:
                    ring.append((x1, y0 + hs[i + 1]))
                ring += [(x1, y0 + h), (x0, y0 + h)]
                if i > 0 and hs[i - 1] < h:
                    ring.append((x0, y0 + hs[i - 1]))
                self.flat_poly([(x, y, zs) for x, y in ring], n, centre_fan=len(ring) > 4)
        for i in range(m):
            x0, x1, h = xs[i], xs[i + 1], y0 + hs[i]
            self.flat_poly([(x0, h, -t), (x1, h, -t), (x1, h, t), (x0, h, t)], (0, 1, 0))
            self.flat_poly([(x0, y0, -t), (x1, y0, -t), (x1, y0, t), (x0, y0, t)], (0, -1, 0))
        for i in range(m - 1):
            x = xs[i + 1]
            lo, hi = sorted((hs[i], hs[i + 1]))
            if hi - lo < 1e-9:
                continue
            n = (1, 0, 0) if hs[i] > hs[i + 1] else (-1, 0, 0)
            self.flat_poly([(x, y0 + lo, -t), (x, y0 + hi, -t), (x, y0 + hi, t), (x, y0 + lo, t)], n)
        self.flat_poly([(xs[0], y0, -t), (xs[0], y0 + hs[0], -t), (xs[0], y0 + hs[0], t), (xs[0], y0, t)], (-1, 0, 0))
        self.flat_poly(
            [(xs[-1], y0, -t), (xs[-1], y0 + hs[-1], -t), (xs[-1], y0 + hs[-1], t), (xs[-1], y0, t)], (1, 0, 0)
        )

    def arch_ring(self, r_in, r_out, depth, y_spring, segments=12, leg=0.0):
        """Semicircular ring in the local xy plane (centre (0, y_spring)), extruded over
        z in [-depth/2, depth/2]; one closed solid, smooth intrados / extrados.
        leg > 0: both feet continue straight down to y_spring - leg (to sink them
        into the piers they stand on)."""
        th = np.linspace(0.0, math.pi, segments + 1)
        d = depth / 2
        radial = np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], -1)
        zs = np.array([-d, d])
        for r, sgn in ((r_out, 1.0), (r_in, -1.0)):
            P = np.array([[[r * c[0], y_spring + r * c[1], z] for z in zs] for c in radial])
            N = np.repeat(sgn * radial[:, None, :], 2, axis=1)
            U = (r * th / self.tile)[:, None].repeat(2, 1)
            if leg > 0:  # straight feet below the springing line, same (horizontal) normals
                foot0 = P[:1] - np.array([0.0, leg, 0.0])
                foot1 = P[-1:] - np.array([0.0, leg, 0.0])
                P = np.concatenate([foot0, P, foot1])
                N = np.concatenate([N[:1], N, N[-1:]])
                U = np.concatenate([U[:1] - leg / self.tile, U, U[-1:] + leg / self.tile])
            V = ((zs + self.uv_offset[2]) / self.tile)[None, :].repeat(len(P), 0)
            if sgn < 0:  # flip the parameter order so the quads face the centre
                P, N, U, V = P[:, ::-1], N[:, ::-1], U[:, ::-1], V[:, ::-1]
            self.grid(P, N, np.stack([U, V], -1))
        for z, n in ((d, (0, 0, 1)), (-d, (0, 0, -1))):
            for k in range(segments):
                a, b = radial[k], radial[k + 1]
                self.flat_poly(
                    [
                        (r_in * a[0], y_spring + r_in * a[1], z),
                        (r_out * a[0], y_spring + r_out * a[1], z),
                        (r_out * b[0], y_spring + r_out * b[1], z),
                        (r_in * b[0], y_spring + r_in * b[1], z),
                    ],
                    n,
                )
            if leg > 0:
                for x0, x1 in ((r_in, r_out), (-r_out, -r_in)):
                    yl = y_spring - leg
                    self.flat_poly([(x0, yl, z), (x1, yl, z), (x1, y_spring, z), (x0, y_spring, z)], n)
        yb = y_spring - max(leg, 0.0)
        for x0, x1 in ((r_in, r_out), (-r_out, -r_in)):
            self.flat_poly([(x0, yb, -d), (x1, yb, -d), (x1, yb, d), (x0, yb, d)], (0, -1, 0))

    # -- output ----------------------------------------------------------
    def finish(self, world_boxmap=False):
        """Transform to world.  world_boxmap: recompute uvs by box-mapping the world
        positions with the world normals (for non-rigid transforms, e.g. Cornell)."""
        P = np.vstack(self.P)
        N = np.vstack(self.N)
        UV = np.vstack(self.UV)
        F = np.vstack(self.F)
        A = self.M[:3, :3]
        Pw = P @ A.T + self.M[:3, 3]
        Nw = N @ np.linalg.inv(A)  # inverse transpose
        Nw /= np.linalg.norm(Nw, axis=1, keepdims=True)
        if world_boxmap:
            UV = _world_boxmap(Pw, Nw, self.tile)
        return Mesh(self.name, self.material, Pw, Nw, UV, F)


def _world_boxmap(P, N, tile):
    uv = np.zeros((len(P), 2))
    for i, (p, n) in enumerate(zip(P, N, strict=True)):
        ax = int(np.argmax(np.abs(n)))
        t, b = _BOXMAP[(ax, 1 if n[ax] > 0 else -1)]
        uv[i] = (p @ np.array(t, float), -(p @ np.array(b, float)))
    return uv / tile


@dataclass
class Mesh:
    name: str
    material: str
    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray  # glTF convention
    faces: np.ndarray
    tangents: np.ndarray = None

    def __post_init__(self):
        self._fix_mirroring()
        self.tangents = compute_tangents(self.positions, self.normals, self.uvs, self.faces)

    def _fix_mirroring(self):
        """Per connected uv patch: flip u if the mapping is mirrored (w would be -1)."""
        w = _tri_handedness(self.positions, self.normals, self.uvs, self.faces)
        if np.all(w > 0):
            return
        # patches: vertices never shared across flat_poly/grid calls -> group by faces
        bad = np.unique(self.faces[w < 0])
        self.uvs[bad, 0] *= -1.0
        w = _tri_handedness(self.positions, self.normals, self.uvs, self.faces)
        assert np.all(w > 0), f"{self.name}: mixed uv handedness"

    @property
    def area(self):
        p = self.positions[self.faces]
        return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()


def _tri_frames(P, UV, F):
    p0, p1, p2 = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    t0, t1, t2 = UV[F[:, 0]], UV[F[:, 1]], UV[F[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    du1, dv1 = t1[:, 0] - t0[:, 0], t1[:, 1] - t0[:, 1]
    du2, dv2 = t2[:, 0] - t0[:, 0], t2[:, 1] - t0[:, 1]
    det = du1 * dv2 - du2 * dv1
    det = np.where(np.abs(det) < 1e-14, 1e-14, det)
    dpdu = (e1 * dv2[:, None] - e2 * dv1[:, None]) / det[:, None]
    dpdv = (e2 * du1[:, None] - e1 * du2[:, None]) / det[:, None]
    return dpdu, dpdv


def _tri_handedness(P, N, UV, F):
    dpdu, dpdv = _tri_frames(P, UV, F)
    n = N[F].mean(axis=1)
    up = -dpdv  # glTF: image up = decreasing v
    return np.sign(np.einsum("ij,ij->i", np.cross(n, dpdu), up))


def compute_tangents(P, N, UV, F):
    dpdu, _ = _tri_frames(P, UV, F)
    T = np.zeros_like(P)
    for k in range(3):
        np.add.at(T, F[:, k], dpdu)
    T -= N * np.einsum("ij,ij->i", T, N)[:, None]
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    w = np.ones((len(P), 1))
    return np.hstack([T, w])
