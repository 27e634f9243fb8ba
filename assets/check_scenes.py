#!/usr/bin/env python3
"""Sanity checks for the scenes written by assets/make_scenes.py.

    python assets/check_scenes.py                       # geometry / material / toml checks
    python assets/check_scenes.py --preview /tmp/scene_previews [--spp 32]
                                                        # + quick Mitsuba renders per camera

Loads each GLB the way the baker does (trimesh.load(force='scene', process=False))
plus the raw glTF JSON, and checks: unit normals that agree with the winding,
closed outward-facing solids, no zero-area triangles, uvs where textures are
used, material conventions, KHR_materials_emissive_strength,
KHR_materials_specular (the Cornell box: specularFactor 0 on every material, and,
where Mitsuba is installed, cornell_box()'s diffuse colours), scene.toml keys,
and how the solids meet.  A "solid" is one connected part of an object (a table's
top and each of its legs are separate solids).  No two solids may have coplanar
overlapping faces facing the same way (z-fighting), and outside CONTACTS_OK no two
solids may touch at all: no coplanar overlapping faces of any facing (a face
resting on another face) and no vertex of one solid on a face of another.  Such
contacts are T-junctions (one mesh's edges in the middle of another's face) and
the rasteriser leaves pixel cracks along them; solids must interpenetrate
instead (make_scenes.OVERLAP).  Exits 1 on any error.
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
import tomllib
from collections import defaultdict
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_scenes import read_glb, srgb_to_linear  # noqa: E402

SCENES = Path(__file__).resolve().parent / "scenes"
TOML_KEYS = {
    "": {"geometry", "sun", "sky", "bake", "render", "camera", "shadows", "occluder", "reflection_probe"},
    "sun": {"direction", "irradiance", "angular_diameter_deg"},
    "sky": {"radiance", "zenith", "horizon"},
    "bake": {"texel_density", "samples", "bounces", "light_samples"},
    "render": {"size", "exposure"},
    "camera": {"name", "position", "target", "fov_y_deg"},
    "reflection_probe": {"position", "box_min", "box_max", "resolution", "blend", "influence_min", "influence_max"},
}
# open one-sided surfaces (everything else must be a closed solid)
OPEN_OK = {"cornell": {"floor", "ceiling", "back", "green_wall", "red_wall", "light"}}
# scenes whose solids may touch (face on face, vertex on face): Mitsuba's cornell_box
# (its boxes stand on the floor rectangle; its geometry is kept exactly)
CONTACTS_OK = {"cornell"}
# scenes that are pure Lambert (KHR_materials_specular specularFactor 0 on every material):
# Mitsuba's cornell_box() is `diffuse` throughout
SPECULAR_ZERO = {"cornell"}
NORMAL_UNIT_TOL = 0.02  # |2c - 1| of an 8-bit normal map texel within this of 1
NORMAL_MIN_Z = 0.3  # every texel points out of the surface (no tilt beyond ~72 degrees)
NORMAL_TILT99 = (8.0, 35.0)  # degrees: the 99th percentile tilt, visible but not violent
ROUGHNESS_RANGE = (0.2, 1.0)  # effective (factor x texture) perceptual roughness
PLANE_TOL = 1e-3  # m: faces this close to one plane count as coplanar
VERTEX_TOL = 1e-4  # m: a vertex this close to another solid's face lies on it


class Report:
    def __init__(self):
        self.errors = []

    def err(self, msg):
        self.errors.append(msg)
        print("  ERROR:", msg)


def geometries(path):
    sc = trimesh.load(path, force="scene", process=False)
    out = {}
    order = {g: i for i, g in enumerate(sc.geometry)}  # file order
    for node in sorted(sc.graph.nodes_geometry, key=lambda n: order.get(sc.graph[n][1], 0)):
        T, gname = sc.graph[node]
        g = sc.geometry[gname]
        if not np.allclose(T, np.eye(4)):
            g = g.copy()
            g.apply_transform(T)
        out[node] = g
    return sc, out


def tri_overlap_area(a, b, basis):
    """Area of the intersection of two coplanar triangles (3x3 each)."""
    pa, pb = a @ basis.T, b @ basis.T

    def clip(poly, p, q):
        out = []
        e = q - p

        def inside(x):
            return e[0] * (x[1] - p[1]) - e[1] * (x[0] - p[0]) >= -1e-12

        for i in range(len(poly)):
            cur, prv = poly[i], poly[i - 1]
            ci, pi = inside(cur), inside(prv)
            if ci:
                if not pi:
                    out.append(_isect(prv, cur, p, q))
                out.append(cur)
            elif pi:
                out.append(_isect(prv, cur, p, q))
        return out

    def orient(t):
        s = (t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0])
        return t if s > 0 else t[::-1]

    pa, pb = orient(pa), orient(pb)
    poly = list(pa)
    for i in range(3):
        if not poly:
            return 0.0
        poly = clip(poly, pb[i], pb[(i + 1) % 3])
    if len(poly) < 3:
        return 0.0
    poly = np.array(poly)
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _isect(p1, p2, q1, q2):
    d1, d2 = p2 - p1, q2 - q1
    den = d1[0] * d2[1] - d1[1] * d2[0]
    t = ((q1[0] - p1[0]) * d2[1] - (q1[1] - p1[1]) * d2[0]) / den
    return p1 + t * d1


def solids(meshes):
    """Split every object into its connected parts (by shared vertex positions).

    Returns {label: (object name, triangles (k, 3, 3))}; label is the object name
    when it is one part, else "name#i"."""
    out = {}
    for name, m in meshes.items():
        tri = np.asarray(m.triangles, dtype=np.float64)
        _, vid = np.unique(np.round(np.asarray(m.vertices), 6), axis=0, return_inverse=True)
        vid = vid.ravel()
        F = vid[np.asarray(m.faces)]
        nf, nv = len(F), int(vid.max()) + 1
        rows = np.repeat(np.arange(nf), 3)
        A = coo_matrix((np.ones(3 * nf), (rows, F.ravel())), shape=(nf, nv)).tocsr()
        ncomp, lab = connected_components(A @ A.T, directed=False)
        for k in range(ncomp):
            label = name if ncomp == 1 else f"{name}#{k}"
            out[label] = (name, tri[lab == k])
    return out


def coplanar_pairs(parts, tol=PLANE_TOL):
    """Faces of different solids lying in (nearly, within tol) the same plane and
    overlapping: {(solid a, solid b, "same-facing" | "touching"): overlap area}."""
    groups = defaultdict(list)
    for label, (_, tris) in parts.items():
        fn = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        fn /= np.linalg.norm(fn, axis=1, keepdims=True)
        d = np.einsum("ij,ij->i", fn, tris[:, 0])
        for i in range(len(tris)):
            n = fn[i]
            k = int(np.argmax(np.abs(n)))
            s = 1.0 if n[k] > 0 else -1.0
            groups[tuple(np.round(n * s, 4))].append((float(d[i] * s), label, i, s))
    found = defaultdict(float)
    for key, items in groups.items():
        if len({it[1] for it in items}) < 2:
            continue
        items.sort()
        n = np.array(key) / np.linalg.norm(key)
        t = np.cross(n, [1, 0, 0] if abs(n[0]) < 0.9 else [0, 1, 0])
        t /= np.linalg.norm(t)
        basis = np.stack([t, np.cross(n, t)])
        for i in range(len(items)):
            for j in range(i + 1, len(items)):
                (da, na, fa, sa), (db, nb, fb, sb) = items[i], items[j]
                if db - da > tol:
                    break
                if na == nb:
                    continue
                area = tri_overlap_area(parts[na][1][fa], parts[nb][1][fb], basis)
                if area > 1e-6:
                    kind = "same-facing" if sa == sb else "touching"
                    found[(min(na, nb), max(na, nb), kind)] += area
    return found


def vertex_contacts(parts, tol=VERTEX_TOL):
    """Vertices of one solid lying on a face of another (T-junction points):
    {(solid with the vertex, solid with the face): count}."""
    found = defaultdict(int)
    labels = list(parts)
    for lb in labels:
        tris = parts[lb][1]
        v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
        n = np.cross(e1, e2)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        lo, hi = tris.min(axis=1) - tol, tris.max(axis=1) + tol
        # barycentric solve in the triangle's plane
        d00, d01, d11 = (np.einsum("ij,ij->i", a, b) for a, b in ((e1, e1), (e1, e2), (e2, e2)))
        den = d00 * d11 - d01 * d01
        for la in labels:
            if la == lb:
                continue
            V = np.unique(parts[la][1].reshape(-1, 3), axis=0)
            near = np.all((V[:, None, :] >= lo[None]) & (V[:, None, :] <= hi[None]), axis=2)
            vi, ti = np.nonzero(near)
            if not len(vi):
                continue
            w = V[vi] - v0[ti]
            dist = np.abs(np.einsum("ij,ij->i", w, n[ti]))
            d20, d21 = np.einsum("ij,ij->i", w, e1[ti]), np.einsum("ij,ij->i", w, e2[ti])
            b1 = (d11[ti] * d20 - d01[ti] * d21) / den[ti]
            b2 = (d00[ti] * d21 - d01[ti] * d20) / den[ti]
            eps = 1e-6
            on = (dist < tol) & (b1 >= -eps) & (b2 >= -eps) & (b1 + b2 <= 1 + eps)
            cnt = len(np.unique(vi[on]))
            if cnt:
                found[(la, lb)] += cnt
    return found


def check_scene(name, rep: Report, verbose=True):
    d = SCENES / name
    cfg = tomllib.loads((d / "scene.toml").read_text())
    for sec, allowed in TOML_KEYS.items():
        if sec == "":
            bad = set(cfg) - allowed
        elif sec in ("camera", "reflection_probe"):  # arrays of tables
            bad = set().union(*[set(c) - allowed for c in cfg.get(sec, [])])
        else:
            bad = set(cfg.get(sec, {})) - allowed
        if bad:
            rep.err(f"{name}: unknown toml keys in [{sec}]: {sorted(bad)}")
    for i, p in enumerate(cfg.get("reflection_probe", [])):
        if not all(lo < x < hi for x, lo, hi in zip(p["position"], p["box_min"], p["box_max"], strict=True)):
            rep.err(f"{name}: reflection_probe {i} at {p['position']} is outside its box")
        if "influence_min" in p and not all(lo < hi for lo, hi in zip(p["influence_min"], p["influence_max"], strict=True)):
            rep.err(f"{name}: reflection_probe {i}'s influence box is empty")
    glb = d / cfg["geometry"]
    gltf, blob = read_glb(glb)
    sc, meshes = geometries(glb)
    print(f"== {name}: {glb.name} {glb.stat().st_size / 1024:.0f} KiB, {len(meshes)} objects")

    # --- materials (raw JSON) ---
    mats = gltf["materials"]
    for m in mats:
        pbr = m.get("pbrMetallicRoughness", {})
        if not m.get("name"):
            rep.err(f"{name}: unnamed material")
        bc = pbr.get("baseColorFactor", [1, 1, 1, 1])
        if not (all(0 <= c <= 1 for c in bc) and bc[3] == 1):
            rep.err(f"{name}/{m.get('name')}: baseColorFactor {bc}")
        if pbr.get("metallicFactor", 1.0) != 0:
            rep.err(f"{name}/{m.get('name')}: metallic != 0")
        if not ROUGHNESS_RANGE[0] <= pbr.get("roughnessFactor", 1.0) <= ROUGHNESS_RANGE[1]:
            rep.err(f"{name}/{m.get('name')}: roughness {pbr.get('roughnessFactor')}")
        if "normalTexture" in m and not 0.0 < m["normalTexture"].get("scale", 1.0) <= 2.0:
            rep.err(f"{name}/{m['name']}: normalTexture.scale {m['normalTexture'].get('scale')}")
        if "emissiveFactor" in m:
            e = m["emissiveFactor"]
            s = m.get("extensions", {}).get("KHR_materials_emissive_strength", {}).get("emissiveStrength")
            if abs(max(e) - 1) > 1e-6 or s is None:
                rep.err(f"{name}/{m['name']}: emissive {e} strength {s}")
            else:
                print(
                    f"  emissive material {m['name']}: factor {e} x strength {s} -> "
                    f"{np.round(np.array(e) * s, 4).tolist()}"
                )
            if "KHR_materials_emissive_strength" not in gltf.get("extensionsUsed", []):
                rep.err(f"{name}: extensionsUsed lacks KHR_materials_emissive_strength")
        spec = m.get("extensions", {}).get("KHR_materials_specular")
        factor = 1.0 if spec is None else spec.get("specularFactor", 1.0)
        if spec is not None and "KHR_materials_specular" not in gltf.get("extensionsUsed", []):
            rep.err(f"{name}: extensionsUsed lacks KHR_materials_specular")
        if not 0.0 <= factor <= 1.0:
            rep.err(f"{name}/{m['name']}: specularFactor {factor} outside [0, 1]")
        if name in SPECULAR_ZERO and factor != 0.0:
            rep.err(f"{name}/{m['name']}: specularFactor {factor}, want 0 (pure Lambert)")
    if name in SPECULAR_ZERO:
        print(f"  KHR_materials_specular: specularFactor 0 on all {len(mats)} materials (pure Lambert)")
    if name == "cornell":
        check_cornell_materials(gltf, rep)
    for s in gltf.get("samplers", []):
        if s.get("wrapS", 10497) != 10497 or s.get("wrapT", 10497) != 10497:
            rep.err(f"{name}: sampler not REPEAT")
    # which role each image plays, from the materials that use it
    roles: dict[int, set[str]] = defaultdict(set)
    for m in mats:
        pbr = m.get("pbrMetallicRoughness", {})
        for role, ref in (("albedo", pbr.get("baseColorTexture")), ("normal", m.get("normalTexture")),
                          ("roughness", pbr.get("metallicRoughnessTexture"))):
            if ref is not None:
                roles[gltf["textures"][ref["index"]]["source"]].add(role)
                if ref.get("texCoord", 0) != 0:
                    rep.err(f"{name}/{m['name']}: {role} texture not on TEXCOORD_0")
        if "metallicRoughnessTexture" in pbr and pbr.get("roughnessFactor", 1.0) != 1.0:
            rep.err(f"{name}/{m['name']}: a roughness texture holds the values: roughnessFactor must be 1")
    for i, img in enumerate(gltf.get("images", [])):
        v = gltf["bufferViews"][img["bufferView"]]
        pil = Image.open(io.BytesIO(blob[v["byteOffset"] : v["byteOffset"] + v["byteLength"]]))
        im = np.asarray(pil)
        line = f"  image {img['name']}: {im.shape[1]}x{im.shape[0]} {pil.mode}, {v['byteLength'] / 1024:.0f} KiB"
        if len(roles[i]) != 1:
            rep.err(f"{name}: image {img['name']} used as {sorted(roles[i]) or 'nothing'} (exactly one role)")
        if pil.mode != "RGB":
            rep.err(f"{name}: image {img['name']} is {pil.mode}, not 8-bit RGB")
        if "albedo" in roles[i]:
            mean = srgb_to_linear(im[..., :3] / 255.0).reshape(-1, 3).mean(0)
            line += f", mean linear albedo {np.round(mean, 3).tolist()} (avg {mean.mean():.3f})"
            if not 0.25 <= mean.mean() <= 0.7:
                rep.err(f"{name}: {img['name']} mean albedo {mean}")
        elif "normal" in roles[i]:
            n = im[..., :3] / 127.5 - 1  # linear data: no sRGB decoding
            length = np.linalg.norm(n, axis=-1)
            tilt = np.degrees(np.arccos(np.clip(n[..., 2] / length, -1.0, 1.0)))
            t50, t99, tmax = np.percentile(tilt, [50, 99, 100])
            line += (f", mean normal {np.round(n.reshape(-1, 3).mean(0), 3).tolist()}, tilt median {t50:.1f} "
                     f"p99 {t99:.1f} max {tmax:.1f} deg")
            if np.abs(length - 1).max() > NORMAL_UNIT_TOL:
                rep.err(f"{name}: {img['name']} not unit normals (|n| off by {np.abs(length - 1).max():.3f})")
            if n[..., 2].min() < NORMAL_MIN_Z:
                rep.err(f"{name}: {img['name']} has normals with z {n[..., 2].min():.3f} < {NORMAL_MIN_Z}")
            if not NORMAL_TILT99[0] <= t99 <= NORMAL_TILT99[1]:
                rep.err(f"{name}: {img['name']} 99th-percentile tilt {t99:.1f} deg outside {NORMAL_TILT99}")
        elif "roughness" in roles[i]:
            rough, metal = im[..., 1] / 255.0, im[..., 2] / 255.0  # glTF: G = roughness, B = metallic
            line += f", roughness {rough.min():.2f}-{rough.max():.2f} (mean {rough.mean():.2f}), metallic max {metal.max():.2f}"
            if metal.max() != 0:
                rep.err(f"{name}: {img['name']} has metallic texels (the scenes are dielectric)")
            if rough.min() < ROUGHNESS_RANGE[0] or rough.max() > ROUGHNESS_RANGE[1] or np.ptp(rough) < 0.1:
                rep.err(f"{name}: {img['name']} roughness {rough.min():.2f}-{rough.max():.2f} (want varied, in {ROUGHNESS_RANGE})")
        print(line)
    mesh_mat = {}
    for mj in gltf["meshes"]:
        for p in mj["primitives"]:
            mesh_mat[mj["name"]] = (mats[p["material"]], p["attributes"])

    # --- per object ---
    tot_tri, tot_area = 0, 0.0
    for node, m in meshes.items():
        mat, attrs = mesh_mat[node]
        nt, area = len(m.faces), float(m.area)
        tot_tri += nt
        tot_area += area
        vn = np.asarray(m.vertex_normals)
        if np.abs(np.linalg.norm(vn, axis=1) - 1).max() > 1e-5:
            rep.err(f"{node}: normals not unit")
        fa = m.area_faces
        if fa.min() < 1e-8:
            rep.err(f"{node}: zero-area triangle ({fa.min():.2e})")
        fn = m.face_normals
        dots = np.einsum("ij,ikj->ik", fn, vn[m.faces])
        if dots.min() <= 0:
            rep.err(f"{node}: vertex normals disagree with winding (min dot {dots.min():.3f})")
        textured = "baseColorTexture" in mat.get("pbrMetallicRoughness", {}) or "normalTexture" in mat
        uv = getattr(m.visual, "uv", None)
        if textured and (uv is None or len(uv) != len(m.vertices)):
            rep.err(f"{node}: textured material {mat['name']} but no uv0")
        if "TEXCOORD_0" in attrs and uv is not None:
            acc = gltf["accessors"][attrs["TEXCOORD_0"]]
            v = gltf["bufferViews"][acc["bufferView"]]
            raw = np.frombuffer(blob, np.float32, acc["count"] * 2, v["byteOffset"] + acc.get("byteOffset", 0))
            if not np.allclose(raw.reshape(-1, 2)[:, 1], 1.0 - uv[:, 1], atol=1e-5):
                rep.err(f"{node}: trimesh uv != 1 - v_gltf")
        # closed solid check on position-merged copy, per connected part
        closed = ""
        if node not in OPEN_OK.get(name, set()):
            w = trimesh.Trimesh(m.vertices.copy(), m.faces.copy(), process=True)
            parts = w.split(only_watertight=False)
            ok = all(p.is_watertight and p.is_winding_consistent and p.volume > 0 for p in parts)
            if not ok:
                rep.err(f"{node}: not a closed outward solid")
            closed = f", {len(parts)} closed part(s), volume {sum(p.volume for p in parts):.3f} m^3"
        if verbose:
            print(f"  {node:18s} {mat['name']:16s} {len(m.vertices):4d} verts {nt:4d} tris {area:8.2f} m^2{closed}")
    print(f"  total: {tot_tri} triangles, {tot_area:.1f} m^2 surface")

    # --- how the solids meet ---
    parts = solids(meshes)
    contacts_ok = name in CONTACTS_OK
    pairs = coplanar_pairs(parts)
    same = {k: ar for k, ar in pairs.items() if k[2] == "same-facing"}
    touching = {k: ar for k, ar in pairs.items() if k[2] == "touching"}
    for (a, b, _), ar in sorted(same.items()):
        rep.err(f"{name}: coplanar same-facing overlap {a} / {b} ({ar:.4f} m^2)")
    if contacts_ok:
        print(f"  opposite-facing coplanar contacts (touching solids, allowed here): {len(touching)}")
    else:
        print(f"  opposite-facing coplanar contacts (touching solids, expected 0): {len(touching)}")
        for (a, b, _), ar in sorted(touching.items()):
            rep.err(f"{name}: {a} and {b} touch face to face ({ar:.4f} m^2) -- make them overlap")
    print(
        f"  coplanar overlapping faces between solids ({len(parts)} solids): {len(pairs)} pair(s)"
        f" ({len(same)} same-facing, {len(touching)} opposite-facing)"
    )
    vc = vertex_contacts(parts)
    nvc = sum(vc.values())
    print(f"  vertices of one solid on a face of another{' (allowed here)' if contacts_ok else ''}: {nvc}")
    if not contacts_ok:
        for (a, b), c in sorted(vc.items()):
            rep.err(f"{name}: {c} vertex(es) of {a} lie on a face of {b} (T-junction)")
    return cfg, gltf, blob, meshes, tot_tri, tot_area


def check_cornell_materials(gltf, rep: Report):
    """Every Cornell object's material against mitsuba.cornell_box(): a `diffuse` BSDF (what
    specularFactor 0 gives) of the same colour, and the light's radiance; skipped without Mitsuba."""
    try:
        import mitsuba as mi
    except ImportError:
        print("  cornell materials vs mitsuba.cornell_box(): skipped (no mitsuba)")
        return
    mi.set_variant("scalar_rgb")
    ref = mi.cornell_box()
    mats = gltf["materials"]
    for mj in gltf["meshes"]:
        obj = ref.get(mj["name"].replace("_", "-"))
        if obj is None:
            rep.err(f"cornell: object {mj['name']} not in mitsuba.cornell_box()")
            continue
        m = mats[mj["primitives"][0]["material"]]
        bsdf = ref[obj["bsdf"]["id"]]
        if bsdf["type"] != "diffuse":
            rep.err(f"cornell/{mj['name']}: cornell_box() BSDF is {bsdf['type']}, this check expects diffuse")
            continue
        colour = m["pbrMetallicRoughness"]["baseColorFactor"][:3]
        if not np.allclose(colour, bsdf["reflectance"]["value"], rtol=1e-6):
            rep.err(f"cornell/{mj['name']}: baseColorFactor {colour} != cornell_box() {bsdf['reflectance']['value']}")
        if "emitter" in obj:
            e = np.array(m.get("emissiveFactor", [0, 0, 0])) * m.get("extensions", {}).get(
                "KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0)
            if not np.allclose(e, obj["emitter"]["radiance"]["value"], rtol=1e-5):
                rep.err(f"cornell/{mj['name']}: emission {e.tolist()} != cornell_box() {obj['emitter']['radiance']['value']}")
    print(f"  cornell materials vs mitsuba.cornell_box(): {len(gltf['meshes'])} objects, diffuse colours checked")


def rays_hit_any(orig, D, tris, chunk=512):
    """Moller-Trumbore, vectorised over rays x triangles (no rtree / embree needed)."""
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    out = np.zeros(len(orig), bool)
    for s in range(0, len(orig), chunk):
        o, d = orig[s : s + chunk, None, :], D[s : s + chunk, None, :]
        p = np.cross(d, e2[None])
        det = np.einsum("rtk,tk->rt", p, e1)
        inv = 1.0 / np.where(np.abs(det) < 1e-12, np.nan, det)
        tv = o - v0[None]
        u = np.einsum("rtk,rtk->rt", tv, p) * inv
        q = np.cross(tv, e1[None])
        v = np.einsum("rtk,rtk->rt", np.broadcast_to(d, q.shape), q) * inv
        t = np.einsum("rtk,tk->rt", q, e2) * inv
        with np.errstate(invalid="ignore"):
            h = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6)
        out[s : s + chunk] = h.any(axis=1)
    return out


