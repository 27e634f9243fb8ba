"""The compiled gather kernels against plain numpy references of the same math."""

from __future__ import annotations

import numpy as np
import pytest

from baker import kernels, sh
from baker.integrate import bilinear
from baker.sampling import frame, stratified, uniform_hemisphere


def _setup(n=40, k=64, seed=0):
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(n, 3)).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    t, b = frame(normals)
    frames = np.stack([t, b, normals], 1).astype(np.float32)
    local = uniform_hemisphere(stratified(rng, n, k)).astype(np.float32)  # a pattern per texel
    pos = rng.normal(size=(n, 3)).astype(np.float32)
    return rng, normals, frames, local, pos


def test_gather_rays_matches_numpy():
    rng, normals, frames, _, pos = _setup()
    n = len(pos)
    for k in (30, 32):  # 5 x 6 strata (cos(theta) in column s % 5); 32: the same and a remainder of 2
        phi = 2 * np.pi * rng.random(k)
        azimuth = np.stack([np.cos(phi), np.sin(phi)], 1).astype(np.float32)
        jitter = rng.random((n, k), dtype=np.float32)
        o, d = kernels.gather_rays(pos, normals, frames, azimuth, jitter, np.float32(0.01))
        local = np.einsum("nkc,njc->nkj", d.reshape(n, k, 3), frames)  # the pattern in each texel's frame
        s = np.arange(k)
        z = np.where(s < 30, (s % 5 + jitter) / 5, jitter)  # sampling.stratified's layout
        r = np.sqrt(1 - z * z)
        expect = np.stack([r * azimuth[:, 0], r * azimuth[:, 1], z], -1)
        assert np.allclose(local, expect, atol=1e-5)
        assert np.allclose(o, np.repeat(pos + 0.01 * normals, k, 0), atol=1e-6)
        assert np.allclose(d.reshape(n, k, 3), np.einsum("nkj,njc->nkc", expect, frames), atol=1e-5)


