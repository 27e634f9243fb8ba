"""The frame graph (viewer/graph.py) and the one function that builds the frame from its options
(viewer/renderer.py build_frame): the order, the culling, the validation, and that no option
change leaves a pass out or in the wrong place."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from baker.variant import Base, Variant
from viewer.graph import FrameGraph, GraphError
from viewer.options import FrameOptions
from viewer.renderer import DISPLAY, LINEAR, build_frame


@dataclass
class Stub:
    name: str
    reads: tuple = ()
    writes: tuple = ()
    raw: bool = False

    def render(self, frame) -> None:
        frame.append(self.name)


# the declarations of the real passes (viewer/passes/*), so build_frame's lists compile as the renderer's
DECLARED = {
    "lightmap": ((), ("radiance", "depth", "ambient", "directional", "normal", "direction")),
    "occluders": (("depth", "normal", "direction"), ("visibility",)),
    "props": (("depth", "normal", "direction", "visibility"), ("visibility",)),
    "lighting": (("ambient", "directional", "direction", "visibility", "depth", "radiance"), ("radiance",)),
    "visibility_view": (("visibility",), ("radiance",)),
    "seams": (("depth", "radiance"), ("radiance",)),
    "characters": (("depth", "radiance"), ("radiance", "depth")),
    "prop_meshes": (("depth", "radiance"), ("radiance", "depth")),
    "prop_boxes": (("depth", "radiance"), ("radiance",)),
    "sky": (("depth", "radiance"), ("radiance",)),
    "tonemap": (("radiance",), ("output",)),
    "fxaa": (("ldr",), ("output",)),
    "overlay": (("output",), ("output",)),
    "panel": (("output",), ("output",)),
}


class StubRenderer:
    """What build_frame asks of a renderer: its passes by name, and whether the scene has props."""

    def __init__(self, has_props: bool) -> None:
        self.has_props = has_props
        self.parts: dict[str, Stub] = {}

    def part(self, name: str) -> Stub:
        if name not in self.parts:
            reads, writes = DECLARED[name]
            self.parts[name] = Stub(name, reads, writes)
        return self.parts[name]


def names(options: FrameOptions, has_props: bool = False, outputs=DISPLAY) -> list[str]:
    r = StubRenderer(has_props)
    declared = build_frame(options, r)
    if options.aa == "fxaa":  # what Renderer._apply does to the tonemap's declaration
        r.part("tonemap").writes = ("ldr",)
    return list(FrameGraph.compile(declared, outputs).names)


def test_the_forward_and_deferred_frames_run_in_the_documented_order():
    assert names(FrameOptions()) == ["lightmap", "sky", "tonemap"]
    deferred = FrameOptions(deferred=True)
    assert names(deferred) == ["lightmap", "occluders", "lighting", "characters", "sky", "tonemap"]
    assert names(deferred, has_props=True) == ["lightmap", "occluders", "props", "lighting", "characters",
                                               "prop_meshes", "sky", "tonemap"]


def test_the_seam_view_draws_onto_the_lit_frame_with_and_without_props():
    """Seams after the lighting (deferred: after the lighting pass, before the characters), with or
    without props: a list spliced by index put them before the lighting when props were present."""
    for props in (False, True):
        order = names(FrameOptions(deferred=True, seams=True), has_props=props)
        assert order.index("seams") == order.index("lighting") + 1, order
        assert order.index("seams") < order.index("characters")
    assert names(FrameOptions(seams=True)) == ["lightmap", "seams", "sky", "tonemap"]


def test_a_frame_without_the_characters_drawn_gets_them_back():
    """characters=False leaves their meshes out (their shadows stay); turning it back on restores
    the pass in its place: nothing is removed from a list that outlives the option."""
    off = FrameOptions(deferred=True, characters=False)
    assert "characters" not in names(off, has_props=True) and "occluders" in names(off, has_props=True)
    assert "characters" in names(FrameOptions(deferred=True, characters=True), has_props=True)


def test_the_display_passes_are_culled_when_a_shot_asks_for_the_radiance():
    opts = FrameOptions(deferred=True, aa="fxaa", overlay=True, panel=True)
    full = names(opts)
    assert full[-4:] == ["tonemap", "fxaa", "overlay", "panel"]
    shot = names(opts, outputs=LINEAR)
    assert shot == [n for n in full if n not in ("tonemap", "fxaa", "overlay", "panel")]


def test_the_visibility_view_culls_the_lighting_it_overwrites():
    """The visibility view draws the visibility over every pixel of the radiance: the lighting
    pass before it writes nothing anyone reads, so the graph culls it."""
    order = names(FrameOptions(deferred=True, debug_view="visibility"))
    assert "visibility_view" in order and "lighting" not in order and "lightmap" in order
    assert order.index("visibility_view") < order.index("characters")


def test_culling_keeps_what_the_outputs_need_through_read_modify_write():
    a = Stub("a", (), ("x",))
    b = Stub("b", ("x",), ("x",))  # blends onto x
    c = Stub("c", (), ("y",))  # y: nobody reads it
    d = Stub("d", ("x",), ("out",))
    g = FrameGraph.compile([a, b, c, d], ("out",))
    assert g.names == ("a", "b", "d") and g.culled == ("c",)
    ran: list[str] = []
    g.execute(ran)
    assert ran == ["a", "b", "d"]
    over = Stub("over", (), ("x",))  # overwrites x whole: a and b are dead
    assert FrameGraph.compile([a, b, over, d], ("out",)).names == ("over", "d")


def test_a_graph_that_cannot_run_is_an_error():
    with pytest.raises(GraphError, match="reads"):
        FrameGraph.compile([Stub("late", ("x",), ("out",)), Stub("x", (), ("x",))], ("out",))
    with pytest.raises(GraphError, match="no pass writes"):
        FrameGraph.compile([Stub("a", (), ("x",))], ("out",))


def test_the_hook_wraps_every_pass_that_runs():
    import contextlib

    seen = []

    @contextlib.contextmanager
    def hook(name):
        seen.append(name)
        yield

    g = FrameGraph.compile([Stub("a", (), ("x",)), Stub("b", ("x",), ("out",))], ("out",))
    g.execute([], hook)
    assert seen == ["a", "b"]


def test_every_variant_prints_as_it_parses():
    for v in Variant.all():
        assert Variant.parse(str(v)) == v
    assert Variant.parse("ad+probes+sun") == Variant(Base.AD, probes=True, sun=True)
    assert len(Variant.all()) == 12


@pytest.mark.parametrize("text", ["glossy", "ad+sun+probes", "flat+probes", "ad+", "+sun", ""])
def test_a_bad_variant_is_one_error(text):
    from baker.errors import DirlightError

    with pytest.raises(DirlightError):
        Variant.parse(text)


def test_the_renderer_runs_the_graph_build_frame_makes(ctx):
    """A real renderer on a scene with an occluder: its passes are build_frame's, in order, for
    every option change, and a change back restores the frame it had."""
    import numpy as np
    from conftest import demo_scene

    from baker.scene import SphereOccluder
    from viewer.renderer import Renderer

    scene, bake = demo_scene()
    scene.occluders = [SphereOccluder(path=np.array([[0.0, 0.5, 0.0]]), radius=0.3)]
    r = Renderer(ctx, scene, bake)
    try:
        first = r.graph().names
        assert first == ("gbuffer", "occluders", "lighting", "characters", "sky", "tonemap")
        r.update(characters=False, seams=True)
        assert r.graph().names == ("gbuffer", "occluders", "lighting", "seams", "sky", "tonemap")
        r.update(characters=True, seams=False)
        assert r.graph().names == first
        assert r.graph(LINEAR).names == first[:-1]
    finally:
        r.release()
