"""The Cornell box scene: Mitsuba 3's cornell_box() rebuilt with the same to_world transforms
(checked against mitsuba when it is installed), pure Lambert materials and an emissive light."""

from __future__ import annotations

import numpy as np

from .gltf import Material, SceneData
from .mesh import MeshBuilder
from .scene_toml import cam
from .transforms import affine, rot_axis


def _rect_corners():
    """Mitsuba 'rectangle': [-1,1]^2 in local xy, facing +z."""
    return [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]


def _mitsuba_cornell_transforms():
    """to_world matrices of mitsuba.cornell_box(), replicated with numpy."""
    T = lambda t, R=None, S=(1, 1, 1): affine(R, t, S)
    rx = lambda d: rot_axis([1, 0, 0], d)
    ry = lambda d: rot_axis([0, 1, 0], d)
    return {
        "light": T([0.0, 0.99, 0.01], rx(90), [0.23, 0.19, 0.19]),
        "floor": T([0.0, -1.0, 0.0], rx(-90)),
        "ceiling": T([0.0, 1.0, 0.0], rx(90)),
        "back": T([0.0, 0.0, -1.0]),
        "green_wall": T([1.0, 0.0, 0.0], ry(-90)),
        "red_wall": T([-1.0, 0.0, 0.0], ry(90)),
        "small_box": T([0.335, -0.7, 0.38], ry(-17), 0.3),
        "large_box": T([-0.33, -0.4, -0.28], ry(18.25), [0.3, 0.61, 0.3]),
    }


def _check_against_mitsuba(mats):
    try:
        import mitsuba as mi

        mi.set_variant("scalar_rgb")
    except Exception:
        return False
    d = mi.cornell_box()
    names = {"green_wall": "green-wall", "red_wall": "red-wall", "small_box": "small-box", "large_box": "large-box"}
    for k, M in mats.items():
        ref = np.array(d[names.get(k, k)]["to_world"].matrix, dtype=np.float64)
        if not np.allclose(ref, M, atol=1e-6):
            raise AssertionError(f"cornell transform mismatch for {k}:\n{ref}\n{M}")
    return True


def scene_cornell():
    sc = SceneData("cornell")
    white = (0.885809, 0.698859, 0.666422)
    # cornell_box() is pure Lambert (`diffuse`): specularFactor 0 removes the GGX lobe
    sc.materials = {
        "white": Material("white", white, 1.0, specular=0.0),
        "green": Material("green", (0.105421, 0.37798, 0.076425), 1.0, specular=0.0),
        "red": Material("red", (0.570068, 0.0430135, 0.0443706), 1.0, specular=0.0),
        "light": Material("light", white, 1.0, emissive=(18.387, 13.9873, 6.75357), specular=0.0),
    }
    mats = _mitsuba_cornell_transforms()
    checked = _check_against_mitsuba(mats)
    mat_of = {
        "floor": "white",
        "ceiling": "white",
        "back": "white",
        "green_wall": "green",
        "red_wall": "red",
        "small_box": "white",
        "large_box": "white",
        "light": "light",
    }
    for name in ("floor", "ceiling", "back", "green_wall", "red_wall", "small_box", "large_box", "light"):
        b = MeshBuilder(name, mat_of[name], M=mats[name])
        if name.endswith("_box"):
            b.box((-1, -1, -1), (1, 1, 1))  # mitsuba 'cube': 24 vertices, outward
        else:
            b.flat_poly(_rect_corners(), (0, 0, 1), centre_fan=False)  # one-sided, +z local
        sc.add(b.finish(world_boxmap=True))  # untextured; uvs = world box map, 1 m tiles
    cfg = {
        "geometry": "cornell.glb",
        "bake": {"texel_density": 32.0, "samples": 256, "bounces": 12, "light_samples": 256},
        "render": {"size": [256, 256], "exposure": 1.0},
        "camera": [
            cam("front", [0, 0, 3.9], [0, 0, 0], 39.3077),
            cam("corner", [-0.8, 0.6, 2.8], [0.1, -0.2, -0.3], 45.0),
        ],
    }
    return (
        sc,
        cfg,
        ("Mitsuba 3 cornell_box() (transforms checked against mitsuba)" if checked else "Mitsuba 3 cornell_box()"),
    )
