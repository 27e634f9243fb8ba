"""Lightmap UVs: the artist's TEXCOORD_1 where it is a valid layout, xatlas charts elsewhere, in
one atlas.

[bake] lightmap_uv (BakeConfig.lightmap_uv): "generate" charts every mesh with xatlas;
"TEXCOORD_1" uses every mesh's TEXCOORD_1 and stops with one line naming the mesh and the reason
where one has none or it is not valid; "auto" uses TEXCOORD_1 where valid and xatlas for the rest,
with one line why for each mesh whose TEXCOORD_1 it could not use. Validity (baker/lightmapuv.py)
is checked at the resolution the texel density implies: R x R texels, R = density
sqrt(world area / UV area).

Layout groups, tried in order: all meshes with TEXCOORD_1 as one layout (the file's layout used
as is: the meshes do not overlap each other); else the meshes whose charts run into each other
(primitives of one glTF mesh split by material: an edge with the same position and UV on both
sides), one layout per group; else each mesh alone (the usual export: each mesh its own [0, 1]
layout, and every instance of a mesh the same one). Each group keeps its layout as one rigid
block, scaled only to its R, so the artist's charts, their padding and their texel alignment stay
as drawn. xatlas packs the blocks together with its charts of the other meshes: each block enters
as a placeholder, a flat rectangle one texel larger than the block's box (the texels within
Chebyshev distance < 1 of its triangles: everything its bilinear lookups read); xatlas puts the
rectangle's corners on texel centres and turns or mirrors it in 90 degree steps, and the block
follows that rigid motion onto whole texels, with xatlas's own padding around it, the same as
between its charts. A lone layout with nothing else is the atlas as it is. xatlas cannot take the
layouts directly: Atlas.add_mesh(uvs=...) with ChartOptions.use_input_mesh_uvs applies to every
mesh of an atlas or none and re-packs each UV island on its own (on two islands of one mesh:
each moved by a fraction of a texel and one scaled 30 vs 26.7 texels per unit along u and v, so
neither the artist's layout nor its texel grid), and add_uv_mesh cannot be mixed with 3D meshes.

xatlas 0.0.11's task scheduler loses a wakeup at shutdown: its destructor sets a worker's flag and
notifies the worker's condition variable without holding the worker's mutex, so a worker that has
checked the flag but not yet gone to sleep (just started, or back from its last task) sleeps on
and the destructor's join waits for ever. It hung a test run twice (the main thread in
~TaskScheduler's join, the worker in its condition wait). `forking.settle` therefore waits until every
thread xatlas started is asleep (Linux: /proc/self/task state S) before the atlas is freed; a
sleeping worker is woken by the notify.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from baker import forking
from baker.atlasmesh import AtlasMesh
from baker.errors import DirlightError
from baker.scene import Mesh

if TYPE_CHECKING:
    from baker import lightmapuv

PADDING = 2  # texels between charts: bilinear lookups never reach another chart
MAX_SIZE = 4096  # texels; a larger atlas means the texel density is too high for the scene
SETTLE_TIMEOUT = 5.0  # seconds to wait for xatlas's worker threads to fall asleep before freeing the atlas
MODES = ("auto", "generate", "TEXCOORD_1")  # [bake] lightmap_uv (baker.scene.LIGHTMAP_UV_MODES)
BOX_HALF = 1.0  # texels: a block's box holds every texel centre within this Chebyshev distance of it (its footprint)
MAX_NOTES = 5  # "why" lines printed in auto mode; the rest are counted
CHILD_TRIES = 4  # xatlas runs in a child process (_xatlas); tries before giving up
REPACK = True  # xatlas's charts repacked into a smaller map (baker/atlaspack.py); False: xatlas's own packing
PACK_OPTIONS: dict = {}  # extra xatlas Chart/PackOptions for every atlas (a study's knob: baker/atlasbench.py)


_UNFREED: list = []  # atlases whose workers never settled: never freed (module doc)


def build_atlas(meshes: list[Mesh], texel_density: float, mode: str = "generate",
                log=None, scales: list[float] | None = None) -> tuple[list[AtlasMesh], tuple[int, int]]:
    """Chart and pack all meshes at `texel_density` texels per metre (module doc for `mode`);
    scales (one per mesh, default 1) multiply the density of the meshes xatlas charts (their
    positions are scaled for xatlas alone; an artist's TEXCOORD_1 layout keeps its own density).

    Returns one AtlasMesh per input mesh (vertex mapping, triangles, uv1 in [0, 1], source
    "TEXCOORD_1" or "xatlas" and, for xatlas where the mesh had a TEXCOORD_1, why) and the atlas
    size (W, H) in texels. log: where the auto mode's lines go (None: nowhere)."""
    if mode not in MODES:
        raise DirlightError(f"lightmap_uv must be one of {', '.join(MODES)}, got {mode!r}")
    # the back copies of double-sided meshes (baker/sides.py) have no TEXCOORD_1 of their own: the
    # file's layout is the front's, so they are charted by xatlas in every mode
    strict = [i for i, m in enumerate(meshes) if not getattr(m, "back", False)]
    if mode == "generate" or not any(m.uv1 is not None for m in meshes):
        if mode == "TEXCOORD_1" and strict:
            raise DirlightError(f"mesh '{meshes[strict[0]].name}' has no TEXCOORD_1 (lightmap_uv = \"TEXCOORD_1\"; "
                                f"\"auto\" charts such meshes with xatlas)")
        return _xatlas(_scaled(meshes, scales), texel_density)
    groups, reasons = artist_groups(meshes, texel_density)
    if mode == "TEXCOORD_1" and any(i in reasons for i in strict):
        i = min(i for i in strict if i in reasons)
        raise DirlightError(f"mesh '{meshes[i].name}': {reasons[i]} (lightmap_uv = \"TEXCOORD_1\"; "
                            f"\"auto\" charts such meshes with xatlas)")
    rest = [i for i in range(len(meshes)) if not any(i in g.members for g in groups)]
    out: list[AtlasMesh | None] = [None] * len(meshes)
    if len(groups) == 1 and not rest:  # a lone layout is the atlas as it is
        g = groups[0]
        size = g.size
        transforms = [(np.eye(2), np.zeros(2))]
    else:  # xatlas packs its charts of the rest and one placeholder rectangle per layout
        charted = _scaled([meshes[i] for i in rest], scales and [scales[i] for i in rest])
        generated, size = _xatlas(charted + [_placeholder(g, texel_density) for g in groups], texel_density)
        transforms = [_block_transform(a, g, size) for a, g in zip(generated[len(rest):], groups, strict=True)]
        for i, a in zip(rest, generated, strict=False):
            out[i] = AtlasMesh(a.vmap, a.indices, a.uv1, source="xatlas", reason=reasons.get(i, "no TEXCOORD_1"))
    for g, (rot, origin) in zip(groups, transforms, strict=True):
        for i in g.members:
            m = meshes[i]
            out[i] = AtlasMesh(np.arange(len(m.uv1), dtype=np.int32), m.indices.astype(np.int32),
                               _place(m.uv1, g, rot, origin, size), source="TEXCOORD_1")
    if log is not None:
        _report(meshes, out, groups, reasons, size, log)
    return out, size  # type: ignore[return-value]


def _scaled(meshes: list[Mesh], scales: list[float] | None) -> list:
    """The meshes as xatlas should chart them: positions x scale (texels per metre x scale)."""
    if not scales or all(s == 1.0 for s in scales):
        return meshes
    return [m if s == 1.0 else _Geometry(np.asarray(m.positions, np.float32) * np.float32(s), m.indices, m.normals)
            for m, s in zip(meshes, scales, strict=True)]


def _placeholder(g: Group, texel_density: float) -> Mesh:
    """A flat rectangle one texel larger than the layout's box along each side at texel_density:
    xatlas packs it as one chart (its corners land on texel centres: half-integer texel edges), the
    layout goes inside it, and xatlas's own padding surrounds it."""
    bw, bh = g.box[2] - g.box[0] + 2, g.box[3] - g.box[1] + 2  # box texels + 1
    p = np.float32([[0, 0, 0], [bw, 0, 0], [bw, bh, 0], [0, bh, 0]]) / np.float32(texel_density)
    return Mesh(name="layout", positions=p, normals=np.float32([[0, 0, 1]] * 4), indices=np.int32([[0, 1, 2], [0, 2, 3]]),
                material=0)


def _block_transform(a: AtlasMesh, g: Group, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Where xatlas put a layout's placeholder -> (rot (2, 2), origin (2,)): atlas texel edge
    coordinates = origin + rot (layout texel edge coordinates), rot a signed permutation (xatlas
    turns and mirrors charts in steps of 90 degrees) and origin whole texels, so the layout's texel
    grid lands on the atlas's. The layout's box (edges lx .. hx + 1) sits half a texel inside the
    placeholder, whose corners xatlas puts on texel centres."""
    e = {int(v): a.uv1[k].astype(np.float64) * size for k, v in enumerate(a.vmap)}
    bw, bh = g.box[2] - g.box[0] + 2, g.box[3] - g.box[1] + 2
    if sorted(e) != [0, 1, 2, 3]:
        raise DirlightError("xatlas split a TEXCOORD_1 layout's placeholder (internal); use lightmap_uv = \"generate\"")
    rot = np.column_stack([(e[1] - e[0]) / bw, (e[3] - e[0]) / bh])
    origin = e[0] + np.round(rot) @ (0.5 - np.array(g.box[:2], np.float64))
    if (not np.allclose(rot, np.round(rot), atol=1e-3) or abs(np.linalg.det(np.round(rot))) != 1
            or not np.allclose(origin, np.round(origin), atol=1e-2)):
        raise DirlightError("xatlas scaled or moved a TEXCOORD_1 layout off the texel grid (internal); "
                            "use lightmap_uv = \"generate\"")
    return np.round(rot), np.round(origin)


@dataclass
class Group:
    """Meshes laid out together in one TEXCOORD_1 layout: members (mesh indices), the layout's
    texel grid size (R, R) and its box (lx, ly, hx, hy), inclusive texel-centre bounds."""

    members: list[int]
    size: tuple[int, int]
    box: tuple[int, int, int, int]
    verdict: lightmapuv.Verdict


def _corners(m: Mesh) -> tuple[np.ndarray, np.ndarray]:
    return m.positions[m.indices].astype(np.float64), m.uv1[m.indices].astype(np.float64)


def _try(meshes: list[Mesh], members: list[int], texel_density: float) -> Group | lightmapuv.Verdict:
    """The members' TEXCOORD_1 as one layout: a Group when valid, else the failed verdict."""
    pos, uv = (np.concatenate(a) for a in zip(*(_corners(meshes[i]) for i in members), strict=True))
    from baker import lightmapuv  # numba: imported where used (the xatlas child never is)

    r = lightmapuv.resolution(pos, uv, texel_density)
    if r > MAX_SIZE:
        return lightmapuv.Verdict(False, f"needs {r}x{r} texels at {texel_density:g} texels/m (max {MAX_SIZE})", (r, r))
    v = lightmapuv.check(pos, uv, (r, r), texel_density)
    if not v.ok:
        return v
    return Group(list(members), (r, r), _box(uv, (r, r)), v)


def artist_groups(meshes: list[Mesh], texel_density: float) -> tuple[list[Group], dict[int, str]]:
    """The TEXCOORD_1 layouts that are valid (module doc: all together, then meshes joined by
    charts, then one by one) and, for every mesh with a TEXCOORD_1 left out, the reason."""
    have = [i for i, m in enumerate(meshes) if m.uv1 is not None]
    reasons = {i: "no TEXCOORD_1" for i, m in enumerate(meshes) if m.uv1 is None}
    if len(have) > 1:
        g = _try(meshes, have, texel_density)
        if isinstance(g, Group):
            return [g], reasons
    groups = []
    for members in _joined(meshes, have):
        g = _try(meshes, members, texel_density) if len(members) > 1 else None
        if isinstance(g, Group):
            groups.append(g)
            continue
        for i in members:
            g = _try(meshes, [i], texel_density)
            if isinstance(g, Group):
                groups.append(g)
            else:
                reasons[i] = f"TEXCOORD_1 is not a valid lightmap layout: {g.reason}"
    return groups, reasons


def _joined(meshes: list[Mesh], have: list[int]) -> list[list[int]]:
    """The meshes of `have` in groups whose UV charts run into each other (lightmapuv.charts
    across meshes), each group sorted; singletons for the rest."""
    if len(have) < 2:
        return [[i] for i in have]
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from baker import lightmapuv

    pos, uv = (np.concatenate(a) for a in zip(*(_corners(meshes[i]) for i in have), strict=True))
    owner = np.repeat(np.arange(len(have)), [len(meshes[i].indices) for i in have])
    ok = np.isfinite(uv).all(axis=(1, 2))
    chart, n, _ = lightmapuv.charts(pos[ok], uv[ok])
    link = coo_matrix((np.ones(int(ok.sum())), (owner[ok], chart)), shape=(len(have), n)).tocsr()
    k, comp = connected_components(link @ link.T, directed=False)
    return [[have[j] for j in np.flatnonzero(comp == c)] for c in range(k)]


def _box(uv: np.ndarray, size: tuple[int, int]) -> tuple[int, int, int, int]:
    """Texel centres within Chebyshev distance < BOX_HALF of the triangles uv (T, 3, 2) on a
    (W, H) grid -> inclusive bounds (lx, ly, hx, hy)."""
    x = uv.reshape(-1, 2) * np.asarray(size, np.float64) - 0.5
    lo = np.floor(x.min(0) - BOX_HALF).astype(int) + 1
    hi = np.ceil(x.max(0) + BOX_HALF).astype(int) - 1
    return int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])


