"""Writing the files: write_scene writes a scene's GLB (with KHR_materials_emissive_strength on
its emissive materials) and scene.toml into assets/scenes/NAME/, write_prop a prop's GLB into a
scene's folder; both print a one-line summary."""

from __future__ import annotations

from pathlib import Path

from .glb import add_emissive_strength, write_glb
from .gltf import SceneData, build_gltf
from .scene_toml import write_toml

ASSETS = Path(__file__).resolve().parent.parent  # assets/
OUT_DIR = ASSETS / "scenes"


def write_prop(sc: SceneData, folder: str, name: str):
    out = OUT_DIR / folder / name
    gltf, blob = build_gltf(sc)
    write_glb(out, gltf, blob)
    ntri = sum(len(m.faces) for m in sc.meshes)
    print(f"{out.relative_to(ASSETS.parent)}: {out.stat().st_size / 1024:.0f} KiB, {ntri} triangles")


def write_scene(sc: SceneData, cfg: dict, comment: str):
    out = OUT_DIR / sc.name
    out.mkdir(parents=True, exist_ok=True)
    gltf, blob = build_gltf(sc)
    glb = out / cfg["geometry"]
    write_glb(glb, gltf, blob)
    strengths = {
        m.name: max(m.emissive)
        for m in sc.materials.values()
        if m.emissive is not None and any(x.material == m.name for x in sc.meshes)
    }
    if strengths:
        add_emissive_strength(glb, strengths)
    write_toml(out / "scene.toml", cfg, comment)
    ntri = sum(len(m.faces) for m in sc.meshes)
    area = sum(m.area for m in sc.meshes)
    print(
        f"{glb.relative_to(ASSETS.parent)}: {glb.stat().st_size / 1024:.0f} KiB, {len(sc.meshes)} meshes, "
        f"{ntri} triangles, {area:.1f} m^2"
    )
    return glb
