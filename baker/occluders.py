"""Dynamic occluders placed at a time t: paths, the procedural capsule walker, and meshes to draw them.

Pure array functions (numpy in, numpy out). `frame_occluders(scene, t)` turns the scene's
[[occluder]] entries into the world-space primitives the occluder passes draw (docs/design.md §3.8:
spheres and capsules, each with its light cone and influence distance); props are passed on as
their rigid transforms for the occlusion-volume stage.

The walker follows Iwanicki's "characters approximated by spheres and capsules": a 13-capsule
body in the character's local frame (metres, y up, facing +z, feet on y = 0, left at +x), its
legs driven by a stride phase that is tied to the distance walked, so a foot on the ground stays
put in the world (no foot sliding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from baker.scene import (
    CHARACTER_LODS,
    CapsuleOccluder,
    CharacterOccluder,
    PropOccluder,
    Scene,
    SphereOccluder,
    SphereSetOccluder,
)

DEFAULT_HEADING = np.array([0.0, 0.0, 1.0])  # where a path that goes nowhere faces
DEFAULT_INFLUENCE_RADII = 3.0  # influence distance / primitive radius when neither [shadows] nor the entry sets one
LENGTH_EPS = 1e-9  # metres: shorter path segments do not count

# Walk cycle, as fractions of the character's height h (body proportions after Drillis & Contini
# 1966: hip joint 0.53 h, thigh 0.245 h, shin 0.246 h, ankle 0.039 h, shoulder 0.818 h).
STRIDE = 0.7  # stride (two steps) / h: ~1.26 m at 1.8 m, a relaxed walk (step ~0.35 h)
DUTY = 0.6  # fraction of a stride that each foot is on the ground (walking: 0.6, both feet down 20 %)
HIP_Y = 0.51  # hip joint height / h at mid-stance, the highest point of the pelvis bob
BOB = 0.035  # pelvis drop / h at double support (legs spread: the straight leg must still reach)
HIP_X = 0.05  # hip joint half-spacing / h
THIGH, SHIN = 0.245, 0.246  # bone lengths / h
ANKLE_Y = 0.039  # ankle height / h
LIFT = 0.06  # highest foot lift in swing / h
SHOULDER_X, SHOULDER_Y = 0.125, 0.80  # shoulder joint / h
UPPER_ARM, FOREARM = 0.17, 0.21  # shoulder-elbow and elbow-mid-hand / h
ARM_SWING_DEG = 20.0  # shoulder swing amplitude, opposite to the leg of the same side
ELBOW_BEND_DEG = 15.0  # forearm ahead of the upper arm (more when the arm swings forward)
HEAD_Y, HEAD_R = 0.935, 0.065  # head centre and radius / h (top of the head at h at mid-stance)
TORSO = (0.62, 0.75, 0.08)  # torso capsule: bottom, top, radius / h
PELVIS = (0.04, 0.025, 0.065)  # pelvis capsule: half-width, height above the hip joints, radius / h
LIMB_R = dict(upper_arm=0.024, forearm=0.02, thigh=0.04, shin=0.03, foot=0.025)  # capsule radii / h
FOOT = (0.025, 0.085)  # heel behind and toe ahead of the ankle / h


@dataclass
class OccluderSet:
    """Every occluder of a scene at one time, world space, metres.

    Per-primitive arrays run over the spheres first, then the capsules (n + m entries).
    influence: distance from a sphere's centre / a capsule's segment at which the primitive's
    occlusion has faded to zero. Props are not primitives: prop_matrices holds each prop's
    model matrix R S | t (column vectors: world = M @ [glTF local, 1]; baker.props.rigid takes
    the R | t that places the baked, already scaled prop frame), with its light cone and
    influence (nan: the baked margin)."""

    spheres: np.ndarray  # (n, 4) centre xyz, radius
    capsules: np.ndarray  # (m, 7) a xyz, b xyz, radius
    cone_deg: np.ndarray  # (n + m,) light-cone half-angle, degrees
    influence: np.ndarray  # (n + m,) metres
    owner: np.ndarray  # (n + m,) int32, index into scene.occluders
    method: str = "exact"  # [shadows].method: "exact" | "approx"
    prop_matrices: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))  # (k, 4, 4)
    prop_owner: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # (k,)
    prop_cone_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (k,) light-cone half-angle
    prop_influence: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (k,) metres; nan: the baked margin

    def __len__(self) -> int:
        return len(self.spheres) + len(self.capsules)


# ---------------------------------------------------------------- paths
def path_position(path: np.ndarray, speed: float, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Where an occluder walking `path` ((k, 3) waypoints, k >= 1) at `speed` m/s is at time t s.

    It goes back and forth (ping-pong): to the last point, then back to the first, period
    2 x length / speed, so the position is continuous in t. Returns (position (3,), heading (3,)),
    heading the unit direction of motion; a path of one point, of repeated points only, or speed 0
    stands still at path[0] facing its first segment (or +z). Zero-length segments are skipped."""
    p = np.asarray(path, np.float64).reshape(-1, 3)
    seg = np.diff(p, axis=0)
    lens = np.linalg.norm(seg, axis=1)
    moving = np.flatnonzero(lens > LENGTH_EPS)
    if len(moving) == 0:
        return p[0].copy(), DEFAULT_HEADING.copy()
    total = float(lens.sum())
    if speed <= 0.0:
        return p[0].copy(), seg[moving[0]] / lens[moving[0]]
    s = math.fmod(speed * t, 2.0 * total)
    if s < 0.0:
        s += 2.0 * total
    backward = s > total
    if backward:
        s = 2.0 * total - s
    cum = np.concatenate([[0.0], np.cumsum(lens)])
    # the segment with cum[k] <= s < cum[k + 1] has length > 0; s = total falls on the last moving one
    k = min(int(np.searchsorted(cum, s, side="right")) - 1, int(moving[-1]))
    f = min(max((s - cum[k]) / lens[k], 0.0), 1.0)
    heading = seg[k] / lens[k]
    return p[k] + f * seg[k], -heading if backward else heading


