"""Rigid props: the cone fit against Monte Carlo and exact solid angles, the twin formulas, the
baked volume's lookups, and the prop occluder pass against its numpy twin: rotation, scale,
points inside, flat props, overlapping props, the camera inside the grid."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import constant_sh, make_bake, make_scene, material, quad

from baker import occlusion as occ
from baker import props
from baker.propcones import fibonacci_sphere, prop_cones, sphere_cone
from baker.scene import Camera
from baker.variant import Base, Variant
from viewer.camera import View, pixel_rays
from viewer.options import FrameOptions
from viewer.passes.props import PropPlacement
from viewer.renderer import LINEAR, Renderer

MC_RAYS = 1 << 15


def _mesh(tm: trimesh.Trimesh, albedo=(0.5, 0.5, 0.5)) -> props.PropMesh:
    v = np.asarray(tm.vertices, np.float32)
    return props.PropMesh(v, np.asarray(tm.vertex_normals, np.float32), np.asarray(tm.faces, np.int32),
                          np.tile(np.asarray(albedo, np.float32), (len(v), 1)))


def _table(scale=1.0) -> props.PropMesh:
    """A table: a thin top on four legs, standing on y = 0 (1 x 0.6 m, 0.7 m high)."""
    parts = [trimesh.creation.box((1.0, 0.04, 0.6), trimesh.transformations.translation_matrix((0, 0.68, 0)))]
    for sx in (-0.45, 0.45):
        for sz in (-0.25, 0.25):
            parts.append(trimesh.creation.box((0.05, 0.66, 0.05),
                                              trimesh.transformations.translation_matrix((sx, 0.33, sz))))
    m = trimesh.util.concatenate(parts)
    m.apply_scale(scale)
    return _mesh(m)


def _uniform_dirs(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ---------------------------------------------------------------- the twin formulas against Monte Carlo
@pytest.mark.parametrize("theta_deg", [5.0, 30.0, 60.0, 89.0, 90.0, 100.0, 135.0, 175.0])
def test_cone_ao_is_the_cosine_weighted_share_of_the_cap(theta_deg):
    """cone_ao = (1/pi) int over the hemisphere of n.w [w in the cap]: above, across and below the
    horizon, for caps under and over 90 degrees."""
    rng = np.random.default_rng(int(theta_deg))
    w = _uniform_dirs(rng, MC_RAYS)
    n = np.array([0.0, 1.0, 0.0])
    cos_t = np.cos(np.radians(theta_deg))
    for alpha in np.radians([0.0, 40.0, 80.0, 100.0, 150.0, 180.0]):
        axis = np.array([np.sin(alpha), np.cos(alpha), 0.0])
        inside = (w @ axis) >= cos_t
        weight = np.maximum(w @ n, 0.0)
        est = 4.0 * (weight * inside).mean()  # (1/pi) x 4 pi x mean
        sigma = 4.0 * np.std(weight * inside) / np.sqrt(MC_RAYS)
        got = float(occ.cone_ao(n, axis, cos_t))
        assert abs(got - est) < 4 * sigma + 2e-3, (theta_deg, np.degrees(alpha), got, est)


@pytest.mark.parametrize("method,tol", [("exact", 0.0), ("approx", 0.12)])
def test_cone_directional_visibility_against_monte_carlo(method, tol):
    rng = np.random.default_rng(7)
    for _ in range(24):
        theta_l, theta_s = rng.uniform(0.02, 0.6), rng.uniform(0.05, 2.8)
        d = _uniform_dirs(rng, 1)[0]
        axis = _uniform_dirs(rng, 1)[0]
        # uniform directions in the light cone around d
        u = rng.uniform(size=MC_RAYS)
        cz = 1 - u * (1 - np.cos(theta_l))
        phi = rng.uniform(0, 2 * np.pi, MC_RAYS)
        t1 = np.cross(d, [1.0, 0, 0] if abs(d[0]) < 0.9 else [0, 1.0, 0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(d, t1)
        s = np.sqrt(1 - cz * cz)
        w = cz[:, None] * d + (s * np.cos(phi))[:, None] * t1 + (s * np.sin(phi))[:, None] * t2
        truth = 1.0 - ((w @ axis) >= np.cos(theta_s)).mean()
        got = float(occ.cone_directional_visibility(d, axis, np.cos(theta_s), theta_l, method))
        assert abs(got - truth) < 4 * np.sqrt(max(truth * (1 - truth), 1e-4) / MC_RAYS) + 2e-3 + tol


# ---------------------------------------------------------------- the cone fit
def test_a_plate_seen_from_above_its_edge_hides_its_exact_solid_angle():
    """Points near an edge: above the middle of a plate's edge the plate is two corner rectangles;
    the solid angle of a rectangle a x b seen from height h above a corner is
    asin(a b / sqrt((a^2 + h^2)(b^2 + h^2)))."""
    a, b = 1.0, 0.6  # full length along x from the edge point, half width along z
    quad_tris = np.array([[[0, 0, -b], [a, 0, -b], [a, 0, b]], [[0, 0, -b], [a, 0, b], [0, 0, b]]], np.float64)
    for h, x in ((0.05, 0.0), (0.2, 0.0), (0.2, -0.1), (0.1, 0.02)):
        got = prop_cones(quad_tris, np.array([[x, h, 0.0]]), rays=4096, seed=3)

        def corner(aa, bb, h=h):
            return np.arcsin(aa * bb / np.sqrt((aa * aa + h * h) * (bb * bb + h * h)))

        # the plate spans [-x, a - x] along x from the point's foot: one rectangle on each side
        # of the foot (x > 0), or the difference of two (x < 0, beyond the edge)
        near = corner(x, b) if x >= 0 else -corner(-x, b)
        omega = 2 * (corner(a - x, b) + near)
        f_true = omega / (4 * np.pi)
        sigma = np.sqrt(f_true * (1 - f_true) / 4096)
        assert abs(got["fraction"][0] - f_true) < 4 * sigma + 2e-3, (h, x, got["fraction"][0], f_true)
        assert got["axis"][0, 1] < -0.5 and got["axis"][0, 0] > 0  # down, and towards the plate


@pytest.mark.slow
def test_the_baked_volume_reproduces_a_sphere_cap_between_its_cells():
    c, r = np.array([0.0, 0.5, 0.0]), 0.4
    sphere = _mesh(trimesh.creation.icosphere(4, r).apply_translation(c))
    vol, st = props.bake_volume(sphere, margin=1.0, resolution=24, rays=1024, seed=1)
    rng = np.random.default_rng(0)
    dirs = _uniform_dirs(rng, 200)
    pts = c + dirs * rng.uniform(0.6, 1.2, (200, 1))  # between cells, 0.2-0.8 m off the surface
    axis, cos = props.cone_of(props.sample(vol, pts))
    t_axis, t_cos = sphere_cone(c, r, pts)
    f, f_true = (1 - cos) / 2, (1 - t_cos) / 2
    # trilinear interpolation of a function with curvature ~ 1 / D^3 across 0.11 m cells
    assert np.abs(f - f_true).max() < 0.012 and np.abs(f - f_true).mean() < 0.004
    assert np.degrees(np.arccos(np.clip(np.sum(axis * t_axis, 1), -1, 1))).max() < 3.0
    assert st["inside"] > 0 and vol.inside[tuple(np.array(vol.inside.shape) // 2)]


def test_inside_cells_carry_the_nearest_outside_cone_and_are_marked():
    box = _mesh(trimesh.creation.box((0.6, 0.6, 0.6)))
    vol, _ = props.bake_volume(box, margin=0.5, resolution=16, rays=256)
    assert vol.inside.sum() > 8 and not vol.inside[0, 0, 0]
    assert vol.cone[..., 3].max() < 0.75  # no "fully occluded" (f = 1) value left in the grid to bleed
    # just outside a face, the lookup is the outside value, not a blend with f = 1
    q = np.array([[0.0, 0.0, 0.31]])
    f = props.sample(vol, q)[0, 3]
    assert 0.3 < f < 0.6


def test_scale_moves_the_grid_with_the_prop_and_keeps_the_cones():
    """The grid is in metres around the scaled mesh: x 0.1 and x 10 give the same cells and the
    same occlusion at the scaled points (solid angles do not change with scale)."""
    base = _table()
    vol1, st1 = props.bake_volume(base, margin=0.5, resolution=12, rays=256, seed=2)
    pts = np.array([[0.0, 0.1, 0.0], [0.6, 0.3, 0.1], [-0.2, 0.9, 0.4], [0.3, 0.0, -0.5]])
    for s in (0.1, 10.0):
        vol, st = props.bake_volume(_table(s), margin=0.5 * s, resolution=12, rays=256, seed=2)
        assert st["shape"] == st1["shape"]
        np.testing.assert_allclose(vol.spacing, vol1.spacing * s, rtol=1e-6)
        np.testing.assert_allclose(props.sample(vol, pts * s), props.sample(vol1, pts), atol=0.02)


def test_a_flat_prop_and_an_empty_one_are_finite():
    flat = _mesh(trimesh.Trimesh([[-0.5, 0, -0.5], [0.5, 0, -0.5], [0.5, 0, 0.5], [-0.5, 0, 0.5]],
                                 [[0, 2, 1], [0, 3, 2]], process=False))
    vol, st = props.bake_volume(flat, margin=props.PROP_MARGIN * 1.0, resolution=8, rays=256)
    assert np.isfinite(vol.cone).all() and not vol.inside.any() and min(vol.shape) >= 2
    below = props.sample(vol, np.array([[0.0, -0.1, 0.0]]))[0]
    assert below[3] > 0.2 and below[1] > 0  # hidden upwards
    amb, dirv = props.prop_visibility(vol, np.eye(4), np.array([[0.0, -0.1, 0.0]]), np.array([[0.0, 1.0, 0.0]]),
                                      np.array([[0.0, 1.0, 0.0]]), 0.2)
    assert amb[0] < 0.5 and dirv[0] < 0.05
    with pytest.raises(Exception, match="resolution"):
        props.grid_layout(vol.box, 0.5, 1)


def test_volumes_round_trip_through_props_npz(tmp_path):
    vol, _ = props.bake_volume(_table(), margin=0.4, resolution=8, rays=64, owner=3)
    props.write(tmp_path / props.FILE, [vol, vol])
    back = props.read(tmp_path / props.FILE)
    assert len(back) == 2 and back[0].owner == 3 and back[0].shape == vol.shape
    np.testing.assert_allclose(back[0].cone, vol.cone, atol=1e-3)  # stored as half floats
    np.testing.assert_array_equal(back[1].inside, vol.inside)
    assert back[0].margin == vol.margin and back[0].spacing == vol.spacing


# ---------------------------------------------------------------- the pass against its twin
SIZE = (64, 48)
CONE = np.radians(12.0)


@pytest.fixture(scope="module")
def floor_scene():
    floor = quad((0, 0, 0), (5, 0, 0), (0, 0, -5), 0, "floor")
    cams = [Camera("above", np.array([0.3, 3.0, 2.2]), np.array([0.0, 0.0, 0.0]), 60.0),
            Camera("inside", np.array([0.2, 0.4, 0.9]), np.array([0.0, 0.0, -0.5]), 70.0)]
    scene = make_scene([floor], [material((0.6, 0.6, 0.6))], cams)
    sky = constant_sh((0.3, 0.3, 0.3))
    sky += props_sun_sh()
    return scene, make_bake(scene, [sky])


def props_sun_sh():
    from baker import sh

    d = np.array([0.4, 0.8, 0.3])
    return sh.project_delta(d / np.linalg.norm(d), np.array([2.0, 2.0, 2.0])).astype(np.float32)


def _pass_and_twin(ctx, scene, bake, meshes: dict, volumes: list, placements: list, camera: str = "above",
                   light: str = "dominant"):
    """The visibility target (h, w, 2) with these props, and the numpy twin at the floor points;
    light "sun": the light cone around the scene's sun direction."""
    assert not bake.has_sun_layer  # mode ad with the sun layer off (the old default for these bakes)
    options = FrameOptions.for_scene(scene, Variant(Base.AD, sun=False), deferred=True).with_shadows(scale=1, light=light)
    r = Renderer(ctx, scene, bake, options, prop_meshes=meshes)
    try:
        r.set_prop_volumes(volumes)
        r.set_props(placements)
        view = View.from_camera(scene.camera(camera))
        f = r.frame(view, SIZE)
        r.render(f, outputs=LINEAR)
        w, h = SIZE
        vis = np.frombuffer(r.targets.gbuffer["visibility"].read(), np.float16).reshape(h, w, 4)[::-1, :, :2]
        direction = np.frombuffer(r.targets.gbuffer["direction"].read(), np.float16).reshape(h, w, 4)[::-1, :, :3]
    finally:
        r.release()
    rays = pixel_rays(view, SIZE).reshape(-1, 3)
    o = np.asarray(view.position, np.float64)
    t = -o[1] / rays[:, 1]
    p = o + t[:, None] * rays
    d = direction.reshape(-1, 3).astype(np.float64)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)  # 0 off the floor (sky)
    if light == "sun":
        d = np.tile(scene.sun.direction / np.linalg.norm(scene.sun.direction), (len(d), 1))
    n = np.tile([0.0, 1.0, 0.0], (len(p), 1))
    amb, dirv = np.ones(len(p)), np.ones(len(p))
    by_owner = {v.owner: v for v in volumes}
    for pl in placements:
        a, b = props.prop_visibility(by_owner[pl.owner], pl.matrix, p, n, d, pl.cone_rad, pl.influence)
        amb, dirv = amb * a, dirv * b
    return vis.astype(np.float64), np.stack([amb, dirv], -1).reshape(SIZE[1], SIZE[0], 2), p.reshape(SIZE[1], SIZE[0], 3)