def _bilinear_pushed(exitant, st, points, push_id, wall, donor):
    """integrate.bilinear, but a tap pushed out from behind a wall (push_id >= 0) reads its donor
    texel where the hit point lies behind that wall (numpy twin of kernels._behind_wall)."""
    h, w = exitant.shape[:2]
    flat = exitant.reshape(h * w, 3)
    x, y = st[:, 0] * w - 0.5, st[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    out = np.zeros((len(st), 3))
    for dx, dy, wt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        tx = np.clip(x0.astype(int) + dx, 0, w - 1)
        ty = np.clip(y0.astype(int) + dy, 0, h - 1)
        idx = ty * w + tx
        j = push_id[ty, tx]
        js = np.maximum(j, 0)
        behind = (j >= 0) & (donor[js] >= 0) & (np.einsum("nc,nc->n", wall[js, :3], points) < wall[js, 3])
        out += wt * flat[np.where(behind, donor[js], idx)]
    return out


@pytest.mark.parametrize("twins,pushed", [(False, False), (True, False), (False, True)])
def test_shade_gather_matches_numpy(twins, pushed):
    rng, normals, frames, local, pos = _setup()
    n, k = len(normals), local.shape[1]
    tris_n, h, w = 7, 5, 6
    face_normal = rng.normal(size=(tris_n, 3)).astype(np.float32)
    uv1 = rng.random((tris_n, 3, 2)).astype(np.float32)
    exitant = rng.random((h, w, 3)).astype(np.float32)
    zen, hor = np.array([0.2, 0.3, 0.9], np.float32), np.array([0.6, 0.5, 0.4], np.float32)
    dirs = np.einsum("nkj,njc->nkc", local, frames).reshape(-1, 3).astype(np.float32)
    geom = np.where(rng.random(n * k) < 0.4, -1, 0).astype(np.int32)
    prim = rng.integers(0, tris_n, n * k).astype(np.int32)
    u = (rng.random(n * k) * 0.5).astype(np.float32)
    v = (rng.random(n * k) * 0.5).astype(np.float32)
    face = rng.normal(size=(n, 3)).astype(np.float32)  # a face normal per texel, partly off the shading normal
    face = normals + 0.3 * face
    face /= np.linalg.norm(face, axis=1, keepdims=True)
    face = face.astype(np.float32)
    weight = np.float32(2 * np.pi / k)
    closed = rng.random(tris_n) < 0.7
    one_sided = rng.random(tris_n) < 0.5
    tfar = (rng.random(n * k) * 2).astype(np.float32)
    near = (rng.random(n) + 0.5).astype(np.float32)
    origins = np.repeat(pos, k, 0).astype(np.float32)
    none = (np.zeros((0, 0), np.int32), np.zeros((0, 4), np.float32), np.zeros(0, np.int64))
    push = none
    if pushed:  # a third of the texels pushed out from behind a wall (a random plane), one without a donor
        ids = np.nonzero(rng.random(h * w) < 0.35)[0]
        push_id = np.full(h * w, -1, np.int32)
        push_id[ids] = np.arange(len(ids))
        wall = rng.normal(size=(len(ids), 4)).astype(np.float32)
        wall[:, :3] /= np.linalg.norm(wall[:, :3], axis=1, keepdims=True)
        donor = rng.integers(0, h * w, len(ids)).astype(np.int64)
        donor[0] = -1
        push = (push_id.reshape(h, w), wall, donor)
    # split double-sided triangles (baker/sides.py): their back faces read the back copy's texels
    twin_uv1 = rng.random((tris_n, 3, 2)).astype(np.float32)
    has_twin = (rng.random(tris_n) < 0.5) if twins else np.zeros(tris_n, bool)
    acc, back = kernels.shade_gather(geom, prim, u, v, tfar, origins, dirs, face_normal, closed, one_sided, near, uv1,
                                     twin_uv1, has_twin, exitant, *push, zen, hor, True, face, normals, weight, k)
    # numpy reference: world-space basis per ray
    hit = geom >= 0
    rad = np.where(hit[:, None], 0.0, hor + (zen - hor) * np.clip(dirs[:, 1:2], 0, 1))
    front = hit & (np.einsum("ij,ij->i", face_normal[prim], dirs) < 0)
    bary = np.stack([1 - u - v, u, v], 1)
    st = np.einsum("nk,nkc->nc", bary, uv1[prim])
    points = origins + dirs * tfar[:, None]

    def lookup(sel, coords):
        if not pushed:
            return bilinear(exitant, coords[sel])
        return _bilinear_pushed(exitant, coords[sel], points[sel], *push)

    rad[front] = lookup(front, st)
    twin_back = hit & ~front & has_twin[prim]
    assert not twins or twin_back.sum() > 20
    rad[twin_back] = lookup(twin_back, np.einsum("nk,nkc->nc", bary, twin_uv1[prim]))
    below = (np.einsum("nc,nkc->nk", face, dirs.reshape(n, k, 3)) <= 0).ravel()
    rad[below] = 0
    rad = rad.reshape(n, k, 3)
    expect_sh = np.einsum("nkj,nkc->njc", sh.basis(dirs.reshape(n, k, 3)), rad) * weight
    expect_e = np.einsum("nk,nkc->nc", local[..., 2], rad) * weight
    inside = closed[prim] | (one_sided[prim] & (tfar < np.repeat(near, k)))
    backfaces = (hit & ~front & ~below & inside & ~has_twin[prim]).reshape(n, k).sum(1) / k
    assert np.allclose(acc[:, :, :9].transpose(0, 2, 1), expect_sh, atol=1e-5)
    assert np.allclose(acc[:, :, 9], expect_e, atol=1e-5)
    assert np.allclose(back, backfaces)
    if pushed:  # the donors were read: the plain lookup gives another answer
        plain, _ = kernels.shade_gather(geom, prim, u, v, tfar, origins, dirs, face_normal, closed, one_sided, near, uv1,
                                        twin_uv1, has_twin, exitant, *none, zen, hor, True, face, normals, weight, k)
        assert not np.allclose(plain, acc, atol=1e-3)


WARM_CHECK = """
import numpy as np
from baker import integrate, kernels
from baker.bake import prepare, resolve_config
from baker.scene import load_scene

kernels.warm()
before = (len(kernels.gather_rays.signatures), len(kernels.shade_gather.signatures))
scene = load_scene({path!r})
_, size, work = prepare(scene, resolve_config(scene, "draft", None, None, None, 0, 1))
integrate.gather(work, slice(0, 64), 0, 0, None)  # pass 0: no exitant map
integrate.gather(work, slice(64, 128), 1, 1, np.ones((size[1], size[0], 3), np.float32))
print(before, (len(kernels.gather_rays.signatures), len(kernels.shade_gather.signatures)))
"""


@pytest.mark.slow
def test_warm_compiles_the_signatures_a_bake_uses():
    """kernels.warm (the Dask forkserver's preload) must load the very signatures a bake's gather
    calls, or every worker still compiles or loads its own: in a fresh process, a gather after it
    adds none."""
    import subprocess
    import sys
    from pathlib import Path

    scene = Path(__file__).resolve().parents[1] / "assets" / "scenes" / "cornell" / "scene.toml"
    out = subprocess.run([sys.executable, "-c", WARM_CHECK.format(path=str(scene))], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split("\n")[-2] == "(1, 1) (1, 1)", out.stdout