def distance_travelled(speed: float, t: float) -> float:
    """Metres walked by time t (the walk cycle's clock: there and back both count)."""
    return max(speed, 0.0) * t


# ---------------------------------------------------------------- the walker
def _foot(q: float, h: float) -> tuple[float, float]:
    """(z, lift) of a foot at its own phase q in [0, 1): on the ground (stance) it moves back at
    the walking speed, so it is still in the world; in swing it eases forward and lifts."""
    reach = 0.5 * STRIDE * DUTY * h
    if q < DUTY:
        return reach * (1.0 - 2.0 * q / DUTY), 0.0
    u = (q - DUTY) / (1.0 - DUTY)
    w = 0.5 - 0.5 * math.cos(math.pi * u)
    return reach * (2.0 * w - 1.0), LIFT * h * math.sin(math.pi * u)


def _knee(hip: np.ndarray, ankle: np.ndarray, h: float) -> np.ndarray:
    """Two-bone IK in the leg's y-z plane, the knee bending forward (+z); an ankle out of reach
    straightens the leg (the shin then stretches by the shortfall, under 1 % here)."""
    l1, l2 = THIGH * h, SHIN * h
    v = ankle - hip
    d = float(np.hypot(v[1], v[2]))
    dd = min(max(d, abs(l1 - l2) + 1e-6 * h), (l1 + l2) * (1.0 - 1e-9))
    alpha = math.acos(min(max((l1 * l1 + dd * dd - l2 * l2) / (2.0 * l1 * dd), -1.0), 1.0))
    vz, vy = v[2] / max(d, 1e-12), v[1] / max(d, 1e-12)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array([hip[0], hip[1] + l1 * (vz * sa + vy * ca), hip[2] + l1 * (vz * ca - vy * sa)])