def _yaw(deg, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    a = np.radians(deg)
    m = np.eye(4)
    m[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    m[:3, 3] = t
    return m


def _close(vis, twin, atol=0.03, share=0.995):
    """The pass matches its twin within atol on nearly every floor pixel (a few pixels sit on a
    discontinuity of the occupancy test, where 8-bit filtering weights decide)."""
    err = np.abs(vis - twin)[np.isfinite(twin).all(-1)]
    assert (err <= atol).mean() >= share, (err.max(), (err > atol).mean())


@pytest.fixture(scope="module")
def table_volume():
    return props.bake_volume(_table(), margin=0.8, resolution=16, rays=256, seed=0, owner=0)[0]


def test_the_prop_pass_matches_its_twin_and_rotates_with_the_prop(ctx, floor_scene, table_volume):
    scene, bake = floor_scene
    meshes = {0: _table()}
    place = [PropPlacement(0, _yaw(90.0, (0.2, 0.0, -0.3)), CONE)]
    vis, twin, p = _pass_and_twin(ctx, scene, bake, meshes, [table_volume], place)
    assert (vis[..., 0] < 0.9).sum() > 40 and (vis[..., 1] < 0.5).sum() > 10
    _close(vis, twin)
    # against the world: cones traced around the rotated mesh itself at the floor points
    m = place[0].matrix
    world = _table().placed(m).triangles
    under = np.abs(p[..., 0] - 0.2) < 0.25
    under &= np.abs(p[..., 2] + 0.3) < 0.4  # under the rotated table: x and z swap
    truth = prop_cones(world, p[under], rays=1024)
    ao_true = occ.cone_ao(np.array([0.0, 1.0, 0.0]), truth["axis"], truth["cos_aperture"])
    assert under.sum() > 10
    assert np.abs(1 - vis[under][:, 0] - ao_true).mean() < 0.06
    # unrotated, the same floor strip is partly outside the table: the occlusion differs
    vis0, _, _ = _pass_and_twin(ctx, scene, bake, meshes, [table_volume], [PropPlacement(0, _yaw(0.0, (0.2, 0, -0.3)), CONE)])
    assert np.abs(vis0[..., 0] - vis[..., 0]).max() > 0.2


def test_the_light_cone_can_follow_the_sun(ctx, floor_scene, table_volume):
    """[shadows] light = "sun": the prop pass takes the sun's direction for every pixel (a low sun
    from -x, far from the floor's dominant direction, moves the shadow to +x)."""
    import dataclasses

    from baker.scene import Sun

    scene, bake = floor_scene
    low = np.array([-0.8, 0.45, 0.1])
    scene = dataclasses.replace(scene, sun=Sun(direction=low / np.linalg.norm(low), irradiance=np.ones(3)))
    place = [PropPlacement(0, np.eye(4), CONE)]
    vis, twin, p = _pass_and_twin(ctx, scene, bake, {0: _table()}, [table_volume], place, light="sun")
    _close(vis, twin)
    dom, _, _ = _pass_and_twin(ctx, scene, bake, {0: _table()}, [table_volume], place)
    dark_sun, dark_dom = vis[..., 1] < 0.5, dom[..., 1] < 0.5
    assert dark_sun.sum() > 10 and p[dark_sun][:, 0].mean() > p[dark_dom][:, 0].mean() + 0.3


def test_points_inside_the_prop_are_fully_occluded(ctx, floor_scene):
    scene, bake = floor_scene
    block = _mesh(trimesh.creation.box((0.8, 0.6, 0.8)))  # centred on y = 0: the floor cuts through it
    vol = props.bake_volume(block, margin=0.6, resolution=16, rays=256, owner=0)[0]
    vis, twin, p = _pass_and_twin(ctx, scene, bake, {0: block}, [vol], [PropPlacement(0, np.eye(4), CONE)])
    deep = (np.abs(p[..., 0]) < 0.25) & (np.abs(p[..., 2]) < 0.25)
    assert deep.sum() > 4 and np.all(vis[deep] == 0.0)
    _close(vis, twin)


def test_overlapping_props_multiply(ctx, floor_scene, table_volume):
    scene, bake = floor_scene
    meshes = {0: _table(), 1: _table()}
    vol_b = props.PropVolume(1, table_volume.origin, table_volume.spacing, table_volume.cone, table_volume.inside,
                             table_volume.box, table_volume.margin)
    a = PropPlacement(0, _yaw(0.0, (0.0, 0.0, 0.0)), CONE)
    b = PropPlacement(1, _yaw(30.0, (0.3, 0.0, 0.2)), CONE)
    both, twin, _ = _pass_and_twin(ctx, scene, bake, meshes, [table_volume, vol_b], [a, b])
    only_a, _, _ = _pass_and_twin(ctx, scene, bake, meshes, [table_volume, vol_b], [a])
    only_b, _, _ = _pass_and_twin(ctx, scene, bake, meshes, [table_volume, vol_b], [b])
    np.testing.assert_allclose(both, only_a * only_b, atol=2e-3)  # multiply blending, half floats
    _close(both, twin)


def test_camera_inside_the_grid(ctx, floor_scene, table_volume):
    scene, bake = floor_scene
    # the "inside" camera stands 0.4 m up within the table's 0.8 m margin: the box is drawn by its
    # back faces, which surround the camera
    vis, twin, _ = _pass_and_twin(ctx, scene, bake, {0: _table()}, [table_volume],
                                  [PropPlacement(0, np.eye(4), CONE)], camera="inside")
    assert np.isfinite(vis).all() and (vis[..., 0] < 0.9).sum() > 40
    _close(vis, twin)


@pytest.mark.parametrize("s", [0.1, 10.0])
def test_a_prop_scaled_by_a_tenth_and_by_ten_shadows_the_same(ctx, floor_scene, table_volume, s):
    """The prop, its margin and the camera all scaled by s: the same visibility image."""
    scene, bake = floor_scene
    place = [PropPlacement(0, np.eye(4), CONE)]
    ref, _, _ = _pass_and_twin(ctx, scene, bake, {0: _table()}, [table_volume], place)
    scaled = props.bake_volume(_table(s), margin=0.8 * s, resolution=16, rays=256, owner=0)[0]
    cam = scene.camera("above")
    floor = quad((0, 0, 0), (5 * s, 0, 0), (0, 0, -5 * s), 0, "floor")
    moved = make_scene([floor], scene.materials, [Camera("above", cam.position * s, cam.target * s, cam.fov_y_deg)])
    vis, twin, _ = _pass_and_twin(ctx, moved, make_bake(moved, [bake.sh[0, 0]]), {0: _table(s)}, [scaled], place)
    _close(vis, twin)
    assert np.abs(vis - ref).mean() < 0.01 and (ref[..., 0] < 0.9).sum() > 40


def test_fibonacci_directions_are_unit_and_balanced():
    d = fibonacci_sphere(1000)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert np.abs(d.mean(0)).max() < 2e-3


# ---------------------------------------------------------------- the bake
def _prop_scene(tmp_path, size=(0.6, 0.4, 0.6), extra=""):
    from scenegen import box as glb_box
    from scenegen import quad as glb_quad
    from scenegen import write_scene

    write_scene(tmp_path / "scene" / "prop", {"crate": glb_box([0, size[1] / 2, 0], size, "crate", (0.6, 0.4, 0.2))}, "")
    toml = ("[sky]\nradiance = [0.3, 0.3, 0.3]\n[bake]\ntexel_density = 2\nsamples = 16\nbounces = 0\n"
            '[[camera]]\nname = "a"\nposition = [0, 3, 4]\ntarget = [0, 0, 0]\n'
            '[[occluder]]\nkind = "prop"\nmesh = "prop/scene.glb"\npath = [[0.5, 0, 0]]\nrotation_deg = [0, 30, 0]\n'
            "influence = 0.7\n" + extra)
    return write_scene(tmp_path / "scene", {"ground": glb_quad([0, 0, 0], [4, 4], 1, "ground")}, toml)


def test_the_bake_stores_one_volume_per_prop_and_the_prop_file_is_part_of_the_key(tmp_path):
    from baker.bake import bake, resolve_config
    from baker.bakefolder import FORMAT_VERSION, read_bake
    from baker.errors import DirlightError
    from baker.scene import load_scene

    path = _prop_scene(tmp_path)
    scene = load_scene(path)
    b = read_bake(bake(scene, resolve_config(scene, workers=1, prop_resolution=12), log=lambda m: None))
    assert b.manifest["format_version"] == FORMAT_VERSION and props.FILE in b.manifest["files"]
    (vol,) = b.props
    assert vol.owner == 0 and max(vol.shape) == 12 and vol.margin == 0.7
    np.testing.assert_allclose(vol.box, [[-0.3, 0, -0.3], [0.3, 0.4, 0.3]], atol=1e-6)
    assert b.manifest["stats"]["props"]["props"][0]["cells"] == int(np.prod(vol.shape))
    # a different prop mesh is a different scene
    from scenegen import box as glb_box
    from scenegen import write_scene

    write_scene(tmp_path / "scene" / "prop", {"crate": glb_box([0, 0.3, 0], (0.6, 0.6, 0.6), "crate")}, "")
    assert load_scene(path).content_hash != scene.content_hash
    with pytest.raises(DirlightError, match="prop resolution"):
        resolve_config(scene, prop_resolution=1000)


def test_a_flat_prop_through_the_pass(ctx, floor_scene):
    """A zero-thickness plate 0.5 m over the floor: its grid is 2 margins tall, nothing is inside,
    the floor below it darkens, and the pass matches its twin."""
    scene, bake = floor_scene
    plate = _mesh(trimesh.Trimesh([[-0.5, 0.5, -0.4], [0.5, 0.5, -0.4], [0.5, 0.5, 0.4], [-0.5, 0.5, 0.4]],
                                  [[0, 2, 1], [0, 3, 2]], process=False))
    vol = props.bake_volume(plate, margin=0.6, resolution=16, rays=256, owner=0)[0]
    assert not vol.inside.any()
    vis, twin, p = _pass_and_twin(ctx, scene, bake, {0: plate}, [vol], [PropPlacement(0, _yaw(15.0), CONE)])
    under = (np.abs(p[..., 0]) < 0.3) & (np.abs(p[..., 2]) < 0.25)
    assert np.isfinite(vis).all() and vis[under][:, 0].max() < 0.9
    _close(vis, twin)
