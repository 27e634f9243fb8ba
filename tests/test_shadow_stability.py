"""Temporal stability of the character shadows: along a walk, each shadowed pixel's visibility
changes smoothly from frame to frame; nothing pops when an occluder crosses its influence distance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import demo_scene

from baker.occlusion import FADE_START
from baker.scene import CharacterOccluder, Shadows
from viewer.camera import View
from viewer.options import FrameOptions
from viewer.passes.occluders import scene_rows
from viewer.renderer import LINEAR, Renderer

SIZE = (120, 90)
FRAMES = 48
DT = 1.0 / 30.0  # seconds per frame: 30 fps
NOISE = 1e-3  # per-step changes below this are half-float rounding of the visibility target
POP_RATIO = 3.0  # a step this many times both neighbouring steps is a spike


def _visibility_sequence(ctx, influence: float, scale: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(visibility (frames, h, w, 2), distance of each pixel's point to the nearest primitive's
    segment (frames, h, w)). At scale 1 the visibility target itself; at a lower resolution the
    visibility as the picture shows it after the upsample: the lit radiance over the radiance
    without occluders (luminance, both channels alike)."""
    scene, bake = demo_scene()
    walker = CharacterOccluder(path=np.array([[-2.2, 0.0, 1.4], [2.2, 0.0, 1.4]]), speed=1.2, height=1.6)
    scene = dataclasses.replace(scene, occluders=[walker], shadows=Shadows(cone_deg=12.0, influence=influence))
    # characters=False: the pixels under the shadow, not the walker itself
    r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, characters=False).with_shadows(scale=scale))
    try:
        assert r.deferred and r.occluder_source is not None
        w, h = SIZE
        out, dist = [], []
        r.configure(r.options.with_shadows(enabled=False))
        f = r.frame(View.from_camera(scene.cameras[0]), SIZE, time=0.0)
        r.render(f, outputs=LINEAR)
        unshadowed = np.maximum(r.read_radiance()[::-1] @ np.array([0.2126, 0.7152, 0.0722]), 1e-6)
        r.configure(r.options.with_shadows(enabled=True))
        for k in range(FRAMES):
            f = r.frame(View.from_camera(scene.cameras[0]), SIZE, time=k * DT)
            r.render(f, outputs=LINEAR)
            if scale == 1:
                out.append(np.frombuffer(r.targets.gbuffer["visibility"].read(), np.float16).reshape(h, w, 4)[..., :2])
            else:  # GL row order, as the depth read below
                ratio = (r.read_radiance()[::-1] @ np.array([0.2126, 0.7152, 0.0722])) / unshadowed
                out.append(np.repeat(ratio[..., None], 2, -1))
            depth = np.frombuffer(r.targets.depth.read(), np.float32).reshape(h, w).astype(np.float64)
            dist.append(_distance_to_occluders(f, depth, scene_rows(scene, k * DT)))
        return np.asarray(out, np.float64), np.asarray(dist)
    finally:
        r.release()


def _distance_to_occluders(f, depth: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Each pixel's G-buffer point's distance to the nearest row's segment (inf on the sky)."""
    h, w = depth.shape
    ys, xs = np.mgrid[0:h, 0:w]
    ndc = np.stack([(xs + 0.5) / w * 2 - 1, (ys + 0.5) / h * 2 - 1, np.ones((h, w))], -1)
    z = f.near * f.far / (f.near + (1 - depth) * (f.far - f.near))
    p = np.asarray(f.view.position) + (ndc @ f.ray_basis.T) * z[..., None]
    best = np.full((h, w), np.inf)
    for row in rows.astype(np.float64):
        a, b = row[0:3], row[4:7]
        ab = b - a
        t = np.clip(((p - a) @ ab) / max(ab @ ab, 1e-12), 0, 1)
        best = np.minimum(best, np.linalg.norm(p - (a + t[..., None] * ab), axis=-1))
    return np.where(depth < 1.0, best, np.inf)


@pytest.mark.parametrize("scale", [1, 4])
def test_no_popping_where_occluders_cross_their_influence_distance(ctx, scale):
    influence = 1.0  # short: the walker's influence edge sweeps many pixels
    seq, dist = _visibility_sequence(ctx, influence, scale)
    assert (seq < 0.9).any()  # there is a shadow
    # pixels whose point is in the fade band (from FADE_START x influence out to past the edge) in
    # both frames of a step: where a hard cutoff would pop
    band = (dist > 0.9 * FADE_START * influence) & (dist < 1.1 * influence)
    edge = (band[:-1] & band[1:])[1:-1]  # the step's both frames; aligned with mid below
    step = np.abs(np.diff(seq, axis=0))
    mid, before, after = step[1:-1], step[:-2], step[2:]
    big = (mid > NOISE) & edge[..., None]
    ratio = mid[big] / np.maximum(np.maximum(before[big], after[big]), NOISE)
    assert big.sum() > 100, big.sum()
    spikes = ratio > POP_RATIO
    # measured with the fade: 0.8% (full resolution) and 3.3% (quarter) of the band's steps spike
    # above POP_RATIO, by at most 0.015 and 0.014 in one frame; the same walk with a hard cutoff
    # (FADE_START = 0.999) spikes at 34% and 44% of them, by up to 0.11 and 0.043
    assert spikes.mean() < 0.1, spikes.mean()
    assert mid[big][spikes].max(initial=0.0) < 0.025, mid[big][spikes].max(initial=0.0)
    assert mid[big].max() < 0.05, mid[big].max()
