"""Dynamic characters drawn as geometry (shaders/characters.glsl): every capsule of the frame's
occluders is one instance of a unit capsule mesh, lit by the bake's SH probe grid.

Drawn after the lighting pass into the radiance target with the scene's depth, and before the sky;
the characters are not in the G-buffer, so their own occluder volumes never shadow them.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from baker.sh import K00
from viewer.frame import Frame
from viewer.passes.occluders import OCCLUDER_FLOATS, pow2_capacity
from viewer.resources import pack_sh
from viewer.shaders import load_program, set_uniforms

CHARACTER_ALBEDO = 0.45  # grey cloth
SEGMENTS = 16  # around the axis
RINGS = 4  # per hemisphere, pole to equator


def unit_capsule(segments: int = SEGMENTS, rings: int = RINGS) -> tuple[np.ndarray, np.ndarray]:
    """A capsule of radius 1 in its own frame (axis +z): vertices as (offset (v, 3) unit, end (v,)
    0 = the hemisphere around a, 1 = around b) and counter-clockwise outward triangles (t, 3).
    The equator ring appears at both ends: the triangles between them are the cylinder."""
    lat = np.concatenate([np.linspace(-math.pi / 2, 0.0, rings + 1), np.linspace(0.0, math.pi / 2, rings + 1)])
    end = np.repeat([0.0, 1.0], rings + 1)
    phi = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    c, s = np.cos(lat)[:, None], np.sin(lat)[:, None]
    offset = np.stack([c * np.cos(phi), c * np.sin(phi), np.broadcast_to(s, (len(lat), segments))], -1)
    ring = np.arange(len(lat) * segments).reshape(len(lat), segments)
    nxt = np.roll(ring, -1, axis=1)
    lo, hi, lo1, hi1 = ring[:-1], ring[1:], nxt[:-1], nxt[1:]
    tris = np.concatenate([np.stack([lo, lo1, hi1], -1).reshape(-1, 3), np.stack([lo, hi1, hi], -1).reshape(-1, 3)])
    return (np.concatenate([offset.reshape(-1, 3), np.repeat(end, segments)[:, None]], 1).astype(np.float32),
            tris.astype(np.int32))


def fallback_probes(sky) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One probe of the sky's average radiance (for bakes without a probe grid) ->
    (origin (3,), spacing (3,), sh (1, 1, 1, 9, 3))."""
    radiance = np.zeros(3) if sky is None else 0.5 * (np.asarray(sky.zenith) + np.asarray(sky.horizon))
    sh = np.zeros((1, 1, 1, 9, 3))
    sh[..., 0, :] = radiance * 4 * math.pi * K00  # L00 of a constant
    return np.zeros(3), np.ones(3), sh


def probe_texture(ctx: moderngl.Context, sh: np.ndarray, sun_visibility: np.ndarray | None = None) -> moderngl.Texture:
    """(nz, ny, nx, 9, 3) SH -> the (nx, ny, 7 nz) RGBA32F 3D texture of include/probes.glsl;
    sun_visibility (nz, ny, nx) goes in the 28th slot, which the SH leaves free (the sun layer)."""
    nz, ny, nx = np.asarray(sh).shape[:3]
    packed = pack_sh(np.asarray(sh, np.float32))  # (nz, ny, nx, 7, 4)
    if sun_visibility is not None:
        packed[..., -1, 3] = sun_visibility
    volume = np.ascontiguousarray(np.moveaxis(packed, 3, 0)).reshape(7 * nz, ny, nx, 4)  # layer-major z
    tex = ctx.texture3d((nx, ny, 7 * nz), 4, volume.astype(np.float32).tobytes(), dtype="f4")
    tex.repeat_x = tex.repeat_y = tex.repeat_z = False
    return tex


def probe_uniforms(origin, spacing, count, name: str = "u_grid") -> dict:
    """The ProbeGrid struct's uniforms (include/probes.glsl)."""
    return {f"{name}.origin": np.asarray(origin, np.float32), f"{name}.spacing": np.asarray(spacing, np.float32),
            f"{name}.count": tuple(int(c) for c in count)}


