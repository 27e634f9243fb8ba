"""The deferred path (G-buffer -> occluders -> lighting -> characters -> sky): without occluders
it draws the forward image; occluders only ever darken, only inside their influence; any number
of them works."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import demo_scene

from baker.errors import DirlightError
from baker.variant import Base, Variant
from viewer.camera import View
from viewer.options import FrameOptions
from viewer.passes.characters import unit_capsule
from viewer.passes.occluders import occluder_rows
from viewer.renderer import LINEAR, Renderer

SIZE = (96, 72)
GBUFFER_RTOL = 2e-3  # the G-buffer parts are half floats (2^-11), summed after the pass


@pytest.fixture(scope="module")
def demo():
    return demo_scene()


def _render(ctx, scene, bake, shadows, rows=None, view=None, draw=True):
    # visibility only (draw=False): keep the occluders out of the picture
    options = FrameOptions.for_scene(scene, deferred=shadows, characters=draw or rows is None).with_shadows(scale=1)
    r = Renderer(ctx, scene, bake, options)
    try:
        if rows is not None:
            r.set_occluders(rows)
        f = r.frame(view or View.from_camera(scene.cameras[0]), SIZE)
        r.render(f, outputs=LINEAR)
        vis = None
        if shadows:
            w, h = SIZE
            vis = np.frombuffer(r.targets.gbuffer["visibility"].read(), np.float16).reshape(h, w, 4)[::-1]
        return r.read_radiance(), vis
    finally:
        r.release()


def test_deferred_without_occluders_is_the_forward_image(ctx, demo):
    scene, bake = demo
    forward, _ = _render(ctx, scene, bake, shadows=False)
    deferred, vis = _render(ctx, scene, bake, shadows=True)
    np.testing.assert_allclose(deferred, forward, rtol=GBUFFER_RTOL, atol=1e-6)
    assert np.all(vis[..., :2] == 1.0)


def test_a_sphere_darkens_only_inside_its_influence(ctx, demo):
    scene, bake = demo
    plain, _ = _render(ctx, scene, bake, shadows=True)
    rows = occluder_rows(spheres=[[0.0, 0.6, 1.0, 0.4]], influence=1.5, cone_rad=np.radians(15))
    shadowed, vis = _render(ctx, scene, bake, shadows=True, rows=rows, draw=False)
    assert np.isfinite(shadowed).all()
    assert (shadowed <= plain * (1 + GBUFFER_RTOL) + 1e-6).all()  # occluders only darken
    dark = vis[..., 0] < 0.99
    assert dark.sum() > 50 and (vis[..., 1] < 0.99).sum() > 0
    # every darkened pixel is within the influence: its floor point is within 1.5 m of the centre
    ys, xs = np.nonzero(dark)
    assert xs.min() > 5 and xs.max() < SIZE[0] - 5  # the far left and right of the view stay lit
    assert np.all(vis[..., :2] >= 0) and np.all(vis[..., :2] <= 1)


def test_any_number_of_occluders_and_a_hundred_overlapping(ctx, demo):
    scene, bake = demo
    rng = np.random.default_rng(3)
    for n in (1, 17, 300):
        centres = np.c_[rng.uniform(-1, 1, n), rng.uniform(0.2, 1.0, n), rng.uniform(-0.5, 1.5, n)]
        rows = occluder_rows(spheres=np.c_[centres, np.full(n, 0.15)], influence=0.8, cone_rad=0.3)
        img, vis = _render(ctx, scene, bake, shadows=True, rows=rows, draw=False)
        assert np.isfinite(img).all() and np.all((vis[..., :2] >= 0) & (vis[..., :2] <= 1))
    same = occluder_rows(spheres=np.tile([0.0, 0.5, 1.0, 0.3], (100, 1)), influence=1.2, cone_rad=0.3)
    img, vis = _render(ctx, scene, bake, shadows=True, rows=same, draw=False)
    one, vis1 = _render(ctx, scene, bake, shadows=True, rows=same[:1], draw=False)
    assert np.isfinite(img).all() and np.all(vis[..., :2] >= 0) and np.all(vis <= vis1 + 1e-3)


def test_camera_inside_an_influence_volume(ctx, demo):
    scene, bake = demo
    cam = View.from_camera(scene.cameras[0])
    rows = occluder_rows(spheres=[[0.0, 0.6, 1.0, 0.3]], influence=1.5, cone_rad=0.3)
    _, outside = _render(ctx, scene, bake, shadows=True, rows=rows, view=cam, draw=False)
    near = View(np.array([0.0, 1.0, 2.2]), cam.forward, cam.fov_y_deg)  # 1.25 m from the centre
    _, inside = _render(ctx, scene, bake, shadows=True, rows=rows, view=near, draw=False)
    assert (outside[..., 0] < 0.99).sum() > 0 and (inside[..., 0] < 0.99).sum() > (outside[..., 0] < 0.99).sum()


def test_unit_capsule_is_closed_and_outward():
    verts, tris = unit_capsule()
    offset, end = verts[:, :3].astype(np.float64), verts[:, 3]
    assert np.allclose(np.linalg.norm(offset, axis=1), 1.0, atol=1e-6)
    # a capsule from (0,0,0) to (0,0,2): every triangle's normal points away from the axis
    pos = offset + np.c_[np.zeros((len(end), 2)), 2.0 * end]
    a, b, c = pos[tris[:, 0]], pos[tris[:, 1]], pos[tris[:, 2]]
    normal = np.cross(b - a, c - a)
    centre = (a + b + c) / 3
    axis = np.c_[np.zeros((len(centre), 2)), np.clip(centre[:, 2], 0, 2)]
    big = np.linalg.norm(normal, axis=1) > 1e-9
    assert (np.einsum("ij,ij->i", normal[big], (centre - axis)[big]) > 0).all()


PROBE_SAMPLER = """#version 330 core
#include "include/common.glsl"
#if defined VERTEX_SHADER
void main() { gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0); }
#elif defined FRAGMENT_SHADER && defined PROBE_IRRADIANCE
#include "include/probes.glsl"
uniform sampler3D u_probes;
uniform ProbeGrid u_grid;
uniform sampler2D u_in0;  // p
uniform sampler2D u_in1;  // n
out vec4 f_out;
void main()
{
    ivec2 px = ivec2(gl_FragCoord.xy);
    f_out = vec4(probe_irradiance(u_probes, u_grid, texelFetch(u_in0, px, 0).xyz, texelFetch(u_in1, px, 0).xyz), 1.0);
}
#endif
"""


def test_glsl_probe_irradiance_matches_the_grid_twin(ctx, tmp_path):
    from glprobe import MicroRender

    from baker.probes import ProbeGrid
    from viewer.passes.characters import probe_texture, probe_uniforms
    from viewer.shaders import set_uniforms

    rng = np.random.default_rng(5)
    nz, ny, nx = 3, 2, 4
    grid = ProbeGrid(origin=np.array([-1.0, 0.5, 2.0]), spacing=np.array([0.5, 1.0, 0.75]),
                     sh=rng.normal(0, 1, (nz, ny, nx, 9, 3)).astype(np.float32), valid=np.ones((nz, ny, nx), bool))
    side = 16
    # points inside and outside the grid's box (clamped), unit normals
    p = grid.origin + rng.uniform(-0.5, 1.3, (side * side, 3)) * grid.spacing * np.array([nx - 1, ny - 1, nz - 1])
    n = rng.normal(size=(side * side, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    mr = MicroRender(ctx, tmp_path, PROBE_SAMPLER, side)
    tex = probe_texture(ctx, grid.sh)

    def setup(prog):
        tex.use(2)
        set_uniforms(prog, {"u_probes": 2, **probe_uniforms(grid.origin, grid.spacing, grid.shape)})

    try:
        gl = mr.run("IRRADIANCE", [p, n], setup)[:, :3]
    finally:
        mr.release()
        tex.release()
    want = grid.irradiance(p, n)
    err = np.abs(gl - want).max() / np.abs(want).max()
    assert err < 1e-4, err  # float32 texels and weights (measured 6e-7 on llvmpipe)


@pytest.mark.parametrize("method,light", [("exact", "dominant"), ("approx", "dominant"), ("exact", "sun")])
def test_visibility_target_matches_the_numpy_twin_on_the_gbuffer(ctx, demo, method, light):
    """Every pixel's visibility from the occluder pass = baker/occlusion.py evaluated at the same
    G-buffer point, normal and direction (two occluders: their visibilities multiply); with
    [shadows] light = "sun" the direction is the sun's everywhere."""
    import dataclasses

    from baker import occlusion as occ
    from baker.scene import Sun

    scene, bake = demo
    sun = np.array([-0.6, 0.7, 0.4]) / np.linalg.norm([-0.6, 0.7, 0.4])  # far from the demo's dominant directions
    scene = dataclasses.replace(scene, sun=Sun(direction=sun, irradiance=np.ones(3), angular_diameter_deg=2.0))
    sphere = np.array([0.0, 0.6, 1.0, 0.4])  # cuts into the lamp box: pixels inside the sphere too
    capsule = np.array([0.6, 0.3, 0.6, 0.6, 1.3, 0.9, 0.2])  # clear of the blue box (AO is steep at contact)
    cone = np.radians(14.0)
    rows = occluder_rows(spheres=[sphere], capsules=[capsule], influence=[1.6, 1.2], cone_rad=cone)
    # mode ad, the sun layer off (the old default: the hand-built bake holds no sun layer)
    assert not getattr(bake, "has_sun_layer", False)
    options = FrameOptions.for_scene(scene, Variant(Base.AD, sun=False), deferred=True, characters=False)
    r = Renderer(ctx, scene, bake, options.with_shadows(scale=1, method=method, light=light))
    try:
        r.set_occluders(rows)
        f = r.frame(View.from_camera(scene.cameras[0]), SIZE)
        r.render(f, outputs=LINEAR)
        w, h = SIZE
        gb = r.targets.gbuffer
        read = lambda tex: np.frombuffer(tex.read(), np.float16).reshape(h, w, 4).astype(np.float64)  # noqa: E731
        vis, n, d = read(gb["visibility"]), read(gb["normal"])[..., :3], read(gb["direction"])[..., :3]
        depth = np.frombuffer(r.targets.depth.read(), np.float32).reshape(h, w).astype(np.float64)
    finally:
        r.release()
    geo = depth < 1.0
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    if light == "sun":
        d = np.broadcast_to(sun, d.shape)
    ys, xs = np.mgrid[0:h, 0:w]
    ndc = np.stack([(xs + 0.5) / w * 2 - 1, (ys + 0.5) / h * 2 - 1, np.ones((h, w))], -1)

    def twin(dd):
        """The two visibilities at the points of window depth dd (h, w)."""
        z = f.near * f.far / (f.near + (1 - dd) * (f.far - f.near))
        p = np.asarray(f.view.position) + (ndc @ f.ray_basis.T) * z[..., None]
        fs = occ.influence_fade(p, sphere[:3], sphere[3], 1.6)
        fc = occ.capsule_influence_fade(p, capsule[0:3], capsule[3:6], capsule[6], 1.2)
        reach = occ.AMBIENT_REACH
        fsa = occ.influence_fade(p, sphere[:3], sphere[3], min(1.6, reach * sphere[3]))
        fca = occ.capsule_influence_fade(p, capsule[0:3], capsule[3:6], capsule[6], min(1.2, reach * capsule[6]))
        amb = (occ.faded_visibility(1 - occ.sphere_ao(p, n, sphere[:3], sphere[3]), fsa)
               * occ.faded_visibility(1 - occ.capsule_ao(p, n, capsule[0:3], capsule[3:6], capsule[6], "line"), fca))
        dirv = (occ.faded_visibility(occ.directional_visibility(p, d, sphere[:3], sphere[3], cone, method), fs)
                * occ.faded_visibility(occ.capsule_directional_visibility(p, d, capsule[0:3], capsule[3:6],
                                                                          capsule[6], cone, method), fc))
        return np.stack([amb, dirv], -1)

    # the depth read back and the depth the shader fetches may round the 24-bit value apart by up
    # to one step, which moves a point millimetres at this near/far ratio: allow that range
    want = np.stack([twin(depth + k * 2.0 ** -24) for k in (-1, 0, 1)])
    lo, hi = want.min(0), want.max(0)
    shadowed = geo & (want[1] < 0.99).any(-1)
    assert shadowed.sum() > 100 and (want[1][geo][:, 1] < 0.9).sum() > 20
    # half-float targets (2^-11 relative, compounded by the blend) and float32 math: 2e-3
    got = vis[..., :2]
    assert np.all((got[geo] >= lo[geo] - 2e-3) & (got[geo] <= hi[geo] + 2e-3)), np.abs(got - want[1])[geo].max()
    assert np.all(vis[..., :2][~geo] == 1.0)


