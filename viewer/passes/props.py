"""Rigid props (baker/props.py): the prop occluder pass (shaders/props.glsl), which multiplies
each prop's baked occlusion cones into the visibility target after the sphere and capsule
occluders, and the pass that draws the props' meshes (shaders/prop_mesh.glsl), lit by the probes
like the characters.

A frame's props arrive as `PropPlacement`s: which volume (the bake's, by its [[occluder]]
index), the rigid transform of the prop frame, the light cone and the influence.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from baker.occlusion import METHODS
from baker.props import PropMesh, PropVolume
from viewer.frame import Frame
from viewer.passes.characters import ProbeTextures, begin_probe_lit
from viewer.passes.occluders import CUBE, light_uniform, sun_uniform
from viewer.shaders import load_program, set_uniforms


@dataclass
class PropPlacement:
    owner: int  # index into scene.occluders (the volume and the mesh of that entry)
    matrix: np.ndarray  # (4, 4) rigid: prop frame -> world (baker.props.rigid)
    cone_rad: float  # light-cone half-angle
    influence: float | None = None  # metres; None: the volume's baked margin


def scene_placements(scene, t: float, cone_deg: float | None = None,
                     influence: float | None = None) -> list[PropPlacement]:
    """The scene's props at time t (baker/occluders.py frame_occluders); cone_deg overrides the cone,
    influence (metres, at most the baked margin) the influence."""
    from baker.occluders import frame_occluders
    from baker.props import rigid

    occ = frame_occluders(scene, t)
    out = []
    for m, owner, cone, inf in zip(occ.prop_matrices, occ.prop_owner, occ.prop_cone_deg, occ.prop_influence,
                                   strict=True):
        c = cone if cone_deg is None else cone_deg
        reach = influence if influence is not None else None if not np.isfinite(inf) else float(inf)
        out.append(PropPlacement(int(owner), rigid(m, scene.occluders[owner].scale), float(np.radians(c)), reach))
    return out


def volume_textures(ctx: moderngl.Context, vol: PropVolume) -> tuple[moderngl.Texture, moderngl.Texture]:
    """(cone RGBA16F, occupancy R8) 3D textures of a volume, LINEAR and clamped to the edge."""
    nx, ny, nz = vol.shape
    cone = ctx.texture3d((nx, ny, nz), 4, np.ascontiguousarray(vol.cone, np.float16).tobytes(), dtype="f2")
    occupancy = np.ascontiguousarray(vol.inside, np.uint8) * np.uint8(255)  # UNORM: 1 inside
    inside = ctx.texture3d((nx, ny, nz), 1, occupancy.tobytes(), dtype="f1")
    for tex in (cone, inside):
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = tex.repeat_z = False
    return cone, inside


def prop_uniforms(vol: PropVolume, place: PropPlacement) -> dict:
    """The per-draw uniforms of shaders/props.glsl for one prop."""
    m = np.asarray(place.matrix, np.float64)
    influence = vol.margin if place.influence is None else min(place.influence, vol.margin)
    lo, hi = vol.box[0] - vol.margin, vol.box[1] + vol.margin
    return {"u_model": m, "u_to_prop": m[:3, :3].T,  # set_uniforms writes them column-major
            "u_translation": m[:3, 3].astype(np.float32), "u_lo": lo.astype(np.float32), "u_hi": hi.astype(np.float32),
            "u_origin": np.asarray(vol.origin, np.float32), "u_spacing": float(vol.spacing),
            "u_cells": np.asarray(vol.shape, np.float32), "u_box_lo": vol.box[0].astype(np.float32),
            "u_box_hi": vol.box[1].astype(np.float32), "u_influence": float(influence), "u_light_cone": float(place.cone_rad)}


class PropOcclusionPass:
    """Multiplies each placed prop's (ambient, directional) visibility into the visibility target
    (the occluder pass before it cleared it to 1)."""

    name = "props"
    reads = ("depth", "normal", "direction", "visibility")
    writes = ("visibility",)

    def __init__(self, ctx: moderngl.Context, volumes: list[PropVolume]) -> None:
        self.ctx = ctx
        self.prog = load_program(ctx, "props")
        self.cube = ctx.buffer(CUBE.tobytes())
        self.vao = ctx.vertex_array(self.prog, [(self.cube, "3f", "in_corner")])
        set_uniforms(self.prog, {"u_depth": 0, "u_normal": 1, "u_direction": 2, "u_cone": 3, "u_inside": 4})
        self.textures: dict[int, tuple[PropVolume, moderngl.Texture, moderngl.Texture]] = {}
        self.set_volumes(volumes)
        self.placements: list[PropPlacement] = []
        self.enabled = True
        self.method = "exact"
        self.light: np.ndarray | None = None  # the light cone's axis everywhere; None: each pixel's dominant direction
        self.sun: np.ndarray | None = None  # the sun layer: (direction, cone half-angle rad) or None (off)

    def set_volumes(self, volumes: list[PropVolume]) -> None:
        """Replace the volumes (by owner): the bake's, or others (the prop study's resolutions)."""
        self._release_textures()
        self.textures = {v.owner: (v, *volume_textures(self.ctx, v)) for v in volumes}

    def set_placements(self, placements: list[PropPlacement]) -> None:
        self.placements = list(placements)

    def render(self, frame: Frame) -> None:
        todo = [p for p in self.placements if p.owner in self.textures]
        if not todo or not self.enabled:
            return
        gb = frame.targets.gbuffer
        gb.visibility_fbo.use()
        frame.targets.depth.use(0)
        gb["normal"].use(1)
        gb["direction"].use(2)
        self.ctx.enable_only(moderngl.CULL_FACE | moderngl.BLEND)
        self.ctx.cull_face = "front"
        self.ctx.blend_func = moderngl.DST_COLOR, moderngl.ZERO
        set_uniforms(self.prog, {"u_view_proj": frame.view_proj, "u_eye": np.asarray(frame.view.position, np.float32),
                                 "u_ray_basis": frame.ray_basis, "u_near": frame.near, "u_far": frame.far,
                                 "u_size": np.asarray(frame.size, np.float32), "u_scale": gb.scale,
                                 "u_method": METHODS.index(self.method),
                                 "u_light": light_uniform(self.light), "u_sun": sun_uniform(self.sun)})
        for place in todo:
            vol, cone, inside = self.textures[place.owner]
            cone.use(3)
            inside.use(4)
            set_uniforms(self.prog, prop_uniforms(vol, place))
            self.vao.render(moderngl.TRIANGLES)
        self.ctx.cull_face = "back"
        self.ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)

    def _release_textures(self) -> None:
        for _, a, b in self.textures.values():
            a.release()
            b.release()
        self.textures = {}

    def release(self) -> None:
        self._release_textures()
        for obj in (self.vao, self.cube, self.prog):
            obj.release()


class PropMeshPass:
    """Draws each placed prop's mesh into the radiance target with the scene's depth, lit by the
    probes (after the lighting pass: the props are not in the G-buffer, so their own volumes never
    shadow them)."""

    name = "prop_meshes"
    reads = ("depth", "radiance")  # drawn over the lit frame, depth-tested
    writes = ("radiance", "depth")

    def __init__(self, ctx: moderngl.Context, meshes: dict[int, PropMesh], probes, sky=None, sun=None,
                 sun_layer: bool = False) -> None:
        self.ctx = ctx
        self.prog = load_program(ctx, "prop_mesh")
        self.vaos = {}
        self.buffers = []
        for owner, m in meshes.items():
            data = np.concatenate([m.positions, m.normals, m.albedo], 1).astype(np.float32)
            vbo, ibo = ctx.buffer(data.tobytes()), ctx.buffer(m.indices.astype(np.uint32).tobytes())
            self.buffers += [vbo, ibo]
            self.vaos[owner] = ctx.vertex_array(self.prog, [(vbo, "3f 3f 3f", "in_position", "in_normal", "in_albedo")],
                                                index_buffer=ibo)
        self.probe_textures = ProbeTextures(ctx, self.prog, probes, sky, sun)
        self.probes = self.probe_textures.select(sun_layer)
        self.placements: list[PropPlacement] = []

    def set_sun_layer(self, on: bool) -> None:
        """Light the props with the sun as its own layer or not (each probe texture uploaded once)."""
        self.probes = self.probe_textures.select(on)

    def set_placements(self, placements: list[PropPlacement]) -> None:
        self.placements = list(placements)

    def render(self, frame: Frame) -> None:
        todo = [p for p in self.placements if p.owner in self.vaos]
        if not todo:
            return
        begin_probe_lit(self.ctx, frame, self.prog, self.probes)
        for place in todo:
            set_uniforms(self.prog, {"u_model": np.asarray(place.matrix, np.float64)})
            self.vaos[place.owner].render(moderngl.TRIANGLES)
        self.ctx.disable(moderngl.CULL_FACE)

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        self.probe_textures.release()
        for obj in (*self.buffers, self.prog):
            obj.release()