class ProbeTextures:
    """The probe grid (or the sky's fallback probe) of a probe-lit program, one 3D texture per
    sun-layer state, each uploaded on first use: with the sun layer (a sun, and a grid that holds
    it: ProbeGrid.layer) the SH without the sun and the sun's visibility, and u_sun_* set so that
    the shader adds the sun per pixel; without it all the SH and u_sun_irradiance = 0. The
    program's u_probes reads unit 0."""

    def __init__(self, ctx: moderngl.Context, prog: moderngl.Program, probes, sky=None, sun=None) -> None:
        self.ctx, self.prog, self.probes, self.sky, self.sun = ctx, prog, probes, sky, sun
        self._made: dict[bool, tuple[moderngl.Texture, dict]] = {}

    def select(self, sun_layer: bool) -> moderngl.Texture:
        """The texture for this sun-layer state, its uniforms set on the program."""
        on = bool(sun_layer) and self.sun is not None and getattr(self.probes, "sun_sh", None) is not None
        if on not in self._made:
            origin, spacing, sh = ((self.probes.origin, self.probes.spacing, self.probes.sh) if self.probes is not None
                                   else fallback_probes(self.sky))
            vis = None
            if on:
                sh, vis = self.probes.layer(True)
            nz, ny, nx = np.asarray(sh).shape[:3]
            uniforms = {"u_probes": 0, **probe_uniforms(origin, spacing, (nx, ny, nz)),
                        "u_sun_direction": np.asarray(self.sun.direction if on else (0, 1, 0), np.float32),
                        "u_sun_irradiance": np.asarray(self.sun.irradiance if on else (0, 0, 0), np.float32)}
            self._made[on] = (probe_texture(self.ctx, sh, vis), uniforms)
        tex, uniforms = self._made[on]
        set_uniforms(self.prog, uniforms)
        return tex

    def release(self) -> None:
        for tex, _ in self._made.values():
            tex.release()
        self._made.clear()


def begin_probe_lit(ctx: moderngl.Context, frame: Frame, prog: moderngl.Program, probes: moderngl.Texture) -> None:
    """GL state of the geometry drawn after the lighting pass (characters, props): the radiance
    target with the scene's depth, depth-tested, back faces culled, the probes on unit 0."""
    frame.targets.radiance_fbo.use()
    ctx.enable_only(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
    ctx.depth_func = "<"
    probes.use(0)
    set_uniforms(prog, {"u_view_proj": frame.view_proj})


class CharacterPass:
    """Draws the capsules of `source(time)` rows (viewer/passes/occluders.py) lit by the probes."""

    name = "characters"
    reads = ("depth", "radiance")  # drawn over the lit frame, depth-tested
    writes = ("radiance", "depth")

    def __init__(self, ctx: moderngl.Context, probes, sky=None, source=None, sun=None, sun_layer: bool = False) -> None:
        """probes: an object with origin (3,), spacing (3,), sh (nz, ny, nx, 9, 3), or None;
        sun, sun_layer: the sun layer (ProbeTextures)."""
        self.ctx = ctx
        self.source = source
        self.prog = load_program(ctx, "characters")
        verts, tris = unit_capsule()
        self.mesh = ctx.buffer(verts.tobytes())
        self.index = ctx.buffer(tris.astype(np.uint32).tobytes())
        self.probe_textures = ProbeTextures(ctx, self.prog, probes, sky, sun)
        self.probes = self.probe_textures.select(sun_layer)
        self.capacity = 0
        self.instances = self.vao = None
        self.count = 0
        self.enabled = True  # off: the occluders still shadow, but are not drawn (the prop study's sphere sets)

    def set_rows(self, rows: np.ndarray) -> None:
        rows = np.ascontiguousarray(rows, np.float32).reshape(-1, OCCLUDER_FLOATS)
        inst = np.zeros((len(rows), 8), np.float32)
        inst[:, 0:4] = rows[:, 0:4]
        inst[:, 4:7] = rows[:, 4:7]
        inst[:, 7] = CHARACTER_ALBEDO
        if len(inst) > self.capacity or self.instances is None:
            self.release_buffers()
            self.capacity = pow2_capacity(len(inst))
            self.instances = self.ctx.buffer(reserve=self.capacity * 32)
            self.vao = self.ctx.vertex_array(self.prog, [(self.mesh, "3f 1f", "in_offset", "in_end"),
                                                         (self.instances, "4f 4f/i", "i_a_radius", "i_b_albedo")],
                                             index_buffer=self.index)
        if len(inst):
            self.instances.write(inst.tobytes())
        self.count = len(inst)

    def render(self, frame: Frame) -> None:
        if self.source is not None:
            self.set_rows(self.source(frame.time))
        if self.count == 0 or not self.enabled:
            return
        begin_probe_lit(self.ctx, frame, self.prog, self.probes)
        self.vao.render(moderngl.TRIANGLES, instances=self.count)
        self.ctx.disable(moderngl.CULL_FACE)

    def set_sun_layer(self, on: bool) -> None:
        """Light the characters with the sun as its own layer or not (each probe texture uploaded once)."""
        self.probes = self.probe_textures.select(on)

    def release_buffers(self) -> None:
        for obj in (self.vao, self.instances):
            if obj is not None:
                obj.release()
        self.vao = self.instances = None

    def release(self) -> None:
        self.release_buffers()
        self.probe_textures.release()
        for obj in (self.mesh, self.index, self.prog):
            obj.release()