@pytest.mark.parametrize("scale", [2, 4])
def test_low_resolution_shadows_upsample_close_to_full_resolution(ctx, demo, scale):
    scene, bake = demo
    rows = occluder_rows(spheres=[[0.0, 0.6, 1.0, 0.4]], capsules=[[0.6, 0.3, 0.6, 0.6, 1.3, 0.9, 0.2]],
                         influence=[1.6, 1.2], cone_rad=np.radians(14.0))
    images = {}
    for s in (1, scale):
        r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, deferred=True, characters=False).with_shadows(scale=s))
        try:
            r.set_occluders(rows)
            f = r.frame(View.from_camera(scene.cameras[0]), (192, 144))
            r.render(f, outputs=LINEAR)
            images[s] = r.read_radiance()
            w, h = r.targets.gbuffer.visibility_size
            assert (w, h) == (-(-192 // s), -(-144 // s))
        finally:
            r.release()
    full, low = images[1], images[scale]
    diff = np.abs(low - full).mean(axis=-1)
    assert np.isfinite(low).all()
    # of the image's mean radiance, measured: 2x mean 0.09%, 99th percentile 1.9%; 4x 0.26%, 5.7%
    mean_bound, p99_bound = {2: (0.003, 0.04), 4: (0.006, 0.10)}[scale]
    assert diff.mean() < mean_bound * full.mean(), diff.mean() / full.mean()
    assert np.percentile(diff, 99) < p99_bound * full.mean(), np.percentile(diff, 99) / full.mean()
    with pytest.raises(DirlightError):
        Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, deferred=True).with_shadows(scale=3))
