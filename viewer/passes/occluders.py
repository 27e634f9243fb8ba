"""The occluder passes (shaders/occluders.glsl): one instanced draw per frame, one instance per
occluder (a character's capsules, or a lone sphere or capsule: the rows of one group) bounded by
the box of its primitives' influence, multiplying the visibility target by what they hide of each
pixel's ambient light and of its cone around the dominant direction.

Occluders arrive as `OCCLUDER_FLOATS`-float rows (see `occluder_rows`), grouped by row[GROUP];
their number changes per frame and is no compile-time constant: the primitive texture and the
instance buffer grow as needed.
"""

from __future__ import annotations

import moderngl
import numpy as np

from baker.occlusion import METHODS
from viewer.frame import Frame
from viewer.shaders import load_program, set_uniforms

OCCLUDER_FLOATS = 12  # a.xyz, radius, b.xyz, influence (m), cone half-angle (rad), group, 2 unused
GROUP = 9  # the column of the occluder (character) a primitive belongs to
MAX_PRIMS = 512  # primitives per draw: shaders/occluders.glsl's uniform array (3 vec4 each)

# a unit cube [-1, 1]^3 as 12 counter-clockwise (outward) triangles
_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float32)
_FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                   [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int32)
CUBE = _CORNERS[_FACES.ravel()]  # (36, 3)


def occluder_rows(spheres: np.ndarray | None = None, capsules: np.ndarray | None = None,
                  influence: np.ndarray | float = 1.0, cone_rad: np.ndarray | float = 0.2,
                  group: np.ndarray | None = None) -> np.ndarray:
    """spheres (n, 4) centre + radius, capsules (m, 7) a, b, radius; influence (metres from the
    centre / segment) and cone half-angle per primitive (n + m,) or one for all; group (n + m,) the
    occluder each belongs to (default: every primitive its own) -> (n + m, 12) float32."""
    s = np.zeros((0, 4)) if spheres is None else np.asarray(spheres, np.float64).reshape(-1, 4)
    c = np.zeros((0, 7)) if capsules is None else np.asarray(capsules, np.float64).reshape(-1, 7)
    k = len(s) + len(c)
    rows = np.zeros((k, OCCLUDER_FLOATS), np.float32)
    rows[: len(s), 0:3] = s[:, :3]
    rows[: len(s), 4:7] = s[:, :3]
    rows[: len(s), 3] = s[:, 3]
    rows[len(s):, 0:3] = c[:, 0:3]
    rows[len(s):, 4:7] = c[:, 3:6]
    rows[len(s):, 3] = c[:, 6]
    rows[:, 7] = np.broadcast_to(influence, (k,))
    rows[:, 8] = np.broadcast_to(cone_rad, (k,))
    rows[:, GROUP] = np.arange(k) if group is None else np.broadcast_to(group, (k,))
    return rows


def scene_rows(scene, t: float, cone_deg: float | None = None, influence: float | None = None) -> np.ndarray:
    """The scene's [[occluder]] primitives at time t (baker/occluders.py frame_occluders) as rows;
    cone_deg overrides every primitive's light-cone half-angle (walk's cone keys), influence
    (metres) every primitive's influence distance (walk's panel)."""
    from baker.occluders import frame_occluders

    occ = frame_occluders(scene, t)
    cone = occ.cone_deg if cone_deg is None else np.full(len(occ), float(cone_deg))
    reach = occ.influence if influence is None else np.full(len(occ), float(influence))
    return occluder_rows(occ.spheres, occ.capsules, reach, np.radians(cone), occ.owner)