def walk_joints(height: float, phase: float) -> dict[str, np.ndarray]:
    """Joint positions (3,) of the walker, local frame, at stride phase (cycles; 1 = one stride
    = STRIDE x height walked). Phase 0: left heel strike (left foot ahead). Left is +x."""
    h = float(height)
    p = phase % 1.0
    hip_y = h * (HIP_Y - BOB * 0.5 * (1.0 - math.cos(4.0 * math.pi * (p - 0.5 * DUTY))))
    drop = hip_y - HIP_Y * h  # <= 0: the upper body bobs with the pelvis
    j: dict[str, np.ndarray] = {"pelvis": np.array([0.0, hip_y, 0.0])}
    for side, sx, q in (("l", 1.0, p), ("r", -1.0, (p + 0.5) % 1.0)):
        z, lift = _foot(q, h)
        hip = np.array([sx * HIP_X * h, hip_y, 0.0])
        ankle = np.array([sx * HIP_X * h, ANKLE_Y * h + lift, z])
        j[f"hip_{side}"], j[f"ankle_{side}"], j[f"knee_{side}"] = hip, ankle, _knee(hip, ankle, h)
        j[f"heel_{side}"] = np.array([ankle[0], LIMB_R["foot"] * h + lift, z - FOOT[0] * h])
        j[f"toe_{side}"] = np.array([ankle[0], LIMB_R["foot"] * h + lift, z + FOOT[1] * h])
        # the arm swings with the opposite leg: back while its own leg is ahead
        swing = math.radians(ARM_SWING_DEG) * -sx * math.cos(2.0 * math.pi * p)
        fore = swing + math.radians(ELBOW_BEND_DEG) + 0.5 * max(swing, 0.0)
        shoulder = np.array([sx * SHOULDER_X * h, SHOULDER_Y * h + drop, 0.0])
        elbow = shoulder + UPPER_ARM * h * np.array([0.0, -math.cos(swing), math.sin(swing)])
        j[f"shoulder_{side}"], j[f"elbow_{side}"] = shoulder, elbow
        j[f"hand_{side}"] = elbow + FOREARM * h * np.array([0.0, -math.cos(fore), math.sin(fore)])
    j["head"] = np.array([0.0, HEAD_Y * h + drop, 0.0])
    j["torso_lo"] = np.array([0.0, TORSO[0] * h + drop, 0.0])
    j["torso_hi"] = np.array([0.0, TORSO[1] * h + drop, 0.0])
    return j


def character_capsules(height: float, phase: float, lod: int = CHARACTER_LODS[-1]) -> np.ndarray:
    """The walker at stride `phase` as (m, 7) capsules (a xyz, b xyz, radius), local frame.

    lod (primitives, baker.scene.CHARACTER_LODS): 13 = head (a = b: a sphere), torso, pelvis,
    upper/lower arms, upper/lower legs, feet; 6 = head, trunk, one capsule per arm and per leg;
    3 = head, trunk with the arms, both legs in one; 1 = one capsule for the whole body.
    Every primitive lies within 0 <= y <= height, and at every level the lowest one touches y = 0
    while a foot is on the ground (the full walker's feet lie flat on it)."""
    if lod not in CHARACTER_LODS:
        raise ValueError(f"lod must be one of {CHARACTER_LODS}, got {lod!r}")
    h = float(height)
    j = walk_joints(h, phase)

    def cap(a, b, r):
        return [*a, *b, r * h]

    head = cap(j["head"], j["head"], HEAD_R)
    if lod == 1:
        r = 0.12
        return np.array([cap([0, r * h, 0], [0, (1.0 - r) * h + (j["head"][1] - HEAD_Y * h), 0], r)])
    if lod == 3:
        mid_hip = 0.5 * (j["hip_l"] + j["hip_r"])
        mid_ankle = 0.5 * (j["ankle_l"] + j["ankle_r"])
        r_leg = 0.07
        foot = np.array([0.0, r_leg * h, mid_ankle[2]])
        return np.array([head, cap(mid_hip + [0, 0.03 * h, 0], j["torso_hi"], 0.11), cap(mid_hip, foot, r_leg)])
    if lod == 6:
        caps = [head, cap(j["pelvis"] + [0, PELVIS[1] * h, 0], j["torso_hi"], TORSO[2])]
        r_leg = LIMB_R["thigh"]
        for s in "lr":
            sole = j[f"ankle_{s}"] + [0.0, (r_leg - ANKLE_Y) * h, 0.0]  # the leg's end touches the ground in stance
            caps.append(cap(j[f"shoulder_{s}"], j[f"hand_{s}"], LIMB_R["upper_arm"]))
            caps.append(cap(j[f"hip_{s}"], sole, r_leg))
        return np.array(caps)
    pel = j["pelvis"] + [0.0, PELVIS[1] * h, 0.0]
    caps = [head, cap(j["torso_lo"], j["torso_hi"], TORSO[2]),
            cap(pel - [PELVIS[0] * h, 0, 0], pel + [PELVIS[0] * h, 0, 0], PELVIS[2])]
    for s in "lr":
        caps += [cap(j[f"shoulder_{s}"], j[f"elbow_{s}"], LIMB_R["upper_arm"]),
                 cap(j[f"elbow_{s}"], j[f"hand_{s}"], LIMB_R["forearm"]),
                 cap(j[f"hip_{s}"], j[f"knee_{s}"], LIMB_R["thigh"]),
                 cap(j[f"knee_{s}"], j[f"ankle_{s}"], LIMB_R["shin"]),
                 cap(j[f"heel_{s}"], j[f"toe_{s}"], LIMB_R["foot"])]
    return np.array(caps)


