"""The shadow study's pieces (dirlight/shadowstudy.py): masks, regions, poses, views."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import demo_scene

from baker.errors import DirlightError
from baker.scene import CharacterOccluder
from lab import shadowstudy as ss
from viewer.camera import View
from viewer.passes.occluders import occluder_rows


def test_capsule_mask_covers_what_is_in_front_and_nothing_behind():
    view = View(np.array([0.0, 1.0, 5.0]), np.array([0.0, 0.0, -1.0]), 60.0)
    front = occluder_rows(capsules=[[0.0, 0.5, 0.0, 0.0, 1.5, 0.0, 0.2]])
    mask = ss.capsule_mask(view, (64, 48), front)
    assert mask[24, 32] and not mask[0, 0] and 20 < mask.sum() < 64 * 48 // 2
    behind = occluder_rows(capsules=[[0.0, 0.5, 8.0, 0.0, 1.5, 8.0, 0.2]])
    assert not ss.capsule_mask(view, (64, 48), behind).any()


def test_shadow_region_is_the_darkened_area_without_the_occluder():
    plain = np.ones((40, 60, 3))
    occ = plain.copy()
    occ[10:20, 30:45] *= 0.5  # the shadow
    covered = np.zeros((40, 60), bool)
    covered[5:12, 20:26] = True  # the occluder itself (also darker in the reference)
    occ[covered] = 0.2
    region = ss.shadow_region(occ, plain, covered)
    assert region[15, 37] and region[10:20, 30:45].mean() > 0.9
    assert not region[covered].any() and not region[35, 5]


def test_poses_are_distinct_times_in_one_loop_and_views_parse():
    scene, _ = demo_scene()
    walker = CharacterOccluder(path=np.array([[-2.0, 0.0, 1.0], [2.0, 0.0, 1.0]]), speed=1.0)
    scene = dataclasses.replace(scene, occluders=[walker])
    times = ss.choose_poses(scene, View.from_camera(scene.cameras[0]), 3)
    assert len(times) == 3 and times == sorted(times) and len(set(times)) == 3
    assert all(0 <= t < 8.0 for t in times)  # 4 m there and back at 1 m/s
    cam = ss.parse_view("1,2,3,0,0,0,40")
    assert cam.fov_y_deg == 40 and np.allclose(cam.position, [1, 2, 3])
    for bad in ("1,2,3", "1,2,3,1,2,3", "a,b,c,d,e,f"):
        with pytest.raises(DirlightError):
            ss.parse_view(bad)
