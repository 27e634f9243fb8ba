"""The procedural textures (deterministic, seeded; TEX_RES texels square, tileable): stone
blocks and bricks in running bond, flagstones, wood planks and their varnished variant, plaster
bumps, each a TextureSet; and the tileable noise, smoothstep and relief scaling they are made
from."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from .texture_maps import TextureSet, srgb8

TEX_RES = 256


def periodic_noise(rng, n, sigma_u, sigma_v=None):
    """Tileable gaussian-filtered white noise (std 1). sigma in pixels (u = columns)."""
    sigma_v = sigma_u if sigma_v is None else sigma_v
    white = rng.standard_normal((n, n))
    f = np.fft.fftfreq(n)
    fv, fu = np.meshgrid(f, f, indexing="ij")
    filt = np.exp(-2.0 * math.pi**2 * ((fu * sigma_u) ** 2 + (fv * sigma_v) ** 2))
    out = np.real(np.fft.ifft2(np.fft.fft2(white) * filt))
    out -= out.mean()
    return out / (out.std() + 1e-12)


def fbm(rng, n, sigma, octaves=4, gain=0.5, aniso=1.0):
    acc = np.zeros((n, n))
    amp, tot = 1.0, 0.0
    for _ in range(octaves):
        acc += amp * periodic_noise(rng, n, sigma * aniso, sigma)
        tot += amp
        amp *= gain
        sigma *= 0.5
    return acc / tot


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def scale_relief(h, texel_m, tilt99_deg):
    """Scale a relief (any units) so that 99 % of its texels tilt the normal by at most
    tilt99_deg (the grooves' and bevels' slopes; the flat tops stay flat)."""
    gx = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) / (2 * texel_m)
    gy = (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0)) / (2 * texel_m)
    slope = np.percentile(np.hypot(gx, gy), 99)
    return h * (math.tan(math.radians(tilt99_deg)) / max(slope, 1e-12))


def _quantise(x, step):
    return np.round(x / step) * step


def tex_running_bond(
    name, seed, tile_m, rows, cols, mortar_px, bevel_px, base_srgb, mortar_srgb, tint_var, noise_amp,
    relief_bevel_px, tilt99_deg,
):
    """Blocks / bricks in running bond (rows x cols per tile, every other row shifted by half).

    The normal map's relief: block edges rounded over relief_bevel_px (wide enough to read at
    render resolution), each block's edges +-15 % higher or lower, a gentle undulation; no
    per-texel noise (it would only alias)."""
    n = TEX_RES
    rng = np.random.default_rng(seed)
    bh, bw = n / rows, n / cols
    r = np.arange(n)[:, None] + 0.5
    c = np.arange(n)[None, :] + 0.5
    row = np.floor(r / bh).astype(int) % rows
    shift = (row % 2) * (bw / 2)
    cc = (c + shift) % n
    col = np.floor(cc / bw).astype(int) % cols
    dy = r - row * bh
    dx = cc - col * bw
    edge = np.minimum(np.minimum(dx, bw - dx), np.minimum(dy, bh - dy))
    tint = 1.0 + tint_var * rng.uniform(-1, 1, size=(rows, cols))
    hue = rng.uniform(-0.04, 0.04, size=(rows, cols, 3))
    block_tint = tint[row, col][..., None] * (1 + hue[row, col])
    coarse = fbm(rng, n, 10.0, octaves=3)
    fine = periodic_noise(rng, n, 1.2)
    body = smoothstep(mortar_px, mortar_px + bevel_px, edge)
    base = srgb8(base_srgb)[None, None, :] * block_tint
    base = base * (1 + noise_amp * _quantise(0.7 * coarse + 0.3 * fine, 0.25)[..., None])
    base *= (0.82 + 0.18 * body)[..., None]  # darker chipped edges
    mortar = srgb8(mortar_srgb)[None, None, :] * (1 + 0.05 * coarse[..., None])
    inside = (edge > mortar_px)[..., None]
    albedo = np.where(inside, base, mortar)
    texel_m = tile_m / n
    rounded = smoothstep(mortar_px, mortar_px + relief_bevel_px, edge)
    trng = np.random.default_rng(seed + 1000)  # its own stream: the albedo stays as it was
    rounded *= 1.0 + 0.15 * trng.uniform(-1, 1, size=(rows, cols))[row, col]
    height = scale_relief(rounded + 0.08 * coarse * rounded, texel_m, tilt99_deg)
    return TextureSet(name, np.clip(albedo, 0.02, 0.95), height, tile_m)


def tex_stone_blocks():
    return tex_running_bond(
        "stone_blocks",
        101,
        1.0,
        rows=4,
        cols=2,
        mortar_px=2.0,
        bevel_px=5.0,
        base_srgb=(196, 182, 158),
        mortar_srgb=(150, 144, 134),
        tint_var=0.12,
        noise_amp=0.10,
        relief_bevel_px=10.0,  # 4 cm
        tilt99_deg=25.0,
    )


def tex_bricks():
    return tex_running_bond(
        "bricks",
        202,
        1.0,
        rows=16,
        cols=4,
        mortar_px=1.5,
        bevel_px=2.0,
        base_srgb=(200, 128, 98),
        mortar_srgb=(178, 170, 158),
        tint_var=0.15,
        noise_amp=0.08,
        relief_bevel_px=3.0,  # 1.2 cm: bricks are small
        tilt99_deg=20.0,
    )


def tex_flagstones():
    """Irregular flagstones (periodic Voronoi), 2 m per repeat."""
    n = TEX_RES
    rng = np.random.default_rng(303)
    g = 6  # 6 x 6 jittered seeds per tile -> ~0.33 m stones
    gy, gx = np.meshgrid(np.arange(g), np.arange(g), indexing="ij")
    seeds = (np.stack([gy, gx], -1).reshape(-1, 2) + 0.5 + rng.uniform(-0.35, 0.35, (g * g, 2))) * (n / g)
    seeds %= n
    tree = cKDTree(seeds, boxsize=n)
    pr, pc = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5, indexing="ij")
    d, idx = tree.query(np.stack([pr.ravel(), pc.ravel()], -1), k=2)
    edge = ((d[:, 1] - d[:, 0]) * 0.5).reshape(n, n)  # ~distance to the cell border, px
    cell = idx[:, 0].reshape(n, n)
    gap, bevel = 1.6, 4.0
    body = smoothstep(gap, gap + bevel, edge)
    tint = 1.0 + 0.18 * rng.uniform(-1, 1, g * g)
    hue = rng.uniform(-0.05, 0.05, (g * g, 3))
    coarse = fbm(rng, n, 8.0, octaves=3)
    fine = periodic_noise(rng, n, 1.0)
    base = srgb8((172, 166, 152))[None, None, :] * (tint[cell][..., None] * (1 + hue[cell]))
    base = base * (1 + 0.12 * _quantise(0.7 * coarse + 0.3 * fine, 0.25)[..., None])
    base *= (0.80 + 0.20 * body)[..., None]
    dirt = srgb8((110, 100, 82))[None, None, :] * (1 + 0.08 * coarse[..., None])
    albedo = np.where((edge > gap)[..., None], base, dirt)
    dome = np.clip(edge / 20.0, 0, 1)
    # relief: pillowed stones (edges rounded over 8 texels = 6 cm) in sunken joints
    pillow = smoothstep(gap, gap + 8.0, edge)
    height = scale_relief(pillow + 0.3 * dome + 0.06 * coarse * pillow, 2.0 / n, 22.0)
    return TextureSet("flagstones", np.clip(albedo, 0.02, 0.95), height, 2.0)


def tex_wood_planks():
    """Floor boards along u: 8 boards of 0.125 m per metre, one butt joint per board per tile."""
    n = TEX_RES
    rng = np.random.default_rng(404)
    boards = 8
    bh = n / boards
    r = np.arange(n)[:, None] + 0.5
    c = np.arange(n)[None, :] + 0.5
    row = np.floor(r / bh).astype(int) % boards
    joint = rng.uniform(0, n, boards)
    cc = (c - joint[row]) % n  # distance along the board from its joint
    dy = r - row * bh
    edge_v = np.minimum(dy, bh - dy)
    edge_u = np.minimum(cc, n - cc)
    edge = np.minimum(edge_v, edge_u)
    gap, bevel = 0.8, 1.5
    body = smoothstep(gap, gap + bevel, edge)
    grain = fbm(rng, n, 2.0, octaves=3, aniso=14.0)  # long streaks along u
    wobble = periodic_noise(rng, n, 30.0, 6.0)
    rings = 0.5 + 0.5 * np.sin(2 * math.pi * (dy / bh * 3.0 + 0.8 * wobble + 0.25 * grain))
    tint = 1.0 + 0.16 * rng.uniform(-1, 1, boards)
    base = srgb8((204, 162, 116))[None, None, :] * tint[row][..., None]
    streak = _quantise(0.10 * grain + 0.10 * (rings - 0.5), 0.02)
    base = base * (1 + streak[..., None])
    base *= (0.75 + 0.25 * body)[..., None]
    albedo = np.where((edge > gap)[..., None], base, srgb8((60, 42, 28))[None, None, :])
    # relief: boards with edges eased over 4 texels (1.6 cm) and a faint grain along them
    eased = smoothstep(gap, gap + 4.0, edge)
    height = scale_relief(eased + 0.02 * grain, 1.0 / n, 14.0)
    return TextureSet("wood_planks", np.clip(albedo, 0.02, 0.95), height, 1.0)


def tex_varnished_planks(planks: TextureSet):
    """The wood planks, varnished: glossy boards (roughness 0.28-0.42 per board) worn rougher in
    streaks along them, rough joints (0.8): the scenes' metallicRoughnessTexture."""
    n = TEX_RES
    rng = np.random.default_rng(505)
    boards = 8
    bh = n / boards
    r = np.arange(n)[:, None] + 0.5
    row = np.floor(r / bh).astype(int) % boards
    dy = r - row * bh
    joints = smoothstep(0.0, 3.0, np.minimum(dy, bh - dy))  # across-board joints only; butt joints stay glossy
    base = rng.uniform(0.28, 0.42, boards)[row]
    wear = smoothstep(0.3, 1.5, periodic_noise(rng, n, 40.0, 4.0))  # streaks along u
    rough = base + 0.2 * wear
    rough = 0.8 + (rough - 0.8) * joints
    return TextureSet("varnished_planks", planks.albedo, planks.height, planks.tile_m,
                      roughness=np.broadcast_to(rough, (n, n)).copy())


def tex_plaster_bumps():
    """Hand-troweled plaster: a normal map only (bumps ~10 cm across, up to ~10 degrees)."""
    n = TEX_RES
    rng = np.random.default_rng(606)
    relief = fbm(rng, n, 10.0, octaves=2, gain=0.4)
    return TextureSet("plaster_bumps", None, scale_relief(relief, 1.0 / n, 10.0), 1.0)