def occluder_boxes(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rows sorted by group -> (order (k,) the sort, boxes (g, 2, 3) each group's influence box,
    spans (g, 2) first primitive and count in the sorted rows)."""
    order = np.argsort(rows[:, GROUP], kind="stable")
    r = rows[order].astype(np.float64)
    lo = np.minimum(r[:, 0:3], r[:, 4:7]) - r[:, 7:8]
    hi = np.maximum(r[:, 0:3], r[:, 4:7]) + r[:, 7:8]
    _, first, count = np.unique(r[:, GROUP], return_index=True, return_counts=True)
    boxes = np.stack([np.minimum.reduceat(lo, first), np.maximum.reduceat(hi, first)], 1) if len(r) else np.zeros((0, 2, 3))
    return order, boxes, np.stack([first, count], 1) if len(r) else np.zeros((0, 2), np.int64)


def _check_rows(rows: np.ndarray) -> np.ndarray:
    rows = np.ascontiguousarray(rows, np.float32).reshape(-1, OCCLUDER_FLOATS)
    if not np.isfinite(rows).all():
        raise ValueError("occluder rows must be finite")
    if (rows[:, 3] < 0).any() or (rows[:, 7] < 0).any():
        raise ValueError("occluder radius and influence must be >= 0")
    return rows


class OccluderPass:
    """Clears the visibility target to 1, then multiplies every occluder's (ambient, directional)
    visibility into it. `source(time) -> rows` gives the occluders of each frame."""

    name = "occluders"
    reads = ("depth", "normal", "direction")
    writes = ("visibility",)

    def __init__(self, ctx: moderngl.Context, source=None) -> None:
        self.ctx = ctx
        self.source = source
        self.prog = load_program(ctx, "occluders")
        self.cube = ctx.buffer(CUBE.tobytes())
        self.capacity = 0
        self.batches: list[tuple[np.ndarray, np.ndarray]] = []
        self.instances: moderngl.Buffer | None = None
        self.vao: moderngl.VertexArray | None = None
        self.boxes = np.zeros((0, 2, 3))
        self.count = 0
        self.enabled = True  # off: the visibility stays 1 (walk's shadow toggle)
        self.method = "exact"  # cap intersection: "exact" (Mazonka) or "approx" (Oat & Sander)
        self.light: np.ndarray | None = None  # the light cone's axis everywhere; None: each pixel's dominant direction
        self.sun: np.ndarray | None = None  # the sun layer: (direction, cone half-angle rad) or None (off)
        set_uniforms(self.prog, {"u_depth": 0, "u_normal": 1, "u_direction": 2})
        self.set_rows(np.zeros((0, OCCLUDER_FLOATS), np.float32))

    def set_rows(self, rows: np.ndarray) -> None:
        """This frame's occluders (k, OCCLUDER_FLOATS), cut into draws of at most MAX_PRIMS
        primitives (a character split between two draws is two instances: visibilities multiply)."""
        rows = _check_rows(rows)
        order, boxes, spans = occluder_boxes(rows)
        self.boxes = boxes
        r = rows[order]
        prims = np.zeros((len(r), 3, 4), np.float32)
        prims[:, 0], prims[:, 1] = r[:, 0:4], r[:, 4:8]
        prims[:, 2, 0], prims[:, 2, 1], prims[:, 2, 2] = r[:, 8], np.cos(r[:, 8]), np.sin(r[:, 8])
        self.batches = []
        for start in range(0, len(r), MAX_PRIMS):
            stop = min(start + MAX_PRIMS, len(r))
            first = np.clip(spans[:, 0], start, stop)
            last = np.clip(spans[:, 0] + spans[:, 1], start, stop)
            keep = last > first
            inst = np.zeros((int(keep.sum()), 8), np.float32)
            inst[:, 0:3], inst[:, 3] = boxes[keep, 0], first[keep] - start
            inst[:, 4:7], inst[:, 7] = boxes[keep, 1], (last - first)[keep]
            block = np.zeros((3 * MAX_PRIMS, 4), np.float32)
            block[: 3 * (stop - start)] = prims[start:stop].reshape(-1, 4)
            self.batches.append((block, inst))
        most = max((len(i) for _, i in self.batches), default=0)
        if most > self.capacity or self.instances is None:
            self._release_buffers()
            self.capacity = pow2_capacity(most)
            self.instances = self.ctx.buffer(reserve=self.capacity * 32)
            self.vao = self.ctx.vertex_array(self.prog, [
                (self.cube, "3f", "in_corner"), (self.instances, "4f 4f/i", "i_box_min", "i_box_max")])
        self.count = len(boxes)

    def render(self, frame: Frame) -> None:
        if self.source is not None:
            self.set_rows(self.source(frame.time))
        gb = frame.targets.gbuffer
        gb.visibility_fbo.use()
        gb.visibility_fbo.clear(1.0, 1.0, 1.0, 1.0)
        if self.count == 0 or not self.enabled:
            return
        frame.targets.depth.use(0)
        gb["normal"].use(1)
        gb["direction"].use(2)
        self.ctx.enable_only(moderngl.CULL_FACE | moderngl.BLEND)
        self.ctx.cull_face = "front"  # back faces: the box's far side, also seen from inside it
        self.ctx.blend_func = moderngl.DST_COLOR, moderngl.ZERO  # visibility *= this occluder's
        set_uniforms(self.prog, {"u_view_proj": frame.view_proj,
                                 "u_eye": np.asarray(frame.view.position, np.float32),
                                 "u_ray_basis": frame.ray_basis, "u_near": frame.near, "u_far": frame.far,
                                 "u_size": np.asarray(frame.size, np.float32), "u_scale": gb.scale,
                                 "u_method": METHODS.index(self.method), "u_light": light_uniform(self.light),
                                 "u_sun": sun_uniform(self.sun)})
        for block, inst in self.batches:
            self.prog["u_prims"].write(block.tobytes())
            self.instances.write(inst.tobytes())
            self.vao.render(moderngl.TRIANGLES, vertices=len(CUBE), instances=len(inst))
        self.ctx.cull_face = "back"
        self.ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)

    def _release_buffers(self) -> None:
        for obj in (self.vao, self.instances):
            if obj is not None:
                obj.release()
        self.vao = self.instances = None

    def release(self) -> None:
        self._release_buffers()
        self.cube.release()
        self.prog.release()


def light_uniform(light) -> np.ndarray:
    """u_light of the occluder passes: (direction, 1), or zeros for each pixel's dominant direction."""
    if light is None:
        return np.zeros(4, np.float32)
    d = np.asarray(light, np.float64)
    return np.array([*(d / np.linalg.norm(d)), 1.0], np.float32)


def sun_uniform(sun) -> np.ndarray:
    """u_sun of the occluder passes: (unit direction, cone half-angle rad) or zeros (no sun layer)."""
    if sun is None:
        return np.zeros(4, np.float32)
    d = np.asarray(sun[:3], np.float64)
    return np.array([*(d / np.linalg.norm(d)), float(sun[3])], np.float32)


def pow2_capacity(n: int) -> int:
    """Instances a growing buffer reserves for n: the next power of two, at least 16."""
    return max(16, 1 << int(np.ceil(np.log2(max(n, 1)))))