def sunlit_fraction(meshes, target, sun_dir, rect=None, res=0.1):
    """Fraction (and lit area) of the +Y faces of `target` seen by the sun (rays to the sun)."""
    tris = np.vstack([mm.triangles for mm in meshes.values()])
    m = meshes[target]
    lo, hi = np.array(m.bounds, dtype=np.float64)
    if rect is not None:
        (lo[0], lo[2]), (hi[0], hi[2]) = rect
    xs = np.arange(lo[0] + res / 2, hi[0], res)
    zs = np.arange(lo[2] + res / 2, hi[2], res)
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    orig = np.stack([X.ravel(), np.full(X.size, hi[1] + 1e-3), Z.ravel()], -1)
    D = np.repeat(np.asarray(sun_dir, float)[None] / np.linalg.norm(sun_dir), len(orig), 0)
    hit = rays_hit_any(orig, D, tris)
    lit = ~hit
    return lit.mean(), lit.sum() * res * res, orig[lit]


# ---------------------------------------------------------------------------
# quick Mitsuba previews
# ---------------------------------------------------------------------------


def write_ply(path, P, N, UV, F):
    hdr = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(P)}\n"
        + "".join(f"property float {k}\n" for k in ("x", "y", "z", "nx", "ny", "nz", "u", "v"))
        + f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    v = np.hstack([P, N, UV]).astype("<f4")
    f = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", 3)])
    f["n"] = 3
    f["i"] = F
    Path(path).write_bytes(hdr.encode() + v.tobytes() + f.tobytes())