def heading_frame(heading: np.ndarray) -> np.ndarray:
    """(3, 3) rotation about y taking local +z to the horizontal part of heading (columns: where
    local x, y, z go); a vertical or zero heading keeps +z."""
    hx, hz = float(heading[0]), float(heading[2])
    n = math.hypot(hx, hz)
    hx, hz = (hx / n, hz / n) if n > LENGTH_EPS else (0.0, 1.0)
    return np.array([[hz, 0.0, hx], [0.0, 1.0, 0.0], [-hx, 0.0, hz]])


# ---------------------------------------------------------------- one frame
def _euler_xyz(deg: np.ndarray) -> np.ndarray:
    """Rotation about x, then y, then z (degrees): Rz @ Ry @ Rx."""
    x, y, z = np.radians(deg)
    rx = np.array([[1, 0, 0], [0, math.cos(x), -math.sin(x)], [0, math.sin(x), math.cos(x)]])
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rz = np.array([[math.cos(z), -math.sin(z), 0], [math.sin(z), math.cos(z), 0], [0, 0, 1]])
    return rz @ ry @ rx


def frame_occluders(scene: Scene, t: float) -> OccluderSet:
    """Every [[occluder]] of `scene` placed at time t (seconds), world space (see OccluderSet).

    Spheres and capsules follow their paths; characters walk theirs feet on the path's points,
    facing the heading, stride phase = distance walked / (STRIDE x height). cone_deg and
    influence come from the entry, else [shadows], else (influence) 3 x the primitive's radius."""
    spheres, capsules, s_meta, c_meta, props, prop_owner, prop_meta = [], [], [], [], [], [], []
    defaults = scene.shadows
    for i, occ in enumerate(scene.occluders):
        pos, heading = path_position(occ.path, occ.speed, t)
        cone = defaults.cone_deg if occ.cone_deg is None else occ.cone_deg
        influence = occ.influence if occ.influence is not None else defaults.influence
        if isinstance(occ, SphereOccluder):
            spheres.append([*pos, occ.radius])
            s_meta.append((cone, influence, i))
        elif isinstance(occ, CapsuleOccluder):
            capsules.append([*(pos + occ.a), *(pos + occ.b), occ.radius])
            c_meta.append((cone, influence, i))
        elif isinstance(occ, CharacterOccluder):
            phase = distance_travelled(occ.speed, t) / (STRIDE * occ.height)
            local = character_capsules(occ.height, phase, occ.spheres)
            rot = heading_frame(heading)
            for row in local:
                capsules.append([*(rot @ row[0:3] + pos), *(rot @ row[3:6] + pos), row[6]])
                c_meta.append((cone, influence, i))
        elif isinstance(occ, SphereSetOccluder):
            rot = heading_frame(heading)
            for c in occ.spheres:
                spheres.append([*(rot @ c[:3] + pos), c[3]])
                s_meta.append((cone, influence, i))
        elif isinstance(occ, PropOccluder):
            m = np.eye(4)
            m[:3, :3] = _euler_xyz(occ.rotation_deg) * occ.scale[None, :]
            m[:3, 3] = pos
            props.append(m)
            prop_owner.append(i)
            prop_meta.append((cone, np.nan if influence is None else influence))
    sph = np.array(spheres, np.float64).reshape(-1, 4)
    cap = np.array(capsules, np.float64).reshape(-1, 7)
    radii = np.concatenate([sph[:, 3], cap[:, 6]])
    meta = s_meta + c_meta
    influence = np.array([DEFAULT_INFLUENCE_RADII * r if inf is None else inf for (_, inf, _), r in zip(meta, radii, strict=True)])
    return OccluderSet(
        spheres=sph, capsules=cap,
        cone_deg=np.array([c for c, _, _ in meta], np.float64),
        influence=influence.astype(np.float64),
        owner=np.array([o for _, _, o in meta], np.int32),
        method=defaults.method,
        prop_matrices=np.array(props, np.float64).reshape(-1, 4, 4),
        prop_owner=np.array(prop_owner, np.int32),
        prop_cone_deg=np.array([c for c, _ in prop_meta], np.float64),
        prop_influence=np.array([f for _, f in prop_meta], np.float64),
    )