def _place(uv: np.ndarray, g: Group, rot: np.ndarray, origin: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A layout's UVs (k, 2) on its own (R, R) grid -> atlas UVs: turned or mirrored in steps of
    90 degrees, moved by whole texels, scaled; nothing else (_block_transform)."""
    edges = uv.astype(np.float64) * np.asarray(g.size, np.float64)
    return ((origin + edges @ rot.T) / np.asarray(size, np.float64)).astype(np.float32)


def uv_sources(meshes: list[Mesh], atlas: list[AtlasMesh]) -> list[dict]:
    """Per mesh, for the bake manifest: its name, where its lightmap UV came from ("TEXCOORD_1"
    or "xatlas") and, for xatlas, why its TEXCOORD_1 was not used."""
    return [{"mesh": m.name, "source": a.source, **({"reason": a.reason} if a.reason else {})}
            for m, a in zip(meshes, atlas, strict=True)]


def _report(meshes, out, groups, reasons, size, log) -> None:
    """The auto mode's lines: why each mesh with a TEXCOORD_1 got xatlas, and what went where."""
    why = [i for i, a in enumerate(out) if a.source == "xatlas" and meshes[i].uv1 is not None]
    for i in why[:MAX_NOTES]:
        log(f"lightmap UV: mesh '{meshes[i].name}' charted by xatlas: {reasons[i]}")
    if len(why) > MAX_NOTES:
        log(f"lightmap UV: {len(why) - MAX_NOTES} more meshes with an invalid TEXCOORD_1 charted by xatlas")
    n_art = sum(len(g.members) for g in groups)
    used = sum(g.verdict.texels for g in groups)
    log(f"lightmap UV: {n_art} of {len(meshes)} meshes on their TEXCOORD_1 ({len(groups)} layouts, "
        f"{used} texels), {len(meshes) - n_art} charted by xatlas; atlas {size[0]}x{size[1]}")


def _xatlas(meshes: list[Mesh], texel_density: float, pack: dict | None = None) -> tuple[list[AtlasMesh], tuple[int, int]]:
    """Every mesh charted and packed by xatlas, in a child interpreter that is tried again if a
    signal kills it. xatlas 0.0.11 segfaults now and then inside Atlas.generate (a crash in one of
    its native threads: a timing race). Measured: after one Mitsuba llvm_ad_rgb render in the
    process, 2 of 3 loops of 60 atlases of the leak room crashed and so did 2 of 3 full-suite
    runs; without Dr.Jit, 0 of 6 loops of 20 and 0 of 40 fresh processes, but 1 of 6 runs of the
    bake tests; children crashed too (2 of 60) while their parent held Dr.Jit's threads. A child
    costs about 0.2 s per atlas. Its charts are then repacked (baker/atlaspack.py) unless
    REPACK is off."""
    atlas, size = _xatlas_isolated(meshes, texel_density, {**PACK_OPTIONS, **(pack or {})})
    if not REPACK:
        return atlas, size
    from baker.atlaspack import repack  # numba: imported where used (the xatlas child never is)

    return repack([m.positions for m in meshes], atlas, size, MAX_SIZE)


@dataclass
class _Geometry:
    """What xatlas reads of a Mesh, picklable for the child process."""

    positions: np.ndarray
    indices: np.ndarray
    normals: np.ndarray


def _xatlas_isolated(meshes: list[Mesh], texel_density: float,
                     pack: dict | None = None) -> tuple[list[AtlasMesh], tuple[int, int]]:
    """_xatlas_here in a fresh interpreter (not multiprocessing: that re-imports the caller's
    __main__), the geometry in and the atlas or the DirlightError out as a pickle, up to
    CHILD_TRIES times. The pickles go through files, not pipes: a process forked while the child
    runs (a local Dask cluster's workers start on a thread beside the atlas: baker/cluster.py)
    inherits a copy of a pipe's write end, so the child would never see its input's end, nor the
    parent its output's (it hung so once in a `daskbench`); a file ends where it ends, and the
    parent waits for the child's exit."""
    import pickle
    import subprocess
    import tempfile

    geometry = pickle.dumps(([_Geometry(m.positions, m.indices, m.normals) for m in meshes], texel_density, pack))
    with tempfile.TemporaryDirectory(prefix="dirlight-xatlas-") as tmp:
        src, dst, err = Path(tmp) / "in.pickle", Path(tmp) / "out.pickle", Path(tmp) / "err.txt"
        src.write_bytes(geometry)
        for _ in range(CHILD_TRIES):  # a child killed by a signal (xatlas's crash) is tried again
            with open(src, "rb") as fin, open(dst, "wb") as fout, open(err, "wb") as ferr:
                rc = subprocess.run([sys.executable, "-c", "import baker.atlas as a; a._child()"],
                                    stdin=fin, stdout=fout, stderr=ferr).returncode
            if rc >= 0:
                break
        if rc != 0:
            raise RuntimeError(f"xatlas child process failed ({rc}): {err.read_bytes().decode(errors='replace')[-2000:]}")
        ok, value = pickle.loads(dst.read_bytes())
    if not ok:
        raise DirlightError(value)
    return value


def _child() -> None:
    """The child of _xatlas_isolated: pickled (geometry, density) on stdin, (ok, result) on stdout."""
    import pickle

    geometry, density, pack = pickle.loads(sys.stdin.buffer.read())
    try:
        out = (True, _xatlas_here(geometry, density, pack))
    except DirlightError as e:
        out = (False, str(e))
    sys.stdout.buffer.write(pickle.dumps(out))


def _xatlas_here(meshes: list, texel_density: float, pack: dict | None = None) -> tuple[list[AtlasMesh], tuple[int, int]]:
    import xatlas

    before = forking.threads()
    atlas = xatlas.Atlas()
    workers = forking.threads() - before
    try:
        return _generate(atlas, meshes, texel_density, pack)
    finally:
        if forking.settle(workers, SETTLE_TIMEOUT):
            del atlas  # freed here, with its workers asleep
        else:  # freeing it now risks the very hang the wait guards against: keep it, unfreed
            _UNFREED.append(atlas)
            print(f"dirlight: note: xatlas's workers did not settle in {SETTLE_TIMEOUT:g} s; its atlas is left "
                  "unfreed until the process ends", file=sys.stderr)


def _generate(atlas, meshes: list[Mesh], texel_density: float, options: dict | None = None) -> tuple[list[AtlasMesh], tuple[int, int]]:
    import xatlas

    for m in meshes:
        atlas.add_mesh(m.positions, m.indices.astype(np.uint32), m.normals)
    pack = xatlas.PackOptions()
    pack.texels_per_unit = float(texel_density)
    pack.padding = PADDING
    pack.bilinear = True
    pack.resolution = 0
    pack.rotate_charts = True
    chart = xatlas.ChartOptions()
    for k, v in (options or {}).items():
        setattr(chart if hasattr(chart, k) and not hasattr(pack, k) else pack, k, v)
    atlas.generate(chart, pack)
    if atlas.atlas_count != 1:
        raise DirlightError(f"xatlas made {atlas.atlas_count} atlases; expected one (lower --texel-density)")
    w, h = int(atlas.width), int(atlas.height)
    if max(w, h) > MAX_SIZE:
        raise DirlightError(f"lightmap would be {w}x{h} texels (max {MAX_SIZE}); lower --texel-density")
    out = []
    for i in range(len(meshes)):
        vmap, idx, uv = atlas[i]
        out.append(AtlasMesh(vmap.astype(np.int32), idx.astype(np.int32), uv.astype(np.float32)))
    return out, (w, h)