def preview(name, cfg, gltf, blob, meshes, out_dir: Path, spp=32, width=160):
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    tmp = Path(tempfile.mkdtemp(prefix=f"preview_{name}_"))
    imgfile = {}
    for i, img in enumerate(gltf.get("images", [])):
        v = gltf["bufferViews"][img["bufferView"]]
        p = tmp / f"{img['name']}.png"
        p.write_bytes(blob[v["byteOffset"] : v["byteOffset"] + v["byteLength"]])
        imgfile[i] = p
    mats = gltf["materials"]
    mesh_mat = {mj["name"]: mats[mj["primitives"][0]["material"]] for mj in gltf["meshes"]}
    d = {"type": "scene", "integrator": {"type": "path", "max_depth": cfg["bake"]["bounces"] + 2}}
    for node, m in meshes.items():
        mat = mesh_mat[node]
        uv = np.array(m.visual.uv, dtype=np.float64)
        uv[:, 1] = 1.0 - uv[:, 1]  # back to glTF (top-left origin) == Mitsuba's bitmap convention
        ply = tmp / f"{node}.ply"
        write_ply(ply, m.vertices, m.vertex_normals, uv, m.faces)
        pbr = mat.get("pbrMetallicRoughness", {})
        if "baseColorTexture" in pbr:
            src = gltf["textures"][pbr["baseColorTexture"]["index"]]["source"]
            refl = {"type": "bitmap", "filename": str(imgfile[src]), "wrap_mode": "repeat"}
        else:
            refl = {"type": "rgb", "value": pbr.get("baseColorFactor", [1, 1, 1])[:3]}
        shape = {"type": "ply", "filename": str(ply), "bsdf": {"type": "diffuse", "reflectance": refl}}
        if "emissiveFactor" in mat:
            s = mat.get("extensions", {}).get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0)
            shape["emitter"] = {
                "type": "area",
                "radiance": {"type": "rgb", "value": [c * s for c in mat["emissiveFactor"]]},
            }
        d[node] = shape
    if "sun" in cfg:
        sd = np.asarray(cfg["sun"]["direction"], float)
        d["sun"] = {
            "type": "directional",
            "direction": (-sd / np.linalg.norm(sd)).tolist(),
            "irradiance": {"type": "rgb", "value": cfg["sun"]["irradiance"]},
        }
    if "sky" in cfg and "radiance" in cfg["sky"]:
        d["sky"] = {"type": "constant", "radiance": {"type": "rgb", "value": cfg["sky"]["radiance"]}}
    rw, rh = cfg["render"]["size"]
    w, h = width, int(round(width * rh / rw))
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = mi.load_dict(d)
    for c in cfg["camera"]:
        sensor = mi.load_dict(
            {
                "type": "perspective",
                "fov_axis": "y",
                "fov": c["fov_y_deg"],
                "to_world": mi.ScalarTransform4f().look_at(origin=c["position"], target=c["target"], up=[0, 1, 0]),
                "sampler": {"type": "independent", "sample_count": spp},
                "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": {"type": "gaussian"}},
            }
        )
        img = mi.render(scene, sensor=sensor, spp=spp)
        exposure = cfg["render"].get("exposure", 1.0)
        arr = np.array(img) * exposure
        png = np.round(
            np.clip(
                np.where(arr <= 0.0031308, 12.92 * arr, 1.055 * np.power(np.clip(arr, 0, None), 1 / 2.4) - 0.055), 0, 1
            )
            * 255
        )
        p = out_dir / f"{name}_{c['name']}.png"
        Image.fromarray(png.astype(np.uint8)).save(p)
        print(f"  preview {p}  (mean {arr.mean():.3f}, p99 {np.percentile(arr, 99):.3f})")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--preview", type=Path, default=None, help="render camera previews into this folder")
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--scenes", nargs="*", default=["cornell", "courtyard", "room"])
    a = ap.parse_args()
    rep = Report()
    for name in a.scenes:
        cfg, gltf, blob, meshes, _, _ = check_scene(name, rep)
        if "sun" in cfg:
            if name == "room":
                frac, area, pts = sunlit_fraction(
                    meshes, "floor", cfg["sun"]["direction"], rect=((-3.0, -2.5), (3.0, 2.5)), res=0.05
                )
                if area < 0.5:
                    rep.err("room: no sunlit patch on the floor")
                else:
                    print(
                        f"  sunlit floor patch: {area:.2f} m^2, x [{pts[:, 0].min():.2f}, {pts[:, 0].max():.2f}]"
                        f" z [{pts[:, 2].min():.2f}, {pts[:, 2].max():.2f}]"
                    )
            else:
                frac, area, _ = sunlit_fraction(
                    meshes, "ground", cfg["sun"]["direction"], rect=((-9.2, -8.8), (9.2, 9.0)), res=0.25
                )
                print(f"  ground inside the walls: {100 * frac:.0f}% sunlit, {100 * (1 - frac):.0f}% in shadow")
        if a.preview:
            preview(name, cfg, gltf, blob, meshes, a.preview, a.spp, a.width)
    if rep.errors:
        print(f"{len(rep.errors)} error(s)")
        sys.exit(1)
    print("all checks passed")


if __name__ == "__main__":
    main()
