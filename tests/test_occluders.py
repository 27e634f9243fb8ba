"""Dynamic occluders: the [[occluder]] / [shadows] schema (typed entries, one-line errors naming
the key), ping-pong paths, the capsule walker, one frame's primitives, and the meshes to draw them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scenegen import write_quad_gltf

from baker.errors import DirlightError
from baker.occluders import (
    DEFAULT_INFLUENCE_RADII,
    STRIDE,
    capsule_mesh,
    character_capsules,
    frame_occluders,
    path_position,
    sphere_mesh,
    walk_joints,
)
from baker.scene import (
    CHARACTER_LODS,
    CapsuleOccluder,
    CharacterOccluder,
    PropOccluder,
    Shadows,
    SphereOccluder,
    load_scene,
)

ASSETS = Path(__file__).resolve().parents[1] / "assets" / "scenes"
LEFT_FOOT = 7  # full walker: head, torso, pelvis, then per side (left first) arm x 2, leg x 2, foot
MATERIAL = {"name": "grey", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0]}}

GOOD = '''
[shadows]
cone_deg = 15
influence = 2.0
method = "approx"

[[occluder]]
kind = "sphere"
center = [0, 1, 0]
radius = 0.5
cone_deg = 5

[[occluder]]
kind = "sphere"
path = [[0, 1, 0], [2, 1, 0]]
speed = 1.0
radius = 0.25
influence = 0.9

[[occluder]]
kind = "capsule"
a = [0, 0.3, 0]
b = [0, 1.5, 0]
radius = 0.3
path = [[1, 0, 1], [1, 0, -1]]
speed = 0.5

[[occluder]]
kind = "character"
path = [[0, 0, 4], [0, 0, -4]]
speed = 1.2
height = 1.7
spheres = 6

[[occluder]]
kind = "prop"
mesh = "quad.gltf"
path = [[3, 0, 0]]
scale = 2
rotation_deg = [0, 90, 0]
'''


def _scene(tmp_path: Path, extra: str):
    return load_scene(write_quad_gltf(tmp_path, MATERIAL, [], toml_extra=extra))


# ---------------------------------------------------------------- scene.toml
def test_every_kind_parses_to_typed_fields(tmp_path):
    sc = _scene(tmp_path, GOOD)
    assert sc.shadows == Shadows(cone_deg=15.0, influence=2.0, method="approx")
    sphere, moving, capsule, walker, prop = sc.occluders
    assert isinstance(sphere, SphereOccluder) and sphere.kind == "sphere"
    np.testing.assert_array_equal(sphere.path, [[0, 1, 0]])
    assert sphere.speed == 0.0 and sphere.radius == 0.5 and sphere.cone_deg == 5.0 and sphere.influence is None
    assert isinstance(moving, SphereOccluder) and moving.path.shape == (2, 3) and moving.influence == 0.9
    assert isinstance(capsule, CapsuleOccluder)
    np.testing.assert_array_equal(capsule.b, [0, 1.5, 0])
    assert isinstance(walker, CharacterOccluder) and walker.kind == "character"
    assert walker.height == 1.7 and walker.spheres == 6 and walker.speed == 1.2
    assert isinstance(prop, PropOccluder) and prop.mesh == (tmp_path / "quad.gltf").resolve()
    np.testing.assert_array_equal(prop.scale, [2, 2, 2])
    np.testing.assert_array_equal(prop.rotation_deg, [0, 90, 0])


def test_defaults(tmp_path):
    sc = _scene(tmp_path, '[[occluder]]\nkind = "character"\npath = [[0, 0, 0]]\n')
    assert sc.shadows == Shadows() and sc.shadows.cone_deg == 10.0 and sc.shadows.method == "exact"
    (walker,) = sc.occluders
    assert walker.height == 1.8 and walker.spheres == CHARACTER_LODS[-1] and walker.speed == 0.0
    assert walker.cone_deg is None and walker.influence is None
    assert _scene(tmp_path, "").occluders == []


BAD = {
    "unknown_top_key": ('[shadow]\ncone_deg = 3\n', "unknown key 'shadow'"),
    "unknown_shadows_key": ('[shadows]\ncone = 3\n', "unknown key 'cone' in [shadows]"),
    "cone_range": ('[shadows]\ncone_deg = 95\n', "shadows.cone_deg"),
    "method": ('[shadows]\nmethod = "fast"\n', "shadows.method"),
    "influence_zero": ('[shadows]\ninfluence = 0\n', "shadows.influence"),
    "no_kind": ('[[occluder]]\nradius = 1\n', "needs 'kind'"),
    "bad_kind": ('[[occluder]]\nkind = "cube"\n', "unknown kind 'cube'"),
    "unknown_key": ('[[occluder]]\nkind = "sphere"\ncenter = [0, 0, 0]\nradius = 1\ncolour = 2\n',
                    "unknown key 'colour' in [[occluder]] #1 (sphere)"),
    "key_of_other_kind": ('[[occluder]]\nkind = "sphere"\ncenter = [0, 0, 0]\nradius = 1\nheight = 2\n',
                          "unknown key 'height'"),
    "sphere_no_radius": ('[[occluder]]\nkind = "sphere"\ncenter = [0, 0, 0]\n', "needs 'radius'"),
    "sphere_radius": ('[[occluder]]\nkind = "sphere"\ncenter = [0, 0, 0]\nradius = -1\n', "radius"),
    "sphere_no_place": ('[[occluder]]\nkind = "sphere"\nradius = 1\n', "needs 'center' or 'path'"),
    "sphere_both": ('[[occluder]]\nkind = "sphere"\nradius = 1\ncenter = [0, 0, 0]\npath = [[0, 0, 0]]\n',
                    "not both"),
    "center_shape": ('[[occluder]]\nkind = "sphere"\nradius = 1\ncenter = [0, 0]\n', "center must be a list of 3"),
    "capsule_no_b": ('[[occluder]]\nkind = "capsule"\na = [0, 0, 0]\nradius = 1\n', "needs 'b'"),
    "character_no_path": ('[[occluder]]\nkind = "character"\nspeed = 1\n', "needs 'path'"),
    "empty_path": ('[[occluder]]\nkind = "character"\npath = []\n', "path must be a list of one or more"),
    "path_point": ('[[occluder]]\nkind = "character"\npath = [[0, 0, 0], [1, 0]]\nspeed = 1\n', "path[1]"),
    "needs_speed": ('[[occluder]]\nkind = "character"\npath = [[0, 0, 0], [1, 0, 0]]\n', "needs 'speed'"),
    "negative_speed": ('[[occluder]]\nkind = "character"\npath = [[0, 0, 0]]\nspeed = -1\n', "speed"),
    "height": ('[[occluder]]\nkind = "character"\npath = [[0, 0, 0]]\nheight = 10\n', "height"),
    "lod": ('[[occluder]]\nkind = "character"\npath = [[0, 0, 0]]\nspheres = 7\n', "spheres must be one of"),
    "lod_float": ('[[occluder]]\nkind = "character"\npath = [[0, 0, 0]]\nspheres = 6.0\n', "spheres must be one of"),
    "entry_cone": ('[[occluder]]\nkind = "character"\npath = [[0, 0, 0]]\ncone_deg = -1\n', "cone_deg"),
    "entry_influence": ('[[occluder]]\nkind = "character"\npath = [[0, 0, 0]]\ninfluence = "far"\n', "influence"),
    "prop_mesh_missing": ('[[occluder]]\nkind = "prop"\nmesh = "nope.glb"\npath = [[0, 0, 0]]\n', "mesh file not found"),
    "prop_scale": ('[[occluder]]\nkind = "prop"\nmesh = "quad.gltf"\npath = [[0, 0, 0]]\nscale = [1, 0, 1]\n', "scale"),
    "prop_rotation": ('[[occluder]]\nkind = "prop"\nmesh = "quad.gltf"\npath = [[0, 0, 0]]\nrotation_deg = 90\n',
                      "rotation_deg"),
    "not_tables": ('[occluder]\nkind = "sphere"\n', "[[occluder]] tables"),
    "shadow_light": ('[shadows]\nlight = "moon"\n', "shadows.light must be one of dominant, sun"),
    "shadow_light_no_sun": ('[shadows]\nlight = "sun"\n', "needs a [sun]"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_entries_give_one_line_naming_the_problem(tmp_path, name):
    extra, message = BAD[name]
    with pytest.raises(DirlightError) as e:
        _scene(tmp_path, extra)
    text = str(e.value)
    assert message in text and "\n" not in text, text


def test_generated_scenes_have_a_walker_and_shadows():
    for name in ("courtyard", "room"):
        sc = load_scene(ASSETS / name / "scene.toml")
        assert any(isinstance(o, CharacterOccluder) and len(o.path) >= 2 and o.speed > 0 for o in sc.occluders)
        assert "shadows" in (ASSETS / name / "scene.toml").read_text()


# ---------------------------------------------------------------- paths
PATH = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 0.0, 4.0]])  # 3 + 4 = 7 m


def test_path_ping_pong_endpoints_and_heading():
    speed = 2.0
    for t, want, heading in ((0.0, PATH[0], [1, 0, 0]), (1.0, [2, 0, 0], [1, 0, 0]), (2.5, [3, 0, 2], [0, 0, 1]),
                             (4.5, [3, 0, 2], [0, 0, -1]), (6.0, [2, 0, 0], [-1, 0, 0]), (7.0, PATH[0], [1, 0, 0]),
                             (8.0, [2, 0, 0], [1, 0, 0]), (-1.0, [2, 0, 0], [-1, 0, 0])):
        pos, h = path_position(PATH, speed, t)
        np.testing.assert_allclose(pos, want, atol=1e-12, err_msg=f"t={t}")
        np.testing.assert_allclose(h, heading, atol=1e-12, err_msg=f"t={t}")
    np.testing.assert_allclose(path_position(PATH, speed, 3.5)[0], PATH[-1], atol=1e-12)  # the far end


def test_path_is_continuous_in_t():
    speed, dt = 1.3, 1e-3
    ts = np.arange(-3.0, 20.0, dt)
    pos = np.array([path_position(PATH, speed, t)[0] for t in ts])
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    assert steps.max() <= speed * dt * (1 + 1e-6)
    assert steps.min() > 0  # never stops: there is no pause at the ends


@pytest.mark.parametrize("path", [[[1, 2, 3]], [[1, 2, 3], [1, 2, 3]], [[0, 0, 0], [0, 0, 0], [2, 0, 0], [2, 0, 0]]])
def test_degenerate_paths_never_nan(path):
    for t in (0.0, 0.5, 1.0, 7.3, -2.0):
        for speed in (0.0, 1.0):
            pos, h = path_position(np.array(path, float), speed, t)
            assert np.all(np.isfinite(pos)) and np.all(np.isfinite(h))
            assert np.linalg.norm(h) == pytest.approx(1.0)
    pos, h = path_position(np.array([[0, 0, 0], [0, 0, 0], [2, 0, 0], [2, 0, 0]], float), 1.0, 1.0)
    np.testing.assert_allclose(pos, [1, 0, 0])
    np.testing.assert_allclose(h, [1, 0, 0])


# ---------------------------------------------------------------- the walker
def _extent(caps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y = caps[:, [1, 4]]
    return y.min(1) - caps[:, 6], y.max(1) + caps[:, 6]


@pytest.mark.parametrize("lod", CHARACTER_LODS)
def test_walk_cycle_is_finite_and_within_the_height(lod):
    for height in (1.0, 1.8):
        for phase in np.linspace(-1.0, 2.0, 97):
            caps = character_capsules(height, phase, lod)
            assert caps.shape == (lod, 7) and np.all(np.isfinite(caps))
            assert np.all(caps[:, 6] > 0)
            lo, hi = _extent(caps)
            assert lo.min() >= -1e-9 and hi.max() <= height + 1e-9
            assert lo.min() == pytest.approx(0.0, abs=1e-9)  # a foot is always down (duty factor > 1/2)
            assert np.all(np.abs(caps[:, [0, 3]]) < 0.4 * height)


def test_full_walker_has_the_body_parts():
    caps = character_capsules(1.8, 0.3)
    assert 10 <= len(caps) <= 16
    head = caps[0]
    np.testing.assert_allclose(head[:3], head[3:6])  # a sphere
    lo, hi = _extent(caps)
    assert hi.max() == pytest.approx(1.8, abs=0.01)  # mid-stance: the head's top at the height


def test_feet_flat_on_the_ground_at_contact():
    h = 1.8
    caps = character_capsules(h, 0.1)  # phase 0.1: the left foot in stance, the right at toe-off
    left_foot, right_foot = caps[LEFT_FOOT], caps[-1]
    assert min(left_foot[1], left_foot[4]) - left_foot[6] == pytest.approx(0.0, abs=1e-9)
    for phase in np.linspace(0.0, 0.59, 20):  # the left foot's stance
        foot = character_capsules(h, phase)[LEFT_FOOT]
        assert foot[1] - foot[6] == pytest.approx(0.0, abs=1e-9) and foot[4] - foot[6] == pytest.approx(0.0, abs=1e-9)
    swing = character_capsules(h, 0.8)[LEFT_FOOT]
    assert swing[1] - swing[6] > 0.02 * h  # lifted in swing
    assert right_foot[1] - right_foot[6] >= -1e-9


def test_stance_foot_does_not_slide_in_the_world(tmp_path):
    sc = _scene(tmp_path, '[[occluder]]\nkind = "character"\npath = [[0, 0, -5], [0, 0, 5]]\nspeed = 1.4\n')
    stride = STRIDE * 1.8
    heels = []
    for t in np.linspace(0.0, 0.59 * stride / 1.4, 12):  # the left foot's stance, phase 0 .. 0.59
        caps = frame_occluders(sc, t).capsules
        heels.append(caps[LEFT_FOOT, :3])
    heels = np.array(heels)
    assert np.ptp(heels, axis=0).max() < 1e-9
    j = walk_joints(1.8, 0.3)
    assert np.linalg.norm(j["knee_l"] - j["hip_l"]) == pytest.approx(0.245 * 1.8)  # bones keep their length
    assert j["knee_l"][2] > j["hip_l"][2]  # mid-stance: the knee bends forward


# ---------------------------------------------------------------- one frame
def test_frame_occluders_places_every_entry(tmp_path):
    sc = _scene(tmp_path, GOOD)
    t = 1.5
    f = frame_occluders(sc, t)
    assert f.spheres.shape == (2, 4) and f.capsules.shape == (1 + 6, 7) and len(f) == 9
    assert f.cone_deg.shape == f.influence.shape == f.owner.shape == (9,)
    np.testing.assert_array_equal(f.owner, [0, 1, 2] + [3] * 6)  # spheres first, then capsules
    np.testing.assert_allclose(f.spheres[0], [0, 1, 0, 0.5])
    np.testing.assert_allclose(f.spheres[1], [1.5, 1, 0, 0.25])
    np.testing.assert_allclose(f.capsules[0], [1, 0.3, 1 - 0.75, 1, 1.5, 1 - 0.75, 0.3])
    np.testing.assert_allclose(f.cone_deg, [5.0] + [15.0] * 8)
    np.testing.assert_allclose(f.influence, [2.0, 0.9] + [2.0] * 7)
    assert f.method == "approx"
    # the walker: walked 1.8 m from z = 4 towards -z, facing -z, feet on the path's y = 0
    walker = f.capsules[1:]
    assert np.all(np.isfinite(walker))
    lo = np.minimum(walker[:, 1], walker[:, 4]) - walker[:, 6]
    assert lo.min() == pytest.approx(0.0, abs=1e-9)
    centre = walker[:, [0, 2]].mean(0)
    assert np.linalg.norm(centre - [0, 4 - 1.8]) < 0.3
    head = walker[0]
    np.testing.assert_allclose(head[[0, 2]], [0, 4 - 1.8], atol=1e-9)
    assert f.prop_matrices.shape == (1, 4, 4) and list(f.prop_owner) == [4]
    np.testing.assert_allclose(f.prop_matrices[0] @ [1, 0, 0, 1], [3, 0, -2, 1], atol=1e-12)  # yaw 90: +x -> -z


def test_influence_defaults_to_three_radii_and_nothing_is_empty(tmp_path):
    sc = _scene(tmp_path, '[[occluder]]\nkind = "sphere"\ncenter = [0, 1, 0]\nradius = 0.4\n'
                          '[[occluder]]\nkind = "character"\npath = [[0, 0, 0]]\nspheres = 3\n')
    f = frame_occluders(sc, 0.0)
    radii = np.concatenate([f.spheres[:, 3], f.capsules[:, 6]])
    np.testing.assert_allclose(f.influence, DEFAULT_INFLUENCE_RADII * radii)
    np.testing.assert_allclose(f.cone_deg, 10.0)
    empty = frame_occluders(_scene(tmp_path, ""), 3.0)
    assert empty.spheres.shape == (0, 4) and empty.capsules.shape == (0, 7) and len(empty) == 0
    assert empty.owner.dtype == np.int32 and empty.prop_matrices.shape == (0, 4, 4)


@pytest.mark.parametrize("name", ["room", "courtyard"])
def test_walkers_in_the_generated_scenes_stay_on_the_floor(name):
    sc = load_scene(ASSETS / name / "scene.toml")
    for t in np.linspace(0.0, 30.0, 61):
        f = frame_occluders(sc, t)
        assert len(f.capsules) >= 10 and np.all(np.isfinite(f.capsules))
        lo = np.minimum(f.capsules[:, 1], f.capsules[:, 4]) - f.capsules[:, 6]
        assert lo.min() == pytest.approx(0.0, abs=1e-6)
        if name == "room":  # inside the walls
            assert np.all(np.abs(f.capsules[:, [0, 3]]) < 3.0 - f.capsules[:, 6:7])
            assert np.all(np.abs(f.capsules[:, [2, 5]]) < 2.5 - f.capsules[:, 6:7])


# ---------------------------------------------------------------- meshes
def _check_closed_outward(pos, nrm, idx, centre_of):
    import trimesh

    assert pos.dtype == np.float32 and nrm.dtype == np.float32 and idx.dtype == np.uint32
    assert idx.max() < len(pos)
    m = trimesh.Trimesh(pos, idx, process=False)
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-6)
    tri = pos[idx].astype(np.float64)
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    centroid = tri.mean(1)
    away = centroid - centre_of(centroid)
    assert np.all(np.einsum("ij,ij->i", fn, away) > 0)  # counter-clockwise seen from outside
    assert np.all(np.einsum("ij,ij->i", nrm, pos - centre_of(pos)) > 0)  # normals point out
    return m


def test_capsule_mesh_closed_with_outward_normals():
    a, b, r = np.array([0.5, 0.2, -1.0]), np.array([1.5, 2.0, 0.0]), 0.3

    def axis_point(p):
        d = (b - a) / np.linalg.norm(b - a)
        s = np.clip((p - a) @ d, 0.0, np.linalg.norm(b - a))
        return a + s[:, None] * d

    m = _check_closed_outward(*capsule_mesh(a, b, r, segments=24), axis_point)
    exact = np.pi * r * r * np.linalg.norm(b - a) + 4 / 3 * np.pi * r**3
    assert 0.95 * exact < m.volume <= exact
    pos = capsule_mesh(a, b, r)[0]
    assert np.abs(np.linalg.norm(pos - axis_point(pos.astype(np.float64)), axis=1) - r).max() < 1e-5


def test_sphere_mesh_closed_with_outward_normals():
    c, r = np.array([1.0, -2.0, 0.5]), 0.7
    m = _check_closed_outward(*sphere_mesh(c, r, segments=20), lambda p: np.broadcast_to(c, p.shape))
    assert 0.95 * 4 / 3 * np.pi * r**3 < m.volume <= 4 / 3 * np.pi * r**3
    with pytest.raises(ValueError):
        capsule_mesh(c, c, 0.0)


def test_a_sphere_set_from_fitspheres_parses_and_turns_with_its_path(tmp_path):
    from baker.occluders import frame_occluders
    from baker.scene import SphereSetOccluder
    from lab.spherefit import sphere_set_toml

    spheres = np.array([[0.0, 1.0, 0.0, 0.2], [0.0, 1.5, 0.3, 0.1]])
    entry = sphere_set_toml(spheres, np.array([[-0.5, 0.0, -0.5], [0.5, 2.0, 0.5]]))
    entry = entry.replace("path = [[0.0, 0.0, 0.0]]", "path = [[0, 0, 0], [0, 0, 4]]\nspeed = 1.0")
    scene = _scene(tmp_path, entry)
    (occ,) = scene.occluders
    assert isinstance(occ, SphereSetOccluder) and np.allclose(occ.spheres, spheres - [0, 0, 0, 0])
    at1 = frame_occluders(scene, 1.0)  # walking +z: local +z forward stays +z
    assert np.allclose(at1.spheres, [[0, 1, 1, 0.2], [0, 1.5, 1.3, 0.1]], atol=1e-9)
    at5 = frame_occluders(scene, 5.0)  # on the way back, turned around: forward is -z
    assert np.allclose(at5.spheres, [[0, 1, 3, 0.2], [0, 1.5, 2.7, 0.1]], atol=1e-9)
    assert (at5.owner == 0).all() and len(at5.capsules) == 0
    for bad in ("[[1, 2, 3]]", "[[0, 0, 0, -1]]", "[]", "'x'"):
        with pytest.raises(DirlightError, match="spheres"):
            _scene(tmp_path, f'[[occluder]]\nkind = "spheres"\npath = [[0, 0, 0]]\nspheres = {bad}\n')


def test_the_light_cone_can_follow_the_sun(tmp_path):
    sc = _scene(tmp_path, '[sun]\ndirection = [0.3, 0.8, 0.2]\nirradiance = [1, 1, 1]\n[shadows]\nlight = "sun"\n')
    assert sc.shadows.light == "sun" and Shadows().light == "dominant"
