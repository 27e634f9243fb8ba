"""Occlusion cones around rigid props (the talk's last technique; Kontkanen & Laine 2005): at a point
near a prop, Monte Carlo rays give the solid angle the prop hides and the mean hidden direction,
kept as one cone (axis, cosine of its half-angle) whose solid angle equals the hidden one.

This module is the bake's per-point estimate, in the prop's local frame; the 3D-texture stage of
baker/props.py builds on it. Shapes: points (m, 3), directions (r, 3), per-point results (m, ...).
"""

from __future__ import annotations

import math

import numpy as np

from baker.tracer import Tracer

INSIDE_BACKFACE = 0.5  # a point is inside the prop when most of its hits are back faces ...
INSIDE_HIDDEN = 0.9  # ... and the prop hides nearly all of its sphere (an open or flat prop never does)
DEFAULT_AXIS = np.array([0.0, 1.0, 0.0])  # the axis of an empty cone (nothing hidden)
ORIGIN_EPS = 1e-5  # x the prop's box diagonal: how far along itself each ray starts


def fibonacci_sphere(n: int) -> np.ndarray:
    """n near-uniform unit directions (n, 3) (the Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], 1)


def cone_from_hits(dirs: np.ndarray, hit: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform directions dirs ((m,) r, 3) and which of them the prop hides, hit (m, r) bool ->
    (axis (m, 3) the mean hidden direction, cos_aperture (m,) of the cone with the hidden solid
    angle: 2 pi (1 - cos) = 4 pi f, fraction f (m,) of the sphere hidden)."""
    hit = np.asarray(hit, bool)
    f = hit.mean(axis=1)
    dirs = np.broadcast_to(dirs, hit.shape + (3,))
    mean = np.einsum("mr,mri->mi", hit.astype(np.float64), dirs)
    length = np.linalg.norm(mean, axis=1, keepdims=True)
    axis = np.where(length > 1e-12, mean / np.maximum(length, 1e-30), DEFAULT_AXIS)
    return axis, np.clip(1.0 - 2.0 * f, -1.0, 1.0), f


def prop_cones(positions: np.ndarray, points: np.ndarray, rays: int = 512, max_dist: float = np.inf,
               seed: int = 0) -> dict[str, np.ndarray]:
    """The occlusion cone of a prop (triangles (T, 3, 3), its local frame) at every point (m, 3):
    rays over the whole sphere (a Fibonacci lattice, randomly rotated per point), a hit counts
    within max_dist. Points inside the prop (hidden all round, mostly by back faces) are fully occluded:
    fraction 1, cos_aperture -1. -> {"axis" (m, 3), "cos_aperture" (m,), "fraction" (m,), "inside" (m,),
    "mean" (m, 3) the mean over all rays of hit x direction (what baker/props.py stores)}"""
    points = np.asarray(points, np.float64).reshape(-1, 3)
    tris = np.asarray(positions, np.float64).reshape(-1, 3, 3)
    m = len(points)
    if m == 0 or len(tris) == 0:
        return {"axis": np.tile(DEFAULT_AXIS, (m, 1)), "cos_aperture": np.ones(m), "fraction": np.zeros(m),
                "inside": np.zeros(m, bool), "mean": np.zeros((m, 3))}
    tracer = Tracer(tris.astype(np.float32))
    base = fibonacci_sphere(rays)
    rng = np.random.default_rng(seed)
    rot = _random_rotations(rng, m)  # (m, 3, 3)
    dirs = np.einsum("mij,rj->mri", rot, base)  # (m, r, 3)
    # every ray starts ORIGIN_EPS of the prop's size along itself: a point on a surface (a flat
    # prop's plane holds a row of cell centres) sees past it instead of hitting it at t = 0
    eps = ORIGIN_EPS * float(np.linalg.norm(np.ptp(tris.reshape(-1, 3), axis=0)) or 1.0)
    origins = np.repeat(points, rays, axis=0) + eps * dirs.reshape(-1, 3)
    h = tracer.intersect(origins, dirs.reshape(-1, 3))
    hit = (h["geomID"] >= 0) & (h["tfar"] <= max_dist)
    normal = np.asarray(h["Ng"], np.float64)
    back = hit & (np.einsum("ij,ij->i", normal, dirs.reshape(-1, 3)) > 0)
    hit, back = hit.reshape(m, rays), back.reshape(m, rays)
    # every point's rays are its own rotation of the lattice; the inside test from the share of
    # back faces among the hits
    axis, cos, f = cone_from_hits(dirs, hit)
    inside = (back.sum(1) > INSIDE_BACKFACE * np.maximum(hit.sum(1), 1)) & (f > INSIDE_HIDDEN)
    mean = np.einsum("mr,mri->mi", hit.astype(np.float64), dirs) / rays  # length <= f: filters linearly
    return {"axis": axis, "cos_aperture": np.where(inside, -1.0, cos), "fraction": np.where(inside, 1.0, f),
            "inside": inside, "mean": mean}


def _random_rotations(rng: np.random.Generator, m: int) -> np.ndarray:
    """m uniformly random rotation matrices (m, 3, 3) (QR of Gaussian matrices, sign-fixed)."""
    q, r = np.linalg.qr(rng.normal(size=(m, 3, 3)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    det = np.linalg.det(q)
    q[det < 0, :, 0] *= -1
    return q


def sphere_cone(center: np.ndarray, radius: float, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The exact occlusion cone of a sphere seen from points outside it: (axis (m, 3) toward the
    centre, cos_aperture (m,) = sqrt(1 - (r / D)^2))."""
    v = np.asarray(center, np.float64) - np.asarray(points, np.float64)
    d = np.linalg.norm(v, axis=1)
    return v / d[:, None], np.sqrt(np.clip(1.0 - (radius / d) ** 2, 0.0, 1.0))