# ---------------------------------------------------------------- meshes to draw them
def _round_mesh(rings: list[tuple[float, float]], segments: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed surface of revolution about +y: `rings` are (latitude, y offset) from the south
    pole to the north pole (exclusive), radius 1; poles at latitude -+90 deg. Unit normals are
    those of the sphere at each latitude (exact for spheres and capsules)."""
    theta = 2.0 * math.pi * np.arange(segments) / segments
    lat = np.array([r[0] for r in rings])
    off = np.array([r[1] for r in rings])
    cl, sl = np.cos(lat)[:, None], np.sin(lat)[:, None]
    nrm = np.stack([cl * np.cos(theta), np.broadcast_to(sl, (len(rings), segments)), cl * -np.sin(theta)], -1)
    pos = nrm.copy()
    pos[..., 1] += off[:, None]
    south, north = np.array([[0.0, -1.0, 0.0]]), np.array([[0.0, 1.0, 0.0]])
    pos = np.concatenate([south + [0, rings[0][1], 0], pos.reshape(-1, 3), north + [0, rings[-1][1], 0]])
    nrm = np.concatenate([south, nrm.reshape(-1, 3), north])
    k = np.arange(segments)
    k1 = (k + 1) % segments
    tris = [np.stack([np.zeros(segments, int), 1 + k1, 1 + k], -1)]  # south cap
    for r in range(len(rings) - 1):
        a, b = 1 + r * segments, 1 + (r + 1) * segments
        tris += [np.stack([a + k, a + k1, b + k1], -1), np.stack([a + k, b + k1, b + k], -1)]
    top, last = 1 + len(rings) * segments, 1 + (len(rings) - 1) * segments
    tris.append(np.stack([np.full(segments, top), last + k, last + k1], -1))  # north cap
    return pos, nrm, np.concatenate(tris)


def _place(pos, nrm, idx, a, b, r):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    axis = b - a
    length = float(np.linalg.norm(axis))
    y = axis / length if length > LENGTH_EPS else np.array([0.0, 1.0, 0.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    rot = np.stack([x, y, z], 1)  # columns: where local x, y, z go (a rotation: keeps the winding)
    return ((pos * r) @ rot.T + 0.5 * (a + b)).astype(np.float32), (nrm @ rot.T).astype(np.float32), idx.astype(np.uint32)


def capsule_mesh(a, b, r: float, segments: int = 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed triangle mesh of the capsule a-b with radius r: (positions (v, 3) f32, outward unit
    normals (v, 3) f32, indices (t, 3) u32, counter-clockwise seen from outside). segments >= 4
    around; each hemisphere has segments / 4 rings."""
    if segments < 4 or r <= 0:
        raise ValueError(f"capsule_mesh needs segments >= 4 and r > 0, got {segments}, {r}")
    half = 0.5 * float(np.linalg.norm(np.asarray(b, float) - np.asarray(a, float))) / r  # in radii
    n = max(segments // 4, 1)
    lats = [(-math.pi / 2 + math.pi / 2 * i / n, -half) for i in range(1, n + 1)]
    lats += [(math.pi / 2 * i / n, half) for i in range(0, n)]
    pos, nrm, idx = _round_mesh(lats, segments)
    return _place(pos, nrm, idx, a, b, r)


def sphere_mesh(c, r: float, segments: int = 16, rings: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed UV sphere at c with radius r, same arrays as capsule_mesh; rings latitude bands
    (default segments / 2)."""
    if segments < 3 or r <= 0:
        raise ValueError(f"sphere_mesh needs segments >= 3 and r > 0, got {segments}, {r}")
    rings = max(rings or segments // 2, 2)
    lats = [(-math.pi / 2 + math.pi * i / rings, 0.0) for i in range(1, rings)]
    pos, nrm, idx = _round_mesh(lats, segments)
    return _place(pos, nrm, idx, c, c, r)
