"""bench(): the report's shape, that any pass in the renderer is timed by name, the chart.

Timing values are not asserted (benchmarks are commands, not timed tests: docs/design.md §4.4).
"""

from __future__ import annotations

import json

import numpy as np
from conftest import demo_scene
from PIL import Image

from baker.variant import Variant
from viewer.bench import bench, camera_path, format_report, write_chart
from viewer.context import is_software
from viewer.options import FrameOptions
from viewer.renderer import Renderer


def test_bench_report_and_chart(ctx, tmp_path):
    scene, bake = demo_scene()
    report = bench(scene, bake, frames=4, size=(64, 48), ctx=ctx, warmup=1)
    json.dumps(report)  # JSON-ready as returned
    assert report["clock"] == ("cpu-finish" if is_software(ctx) else "gl-timer-query")
    assert report["renderer"] == ctx.info["GL_RENDERER"] and report["size"] == [64, 48]
    assert list(report["passes"]) == ["lightmap", "sky", "tonemap"]
    assert len(report["samples"]["frame"]) == 4
    for name, stats in report["passes"].items():
        assert len(report["samples"][name]) == 4
        assert 0 < stats["median_ms"] <= stats["p95_ms"]
    f = report["frame"]
    assert f["fps_median"] == 1000.0 / f["median_ms"]
    text = format_report(report)
    for name in ("lightmap", "sky", "tonemap", "frame", "cpu-finish" if is_software(ctx) else "gl-timer-query"):
        assert name in text
    png = write_chart(report, tmp_path / "bench.png")
    assert Image.open(png).size[0] > 300
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.png"]


def test_every_pass_of_the_frame_is_timed_without_bench_code(ctx):
    # options that add passes bench has no code for (the deferred path's, the seam view, FXAA):
    # the report has one entry per pass of the renderer's frame graph, each timed every frame
    scene, bake = demo_scene()
    options = FrameOptions.for_scene(scene, deferred=True, seams=True, aa="fxaa")
    r = Renderer(ctx, scene, bake, options)
    try:
        names = list(r.graph().names)
    finally:
        r.release()
    assert {"seams", "fxaa", "occluders", "characters"} <= set(names)
    report = bench(scene, bake, frames=2, size=(32, 24), ctx=ctx, warmup=0, options=options)
    assert list(report["passes"]) == names
    for name in names:
        assert len(report["samples"][name]) == 2, name


def test_camera_paths():
    scene, _ = demo_scene()
    path = camera_path(scene, 10)
    assert len(path) == 10
    np.testing.assert_allclose(path[0].position, scene.cameras[0].position)
    np.testing.assert_allclose(path[5].position, scene.cameras[1].position)  # halfway round the loop
    one = demo_scene()[0]
    one.cameras = one.cameras[:1]
    pan = camera_path(one, 8)
    assert all(np.allclose(v.position, one.cameras[0].position) for v in pan)
    assert len({round(float(v.forward[0]), 6) for v in pan}) > 3
    none = demo_scene()[0]
    none.cameras = []
    orbit = camera_path(none, 8)
    lo, hi = none.bounds()
    radii = [np.linalg.norm((v.position - (lo + hi) / 2)[[0, 2]]) for v in orbit]
    np.testing.assert_allclose(radii, radii[0])
    for v in orbit:  # always looking at the middle of the box
        to_centre = (lo + hi) / 2 - v.position
        assert np.dot(to_centre / np.linalg.norm(to_centre), v.forward) > 0.999


def test_bench_times_modes_side_by_side(ctx):
    scene, bake = demo_scene()
    modes = ["ad", "flat", "sh"]
    report = bench(scene, bake, frames=3, size=(48, 32), ctx=ctx, warmup=1, variants=[Variant.parse(m) for m in modes])
    json.dumps(report)
    assert report["mode"] == "ad" and report["baseline"] == "flat"
    assert list(report["modes"]) == modes
    for r in report["modes"].values():
        assert len(r["samples"]["frame"]) == 3 and list(r["passes"]) == ["lightmap", "sky", "tonemap"]
        assert r["ratio"] == r["frame"]["median_ms"] / report["modes"]["flat"]["frame"]["median_ms"]
    assert report["modes"]["flat"]["ratio"] == 1.0
    assert report["frame"] == report["modes"]["ad"]["frame"]  # the top level is the first mode's
    text = format_report(report)
    assert "ratio to flat" in text and "goal: no mode above 1.5x flat" in text
    for m in modes:
        assert f"\n{m} " in text
