"""Loaded meshes against a case's expected meshes, independent of vertex order, vertex sharing,
triangle order and mesh order, but not of winding: each expected triangle is matched to the
loaded triangle with the nearest centroid, then to the cyclic rotation of its corners that fits
(a reversed winding is reported as such)."""

from __future__ import annotations

import numpy as np

ATOL = {"positions": 1e-5, "normals": 2e-4, "uv0": 1e-5, "uv1": 1e-5, "colors": 1e-5, "tangents": 2e-4}
ATTRIBUTES = ("positions", "normals", "uv0", "uv1", "colors", "tangents")


def corners(mesh) -> dict[str, np.ndarray | None]:
    """A loaded Mesh -> per-corner arrays (m, 3, k) float64 (None where the mesh has none)."""
    out = {}
    for key in ATTRIBUTES:
        arr = getattr(mesh, key, None)
        out[key] = None if arr is None else np.asarray(arr, np.float64)[np.asarray(mesh.indices)]
    return out


def pair_triangles(expected_p: np.ndarray, loaded_p: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray, str]:
    """(m, 3, 3) expected and loaded corner positions -> (tri, rot, problem): for expected
    triangle i the loaded triangle tri[i] with its corners rolled by rot[i]; problem '' or why
    they do not match."""
    ce, cl = expected_p.mean(1), loaded_p.mean(1)
    d = np.linalg.norm(ce[:, None] - cl[None], axis=2)
    tri = d.argmin(1)
    if len(set(tri.tolist())) != len(tri):
        return tri, np.zeros(len(tri), int), "two expected triangles map onto one loaded triangle"
    tol = ATOL["positions"] * max(scale, 1.0)
    rot = np.zeros(len(tri), int)
    for i, j in enumerate(tri):
        errs = [np.abs(np.roll(loaded_p[j], -r, axis=0) - expected_p[i]).max() for r in range(3)]
        rot[i] = int(np.argmin(errs))
        if errs[rot[i]] > tol:
            flipped = min(np.abs(np.roll(loaded_p[j][::-1], -r, axis=0) - expected_p[i]).max() for r in range(3))
            if flipped <= tol:
                return tri, rot, f"triangle {i} {expected_p[i].round(4).tolist()} has its winding reversed"
            return tri, rot, (f"triangle {i} {expected_p[i].round(4).tolist()}: nearest loaded "
                              f"{loaded_p[j].round(4).tolist()} (error {min(errs):.2e})")
    return tri, rot, ""


def align(arr: np.ndarray, tri: np.ndarray, rot: np.ndarray) -> np.ndarray:
    return np.stack([np.roll(arr[j], -r, axis=0) for j, r in zip(tri, rot, strict=True)])


def match_meshes(expected: list[dict], loaded: list) -> tuple[list[tuple[dict, object, np.ndarray, np.ndarray]], str]:
    """Each expected mesh -> an unused loaded mesh with the same triangles: [(expected, loaded,
    tri, rot)] and '' or the first problem found."""
    if len(loaded) != len(expected):
        return [], f"{len(loaded)} meshes loaded, {len(expected)} expected"
    used: set[int] = set()
    out = []
    for k, e in enumerate(expected):
        ep = np.asarray(e["positions"], np.float64)
        scale = float(np.abs(ep).max())
        problems = []
        for i, mesh in enumerate(loaded):
            if i in used or len(mesh.indices) != len(ep):
                continue
            tri, rot, problem = pair_triangles(ep, corners(mesh)["positions"], scale)
            if not problem:
                used.add(i)
                out.append((e, mesh, tri, rot))
                break
            problems.append(f"mesh {i}: {problem}")
        else:
            counts = [len(m.indices) for m in loaded]
            return out, (f"expected mesh {k} ({len(ep)} triangles) matches no loaded mesh (triangle counts {counts}); "
                         + "; ".join(problems))
    return out, ""


def attribute_problems(e: dict, mesh, tri: np.ndarray, rot: np.ndarray) -> list[str]:
    """Differences between an expected mesh and its matched loaded mesh, attribute by attribute."""
    got = corners(mesh)
    out = []
    for key in ATTRIBUTES:
        if key not in e or key == "positions":
            continue
        want = e[key]
        if want is None:
            if got[key] is not None:
                out.append(f"{key}: expected None, got an array")
            continue
        if got[key] is None:
            out.append(f"{key}: expected an array, got None")
            continue
        have = align(got[key], tri, rot)
        want = np.asarray(want, np.float64)
        if have.shape != want.shape:
            out.append(f"{key}: shape {have.shape}, expected {want.shape}")
            continue
        err = np.abs(have - want)
        if err.max() > ATOL[key]:
            t, c = np.unravel_index(err.max(axis=2).argmax(), err.shape[:2])
            out.append(f"{key}: max error {err.max():.3g} at triangle {t} corner {c}: got {have[t, c].round(5).tolist()}, "
                       f"expected {want[t, c].round(5).tolist()}")
    return out


def material_problems(expected: dict, material) -> list[str]:
    out = []
    for key, want in expected.items():
        have = getattr(material, key)
        if isinstance(want, str) or isinstance(want, bool) or (isinstance(want, int) and key == "index"):
            if have != want:
                out.append(f"material.{key} = {have!r}, expected {want!r}")
            continue
        want = np.asarray(want, np.float64)
        if have is None:
            out.append(f"material.{key} is None, expected {want.shape if want.ndim else want}")
            continue
        have = np.asarray(have, np.float64)
        if want.ndim >= 2 and have.ndim == want.ndim + 1 and have.shape[-1] == 1:
            have = have[..., 0]
        if have.shape != want.shape:
            out.append(f"material.{key} shape {have.shape}, expected {want.shape}")
        elif not np.allclose(have, want, atol=2e-3 if want.ndim >= 2 else 1e-6):
            out.append(f"material.{key} = {have.round(4).tolist() if have.size < 20 else 'array'}, "
                       f"expected {want.round(4).tolist() if want.size < 20 else 'array'} "
                       f"(max error {np.abs(have - want).max():.3g})")
    return out
